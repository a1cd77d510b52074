"""The backend registry, the accuracy profiles and every backend's dual convention."""

from __future__ import annotations

import shutil

import numpy as np
import pytest

from mskqp.backends.base import solve_one
from mskqp.backends import base, known_backends, load_all, make_solver, parse_spec
from mskqp.backends.base import Profile, check_profile
from mskqp.cli import main
from mskqp.errors import MskqpError, ProfileError, SolverUnavailable
from mskqp.qp.problem import QP, QPSolution, residuals

load_all()
INSTALLED = base.available_backends()
SPECS = [(b, p) for b in INSTALLED for p in base.backend_paths(b)]


def analytic_qp() -> QP:
    """min (x1-1)² + (x2-3)² + (x3-2)² - 14 s.t. x1 + x2 = 1.5, 0 ≤ x1, x2 ≤ 5, x3 free.

    On the line x2 = 1.5 - x1 the minimum would be at x1 = -0.25 < 0, so x1 sits
    on its lower bound: x* = (0, 1.5, 2). Stationarity P x + q + Aᵀy + z = 0 gives
    y = 6 - 2·1.5 = 3 from x2, then z1 = 2 - y = -1 (≤ 0: lower bound active), z2 = z3 = 0.
    """
    return QP(P=np.diag([2.0, 2.0, 2.0]), q=np.array([-2.0, -6.0, -4.0]),
              A=np.array([[1.0, 1.0, 0.0]]), b=np.array([1.5]),
              lb=np.array([0.0, 0.0, -np.inf]), ub=np.array([5.0, 5.0, np.inf]))


X_STAR, Y_STAR, Z_STAR = np.array([0.0, 1.5, 2.0]), np.array([3.0]), np.array([-1.0, 0.0, 0.0])


# -- registry ------------------------------------------------------------------------------

def test_unknown_backend_lists_the_available_ones():
    with pytest.raises(SolverUnavailable) as err:
        parse_spec("gurobi:high")
    msg = str(err.value)
    assert "unknown solver 'gurobi'" in msg
    assert all(name in msg for name in ("osqp", "proxqp", "clarabel"))


def test_missing_backend_names_the_extra_that_installs_it(monkeypatch):
    # Simulate the fault of daqp not being installed.
    real = base._importable
    monkeypatch.setattr(base, "_importable", lambda package: package != "daqp" and real(package))
    with pytest.raises(SolverUnavailable,
                       match=r"'daqp' is not installed: pip install 'mskqp\[daqp\]'"):
        parse_spec("daqp")
    # daqp among the installable ones, whatever else is missing here
    with pytest.raises(SolverUnavailable,
                       match=r"; installable: (\S+ \(pip install [^)]+\), )*daqp "
                             r"\(pip install 'mskqp\[daqp\]'\)"):
        parse_spec("nosuch")


def test_paths_and_profiles_are_checked():
    # without a path: qpsolvers, as the default solver proxqp:tight always meant
    assert parse_spec("osqp:high") == base.SolverSpec("osqp", "qpsolvers", "high")
    assert parse_spec("osqp/native").profile == "default"
    assert parse_spec("exact:tight").path == "native"  # its only path
    with pytest.raises(SolverUnavailable, match="has no path 'native'; paths: qpsolvers"):
        parse_spec("quadprog/native")
    with pytest.raises(SolverUnavailable, match="has no profile 'ultra'"):
        parse_spec("proxqp:ultra")


def test_required_backends_have_both_paths():
    for name in ("osqp", "proxqp", "clarabel"):
        assert base.backend_paths(name) == ["qpsolvers", "native"]


def test_the_cvxpy_reference_has_the_native_path_only():
    pytest.importorskip("cvxpy", reason="the cvxpy reference is the [cvxpy] extra")
    assert base.backend_paths("cvxpy") == ["native"]
    assert parse_spec("cvxpy:tight") == base.SolverSpec("cvxpy", "native", "tight")


