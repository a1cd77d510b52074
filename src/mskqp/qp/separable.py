"""Exact optimum of a small convex problem with a separable objective, by active sets.

    minimise f(x) = Σ_i f_i(x_i)   subject to   A x = b,   G x ≤ h,   lb ≤ x ≤ ub

with each f_i convex and twice differentiable where it matters (``gradient`` gives ∇f,
``curvature`` its diagonal Hessian): a QP with a diagonal Hessian (f_i = ½ p_i x_i² + q_i x_i,
some p_i possibly 0), or Σ w a^P. Given a guess, the variables on a bound and the rows
G x ≤ h that hold with equality are taken as active; on that active set the KKT
conditions are equations — ∇f(x)_free + A_freeᵀ y + G_active,freeᵀ z = 0, A x = b,
G_active x = h_active — solved by Newton's method (one step for a QP). The answer is
accepted only when it satisfies every KKT condition: free variables within their bounds,
inactive rows satisfied, multipliers of bounds and rows of the right sign (KKT conditions
are sufficient for a convex problem, so it is then *the* optimum). Otherwise the most
violated condition changes the active set (a variable outside its bounds is held at it;
a bound or row with a multiplier of the wrong sign is released; a violated row made
active) and the equations are solved again, a bounded number of times.

Dual convention as :mod:`.problem`: ∇f(x) + Aᵀ y + Gᵀ z + z_box = 0, z ≥ 0, z_box ≤ 0
on active lower bounds and ≥ 0 on active upper bounds.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from .problem import QP, QPSolution

Vector = Callable[[np.ndarray], np.ndarray]
_FEAS = 1e-12
_ACTIVE = 1e-7  # a guess within this share of a bound's span (or of a row's scale) is on it
MAX_NEWTON = 100
_ROUNDING = 1e-13  # residual of a KKT equation, relative to the size of its terms, at the end


def _newton(qp: QP, gradient: Vector, curvature: Vector, x: np.ndarray, state: np.ndarray,
            active: np.ndarray, interior: np.ndarray
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """x, y, z (rows ``active``) solving the KKT equations of the active set, or None when
    its system is singular or Newton does not converge. Free ``interior`` variables stay
    above their lower bound: a step is shortened to keep at least a tenth of their
    distance to it."""
    free = np.flatnonzero(state == 0)
    x = x.copy()
    x[state < 0], x[state > 0] = qp.lb[state < 0], qp.ub[state > 0]
    me, G = qp.A.shape[0], qp.G[active] if qp.G is not None else np.zeros((0, qp.n))
    h = qp.h[active] if qp.G is not None else np.zeros(0)
    # an active row on held variables only is no equation: it holds there (multiplier 0),
    # or the active set is infeasible
    idle = ~np.any(G[:, free] != 0, axis=1)
    if np.any(np.abs(G[idle] @ x - h[idle]) > _FEAS * (1.0 + np.abs(h[idle]))):
        return None
    G, h = G[~idle], h[~idle]
    C = np.vstack([qp.A, G])  # the equations that hold: A x = b, G_active x = h_active
    d = np.concatenate([qp.b, h])
    nf, mc = len(free), C.shape[0]
    y = np.zeros(mc)
    for _ in range(MAX_NEWTON):
        g = gradient(x)
        residual = np.concatenate([g[free] + C[:, free].T @ y, C @ x - d])
        # converged: the stationarity and the constraint equations hold to rounding of the
        # largest of their terms
        stationarity = np.abs(g[free]) + np.abs(C[:, free]).T @ np.abs(y)
        feasibility = np.abs(C) @ np.abs(x) + np.abs(d)
        size = np.concatenate([np.full(nf, stationarity.max(initial=0.0)),
                               np.full(mc, feasibility.max(initial=0.0))])
        if np.all(np.abs(residual) <= _ROUNDING * size):
            z = np.zeros(len(idle))
            z[~idle] = y[me:]
            return x, y[:me], z
        # the system in scaled variables, x_free = s·x̃ with s = 1/√f'' (1 where f'' = 0: a
        # linear term) and rows of unit size: its condition measures the geometry, not the
        # objective's scale
        f2 = curvature(x)[free]
        s = np.where(f2 > 0, 1.0 / np.sqrt(np.where(f2 > 0, f2, 1.0)), 1.0)
        Cs = C[:, free] * s
        r = 1.0 / np.maximum(np.abs(Cs).max(axis=1, initial=0.0), np.finfo(float).tiny)
        K = np.zeros((nf + mc, nf + mc))
        K[np.arange(nf), np.arange(nf)] = (f2 > 0).astype(float)
        K[:nf, nf:], K[nf:, :nf] = (Cs * r[:, None]).T, Cs * r[:, None]
        try:
            scaled = np.linalg.solve(K, -residual * np.concatenate([s, r]))
        except np.linalg.LinAlgError:
            return None
        if K.size and np.linalg.cond(K) > 1e12:
            return None
        step = np.concatenate([s * scaled[:nf], r * scaled[nf:]])
        inside = interior[free] & (step[:nf] < 0)
        if inside.any():
            room = 0.9 * (x[free] - qp.lb[free])[inside] / -step[:nf][inside]
            step *= min(1.0, float(room.min()))
        x[free] += step[:nf]
        y += step[nf:]
    return None


def active_set_solve(qp: QP, gradient: Vector, curvature: Vector, guess: np.ndarray,
                     interior: np.ndarray | None = None,
                     max_changes: int | None = None) -> QPSolution:
    """The optimum of the problem with ``qp``'s constraints (its P and q unused) and the
    objective whose gradient and diagonal curvature are given, from ``guess`` (see the
    module docstring); ``interior`` (n,) marks the variables whose objective term is
    defined only above their lower bound (free, they are kept above it, e.g. a^P with
    P < 2). Not found when no active set reached within ``max_changes`` changes (default:
    twice the number of variables and rows) satisfies the KKT conditions."""
    n, mi = qp.n, qp.inequalities
    lb, ub = qp.lb, qp.ub
    span = np.where(np.isfinite(lb) & np.isfinite(ub), ub - lb, 1.0)
    state = np.zeros(n, dtype=int)
    state[np.isfinite(lb) & (guess <= lb + _ACTIVE * span)] = -1
    state[np.isfinite(ub) & (guess >= ub - _ACTIVE * span) & (state == 0)] = 1
    active = np.zeros(mi, dtype=bool)
    if mi:
        row_scale = 1.0 + np.abs(qp.G).max(axis=1) * np.max(np.abs(guess), initial=0.0)
        active = qp.G @ guess - qp.h >= -_ACTIVE * row_scale
    limit = 2 * (n + mi) if max_changes is None else max_changes
    x = np.clip(guess, lb, ub)
    interior = np.zeros(n, dtype=bool) if interior is None else interior
    for tried in range(1, limit + 2):
        out = _newton(qp, gradient, curvature, x, state, active, interior)
        if out is None:
            break
        x, y, z_rows = out
        z = np.zeros(mi)
        z[active] = z_rows
        z_box = -(gradient(x) + qp.A.T @ y + (qp.G.T @ z if mi else 0.0))
        z_box[state == 0] = 0.0
        scale = 1.0 + np.max(np.abs(z_box), initial=0.0) + np.max(np.abs(z), initial=0.0)
        # every KKT condition's violation, the worst decides the change
        free = state == 0
        signs = np.where(state < 0, z_box, np.where(state > 0, -z_box, -np.inf))
        violations = np.concatenate([
            np.where(free, np.maximum(lb - x, x - ub), -np.inf),  # free outside bounds
            np.where(lb == ub, -np.inf, signs) / scale,  # either sign holds a pinned variable
            np.where(active, -z, -np.inf) / scale,  # active rows must push, z ≥ 0
            np.where(active, -np.inf, (qp.G @ x - qp.h) if mi else 0.0)[:mi],
        ])
        worst = int(np.argmax(violations)) if violations.size else 0
        if not violations.size or violations[worst] <= _FEAS:
            return QPSolution(x, y, z_box, True, "optimal (KKT verified)", iterations=tried,
                              z=z if mi else None)
        if worst < n:  # hold at the violated bound
            state[worst] = -1 if x[worst] < lb[worst] else 1
        elif worst < 2 * n:  # release the bound
            state[worst - n] = 0
        elif worst < 2 * n + mi:
            active[worst - 2 * n] = False
        else:
            active[worst - 2 * n - mi] = True
    return QPSolution(None, None, None, False, "no active set reached from the answer "
                      "satisfies the KKT conditions", iterations=tried)
