"""Kinematic analysis of a prescribed motion, frame by frame.

Positions by Newton-Raphson on Φ(q, t) = 0, velocities from Φ_q q̇ = -Φ_t,
accelerations from Φ_q q̈ = γ; each frame keeps the violation of all three levels.

A fully driven tree (:mod:`.tree`) gives every frame's body motion in closed form:
its coordinates are Newton's starting point and usually already satisfy all three
levels to rounding, so no frame needs a linear solve. Frames that miss any level,
and every frame of other models, are solved one after the other, Newton
warm-started from a second-order prediction out of the previous frame.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from ..errors import KinematicsError
from .base import Formulation
from .tree import BodyMotion, TreeKinematics

POSITION_TOL = 1e-12
MAX_NEWTON = 30


@dataclass
class Motion:
    """The kinematics of every frame.

    ``t`` (F,) s; ``q``, ``qd``, ``qdd`` (F, n); ``violation`` (F, 3): max |Φ|,
    max |Φ_q q̇ + Φ_t|, max |Φ_q q̈ - γ| per frame; ``newton_iterations`` (F,);
    ``bodies``: the closed-form body motion of a tree, or None. ``phi_q`` (F, m, n)
    and ``driver_jacobian`` are evaluated on first use.
    """

    formulation: Formulation
    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    violation: np.ndarray
    newton_iterations: np.ndarray
    bodies: BodyMotion | None = None

    @cached_property
    def phi_q(self) -> np.ndarray:
        return self.formulation.phi_q(self.q, self.t)

    @cached_property
    def driver_jacobian(self) -> np.ndarray:
        """D = ∂q/∂θ (F, n, nd): the coordinate rates per unit rate of each driver's
        angle (the case's driver order); Φ_q D = the driver rows of the identity."""
        if self.bodies is not None:
            v, omega = self.bodies.driver_twists()
            A = self.bodies.A[:, None]
            return np.swapaxes(self.formulation.velocity_coordinates(A, v, omega), 1, 2)
        rows = [i for i, c in enumerate(self.formulation.constraints) if c.kind == "driver"]
        E = np.zeros((len(self.formulation.constraints), len(rows)))
        E[rows, np.arange(len(rows))] = 1.0
        return np.linalg.solve(self.phi_q, np.broadcast_to(E, self.phi_q.shape[:1] + E.shape))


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


def analyse(f: Formulation, times: np.ndarray, closed_form: bool = True) -> Motion:
    """Positions, velocities and accelerations of formulation ``f`` at ``times``.

    ``closed_form=False`` solves every frame, even of a fully driven tree.
    """
    check_square(f)
    times = np.asarray(times, dtype=float)
    F = len(times)
    iterations = np.zeros(F, dtype=int)
    tree = TreeKinematics.of(f.case) if closed_form else None
    bodies = tree.motion(times) if tree is not None else None
    if bodies is not None:
        q, qd, qdd = f.coordinates(bodies)
        violation = _violation(f, q, qd, qdd, times)
        todo = np.flatnonzero(violation.max(axis=1) > POSITION_TOL)
    else:
        q, qd, qdd = (np.zeros((F, f.n)) for _ in range(3))
        todo = np.arange(F)
    guess = f.normalize(f.initial_guess()) if bodies is None else None
    for k in todo:
        t = times[k]
        if tree is not None:
            guess = q[k]
        elif k > 0:
            h = t - times[k - 1]
            guess = q[k - 1] + h * qd[k - 1] + 0.5 * h * h * qdd[k - 1]
        q[k], iterations[k] = assemble(f, guess, t)
        tt = np.array([t])
        J = f.phi_q(q[k][None], tt)[0]
        qd[k] = _solve(f, J, -f.phi_t(q[k][None], tt)[0], t)
        qdd[k] = _solve(f, J, f.gamma(q[k][None], qd[k][None], tt)[0], t)
    if len(todo):
        violation = _violation(f, q, qd, qdd, times)
        bodies = None  # some frames were corrected: the closed form no longer describes them
    return Motion(f, times, q, qd, qdd, violation, iterations, bodies)


def _violation(f: Formulation, q, qd, qdd, times) -> np.ndarray:
    """max |Φ|, |Φ_q q̇ + Φ_t|, |Φ_q q̈ - γ| per frame, (F, 3)."""
    return np.stack([np.abs(x).max(axis=1) for x in f.constraint_derivatives(q, qd, qdd, times)],
                    axis=1)
