"""The objective library against independent solutions of the same problems.

activation: an active-set enumeration written here (every assignment of the MTUs to
free / at 0 / at their upper bound, the least-norm point of each, the best feasible one);
activation:P: scipy's SLSQP; minmax and activation:1: scipy's linprog, and the tie-break
against the enumeration restricted to the linear program's optimal face.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import linprog, minimize

import mskqp
from mskqp.backends import make_solver
from mskqp.backends.base import Answers
from mskqp.pipeline.certify import Tolerances, certify
from mskqp.problem.objectives import TIE_BREAK
from support import CASES, case_text, enumerated_optimum

SLSQP_FTOL = 1e-14


def slsqp_bound(P: float) -> float:
    """How far SLSQP's activations may be from the optimum when it stops (its objective
    changes by less than ftol): Σ a^P rises from its optimum at least like |δ|² (P ≤ 2) or,
    along an activation near 0, like |δ|^P (P > 2), so |δ| ≲ ftol^(1/max(2, P)); ×10."""
    return 10.0 * SLSQP_FTOL ** (1.0 / max(2.0, P))


@pytest.mark.parametrize("name", CASES)
def test_activation_is_the_enumerated_optimum(name):
    r = mskqp.solve(name, objective="activation")
    assert r.ok, r.failures[:3]
    Q = r.problem.batch("reduced")
    worst = max(np.abs(r.a[k] - enumerated_optimum(Q.A[k], Q.b[k], Q.ub[k])).max()
                for k in range(0, Q.frames, 5))
    assert worst <= 1e-8
    assert r.problem.objective.unit == "-"
    assert r.objective == pytest.approx(np.sum(r.a**2, axis=1), abs=1e-12)


def test_volume_weights_weigh_each_term(tmp_path):
    path = tmp_path / "case5v.toml"
    path.write_text('weights = "volume"\n' + case_text("case5"))
    r = mskqp.solve(path, objective="activation")
    w = np.array([m.F0 * m.l0 for m in r.case.model.mtus])
    assert [m.weight for m in r.case.model.mtus] == pytest.approx(w, rel=1e-15)
    Q = r.problem.batch("reduced")
    worst = max(np.abs(r.a[k] - enumerated_optimum(Q.A[k], Q.b[k], Q.ub[k], w)).max()
                for k in range(0, Q.frames, 10))
    assert worst <= 1e-8
    assert r.objective == pytest.approx(np.sum(w * r.a**2, axis=1), rel=1e-12)
    assert np.max(np.abs(r.a - mskqp.solve("case5", objective="activation").a)) > 1e-3


@pytest.mark.parametrize("P", [3.0, 1.5])
@pytest.mark.parametrize("name", ["case3", "case5"])
def test_activation_power_matches_slsqp(name, P):
    r = mskqp.solve(name, objective=f"activation:{P:g}")
    assert r.ok, r.failures[:3]
    so = r.problem
    Q, nm = so.batch("reduced"), so.nm
    for k in range(0, Q.frames, 8):
        X, y, ub = Q.A[k], Q.b[k], Q.ub[k]
        res = minimize(lambda a: np.sum(np.maximum(a, 0) ** P), 0.5 * ub,
                       jac=lambda a: P * np.maximum(a, 0) ** (P - 1), method="SLSQP",
                       bounds=list(zip(np.zeros(nm), ub)),
                       constraints=[{"type": "eq", "fun": lambda a: X @ a - y,
                                     "jac": lambda a: X}],
                       options={"ftol": SLSQP_FTOL, "maxiter": 1000})
        assert res.success, res.message
        assert np.abs(r.a[k] - res.x).max() <= slsqp_bound(P)
        # mskqp's answer is at least as good as SLSQP's, to SLSQP's tolerance
        assert np.sum(r.a[k] ** P) <= res.fun + SLSQP_FTOL


def test_power_objective_is_certified_by_its_own_kkt_conditions():
    # the sequence's first QP is Σ a²: its optimum, handed in as the answer to Σ a³, is
    # a perfectly good QP answer and must be rejected by the true problem's conditions
    so = mskqp.prepare("case5", objective="activation:3")
    batch = so.batch("reduced")
    first = make_solver("exact").solve_batch(batch, np.arange(batch.frames))
    checks = certify(so, "reduced", first, Tolerances())
    assert not checks.ok.any()
    assert all(any(f.startswith("dual") for f in reasons) for reasons in checks.failures.values())
    r = mskqp.solve("case5", objective="activation:3")
    assert r.ok and np.max(np.abs(r.a - first.x[:, :so.nm])) > 1e-2
    assert all("QPs" in s for s in r.run.status)


@pytest.mark.parametrize("solver", ["exact", "proxqp:tight"])
def test_power_objective_through_any_backend(solver):
    r = mskqp.solve("case1", objective="activation:1.5", solver=solver)
    assert r.ok, r.failures[:3]
    assert np.max(np.abs(r.a - mskqp.solve("case1", objective="activation:1.5").a)) <= 1e-9


def _largest_activation_lp(Q, k, nm):
    """min t subject to X a = y, 0 ≤ a ≤ ub, a_i ≤ t (linprog, HiGHS)."""
    cost = np.r_[np.zeros(nm), 1.0]
    A_ub = np.hstack([np.eye(nm), -np.ones((nm, 1))])
    return linprog(cost, A_ub=A_ub, b_ub=np.zeros(nm),
                   A_eq=np.hstack([Q.A[k][:, :nm], np.zeros((Q.A.shape[1], 1))]), b_eq=Q.b[k],
                   bounds=list(zip(np.zeros(nm), Q.ub[k][:nm])) + [(0, None)], method="highs",
                   options={"primal_feasibility_tolerance": 1e-10,
                            "dual_feasibility_tolerance": 1e-10})


@pytest.mark.parametrize("name", CASES)
def test_minmax_matches_linprog_and_breaks_ties_by_least_squares(name):
    r = mskqp.solve(name, objective="minmax")  # the default for minmax: clarabel/native:tight
    assert r.ok, r.failures[:3]
    assert r.spec.backend == "clarabel"
    so = r.problem
    Q, nm = so.batch("reduced"), so.nm
    assert Q.G is not None and so.ne == 1
    for k in range(0, Q.frames, 4):
        lp = _largest_activation_lp(Q, k, nm)
        assert lp.status == 0
        assert abs(r.a[k].max() - lp.fun) <= 1e-8
        # among the activations whose largest is the optimum, the least Σ a²
        tie = enumerated_optimum(Q.A[k][:, :nm], Q.b[k], np.minimum(Q.ub[k][:nm], lp.fun))
        assert np.abs(r.a[k] - tie).max() <= 1e-7
    assert r.objective == pytest.approx(r.a.max(axis=1), abs=1e-9)  # of the backend answer


def test_minmax_through_highs():
    # HiGHS regularises its QP Hessian by 1e-7 unless told not to, which leaves dual
    # residuals of 1e-7; without it, its answers certify
    highs = make_solver("highs:tight")
    highs.options["qp_regularization_value"] = 0.0
    r, ref = mskqp.solve("case3", objective="minmax", solver=highs), mskqp.solve(
        "case3", objective="minmax")
    assert r.ok, r.failures[:3]
    assert np.max(np.abs(r.a - ref.a)) <= 1e-12  # both report the verified exact optimum


def test_exact_backend_refuses_minmax_rows():
    with pytest.raises(mskqp.MskqpError, match="cannot take the inequality rows"):
        mskqp.solve("case1", objective="minmax", solver="exact")
    so = mskqp.prepare("case1", objective="minmax")
    batch = so.batch("reduced")
    answers = make_solver("exact").solve_batch(batch, np.arange(batch.frames))
    assert isinstance(answers, Answers) and not answers.found.any()
    assert "no inequality rows" in answers.problems[0][0]


@pytest.mark.parametrize("name", ["case2", "case5"])
def test_linear_activation_matches_linprog(name):
    r = mskqp.solve(name, objective="activation:1")
    assert r.ok, r.failures[:3]
    so = r.problem
    Q, nm = so.batch("reduced"), so.nm
    assert np.allclose(Q.p[:, :nm], 2 * TIE_BREAK) and np.allclose(Q.q[:, :nm], 1.0)
    for k in range(0, Q.frames, 4):
        lp = linprog(np.ones(nm), A_eq=Q.A[k], b_eq=Q.b[k], bounds=list(zip(np.zeros(nm),
                                                                             Q.ub[k])),
                     method="highs", options={"primal_feasibility_tolerance": 1e-10,
                                              "dual_feasibility_tolerance": 1e-10})
        assert abs(r.a[k].sum() - lp.fun) <= 1e-8


def test_objectives_share_one_reserve_term():
    # reserves cost (τ/τ_opt)² next to every objective: with a huge optimal force they take
    # almost the whole moment, whatever the criterion
    for objective in ("activation", "activation:3", "minmax"):
        r = mskqp.solve("case1", objective=objective, reserves=1e4)
        assert r.ok, (objective, r.failures[:2])
        assert np.nanmax(r.a) < 1e-2


def test_passive_off_and_cos_alpha_off_change_the_forces():
    on = mskqp.solve("case5", objective="activation", curves="degroote2016")
    off = mskqp.solve("case5", objective="activation", curves="degroote2016", passive=False,
                      cos_alpha=False)
    assert on.ok and off.ok
    assert np.all(off.F_pe == 0) and np.all(on.F_pe > 0)  # De Groote's passive curve
    assert np.allclose(off.F_mt, off.F_ce, rtol=0, atol=0)  # along the path, unprojected
    assert np.allclose(on.F_mt, (on.F_ce + on.F_pe) * np.cos(on.muscles.alpha), rtol=1e-15)
    assert all(m.curves == "degroote2016" for m in off.case.model.mtus)
    # both balance the same moments
    assert np.allclose(np.einsum("fid,fi->fd", off.moment_arms, off.F_mt), off.joint_moments,
                       rtol=0, atol=1e-8)


@pytest.mark.parametrize("text, message", [
    ("bogus", "unknown objective 'bogus'; known: stress, activation, activation:P"),
    ("activation:0.5", "at least 1"),
    ("activation:nan", "finite number"),
    ("activation:inf", "finite number"),
    ("minmax:2", "takes no exponent"),
])
def test_bad_objectives_are_one_line(text, message):
    with pytest.raises(mskqp.MskqpError, match=message):
        mskqp.solve("case1", objective=text)


def test_objective_names_are_canonical():
    for text, name in (("activation:2", "activation"), ("activation:3.0", "activation:3"),
                       ("activation:1.5", "activation:1.5"), ("stress", "stress")):
        assert mskqp.prepare("case1", objective=text).objective.name == name
