"""The per-frame QP: forms agree, the default solver is exact, certification bites,
and the benchmark's expected behaviours show in the numbers."""

from __future__ import annotations

import numpy as np
import pytest

import mskqp
from mskqp.backends.base import Answers, solve_one
from mskqp.pipeline.certify import Tolerances, certify
from mskqp.qp.exact import exact_solve
from mskqp.qp.problem import QPSolution
from support import CASES, FULL_FORM_SOLVER, edited, solved, weak


@pytest.mark.parametrize("name", CASES)
def test_every_frame_certifies_with_the_default_solver(name):
    r = solved(name)
    assert r.ok, r.failures[:3]
    assert r.a.shape == (201, len(r.mtu_names))
    assert r.max_metric("eom_residual") < 1e-8
    assert np.nanmax(np.abs(r.lambda_star)) < 1e-9


@pytest.mark.parametrize("name, reserves", [("case1", None), ("case4", 10.0), ("case5", 10.0)])
def test_the_stacked_eom_residuals_are_the_frame_by_frame_ones(name, reserves):
    # every frame at once against each frame's own terms (FrameTerms.eom_residual), at the
    # answer and at multipliers far from it (residuals of ~1e2 N, not ~1e-12)
    r = mskqp.solve(mskqp.load_case(name), reserves=reserves)
    so, k = r.problem, np.flatnonzero(r.certified)
    rng = np.random.default_rng(5)
    for lam in (r.multipliers[k], 100 * rng.standard_normal(r.multipliers[k].shape)):
        a, tau = r.a[k], r.reserves[k]
        stacked = so.eom_residuals(k, a, lam, tau)
        one_by_one = np.array([so.terms(int(f)).eom_residual(a[i], lam[i], tau[i])
                               for i, f in enumerate(k)])
        # products summed in another order differ by rounding: a few ulps of the terms
        scale = (np.abs(so.B[k]) @ np.abs(a)[..., None])[..., 0].max(axis=1) + np.abs(
            so.c[k]).max(axis=1) + (np.abs(so.motion.phi_q[k]).sum(axis=1)
                                    * np.abs(lam).max(axis=1)[:, None]).max(axis=1)
        assert np.all(np.abs(stacked - one_by_one) <= 64 * np.finfo(float).eps * scale)


@pytest.mark.parametrize("name", CASES)
def test_full_and_reduced_forms_agree(name):
    full, reduced = solved(name, "full"), solved(name, "reduced")
    assert reduced.ok
    assert np.max(np.abs(full.a - reduced.a)) <= 1e-7


@pytest.mark.parametrize("name", CASES)
def test_default_solver_matches_an_exhaustive_active_set_solution(name):
    # Reference without any guess: every active set is tried, KKT decides.
    r = solved(name)
    so = r.problem
    for k in range(0, so.frames, 4):
        ref = exact_solve(so.batch('reduced').frame(k))
        assert ref.found
        assert np.max(np.abs(r.a[k] - ref.x)) <= 1e-9


# case 3 with every F0 five times smaller: E_Lat saturates (a = 1) while E_Med takes the rest
WEAK_CASE3 = (("F0 = 100.0", "F0 = 20.0"), ("F0 = 25.0", "F0 = 5.0"), ("F0 = 50.0", "F0 = 10.0"),
              ("F0 = 50.0", "F0 = 10.0"))


@pytest.fixture(scope="module")
def weak_case3(tmp_path_factory):
    path = tmp_path_factory.mktemp("weak3") / "weak3.toml"
    path.write_text(edited(*WEAK_CASE3, name="case3"))
    r = mskqp.solve(path)
    assert r.ok, r.failures[:3]
    return r


def _steepest_feasible_descent(qp, a: np.ndarray) -> float:
    """min ∇f·d over every feasible direction d at a (A d = 0, d ≥ 0 where a is at its lower
    bound, d ≤ 0 where at its upper, |d_i| ≤ 1), by linear programming (HiGHS): ≥ 0 exactly
    when a is optimal (first-order condition; sufficient, as the QP is convex)."""
    from scipy.optimize import linprog

    lower, upper = a <= qp.lb + 1e-12, a >= qp.ub - 1e-12
    box = [(0.0 if lo else -1.0, 0.0 if up else 1.0) for lo, up in zip(lower, upper)]
    lp = linprog(qp.P @ a + qp.q, A_eq=qp.A, b_eq=np.zeros(qp.A.shape[0]), bounds=box)
    assert lp.status == 0, lp.message
    return float(lp.fun)


