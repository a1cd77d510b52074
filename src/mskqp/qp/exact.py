"""Exact solution of a small convex QP with bounds and equalities, by active sets.

For an active set W (variables held at a bound) the KKT conditions are a linear
system; its solution is *the* optimum when it is primal feasible and every
bound multiplier has the right sign (KKT conditions are sufficient for a convex
QP). We try the active set suggested by a guess first, then every assignment of
the variables to {free, lower, upper}, so the answer is exact to the accuracy of
one dense linear solve (about 1e-15 relative) or an error is raised. A variable
without a finite bound (a reserve moment) is always free; the objective must be
strictly convex in such variables.
"""

from __future__ import annotations

import itertools

import numpy as np

from .problem import QP, QPSolution

MAX_ENUMERATED = 10
_FEAS = 1e-12


def _kkt(qp: QP, state: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """x, y, z_box for bound states (0 free, -1 at lb, +1 at ub), or None if singular."""
    n, me = qp.n, qp.A.shape[0]
    x = np.zeros(n)
    x[state < 0], x[state > 0] = qp.lb[state < 0], qp.ub[state > 0]
    free = np.flatnonzero(state == 0)
    K = np.zeros((len(free) + me, len(free) + me))
    K[: len(free), : len(free)] = qp.P[np.ix_(free, free)]
    K[: len(free), len(free):] = qp.A[:, free].T
    K[len(free):, : len(free)] = qp.A[:, free]
    fixed = np.flatnonzero(state != 0)
    rhs = np.concatenate([-qp.q[free] - qp.P[np.ix_(free, fixed)] @ x[fixed],
                          qp.b - qp.A[:, fixed] @ x[fixed]])
    try:
        sol = np.linalg.solve(K, rhs)
    except np.linalg.LinAlgError:
        return None
    if K.size and np.linalg.cond(K) > 1e12:
        return None
    x[free] = sol[: len(free)]
    y = sol[len(free):]
    z = -(qp.P @ x + qp.q + qp.A.T @ y)
    z[free] = 0.0
    return x, y, z


def _optimal(qp: QP, x: np.ndarray, z: np.ndarray, state: np.ndarray) -> bool:
    scale = 1.0 + np.max(np.abs(z), initial=0.0)
    free = state == 0
    within = np.all(x[free] >= qp.lb[free] - _FEAS) and np.all(x[free] <= qp.ub[free] + _FEAS)
    signs = np.all(z[state < 0] <= _FEAS * scale) and np.all(z[state > 0] >= -_FEAS * scale)
    return bool(within and signs)


def _assignments(choices: list[tuple[int, ...]]):
    """Every bound state the variables allow (``choices`` per variable), fewest active
    bounds first (interior optima are found at once); sorted only when first asked for,
    that is when the guess's active set is not the optimum's."""
    yield from (np.array(s, dtype=int) for s in sorted(itertools.product(*choices),
                                                       key=lambda s: sum(map(abs, s))))


def exact_solve(qp: QP, guess: np.ndarray | None = None) -> QPSolution:
    """The optimum of ``qp``, certified by KKT (every variable with some finite bound may be
    enumerated; at most :data:`MAX_ENUMERATED` of them); equality rows and bounds only."""
    if qp.G is not None:
        raise ValueError("exact_solve takes equality rows and bounds only, no rows G x ≤ h")
    n = qp.n
    low, up = np.isfinite(qp.lb), np.isfinite(qp.ub)
    candidates = []
    if guess is not None:
        span = np.where(low & up, qp.ub - qp.lb, 1.0)
        state = np.zeros(n, dtype=int)
        state[low & (guess <= qp.lb + 1e-7 * span)] = -1
        state[up & (guess >= qp.ub - 1e-7 * span)] = 1
        candidates.append(state)
    choices = [(0,) + ((-1,) if low[i] else ()) + ((1,) if up[i] else ()) for i in range(n)]
    bounded = sum(len(c) > 1 for c in choices)
    enumerated = _assignments(choices) if bounded <= MAX_ENUMERATED else iter(())
    tried = 0
    for state in itertools.chain(candidates, enumerated):
        tried += 1
        out = _kkt(qp, state)
        if out is not None and _optimal(qp, out[0], out[2], state):
            x, y, z = out
            return QPSolution(x, y, z, True, "optimal (KKT verified)", iterations=tried)
    return QPSolution(None, None, None, False,
                      f"no active set of {tried} satisfies the KKT conditions "
                      "(infeasible problem, or too many variables to enumerate)", tried)
