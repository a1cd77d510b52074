"""The batched active-set solve of every frame's reduced QP is the exact optimum."""

from __future__ import annotations

import numpy as np
import pytest

import mskqp
from mskqp.qp.bound import error_bound
from mskqp.qp.dual_newton import solve_frames
from mskqp.qp.exact import exact_solve
from mskqp.qp.problem import QPBatch, QPSolution, residuals
from mskqp.qp.structure import DenseRows, SparseRows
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


def _sparse_batch(rng, F=120, n=40, m=6):
    """Random QPs whose rows each touch a few variables (as an MTU spans a few angles),
    with some variables in several rows and one variable in none."""
    pattern = np.zeros((m, n), dtype=bool)
    for i in range(n - 1):
        pattern[rng.choice(m, size=1 + (i % 3 == 0), replace=False), i] = True
    X = rng.normal(size=(F, m, n)) * pattern
    x_feasible = rng.uniform(0.1, 0.9, (F, n))
    y = np.einsum("fmn,fn->fm", X, x_feasible)
    lb, ub = np.zeros((F, n)), np.ones((F, n))
    ub[:5, 3] = 0.0  # pinned variables
    return QPBatch(rng.uniform(0.1, 10.0, (F, n)), rng.normal(0, 3, (F, n)), X, y, lb, ub)


def test_products_over_structural_nonzeros_equal_the_dense_products():
    rng = np.random.default_rng(11)
    Q = _sparse_batch(rng)
    sparse, dense = Q.rows, DenseRows(Q.A)
    assert isinstance(sparse, SparseRows)
    F, m, n = Q.A.shape
    idx = np.array([0, 5, 7, 100])
    x, mu, w = rng.normal(size=(4, n)), rng.normal(size=(4, m)), rng.uniform(0, 2, (4, n))
    w[:, ::4] = 0.0  # held variables
    assert np.allclose(sparse.dot(idx, x), dense.dot(idx, x), rtol=0, atol=1e-13)
    assert np.allclose(sparse.tdot(idx, mu), dense.tdot(idx, mu), rtol=0, atol=1e-13)
    S = sparse.schur(idx, w)
    assert np.allclose(S, dense.schur(idx, w), rtol=0, atol=1e-12)
    assert np.array_equal(S, np.swapaxes(S, 1, 2))  # exactly symmetric
    # rows that share no variable have an exact zero in S
    pattern = np.any(Q.A != 0, axis=0).astype(int)
    apart = pattern @ pattern.T == 0
    assert apart.any() and np.all(S[:, apart] == 0.0)


def test_sparse_and_dense_products_give_the_same_optima():
    rng = np.random.default_rng(12)
    Q = _sparse_batch(rng)
    dense = QPBatch(Q.p, Q.q, Q.A, Q.b, Q.lb, Q.ub)
    dense.__dict__["rows"] = DenseRows(dense.A)  # the batched dense products
    a, b = solve_frames(Q), solve_frames(dense)
    assert isinstance(Q.rows, SparseRows) and a.converged.mean() > 0.9
    assert np.array_equal(a.converged, b.converged)
    assert np.allclose(a.x, b.x, rtol=0, atol=1e-12, equal_nan=True)
    for k in np.flatnonzero(a.converged)[:20]:
        res = residuals(Q.frame(k), QPSolution(a.x[k], a.mu[k], a.z[k], True, "ok"))
        assert max(res.values()) < 1e-10
    # and the a-posteriori bounds agree: at rounding level on the converged frames, inf elsewhere
    bounds = [error_bound(B, s.x, s.mu, s.z) for B, s in ((Q, a), (dense, b))]
    assert np.array_equal(np.isinf(bounds[0]), ~a.converged)
    assert np.array_equal(np.isinf(bounds[1]), ~a.converged)
    assert max(bounds[0][a.converged].max(), bounds[1][a.converged].max()) < 1e-11


def test_the_chain_takes_the_sparse_products_and_small_cases_the_dense():
    assert isinstance(mskqp.prepare("chain:bodies=5,mtus=4,frames=5").batch("reduced").rows,
                      SparseRows)
    assert isinstance(mskqp.prepare("case5").batch("reduced").rows, DenseRows)
