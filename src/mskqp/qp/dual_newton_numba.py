"""The exact dual Newton solve of :mod:`.dual_newton` as compiled per-frame loops (numba).

The same algorithm, tests and outcomes as the numpy module, whose docstring explains it;
the names are its names: per frame k, the diagonal p, the linear term q, the bounds lb,
ub (n,), the equality rows A (m, n) and right-hand side b (m,), the multipliers μ (m,) of
A x = b and z (n,) of the bounds (diag(p) x + q + Aᵀ μ + z = 0), all in the QP's own
units; ``state`` marks each variable held at its lower bound (-1), free (0) or held at
its upper bound (+1).

The frames are iterated on the numpy module's schedule, not one after the other: every
iteration, the unsolved frames first try the exact KKT solve of their current bound
pattern, and only then does each still-unsolved frame either take a solved neighbour's
multipliers (the previous frame's, else the next one's; once per frame) or a Newton step
with the exact line search. The Schur systems of one such pass are accepted by the tests
of :func:`.dual_newton.spd_solve` as it applies them to the pass's batch: the residual
test, or the eigenvalue test for every frame if one frame's S is exactly singular. So a
frame's warm starts, path, iteration count and outcome are the numpy module's, up to
rounding in the decisions. The rounding differs:

- sums run in index order, where numpy's einsum, matmul and LAPACK may order (and fuse)
  them otherwise: the answers agree to rounding, not bit for bit;
- the Schur systems (m is a few rows) are solved by :func:`mskqp.compiled.lu_solve`,
  Gaussian elimination with partial pivoting scaling by the pivot's reciprocal as
  LAPACK's LU does (a duplicated row is then exactly singular to both, or to neither),
  and the eigenvalue test is :func:`mskqp.compiled.regular_psd`'s Jacobi rotations.

This module's helpers, like those of :mod:`mskqp.compiled`, are inlined into the solve
(``helper``): called instead, with the dozen arrays they pass, the solve takes twice as
long.
"""

from __future__ import annotations

import numpy as np

from ..compiled import abs_max, array, helper, kernel, lu_solve, regular_psd
from .problem import QPBatch


@helper
def _residual_holds(S, r, mu):
    """:func:`.dual_newton.spd_solve`'s acceptance of a solve: μ finite and
    |S μ - r| ≤ 1e-12 (max|S| max|μ| + max|r|)."""
    m = r.shape[0]
    residual, finite = 0.0, True
    for i in range(m):
        finite = finite and np.isfinite(mu[i])
        total = 0.0
        for j in range(m):
            total += S[i, j] * mu[j]
        deviation = abs(total - r[i])
        if deviation > residual or deviation != deviation:  # NaN fails the test, as in numpy
            residual = deviation
    return finite and residual <= 1e-12 * (abs_max(S) * abs_max(mu) + abs_max(r))


@helper
def _schur(A, w, S):
    """S = A diag(w) Aᵀ, each term (A_ei w_i) A_gi as numpy's (A * w) @ Aᵀ groups it."""
    m, n = A.shape
    for e in range(m):
        for g in range(m):
            total = 0.0
            for i in range(n):
                total += (A[e, i] * w[i]) * A[g, i]
            S[e, g] = total
    return S


@helper
def _clipped(A, q, lb, ub, pinned, inverse_p, mu, x, state):
    """x(μ) and its bound pattern (pinned variables held at lb)."""
    m, n = A.shape
    for i in range(n):
        grad = 0.0
        for e in range(m):
            grad += A[e, i] * mu[e]
        free_x = -(q[i] + grad) * inverse_p[i]
        x[i] = min(max(free_x, lb[i]), ub[i])
        state[i] = -1 if pinned[i] or free_x < lb[i] else (1 if free_x > ub[i] else 0)


@helper
def _schur_system(A, q, b, lb, ub, inverse_p, state, w, held, S, r):
    """S = A W Aᵀ and r = A (held - W q) - b of the KKT conditions with the variables held
    as ``state`` says (W: 1/p on the free variables, 0 on the held ones)."""
    m, n = A.shape
    for i in range(n):
        held[i] = lb[i] if state[i] < 0 else (ub[i] if state[i] > 0 else 0.0)
        w[i] = inverse_p[i] if state[i] == 0 else 0.0
    _schur(A, w, S)
    for e in range(m):
        total = 0.0
        for i in range(n):
            total += A[e, i] * (held[i] - w[i] * q[i])
        r[e] = total - b[e]