# -- profiles ------------------------------------------------------------------------------

SHIPPED = ["clarabel", "cvxpy", "daqp", "exact", "highs", "osqp", "piqp", "proxqp", "quadprog"]


def test_every_shipped_backend_has_the_five_profiles_and_their_tolerances():
    # every file of solvers/ is read (installed or not), each with the five profiles
    assert sorted(known_backends()) == SHIPPED
    for name, info in known_backends().items():
        tol = {p: profile.tolerance for p, profile in info.profiles.items()}
        assert list(tol)[:5] == ["default", "low", "mid", "high", "tight"], name
        assert (tol["low"], tol["mid"], tol["high"], tol["tight"]) == (1e-3, 1e-6, 1e-9,
                                                                        1e-12), name
        assert tol["default"] in (1e-3, 1e-6, 1e-9), name
        # qpbenchmark's rule: relative tolerances 0, so the profile's tolerance is absolute
        for p in ("low", "mid", "high", "tight"):
            rel = {k: v for k, v in info.profiles[p].options.items() if "rel" in k}
            assert all(v == 0.0 for v in rel.values()), (name, p, rel)


@pytest.mark.parametrize("backend, path", SPECS)
def test_every_shipped_profile_is_accepted(backend, path):
    info = known_backends()[backend]
    for profile in info.profiles.values():
        check_profile(info, profile, path)


@pytest.mark.parametrize("backend, path", SPECS)
def test_an_unknown_option_is_an_error_not_ignored(backend, path):
    info = known_backends()[backend]
    base_options = dict(info.profiles["high"].options)
    bad = Profile("typo", 1e-9, {**base_options, "eps_absolute": 1e-9})
    with pytest.raises(ProfileError,
                       match=rf"solvers/{backend}\.toml: profiles\.typo .*eps_absolute"):
        check_profile(info, bad, path)


@pytest.mark.parametrize("backend", [
    "osqp", "proxqp", "clarabel",
    pytest.param("piqp", marks=pytest.mark.skipif("piqp" not in INSTALLED,
                                                  reason="PIQP is the [piqp] extra"))])
def test_a_bad_option_value_is_an_error(backend):
    info = known_backends()[backend]
    name = next(iter(info.profiles["high"].options))
    with pytest.raises(ProfileError, match=name):
        check_profile(info, Profile("bad", 1e-9, {name: "tight"}), "native")


def test_cvxpy_reference_must_name_its_solver():
    # cvxpy would pick OSQP itself (the pitfall cvxpy-default-qp-solver-is-osqp)
    pytest.importorskip("cvxpy", reason="the cvxpy reference is the [cvxpy] extra")
    info = known_backends()["cvxpy"]
    with pytest.raises(ProfileError, match="needs option 'solver'"):
        check_profile(info, Profile("x", 1e-9, {"tol_feas": 1e-9}), "native")


# -- residuals and the dual convention ------------------------------------------------------

def test_residuals_of_a_known_solution_and_of_a_perturbed_one():
    qp = analytic_qp()
    exact = residuals(qp, QPSolution(X_STAR, Y_STAR, Z_STAR, True, "exact"))
    assert max(exact.values()) <= 1e-15
    # x2 moved by d: A x - b = d; stationarity row 2 becomes 2d; gap works out to 2 d².
    d = 1e-3
    moved = residuals(qp, QPSolution(X_STAR + [0, d, 0], Y_STAR, Z_STAR, True, "moved"))
    assert moved["primal"] == pytest.approx(d, rel=1e-9)
    assert moved["dual"] == pytest.approx(2 * d, rel=1e-9)
    assert moved["gap"] == pytest.approx(2 * d**2, rel=1e-6)
    # A wrong dual sign on the active bound shows in the dual residual: |2 z1| = 2.
    flipped = residuals(qp, QPSolution(X_STAR, Y_STAR, -Z_STAR, True, "flipped"))
    assert flipped["dual"] == pytest.approx(2.0)


