"""Exact solution of many small QPs at once: the reduced QP of every frame.

Each frame k poses

    minimise ½ xᵀ diag(p_k) x + q_kᵀ x   subject to   A_k x = b_k,   lb ≤ x ≤ ub

with p_k > 0 (the stress objective and reserve penalties are diagonal), except on
variables pinned by lb = ub (an MTU held inactive), which never move. Its dual
is a concave piecewise quadratic in the few equality multipliers μ: for given μ
the best x is the clipped x(μ) = clip(-(q + Aᵀμ)/p, lb, ub), and the dual's
gradient is A x(μ) - b. Semismooth Newton directions on μ, with the Hessian
-A W Aᵀ (W = 1/p on the unclipped variables), each followed by an exact line
search on the dual (along a line it is a concave piecewise quadratic whose
derivative changes slope only where a variable reaches or leaves a bound), find
which variables sit on a bound, from any start. For that guess the KKT
conditions are then solved exactly: a Schur system S μ = r per frame,
S = A W Aᵀ, all frames in one batched call. The answer is accepted only if it
satisfies every KKT condition — free variables within their bounds, bound
multipliers of the right sign — which makes it *the* optimum. Frames that do not
get there within ``max_iter`` steps, or whose Schur system is singular, are
returned as not converged for the caller to solve otherwise.

Dual convention as :mod:`.problem`: diag(p) x + q + Aᵀ μ + z = 0, z ≤ 0 on active
lower bounds, z ≥ 0 on active upper bounds.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from .. import kernels
from .problem import QPBatch


@dataclass(frozen=True)
class FrameSolutions:
    """x (F, n), μ (F, m), z (F, n), NaN where not ``converged`` (F,); ``iterations`` (F,)."""

    x: np.ndarray
    mu: np.ndarray
    z: np.ndarray
    converged: np.ndarray
    iterations: np.ndarray


_TINY = np.finfo(float).tiny


@lru_cache(maxsize=16)
def _identity(m: int) -> np.ndarray:
    eye = np.eye(m)
    eye.flags.writeable = False
    return eye


def _clipped(Q: QPBatch, idx: np.ndarray, mu: np.ndarray):
    """x(μ) and its pattern of held variables (-1 lower, +1 upper, 0 free), for frames ``idx``."""
    grad = Q.q[idx] + Q.rows.tdot(idx, mu)
    pinned = Q.pinned[idx]
    free_x = -grad * Q.inverse_p[idx]
    lb, ub = Q.lb[idx], Q.ub[idx]
    x = np.clip(free_x, lb, ub)
    state = np.where(pinned | (free_x < lb), -1, np.where(free_x > ub, 1, 0)).astype(np.int8)
    return x, state


def regular_psd(S: np.ndarray) -> np.ndarray:
    """Which positive semidefinite matrices of a batch (F, m, m) are regular: smallest
    eigenvalue above 1e-12 of the largest (1×1: positive)."""
    if S.shape[-1] == 0:
        return np.ones(S.shape[0], dtype=bool)
    if S.shape[-1] == 1:
        return S[:, 0, 0] > 0.0
    eig = np.linalg.eigvalsh(S)  # (a determinant would shrink with m whatever S's conditioning)
    return eig[:, 0] > 1e-12 * np.maximum(eig[:, -1], _TINY)


def spd_solve(S: np.ndarray, r: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """μ with S μ = r per frame for positive semidefinite S (F, m, m), and which frames got one.

    With x from μ as :func:`_solve_guess` builds it, S μ - r is exactly -(X x - y): a
    solve with a small residual gives a KKT point even where S is ill-conditioned, so a
    residual test is all that acceptance needs. Only an exactly singular S, for which
    the batched LU raises, sends the batch to the eigenvalue test. With one muscle-driven
    coordinate (one row) S is 1×1, and the solve a division."""
    if S.shape[-1] == 1:
        s = S[:, 0, 0]
        ok = s > 0.0  # S ⪰ 0: regular where positive
        return (r[:, 0] / np.where(ok, s, 1.0))[:, None], ok
    try:
        mu = np.linalg.solve(S, r[..., None])[..., 0]
    except np.linalg.LinAlgError:
        ok = regular_psd(S)
        mu = np.linalg.solve(np.where(ok[:, None, None], S, _identity(S.shape[-1])),
                             r[..., None])[..., 0]
        return mu, ok
    residual = np.abs(np.einsum("fij,fj->fi", S, mu) - r).max(axis=1)
    scale = np.abs(S).max(axis=(1, 2)) * np.abs(mu).max(axis=1) + np.abs(r).max(axis=1)
    return mu, np.isfinite(mu).all(axis=1) & (residual <= 1e-12 * scale)


def _solve_guess(Q: QPBatch, idx: np.ndarray, state: np.ndarray):
    """x, μ, z of the KKT conditions with variables held as ``state`` says
    (-1 lower, +1 upper, 0 free), for frames ``idx``; ok marks a regular Schur system."""
    q, y, p = Q.q[idx], Q.b[idx], Q.p[idx]
    free = state == 0
    held = np.where(state < 0, Q.lb[idx], np.where(state > 0, Q.ub[idx], 0.0))
    w = np.where(free, Q.inverse_p[idx], 0.0)
    if y.shape[1]:  # S = X W Xᵀ with the free-variable weights w = 1/p (0 if held)
        S = Q.rows.schur(idx, w)
        r = Q.rows.dot(idx, held - w * q) - y
        mu, ok = spd_solve(S, r)
    else:
        ok, mu = np.ones(len(idx), dtype=bool), np.zeros((len(idx), 0))
    grad = q + Q.rows.tdot(idx, mu)
    x = np.where(free, -w * grad, held)
    z = np.where(free, 0.0, -(p * x + grad))
    return x, mu, z, ok


def _kkt_holds(Q: QPBatch, idx: np.ndarray, x: np.ndarray, z: np.ndarray,
               state: np.ndarray) -> np.ndarray:
    """Free variables within bounds and bound multipliers of the right sign (either
    sign on a pinned variable), per frame."""
    inside = (x >= Q.lb[idx]) & (x <= Q.ub[idx])
    signs = np.where(state < 0, z <= 0, np.where(state > 0, z >= 0, inside))
    signs |= Q.pinned[idx]
    return np.all(signs, axis=1)


def _line_search(Q: QPBatch, idx: np.ndarray, mu: np.ndarray, d: np.ndarray) -> np.ndarray:
    """The step t > 0 maximising the dual along μ + t d, per frame (inf: unbounded).

    With u(t) = -(q + Xᵀ(μ + t d))/p = u0 + b t and x = clip(u, lb, ub), the slope
    φ'(t) = (Xᵀd)·x(t) - yᵀd is piecewise linear and non-increasing: variable i adds
    (Xᵀd)_i b_i = -p_i b_i² to its slope while free. Walking the sorted breakpoints
    accumulates φ' and finds its zero.
    """
    c = Q.rows.tdot(idx, d)  # Xᵀ d
    pinned, inverse_p = Q.pinned[idx], Q.inverse_p[idx]
    lb, ub = Q.lb[idx], Q.ub[idx]
    u0 = np.where(pinned, lb, -(Q.q[idx] + Q.rows.tdot(idx, mu)) * inverse_p)
    b = np.where(pinned, 0.0, -c * inverse_p)  # a pinned variable stays on its bound
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):  # b tiny or 0: ±inf
        t_low, t_up = (lb - u0) / b, (ub - u0) / b
    # free just after t = 0 (a variable exactly on a bound counts by where it is heading)
    inside = (((u0 > lb) | ((u0 == lb) & (b > 0)))
              & ((u0 < ub) | ((u0 == ub) & (b < 0))))
    enter = np.where(b > 0, t_low, t_up)  # where u reaches the inside (from below/above)
    leave = np.where(b > 0, t_up, t_low)  # where u leaves it
    moving = b != 0
    enter = np.where(moving & ~inside & (enter > 0), enter, np.inf)
    leave = np.where(moving & (leave > 0), leave, np.inf)
    slope_i = c * b  # ≤ 0
    slope0 = np.sum(np.where(inside, slope_i, 0.0), axis=1)
    phi0 = np.sum(c * np.clip(u0, lb, ub), axis=1) - np.sum(Q.b[idx] * d, axis=1)
    times = np.concatenate([enter, leave], axis=1)
    change = np.concatenate([np.where(np.isfinite(enter), slope_i, 0.0),
                             np.where(np.isfinite(leave), -slope_i, 0.0)], axis=1)
    rows = np.arange(len(idx))[:, None]
    order = times.argsort(axis=1)
    times, change = times[rows, order], change[rows, order]
    starts = np.concatenate([np.zeros((len(idx), 1)), times], axis=1)  # interval starts
    slopes = slope0[:, None] + np.concatenate(
        [np.zeros((len(idx), 1)), np.cumsum(change, axis=1)], axis=1)
    ends = np.concatenate([times, np.full((len(idx), 1), np.inf)], axis=1)
    finite = np.isfinite(ends)
    widths = np.where(finite, ends - np.where(finite, starts, 0.0), np.inf)
    with np.errstate(invalid="ignore"):
        rise = np.where(finite, slopes * np.where(finite, widths, 0.0),
                        np.where(slopes < 0, -np.inf, 0.0))
    phi_start = phi0[:, None] + np.concatenate(
        [np.zeros((len(idx), 1)), np.cumsum(rise[:, :-1], axis=1)], axis=1)
    # the first interval whose end has φ' ≤ 0 holds the zero
    phi_end = phi_start + rise
    reached = phi_end <= 0
    k = reached.argmax(axis=1)
    at = (rows[:, 0], k)
    found, s0, f0, sl = reached[at], starts[at], phi_start[at], slopes[at]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(sl < 0, s0 + f0 / -sl, s0)
    return np.where(found, t, np.inf)


def solve_frames(Q: QPBatch, max_iter: int = 50) -> FrameSolutions:
    """The exact optimum of every frame's QP (see the module docstring)."""
    if kernels.compiled() and Q.dense_rows:  # the same algorithm frame by frame, compiled
        from .dual_newton_numba import solve_frames as compiled_solve
        return FrameSolutions(*compiled_solve(Q, max_iter))
    F, n = Q.q.shape
    m = Q.A.shape[1]
    x, z = np.full((F, n), np.nan), np.full((F, n), np.nan)
    mu_out = np.full((F, m), np.nan)
    mu = np.zeros((F, m))  # the dual iterate
    converged = np.zeros(F, dtype=bool)
    tried_neighbour = np.zeros(F, dtype=bool)
    iterations = np.zeros(F, dtype=int)
    todo = np.arange(F)
    if m:  # start from the multipliers of the guess that no variable is on a bound
        _, start, _, regular = _solve_guess(Q, todo, np.where(Q.pinned, -1, 0).astype(np.int8))
        mu[regular] = start[regular]
    for _ in range(max_iter):
        if not len(todo):
            break
        iterations[todo] += 1
        xc, state = _clipped(Q, todo, mu[todo])
        # The exact KKT solution of the current pattern: the optimum if its conditions hold.
        xs, mus, zs, ok = _solve_guess(Q, todo, state)
        done = ok & _kkt_holds(Q, todo, xs, zs, state)
        x[todo[done]], mu_out[todo[done]], z[todo[done]] = xs[done], mus[done], zs[done]
        converged[todo[done]] = True
        todo, xc, state = todo[~done], xc[~done], state[~done]
        if not len(todo) or not m:
            break
        # The batched warm start: a frame next to a solved one first tries its
        # neighbour's multipliers (the motion is smooth, its bound pattern most often the same).
        near = np.clip(todo - 1, 0, F - 1)
        near = np.where(converged[near], near, np.clip(todo + 1, 0, F - 1))
        warm = converged[near] & ~tried_neighbour[todo]
        tried_neighbour[todo[warm]] = True
        mu[todo[warm]] = mu_out[near[warm]]
        # The others take a semismooth Newton direction on the dual, searched exactly; a
        # singular S gets a small ridge so that the direction stays defined.
        step, xc, state = todo[~warm], xc[~warm], state[~warm]
        if len(step):
            grad = Q.rows.dot(step, xc) - Q.b[step]
            S = Q.rows.schur(step, np.where(state == 0, Q.inverse_p[step], 0.0))
            ridge = 1e-10 * (1.0 + np.abs(S).max(axis=(1, 2), initial=0.0))
            d = np.linalg.solve(S + ridge[:, None, None] * _identity(m), grad[..., None])[..., 0]
            t = _line_search(Q, step, mu[step], d)
            moving = np.isfinite(t)  # else the dual rises forever: the frame is infeasible
            mu[step[moving]] += t[moving, None] * d[moving]
            step = step[moving]
        todo = np.concatenate([todo[warm], step])
    return FrameSolutions(x, mu_out, z, converged, iterations)