@helper
def _solve_guesses(A, q, b, lb, ub, inverse_p, state, which, S, r, mu, ok, w, held, work):
    """μ (into ``mu``) of the KKT conditions of the frames ``which`` with their variables
    held as ``state`` says, and ``ok``: whether :func:`.dual_newton.spd_solve` accepts it,
    with its tests as it applies them to a batch: 1×1, a division, regular where
    positive; else the residual test, or, if any frame's S of the batch is exactly
    singular, the eigenvalue test for every frame."""
    F, m, n = A.shape
    singular = False
    for k in range(F):
        if not which[k]:
            continue
        _schur_system(A[k], q[k], b[k], lb[k], ub[k], inverse_p[k], state[k], w, held, S[k],
                      r[k])
        if m == 1:  # a division, regular where positive (regular_psd's 1×1 rule)
            ok[k] = S[k, 0, 0] > 0.0
            mu[k, 0] = r[k, 0] / (S[k, 0, 0] if ok[k] else 1.0)
        else:
            for i in range(m):
                for j in range(m):
                    work[i, j] = S[k, i, j]
            ok[k] = lu_solve(work, r[k], mu[k])
            singular = singular or not ok[k]
    if m == 1:
        return
    for k in range(F):
        if which[k]:  # (an exactly singular S is never regular: see compiled.lu_solve)
            ok[k] = ok[k] and (regular_psd(S[k], work) if singular
                               else _residual_holds(S[k], r[k], mu[k]))


@helper
def _kkt_point(A, p, q, lb, ub, inverse_p, state, mu, x, z):
    """x and z from μ, with the variables held as ``state`` says."""
    m, n = A.shape
    for i in range(n):
        grad = 0.0
        for e in range(m):
            grad += A[e, i] * mu[e]
        grad = q[i] + grad
        if state[i] == 0:
            x[i], z[i] = -inverse_p[i] * grad, 0.0
        else:
            x[i] = lb[i] if state[i] < 0 else ub[i]
            z[i] = -(p[i] * x[i] + grad)


@helper
def _kkt_holds(x, z, lb, ub, pinned, state):
    """Free variables within bounds, bound multipliers of the right sign (either on a
    pinned variable)."""
    for i in range(x.shape[0]):
        if pinned[i]:
            continue
        if state[i] < 0:
            if not z[i] <= 0.0:
                return False
        elif state[i] > 0:
            if not z[i] >= 0.0:
                return False
        elif not (x[i] >= lb[i] and x[i] <= ub[i]):
            return False
    return True


@helper
def _line_search(A, q, b, lb, ub, pinned, inverse_p, mu, d, times, change):
    """The step t maximising the dual along μ + t d (inf: unbounded), by
    :func:`.dual_newton._line_search`'s walk over the sorted breakpoints, with its
    sums grouped as there (the slopes and rises accumulated, then added to the start's)."""
    m, n = A.shape
    slope0, phi0, rhs = 0.0, 0.0, 0.0
    for i in range(n):
        tc, tm = 0.0, 0.0
        for e in range(m):
            tc += A[e, i] * d[e]
            tm += A[e, i] * mu[e]
        u0 = lb[i] if pinned[i] else -(q[i] + tm) * inverse_p[i]
        bi = 0.0 if pinned[i] else -tc * inverse_p[i]  # a pinned variable stays on its bound
        t_low, t_up = (lb[i] - u0) / bi, (ub[i] - u0) / bi  # b tiny or 0: ±inf
        # free just after t = 0 (a variable exactly on a bound counts by where it is heading)
        inside = (((u0 > lb[i]) or (u0 == lb[i] and bi > 0))
                  and ((u0 < ub[i]) or (u0 == ub[i] and bi < 0)))
        enter = t_low if bi > 0 else t_up
        leave = t_up if bi > 0 else t_low
        if not (bi != 0 and not inside and enter > 0):
            enter = np.inf
        if not (bi != 0 and leave > 0):
            leave = np.inf
        slope_i = tc * bi
        slope0 += slope_i if inside else 0.0
        phi0 += tc * min(max(u0, lb[i]), ub[i])
        times[i], change[i] = enter, (slope_i if np.isfinite(enter) else 0.0)
        times[n + i], change[n + i] = leave, (-slope_i if np.isfinite(leave) else 0.0)
    for e in range(m):
        rhs += b[e] * d[e]
    phi0 = phi0 - rhs
    # insertion sort of the 2n breakpoints, carrying their slope changes
    for j in range(1, 2 * n):
        tj, cj, k = times[j], change[j], j - 1
        while k >= 0 and times[k] > tj:
            times[k + 1], change[k + 1] = times[k], change[k]
            k -= 1
        times[k + 1], change[k + 1] = tj, cj
    start, slope_sum, rise_sum = 0.0, 0.0, 0.0
    for j in range(2 * n + 1):
        end = times[j] if j < 2 * n else np.inf
        slope = slope0 + slope_sum
        phi_start = phi0 + rise_sum
        if np.isfinite(end):
            rise = slope * (end - start)
        else:
            rise = -np.inf if slope < 0 else 0.0
        if phi_start + rise <= 0:  # the first interval whose end has φ' ≤ 0 holds the zero
            return start + phi_start / -slope if slope < 0 else start
        if j < 2 * n:
            slope_sum += change[j]
        rise_sum += rise
        start = end
    return np.inf


