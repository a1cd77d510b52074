"""A rigorous a-posteriori bound on the distance of an answer to the exact optimum.

For frames of a :class:`~.problem.QPBatch` (diagonal, positive curvature on the variables
that can move) and an answer x, μ, z whose active variables sit exactly on their bounds
with bound multipliers of the right sign: moving the free variables by the least-norm Δ
that makes A x = b exact leaves x̃ = x + Δ the exact optimum of the same QP with q
replaced by q - r, r = P x̃ + q + Aᵀ μ + z (its KKT conditions then hold exactly). The
optimum of a QP whose Hessian has smallest eigenvalue κ > 0 moves by at most ‖r‖₂/κ
when q moves by r, so

    ‖x - x*‖∞ ≤ ‖Δ‖∞ + ‖r‖₂/κ,

up to rounding in evaluating Δ and r. The bound is inf where its premises fail: a
multiplier off its bound or of the wrong sign, A rank deficient on the free variables,
x̃ outside the bounds, or a non-finite answer.
"""

from __future__ import annotations

import numpy as np

from .. import kernels
from .dual_newton import regular_psd, spd_solve
from .problem import QPBatch


def error_bound(Q: QPBatch, x: np.ndarray, mu: np.ndarray, z: np.ndarray,
                balance: np.ndarray | None = None) -> np.ndarray:
    """The bound (F,) on max |x - x*| of answers x (F, n), μ (F, me), z (F, n) to ``Q``
    (equality rows only: the batch must have no inequality rows); ``balance``: A x - b, when
    the caller has it. With the compiled kernels (:mod:`mskqp.kernels`) the same bound,
    frame by frame (:mod:`.certify_numba`)."""
    if Q.G is not None:
        raise ValueError("the a-posteriori bound covers equality-constrained QPs only")
    if kernels.compiled() and Q.dense_rows:  # the same bound frame by frame, compiled
        from .certify_numba import error_bound as compiled
        return compiled(Q, x, mu, z, balance)
    with np.errstate(invalid="ignore", over="ignore"):
        finite = np.isfinite(x).all(axis=1) & np.isfinite(mu).all(axis=1)
        if balance is None:
            balance = Q.rows.dot(slice(None), x) - Q.b
        free = (z == 0) & ~Q.pinned  # pinned variables (lb = ub) cannot move
        premises = ((~(z < 0) | (x == Q.lb)) & (~(z > 0) | (x == Q.ub))).all(axis=1)
        S = Q.rows.schur(slice(None), free.astype(float))  # A_f A_fᵀ over the free variables
        regular = regular_psd(S)  # X full row rank on the free variables
        delta = (free * Q.rows.tdot(slice(None), spd_solve(S, -balance)[0]) if Q.A.shape[1]
                 else np.zeros_like(x))
        moved = x + delta
        inside = (~free | ((moved >= Q.lb) & (moved <= Q.ub))).all(axis=1)
        r = Q.p * moved + Q.q + Q.rows.tdot(slice(None), mu) + z
        # strong convexity over the variables that can move
        curvature = np.where(Q.pinned, np.inf, Q.p).min(axis=1, initial=np.inf)
        bound = np.abs(delta).max(axis=1, initial=0.0) + np.sqrt((r * r).sum(axis=1)) / curvature
    return np.where(premises & regular & inside & finite, bound, np.inf)
