"""The reference optimum that activation errors are measured against is accurate to
far better than 1e-10: a posteriori bounds on every frame, and independent solvers agree."""

from __future__ import annotations

import numpy as np
import pytest

from mskqp.backends.base import solve_one
from mskqp.backends import make_solver
from mskqp.qp.bound import error_bound
from mskqp.qp.exact import exact_solve
from mskqp.qp.problem import residuals
from support import CASES, solved


@pytest.mark.parametrize("name", CASES)
def test_every_frame_of_the_reference_is_certified_to_1e_13(name):
    Q = solved(name).problem.batch("reduced")
    refs = [exact_solve(Q.frame(k)) for k in range(Q.frames)]
    assert all(ref.found for ref in refs)
    for k, ref in enumerate(refs):
        assert max(residuals(Q.frame(k), ref).values()) <= 1e-13
    x, mu, z = (np.array([getattr(r, name) for r in refs]) for name in ("x", "y", "z_box"))
    assert np.max(error_bound(Q, x, mu, z)) <= 1e-13


def test_the_error_bound_is_not_smaller_than_a_known_error():
    Q = solved("case3").problem.batch("reduced").take(np.array([40]))
    ref = exact_solve(Q.frame(0))
    free = np.flatnonzero(ref.z_box == 0)
    assert free.size
    moved = ref.x.copy()
    moved[free[0]] += 1e-7  # an answer 1e-7 away from the optimum
    bound = error_bound(Q, moved[None], ref.y[None], ref.z_box[None])[0]
    assert bound >= 1e-7 * (1 - 1e-6)


@pytest.mark.parametrize("name", CASES)
def test_independent_solvers_agree_with_the_reference(name):
    so = solved(name).problem
    daqp = make_solver("daqp/native:tight")  # another active-set method
    cvx = make_solver("cvxpy:tight")  # the problem restated in cvxpy, Clarabel named
    for k in range(0, so.frames, 25):
        qp = so.batch('reduced').frame(k)
        ref = exact_solve(qp).x
        assert np.max(np.abs(solve_one(daqp, qp).x - ref)) <= 1e-12
        # an interior point is only ~sqrt(tol) close near weakly active bounds
        assert np.max(np.abs(solve_one(cvx, qp).x - ref)) <= 1e-8


def test_the_active_sets_are_enumerated_only_when_the_guess_fails(monkeypatch):
    # With a guess on the optimum's active set, no other assignment is generated: with
    # 10 variables the 3^10 of them, sorted, cost far more than the solve.
    import mskqp.qp.exact as exact

    so = solved("case3").problem
    qp = so.batch('reduced').frame(40)
    optimum = exact_solve(qp)

    def refused(*args, **kwargs):
        raise AssertionError("enumerated although the guess was right")

    monkeypatch.setattr(exact.itertools, "product", refused)
    assert exact_solve(qp, guess=optimum.x).iterations == 1
    with pytest.raises(AssertionError, match="enumerated"):  # all at 0: muscles must pull
        exact_solve(qp, guess=np.zeros(qp.n))