@pytest.mark.parametrize("backend, path", SPECS)
def test_every_backend_returns_duals_in_mskqps_convention(backend, path):
    sol = solve_one(make_solver(f"{backend}/{path}:high"), analytic_qp())
    assert sol.found, sol.status
    assert np.allclose(sol.x, X_STAR, atol=1e-6)
    assert np.allclose(sol.y, Y_STAR, atol=1e-5)
    assert np.allclose(sol.z_box, Z_STAR, atol=1e-5)
    assert residuals(analytic_qp(), sol)["dual"] <= 1e-6


@pytest.mark.parametrize("backend, path", SPECS)
def test_an_infeasible_frame_fails_on_every_backend(backend, path):
    qp = analytic_qp()
    qp.b = np.array([20.0])  # x1 + x2 = 20 with x1, x2 ≤ 5: no feasible point
    sol = solve_one(make_solver(f"{backend}/{path}:high"), qp)
    # qpsolvers does not raise on infeasibility: found is False, or x is garbage
    assert not sol.found or residuals(qp, sol)["primal"] > 1.0


# -- the backend records: solvers/*.toml --------------------------------------------------------

@pytest.fixture
def solvers_dir(tmp_path, monkeypatch):
    """A copy of the shipped solvers/ folder that a test may break, read by the registry."""
    real = base.data_dir
    folder = tmp_path / "solvers"
    shutil.copytree(real("solvers"), folder)
    monkeypatch.setattr(base, "data_dir", lambda name: folder if name == "solvers" else real(name))
    base.known_backends.cache_clear()
    yield folder
    base.known_backends.cache_clear()  # the next reader reads the shipped folder again


def _replace(old: str, new: str):
    def edit(text: str) -> str:
        assert old in text, old
        return text.replace(old, new, 1)
    return edit


# an edit of solvers/osqp.toml, and the item the message must name
BROKEN_RECORDS = [
    pytest.param(_replace('name = "osqp"', 'name = = "osqp"'), "line 3", id="malformed TOML"),
    pytest.param(_replace('name = "osqp"\n', ""), "name", id="no name"),
    pytest.param(lambda text: text[:text.index("[profiles.")], "profiles", id="no profiles"),
    pytest.param(_replace('qpsolvers = "osqp"', 'qpsolver = "osqp"'), "qpsolver",
                 id="unknown key"),
    pytest.param(_replace("tolerance = 1e-9", 'tolerance = "tight"'), "profiles.high",
                 id="tolerance not a number"),
    pytest.param(_replace("options = { eps_abs = 1e-9, eps_rel = 0.0, max_iter = 100000 }",
                          "options = 3"), "profiles.high", id="options not a table"),
    pytest.param(_replace("tolerance = 1e-9\n", ""), "profiles.high", id="no tolerance"),
    pytest.param(_replace("tolerance = 1e-9\n", "tolerance = 1e-9\ntolerence = 1\n"),
                 "profiles.high", id="unknown profile key"),
]


@pytest.mark.parametrize("edit, item", BROKEN_RECORDS)
def test_a_broken_backend_record_is_a_one_line_error(solvers_dir, edit, item):
    path = solvers_dir / "osqp.toml"
    path.write_text(edit(path.read_text()))
    with pytest.raises(MskqpError) as err:
        known_backends()
    message = str(err.value)
    assert "\n" not in message and message.startswith("osqp.toml: ") and item in message


def test_a_broken_backend_record_stops_the_command_with_one_line(solvers_dir, tmp_path, capsys):
    path = solvers_dir / "osqp.toml"
    path.write_text(path.read_text().replace("tolerance = 1e-9\n", "", 1))
    assert main(["run", "case1", "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert "Traceback" not in err and len(err.splitlines()) == 1
    assert "osqp.toml: profiles.high: needs 'tolerance'" in err
    assert not (tmp_path / "out").exists()
