"""Kinematic analysis of a prescribed motion, frame by frame.

Positions by Newton-Raphson on Φ(q, t) = 0, warm-started from a second-order
prediction out of the previous frame; velocities from Φ_q q̇ = -Φ_t;
accelerations from Φ_q q̈ = γ. Each frame keeps the violation of all three levels.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import KinematicsError
from .base import Formulation

POSITION_TOL = 1e-12
MAX_NEWTON = 30


@dataclass(frozen=True)
class Motion:
    """The kinematics of every frame.

    ``t`` (F,) s; ``q``, ``qd``, ``qdd`` (F, n); ``phi_q`` (F, m, n);
    ``violation`` (F, 3): max |Φ|, max |Φ_q q̇ + Φ_t|, max |Φ_q q̈ - γ| per frame;
    ``newton_iterations`` (F,).
    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    phi_q: np.ndarray
    violation: np.ndarray
    newton_iterations: np.ndarray


def check_square(f: Formulation) -> None:
    """Inverse dynamics needs a fully driven model: as many constraints as coordinates."""
    m, n = len(f.constraints), f.n
    if m < n:
        raise KinematicsError(
            f"the model has {n - m} degree(s) of freedom without a driver: "
            f"{n} coordinates, {m} constraints; drive every joint angle")
    if m > n:
        raise KinematicsError(
            f"the model has {m - n} constraint(s) more than coordinates ({m} for {n}): "
            "it is over-constrained (a redundant joint or driver)")


def dependent_constraints(f: Formulation, J: np.ndarray) -> list[str]:
    """Names of constraints whose Jacobian rows depend on the others (rank tests)."""
    u, s, vt = np.linalg.svd(J)
    tol = max(J.shape) * np.finfo(float).eps * (s[0] if s.size else 1.0) * 1e3
    null_left = u[:, s < tol] if s.size else u
    if null_left.shape[1] == 0:
        return []
    weight = np.abs(null_left).max(axis=1)
    return [f.constraints[i].name for i in np.flatnonzero(weight > 1e-6)]


def _solve(f: Formulation, J: np.ndarray, rhs: np.ndarray, t: float) -> np.ndarray:
    try:
        x = np.linalg.solve(J, rhs)
    except np.linalg.LinAlgError:
        x = None
    if x is None or not np.all(np.isfinite(x)) or np.linalg.cond(J) > 1e12:
        names = dependent_constraints(f, J)
        raise KinematicsError(
            f"singular constraint Jacobian at t = {t:.6g} s: dependent constraints "
            f"among {', '.join(names) or 'unknown'}; remove a redundant joint equation "
            "or driver")
    return x


def assemble(f: Formulation, q_guess: np.ndarray, t: float) -> tuple[np.ndarray, int]:
    """Positions at time t by Newton-Raphson from ``q_guess``."""
    q = q_guess.copy()
    tt = np.array([t])
    for it in range(MAX_NEWTON + 1):
        phi = f.phi(q[None], tt)[0]
        res = float(np.max(np.abs(phi)))
        if res <= POSITION_TOL:
            return q, it
        if it == MAX_NEWTON or not np.isfinite(res):
            break
        q = q - _solve(f, f.phi_q(q[None], tt)[0], phi, t)
    worst = f.constraints[int(np.nanargmax(np.abs(phi)))].name if np.isfinite(res) else "?"
    raise KinematicsError(
        f"position analysis did not converge at t = {t:.6g} s: max |Φ| = {res:.3g} "
        f"(largest in '{worst}') after {MAX_NEWTON} Newton iterations; the drivers "
        "contradict the joints or the initial pose is far from an assembled one")


def analyse(f: Formulation, times: np.ndarray) -> Motion:
    """Positions, velocities and accelerations of formulation ``f`` at ``times``."""
    check_square(f)
    times = np.asarray(times, dtype=float)
    F = len(times)
    q = np.zeros((F, f.n))
    qd = np.zeros((F, f.n))
    qdd = np.zeros((F, f.n))
    J = np.zeros((F, len(f.constraints), f.n))
    iterations = np.zeros(F, dtype=int)
    guess = f.normalize(f.initial_guess())
    for k, t in enumerate(times):
        if k > 0:
            h = t - times[k - 1]
            guess = q[k - 1] + h * qd[k - 1] + 0.5 * h * h * qdd[k - 1]
        q[k], iterations[k] = assemble(f, guess, t)
        tt = np.array([t])
        J[k] = f.phi_q(q[k][None], tt)[0]
        qd[k] = _solve(f, J[k], -f.phi_t(q[k][None], tt)[0], t)
        qdd[k] = _solve(f, J[k], f.gamma(q[k][None], qd[k][None], tt)[0], t)
    violation = np.stack([
        np.abs(f.phi(q, times)).max(axis=1),
        np.abs(np.einsum("fmn,fn->fm", J, qd) + f.phi_t(q, times)).max(axis=1),
        np.abs(np.einsum("fmn,fn->fm", J, qdd) - f.gamma(q, qd, times)).max(axis=1),
    ], axis=1)
    return Motion(times, q, qd, qdd, J, violation, iterations)
