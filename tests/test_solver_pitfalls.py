"""One test per pitfall of solver-notes.md that applies to mskqp's backends."""

from __future__ import annotations

import warnings
from functools import cache

import numpy as np
import pytest

from mskqp.backends.base import solve_one
from mskqp.backends import base, known_backends, make_solver
from mskqp.backends.base import check_profile
from mskqp.bench.runner import CaseData, Config, run_config
from mskqp.errors import ProfileError
from mskqp.qp.exact import exact_solve
from mskqp.qp.problem import QP


@cache
def _data(case: str, form: str) -> CaseData:
    return CaseData(case, form)


def _run(case, solver, path, profile, form):
    return run_config(Config(case, solver, path, profile, form), _data(case, form))


def test_osqp_default_claims_success_outside_the_optimum():
    # eps 1e-3: activations leave [0, 1] or the optimum while the status says "solved"
    row, frames = _run("case1", "osqp", "native", "default", "full")
    wrong = [f for f in frames if f["found"] and not f["success"]]
    assert row["claimed_but_failed"] == len(wrong) > 0
    assert max(f["activation_error"] for f in wrong) > 1e-4
    assert any(f["bound_violation"] > 1e-9 for f in wrong)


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
    # osqp 1.x warns on every solve() unless raise_error is given
    solver = make_solver("osqp/native:mid")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        for a13 in (0.0, 0.0):
            solve_one(solver, _box_qp(a13))
    assert not caught


def test_proxqp_native_gives_no_stale_answers():
    # WARM_START_WITH_PREVIOUS_RESULT returned "solved" after one iteration with x off
    # by up to 5e-2 on 4-17 % of frames; the native path must never do that
    from proxsuite import proxqp

    row, frames = _run("case5", "proxqp", "native", "high", "full")
    assert row["success_rate"] == 1.0
    assert max(f["activation_error"] for f in frames) <= 1e-9
    solver = make_solver("proxqp/native:high")
    solve_one(solver, _data("case5", "full").batch.frame(0))
    assert solver._qp.settings.initial_guess == proxqp.InitialGuess.COLD_START_WITH_PREVIOUS_RESULT


def test_clarabel_refuses_updates_with_infinite_rows_so_none_are_emitted():
    import clarabel
    import scipy.sparse as sp

    s = clarabel.DefaultSettings()
    s.verbose = False
    with_inf = clarabel.DefaultSolver(sp.csc_matrix(np.eye(2)), np.zeros(2),
                                      sp.csc_matrix(np.eye(2)), np.array([1.0, np.inf]),
                                      [clarabel.NonnegativeConeT(2)], s)
    assert not with_inf.is_data_update_allowed()  # the pitfall, in this clarabel version
    # mskqp's native path on the full form (free multipliers) keeps updating
    solver = make_solver("clarabel/native:mid")
    for qp in map(_data("case1", "full").batch.frame, range(40)):
        assert solve_one(solver, qp).found
    assert solver._updatable and solver.setups <= 3


def test_clarabel_high_passes_residual_checks_yet_misses_the_activations():
    # an interior point stays about sqrt(tol) away from bounds with small multipliers:
    # only the activation error against the exact optimum catches it
    row, frames = _run("case1", "clarabel", "native", "high", "full")
    caught = [f for f in frames if f["found"] and f["failures"].startswith("activation")
              and ";" not in f["failures"]]
    assert caught and row["claimed_but_failed"] >= len(caught)
    assert all(max(f["primal_residual"], f["dual_residual"], f["duality_gap"]) <= 1e-9
               for f in caught)
    assert max(f["activation_error"] for f in caught) > 1e-8


def test_quadprog_refuses_the_singular_full_form_and_solves_the_reduced_one():
    full = make_solver("quadprog:high")
    sol = solve_one(full, _data("case1", "full").batch.frame(0))
    assert not sol.found and "positive definite" in sol.status
    row, _ = _run("case1", "quadprog", "qpsolvers", "high", "reduced")
    assert row["success_rate"] == 1.0


def test_daqp_handles_the_singular_full_form():
    row, frames = _run("case1", "daqp", "native", "high", "full")
    assert row["success_rate"] == 1.0 and row["setups"] == 1
    assert max(f["activation_error"] for f in frames) <= 1e-11


def test_native_warm_start_beats_the_primal_only_initvals_of_qpsolvers():
    # qpsolvers' initvals is a primal-only warm start; the native path keeps the duals too
    native, _ = _run("case1", "osqp", "native", "mid", "reduced")
    through, _ = _run("case1", "osqp", "qpsolvers", "mid", "reduced")
    assert native["median_iterations"] < through["median_iterations"]


def test_highs_tolerance_floor_is_refused_not_ignored():
    pytest.importorskip("highspy")
    info = known_backends()["highs"]
    tight = base.Profile("x", 1e-12, {"primal_feasibility_tolerance": 1e-12})
    with pytest.raises(ProfileError, match="primal_feasibility_tolerance"):
        check_profile(info, tight, "qpsolvers")
