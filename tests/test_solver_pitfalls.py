"""The solver pitfalls: mskqp's workarounds hold whatever the solver does, and each pitfall
of tests/pitfalls.py is checked against the installed solver, by name (marker `pitfall`)."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import pitfalls
from mskqp.backends import known_backends, make_solver
from mskqp.backends.base import Profile, check_profile, solve_one
from mskqp.errors import ProfileError
from mskqp.qp.exact import exact_solve
from mskqp.qp.problem import QP


# -- each pitfall, judged against the installed versions -----------------------------------

@pytest.mark.pitfall
@pytest.mark.parametrize("pitfall", pitfalls.PITFALLS, ids=lambda p: p.name)
def test_the_pitfall_still_shows(pitfall):
    verdict = pitfalls.judge(pitfall)
    if verdict.status == "not installed":
        pytest.skip(verdict.message())
    if verdict.status == "no longer holds":
        if verdict.drift:  # a new release changed it: news, named, not a red run
            pytest.xfail(verdict.message())
        pytest.fail(verdict.message())


def _fake(holds: bool, distribution: str = "numpy") -> pitfalls.Pitfall:
    return pitfalls.Pitfall("fake-pitfall", "a behaviour", (distribution,),
                            lambda: pitfalls.Observation(holds, "as seen"))


def test_a_verdict_names_the_pitfall_and_the_versions(monkeypatch):
    installed = np.__version__
    monkeypatch.setitem(pitfalls.MEASURED, "numpy", installed)
    assert pitfalls.judge(_fake(True)).message() == "fake-pitfall: holds (as seen)"
    same = pitfalls.judge(_fake(False))
    assert same.status == "no longer holds" and not same.drift
    assert same.message() == ("fake-pitfall: does not show with the versions it was measured "
                              f"with (numpy {installed}): as seen")
    monkeypatch.setitem(pitfalls.MEASURED, "numpy", "0.1")
    gone = pitfalls.judge(_fake(False))
    assert gone.drift == {"numpy": ("0.1", installed)}
    assert gone.message().startswith(
        f"fake-pitfall: no longer holds with numpy {installed} (measured with 0.1): as seen;")
    assert "fake-pitfall  no longer holds  numpy 0.1 -> " + installed in pitfalls.table([gone])


def test_a_check_that_breaks_on_a_new_release_is_drift_not_an_error(monkeypatch):
    def broken() -> pitfalls.Observation:
        raise AttributeError("no attribute 'settings'")

    monkeypatch.setitem(pitfalls.MEASURED, "numpy", "0.1")
    p = pitfalls.Pitfall("fake-pitfall", "a behaviour", ("numpy",), broken)
    verdict = pitfalls.judge(p)
    assert verdict.status == "no longer holds"
    assert "its check raised AttributeError: no attribute 'settings'" in verdict.message()
    monkeypatch.setitem(pitfalls.MEASURED, "numpy", np.__version__)
    with pytest.raises(AttributeError):  # with the measured versions it is a bug of the check
        pitfalls.judge(p)


def test_a_missing_package_names_the_extra_that_installs_it(monkeypatch):
    monkeypatch.setattr(pitfalls, "_version", lambda d: None)
    verdict = pitfalls.judge(_fake(True, "daqp"))
    assert verdict.status == "not installed"
    assert verdict.message() == "fake-pitfall: daqp not installed (pip install 'mskqp[daqp]')"


def test_every_pitfall_concerns_measured_packages_and_has_a_unique_name():
    names = [p.name for p in pitfalls.PITFALLS]
    assert len(names) == len(set(names)) >= 14
    assert all(set(p.packages) <= set(pitfalls.MEASURED) for p in pitfalls.PITFALLS)


# -- mskqp's workarounds: these hold whatever the solvers do --------------------------------

def _box_qp(a13: float) -> QP:
    return QP(np.diag([2.0, 2.0, 2.0]), np.array([-2.0, -6.0, -4.0]),
              np.array([[1.0, 1.0, a13]]), np.array([1.5]), np.zeros(3), np.full(3, 5.0))


@pytest.mark.parametrize("backend", ["osqp", "clarabel"])
def test_sparse_native_paths_rebuild_when_a_new_nonzero_appears(backend):
    # setup once, then update with the same pattern; an entry that was exactly 0 and
    # is not any more needs a new setup, which must still give the right answer
    solver = make_solver(f"{backend}/native:tight")
    for a13, setups in ((0.0, 1), (0.5, 2), (0.25, 2)):
        qp = _box_qp(a13)
        sol = solve_one(solver, qp)
        assert sol.found and solver.setups == setups
        assert np.max(np.abs(sol.x - exact_solve(qp).x)) < 1e-7


def test_osqp_native_solve_emits_no_warning():
    # the workaround of osqp-warns-without-raise-error
    solver = make_solver("osqp/native:mid")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        for a13 in (0.0, 0.0):
            solve_one(solver, _box_qp(a13))
    assert not caught


def test_proxqp_native_is_accurate_on_every_frame():
    # the workaround of proxqp-warm-start-stale-answers: never a stale "solved"
    row, frames = pitfalls.bench_run("case5", "proxqp", "native", "high", "full")
    assert row["success_rate"] == 1.0
    assert max(f["activation_error"] for f in frames) <= 1e-9


def test_clarabel_native_updates_through_the_full_form():
    # the workaround of clarabel-no-update-after-presolve: free multipliers get no bound
    # rows, so the solver is updated, not rebuilt, frame after frame (two setups: the first
    # frame, and once when an entry that was exactly 0 becomes nonzero)
    data = pitfalls.case_frames("case1", "full")
    solver = make_solver("clarabel/native:mid")
    assert all(solve_one(solver, data.batch.frame(k)).found for k in range(data.batch.frames))
    assert solver.setups <= 3 < data.batch.frames


def test_quadprog_solves_the_reduced_form():
    # the workaround of quadprog-refuses-singular-hessian: the reduced form's Hessian is
    # diagonal and positive
    pytest.importorskip("quadprog", reason="quadprog is the [quadprog] extra")
    row, _ = pitfalls.bench_run("case1", "quadprog", "qpsolvers", "high", "reduced")
    assert row["success_rate"] == 1.0


def test_a_highs_option_out_of_range_is_refused_not_ignored():
    # HiGHS reports a refused option by a return status qpsolvers does not read
    pytest.importorskip("highspy", reason="HiGHS is the [highs] extra")
    info = known_backends()["highs"]
    bad = Profile("x", 1e-9, {"primal_feasibility_tolerance": -1.0})
    with pytest.raises(ProfileError, match="primal_feasibility_tolerance"):
        check_profile(info, bad, "qpsolvers")