def _check_optimal(qp, a: np.ndarray) -> None:
    # feasible: both bounds, and the moment balances (N·m)
    assert np.all(a >= qp.lb) and np.all(a <= qp.ub)
    assert np.max(np.abs(qp.A @ a - qp.b)) <= 1e-9
    # no feasible direction descends
    assert _steepest_feasible_descent(qp, a) >= -1e-12 * np.max(np.abs(qp.P @ a + qp.q))
    # and a finite step along the face (active bounds held) costs more, both ways
    cost = lambda x: 0.5 * x @ qp.P @ x + qp.q @ x  # noqa: E731
    held = np.flatnonzero((a <= qp.lb) | (a >= qp.ub))
    face = np.vstack([qp.A, np.eye(qp.n)[held]])
    directions = np.linalg.svd(face)[2][np.linalg.matrix_rank(face):]
    directions[:, held] = 0.0  # exactly, not to rounding: the step must not leave a bound
    for d in directions:
        for step in (1e-4, -1e-4):
            x = a + step * d
            assert np.all(x >= qp.lb) and np.all(x <= qp.ub), "the step left the bounds"
            assert cost(x) > cost(a)


def test_case3_optimum_with_activations_at_zero():
    r = solved("case3")
    k = 40
    qp, a = r.problem.batch('reduced').frame(k), r.a[k]
    assert np.any(a == qp.lb) and np.all(a < qp.ub), "this frame should rest some muscles"
    _check_optimal(qp, a)


def test_optimum_with_an_activation_at_one(weak_case3):
    r = weak_case3
    at_one = np.flatnonzero(np.any(r.a == 1.0, axis=1))
    assert at_one.size > 10, "the weakened case 3 should saturate a muscle"
    names = {r.mtu_names[i] for i in np.flatnonzero(np.any(r.a == 1.0, axis=0))}
    assert names == {"E_Lat"}
    for k in at_one[::5]:
        qp, a = r.problem.batch('reduced').frame(k), r.a[k]
        assert np.sum(a == qp.ub) == 1 and np.sum((a > qp.lb) & (a < qp.ub)) >= 1
        _check_optimal(qp, a)


def test_the_optimality_check_finds_a_descent_from_a_wrong_answer():
    # a feasible point off the optimum: move along the face until the cost rises by a
    # measurable amount; the steepest feasible descent is then negative
    r = solved("case3")
    qp, a = r.problem.batch('reduced').frame(40), r.a[40]
    held = np.flatnonzero(a <= qp.lb)
    face = np.vstack([qp.A, np.eye(qp.n)[held]])
    d = np.linalg.svd(face)[2][np.linalg.matrix_rank(face):][0]
    d[held] = 0.0
    x = a + 1e-3 * d
    assert np.all(x >= qp.lb) and np.all(x <= qp.ub)
    assert _steepest_feasible_descent(qp, x) < -1e-6


def _answer(so, k: int, sol) -> Answers:
    """Frame k's answer ``sol`` to the problem's own form, as a backend hands it over."""
    batch = so.batch()
    answers = Answers.empty(batch, [k])
    answers.record(k, batch.frame(k), sol, 0.0)
    return answers


def test_certification_rejects_a_wrong_answer_that_claims_success():
    so, k = mskqp.prepare("case1", form="full"), 50
    qp = so.batch().frame(k)
    ref = exact_solve(so.batch("reduced").frame(k))
    sol = mskqp.backends.make_solver("proxqp:tight").solve(qp)
    ok = certify(so, "full", _answer(so, k, sol), Tolerances()).frame(k)
    assert ok.ok and ok.activation_error < 1e-9
    assert np.max(np.abs(ok.optimum - ref.x)) <= 1e-14  # the verified optimum is reported
    x = sol.x.copy()
    x[0] += 1e-6  # a small error in one activation, status still "solved"
    bad = certify(so, "full", _answer(so, k, QPSolution(x, sol.y, sol.z_box, True, "solved")),
                  Tolerances()).frame(k)
    assert not bad.ok
    failed = {f.split(":")[0] for f in bad.failures}
    assert {"eom", "activation"} <= failed
    assert bad.activation_error == pytest.approx(1e-6, rel=1e-6)