@kernel
def _solve(p, q, A, b, lb, ub, pinned, inverse_p, max_iter):
    """:func:`.dual_newton.solve_frames` on the batch's arrays (``inverse_p``: 1/p, 1 on
    pinned variables), on its schedule (module docstring)."""
    F, m, n = A.shape
    x, z = np.full((F, n), np.nan), np.full((F, n), np.nan)
    mu_out = np.full((F, m), np.nan)
    mu = np.zeros((F, m))  # the dual iterates
    converged = np.zeros(F, dtype=np.bool_)
    todo = np.ones(F, dtype=np.bool_)
    tried_neighbour = np.zeros(F, dtype=np.bool_)
    iterations = np.zeros(F, dtype=np.int64)
    xc, state = np.empty((F, n)), np.empty((F, n), dtype=np.int8)
    S, r, mus, ok = np.empty((F, m, m)), np.empty((F, m)), np.empty((F, m)), np.empty(F, np.bool_)
    xs, zs, w, held = np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    grad, d, work = np.empty(m), np.empty(m), np.empty((m, m))
    times, change = np.empty(2 * n), np.empty(2 * n)
    left = F
    # pass -1 is the start: the multipliers of the guess that no variable is on a bound (one
    # call of _solve_guesses in the code: it is inlined, and compiling it twice is slow)
    for it in range(-1 if m else 0, max_iter):
        if not left:
            break
        for k in range(F):
            if it < 0:
                for i in range(n):
                    state[k, i] = -1 if pinned[k, i] else 0
            elif todo[k]:
                iterations[k] += 1
                _clipped(A[k], q[k], lb[k], ub[k], pinned[k], inverse_p[k], mu[k], xc[k],
                         state[k])
        # The exact KKT solution of the current pattern: the optimum if its conditions hold.
        if m:
            _solve_guesses(A, q, b, lb, ub, inverse_p, state, todo, S, r, mus, ok, w, held,
                           work)
        if it < 0:
            for k in range(F):
                if ok[k]:
                    mu[k] = mus[k]
            continue
        for k in range(F):
            if not todo[k] or (m and not ok[k]):
                continue
            _kkt_point(A[k], p[k], q[k], lb[k], ub[k], inverse_p[k], state[k], mus[k], xs, zs)
            if _kkt_holds(xs, zs, lb[k], ub[k], pinned[k], state[k]):
                x[k], mu_out[k], z[k] = xs, mus[k], zs
                converged[k], todo[k] = True, False
                left -= 1
        if not left or not m:
            break
        # only now, with this iteration's solved frames known, the warm starts and steps
        for k in range(F):
            if not todo[k]:
                continue
            near = max(k - 1, 0)
            if not converged[near]:
                near = min(k + 1, F - 1)
            if converged[near] and not tried_neighbour[k]:
                tried_neighbour[k] = True
                mu[k] = mu_out[near]
                continue
            Ak = A[k]
            for e in range(m):
                total = 0.0
                for i in range(n):
                    total += Ak[e, i] * xc[k, i]
                grad[e] = total - b[k, e]
            for i in range(n):
                w[i] = inverse_p[k, i] if state[k, i] == 0 else 0.0
            _schur(Ak, w, work)
            ridge = 1e-10 * (1.0 + abs_max(work))  # a singular S: the direction stays defined
            for e in range(m):
                work[e, e] = work[e, e] + ridge
            t = np.inf
            if lu_solve(work, grad, d):  # S + ridge is positive definite: the LU completes
                t = _line_search(Ak, q[k], b[k], lb[k], ub[k], pinned[k], inverse_p[k], mu[k],
                                 d, times, change)
            if np.isfinite(t):
                for e in range(m):
                    mu[k, e] = mu[k, e] + t * d[e]
            else:  # the dual rises forever: the frame is infeasible
                todo[k] = False
                left -= 1
    return x, mu_out, z, converged, iterations


def solve_frames(Q: QPBatch, max_iter: int = 50):
    """The fields of :class:`.dual_newton.FrameSolutions` — x (F, n), μ (F, m), z (F, n),
    converged (F,), iterations (F,) — as a tuple (this module stays below
    :mod:`.dual_newton`, which wraps them)."""
    return _solve(array(Q.p), array(Q.q), array(Q.A), array(Q.b), array(Q.lb), array(Q.ub),
                  array(Q.pinned, np.bool_), array(Q.inverse_p), int(max_iter))
