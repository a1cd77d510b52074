"""The batched active-set solve of every frame's reduced QP is the exact optimum."""

from __future__ import annotations

import numpy as np
import pytest

import mskqp
from mskqp.qp.dual_newton import solve_frames
from mskqp.qp.exact import exact_solve
from mskqp.qp.problem import QPBatch, QPSolution, residuals
from support import CASES


@pytest.mark.parametrize("name", CASES)
def test_every_frame_is_the_enumerated_optimum(name):
    Q = mskqp.prepare(name, form="reduced").batch("reduced")
    sol = solve_frames(Q)
    assert sol.converged.all()
    for k in range(Q.frames):
        ref = exact_solve(Q.frame(k))  # every active set tried, KKT decides
        assert np.max(np.abs(sol.x[k] - ref.x)) <= 1e-13
        # and the returned duals certify it: residuals at rounding level
        res = residuals(Q.frame(k), QPSolution(sol.x[k], sol.mu[k], sol.z[k], True, "ok"))
        assert max(res.values()) < 1e-12


def test_random_problems_with_bounds_active_and_inactive():
    rng = np.random.default_rng(7)
    F, n, m = 300, 8, 3
    p = rng.uniform(0.1, 10.0, (F, n))
    q = rng.normal(0, 3, (F, n))
    X = rng.normal(size=(F, m, n))
    x_feasible = rng.uniform(0.1, 0.9, (F, n))  # a strictly feasible point keeps them solvable
    y = np.einsum("fmn,fn->fm", X, x_feasible)
    lb, ub = np.zeros(n), np.ones(n)
    ub[-1] = np.inf  # an unbounded variable, like a reserve moment
    lb[-1] = -np.inf
    Q = QPBatch(p, q, X, y, np.broadcast_to(lb, (F, n)), np.broadcast_to(ub, (F, n)))
    sol = solve_frames(Q)
    assert sol.converged.mean() > 0.95  # the rest are left to the caller, never wrong
    for k in np.flatnonzero(sol.converged):
        # KKT conditions, recomputed from the returned vectors, certify the optimum
        qp = Q.frame(k)
        res = residuals(qp, QPSolution(sol.x[k], sol.mu[k], sol.z[k], True, "ok"))
        assert max(res.values()) < 1e-10
        at_low, at_up = sol.z[k] < 0, sol.z[k] > 0
        assert np.all(sol.x[k][at_low] == lb[at_low]) and np.all(sol.x[k][at_up] == ub[at_up])
    active = (sol.x[sol.converged] <= 0) | (sol.x[sol.converged] >= 1)
    assert 0.2 < active.mean() < 0.8  # the test exercises both kinds of variables


def test_singular_guesses_are_reported_not_solved():
    # one equality, but its only variable is pushed against a bound it cannot leave
    Q = QPBatch(np.ones((1, 1)), np.array([[5.0]]), np.ones((1, 1, 1)), np.array([[2.0]]),
                 np.zeros((1, 1)), np.ones((1, 1)))
    sol = solve_frames(Q)
    assert not sol.converged[0]