def test_an_infeasible_frame_is_reported_failed_not_written_as_good():
    # Muscles 100 times weaker cannot hold the motion: no activation in [0, 1] balances it.
    r = weak(form="reduced")
    assert not r.ok and len(r.failures) > 100
    bad = [f.frame for f in r.failures]
    assert np.all(np.isnan(r.a[bad])) and np.all(np.isnan(r.F_mt[bad]))


def test_case3_recruits_both_muscles_of_each_pair():
    r = solved("case3")
    a = dict(zip(r.mtu_names, r.a.T))
    flexing = (a["F_Med"] > 1e-3) | (a["F_Lat"] > 1e-3)
    extending = (a["E_Med"] > 1e-3) | (a["E_Lat"] > 1e-3)
    assert flexing.sum() > 50 and extending.sum() > 50
    assert np.all((a["F_Med"] > 1e-3)[flexing] & (a["F_Lat"] > 1e-3)[flexing])
    assert np.all((a["E_Med"] > 1e-3)[extending] & (a["E_Lat"] > 1e-3)[extending])


def test_case4_antagonists_coactivate_to_cancel_the_frontal_moment():
    r3, r4 = solved("case3"), solved("case4")
    a3, a4 = dict(zip(r3.mtu_names, r3.a.T)), dict(zip(r4.mtu_names, r4.a.T))
    extending = (r4.t > 1.05) & (r4.t < 1.95)
    # In case 4 the medial flexor works with the extensors; in case 3 it rests.
    assert np.all(a4["F_Med"][extending] > 1e-3)
    assert np.all(a4["E_Lat"][extending] > 1e-3)
    assert np.all(a3["F_Med"][extending] < 1e-6)
    # ... which costs extra stress: the objective is higher in case 4
    obj3 = np.array([m.objective for m in r3.metrics])
    obj4 = np.array([m.objective for m in r4.metrics])
    assert np.all(obj4[extending] > obj3[extending])


def test_case5_biarticular_extensor_carries_the_largest_extensor_peak():
    peaks = solved("case5").peak_activation
    assert peaks["E12"] > peaks["E1"] and peaks["E12"] > peaks["E2"]
    assert peaks["E12"] == max(peaks.values())


@pytest.mark.parametrize("name", ["case1", "case4"])
def test_fixed_lambda_star_gives_the_bounded_activations_and_exact_zeros(name):
    # λ* removed from the full form and fixed at 0 is the same problem as |λ*| ≤ 1e-15:
    # the backend's own answers (unpolished) agree within what certification allows
    # (1e-9 each), and the fixed λ* are 0 exactly, not within a box
    bounded = solved(name, "full")
    fixed = mskqp.solve(name, solver=FULL_FORM_SOLVER, form="full", lambda_star="fixed",
                        polish=False)
    assert bounded.ok and fixed.ok
    star = bounded.lambda_star.shape[1]
    assert star == {"case1": 1, "case4": 2}[name]
    # the fixed form has λ* no more among its unknowns
    assert fixed.problem.batch().n == bounded.problem.batch().n - star
    assert np.max(np.abs(fixed.a - bounded.a)) <= 2e-9
    assert np.max(fixed.a) > 0.01
    assert fixed.lambda_star.shape == (201, star) and np.all(fixed.lambda_star == 0.0)


def test_the_exact_solver_refuses_the_full_form():
    # the default backend solves the reduced form only (a diagonal, positive Hessian): the
    # full form's multipliers have no curvature
    with pytest.raises(mskqp.MskqpError, match="solves the reduced form only") as err:
        mskqp.solve("case1", form="full")
    assert "\n" not in str(err.value) and "proxqp:tight" in str(err.value)
    # handed a full-form frame one at a time (bench, solver chains), it fails that frame
    qp = mskqp.prepare("case1", form="full").batch().frame(0)
    sol = solve_one(mskqp.backends.make_solver("exact"), qp)
    assert not sol.found and sol.x is None and "reduced-form QP" in sol.status
