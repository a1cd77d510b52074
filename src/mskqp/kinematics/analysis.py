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

from .. import kernels
from ..errors import KinematicsError
from ..geometry.rotations import cross
from ..model.joint_types import JOINT_TYPES
from ..model.schema import Case
from .base import Formulation
from .topology import ungrounded_bodies
from .tree import BodyMotion, TreeKinematics

POSITION_TOL = 1e-12
MAX_NEWTON = 30
# The largest length (m) of a model's geometry: a constraint equation sums a few products of
# coordinates, each rounded to 2.2e-16 of its size, so POSITION_TOL is reachable only for
# coordinates up to about a kilometre (case 5 scaled by 1e4 already misses it).
MAX_LENGTH = 1e3


@dataclass
class Kinematics:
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
        rows = list(self.formulation.driver_rows)
        E = np.zeros((len(self.formulation.constraints), len(rows)))
        E[rows, np.arange(len(rows))] = 1.0
        return np.linalg.solve(self.phi_q, np.broadcast_to(E, self.phi_q.shape[:1] + E.shape))

    def driver_forces(self, Q: np.ndarray, drivers) -> np.ndarray:
        """Dᵀ Q (F, len(drivers)), N·m: generalized forces Q (F, n) along the angles of the
        drivers ``drivers`` (indices in the case's order), the power they put into each
        angle per unit rate.

        On a tree without forming D: a driver's angle turns the bodies below its joint
        about its axis n through its centre C, so its share is n·Σ_b ((r_b - C) × f_b + m_b)
        over those bodies, with (f_b, m_b) the wrench Q amounts to on body b
        (:meth:`~.base.Formulation.body_wrenches`): n·(Σ_b (r_b × f_b + m_b) - C × Σ_b f_b),
        both sums one product with the map of the bodies each angle moves."""
        drivers = np.asarray(drivers, dtype=int)
        if self.bodies is None:
            return np.einsum("fn,fnd->fd", Q, self.driver_jacobian[:, :, drivers])
        b = self.bodies
        f, m = self.formulation.body_wrenches(b.A, Q)
        distal = b.distal[drivers].astype(float)  # (drivers, bodies)
        about_origin = distal @ (cross(b.r, f) + m)  # (F, drivers, 3)
        total = distal @ f
        return np.einsum("fdk,fdk->fd", b.axes[:, drivers],
                         about_origin - cross(b.centres[:, drivers], total))


def check_square(f: Formulation, t0: float) -> None:
    """Inverse dynamics needs a fully driven model: as many constraints as coordinates.

    Redundant rows are named from the constraint Jacobian at the initial pose, at ``t0``.
    """
    m, n = len(f.constraints), f.n
    if m < n:
        loose, free = ungrounded_bodies(f.case.model), undriven_coordinates(f.case)
        raise KinematicsError(
            f"the model has {n - m} degree(s) of freedom without a driver: "
            f"{n} coordinates, {m} constraints; " + (
                f"no joint connects {_listed('body|bodies', loose)} to the ground, directly or "
                "through other bodies: join it with a joint" if loose else
                f"undriven: {_listed('joint coordinate|joint coordinates', free)}; "
                "drive every joint angle"))
    if m > n:
        dependent = _dependencies(f, _initial_jacobian(f, t0))
        raise KinematicsError(
            f"the model is over-constrained, {m} constraints for {n} coordinates; "
            f"dependent constraints at the initial pose: {dependent}; remove the "
            "redundant joint or driver")


def _listed(what: str, names: list[str], most: int = 5) -> str:
    """``body 'a'``, ``bodies 'a', 'b'``: ``what`` is the singular and its plural."""
    one, many = what.split("|")
    shown = ", ".join(f"'{n}'" for n in names[:most]) + (
        f" and {len(names) - most} more" if len(names) > most else "")
    return f"{many if len(names) > 1 else one} {shown}"


def undriven_coordinates(case: Case) -> list[str]:
    """The joint coordinates no driver prescribes (``joint.axis``; a spherical joint's
    three angles as ``joint``): the free motions of a tree, and in a closed loop the
    candidates for the ones it leaves free."""
    driven = {(d.joint, d.coordinate) for d in case.model.drivers}
    out = []
    for joint in case.model.joints:
        kind = JOINT_TYPES[joint.type]
        if kind.opensim_coordinates and not kind.coordinates:
            out.append(f"{joint.name} ({joint.type})")
        out += [f"{joint.name}.{c}" for c in kind.coordinates if (joint.name, c) not in driven]
    return out


def _initial_jacobian(f: Formulation, t0: float) -> np.ndarray:
    return f.phi_q(f.normalize(f.initial_guess())[None], np.array([t0]))[0]


def dependent_constraints(f: Formulation, J: np.ndarray) -> list[tuple[str, list[str]]]:
    """Constraints whose Jacobian rows are combinations of earlier rows.

    Rows are taken in order; a row that does not raise the rank of the rows kept
    so far is dependent, and is listed with the kept rows that combine into it
    (least-squares coefficients above 1e-8 of the largest). For a doubled joint
    this names the second copy and the first, the copy to remove.
    """
    scale = float(np.max(np.abs(J), initial=0.0)) or 1.0
    tol = max(J.shape) * np.finfo(float).eps * scale * 1e3
    kept: list[int] = []
    out = []
    for i in range(J.shape[0]):
        if kept:
            basis = J[kept].T
            coef = np.linalg.lstsq(basis, J[i], rcond=None)[0]
            remainder = float(np.max(np.abs(basis @ coef - J[i])))
        else:
            coef, remainder = np.zeros(0), float(np.max(np.abs(J[i])))
        if remainder > tol:
            kept.append(i)
            continue
        big = np.abs(coef) > 1e-8 * max(float(np.max(np.abs(coef), initial=0.0)), 1e-300)
        out.append((f.constraints[i].name, [f.constraints[kept[j]].name
                                            for j in np.flatnonzero(big)]))
    return out


def _dependencies(f: Formulation, J: np.ndarray, most: int = 6) -> str:
    if not np.all(np.isfinite(J)):
        return "not computable (the Jacobian overflows: check the magnitudes of the pose)"
    deps = dependent_constraints(f, J)
    text = "; ".join(f"{name} (on {', '.join(on) or 'nothing: a zero row'})"
                     for name, on in deps[:most])
    return (text + (f"; and {len(deps) - most} more" if len(deps) > most else "")) or "none found"


def _where(k: int | None, t: float) -> str:
    return f"frame {k} (t = {t:.6g} s)" if k is not None else f"t = {t:.6g} s"


def _overflow(k: int | None, t: float, *arrays: np.ndarray) -> None:
    if not all(np.all(np.isfinite(a)) for a in arrays):
        raise KinematicsError(
            f"the motion overflows at {_where(k, t)} (non-finite positions, velocities or "
            "accelerations); check the drivers' amplitude_deg and period and the magnitudes "
            "of the initial pose and joint points")


def _linear_solve(J: np.ndarray, rhs: np.ndarray, t: float, k: int | None) -> np.ndarray | None:
    """J⁻¹ rhs, or None when J is singular (condition number above 1e12)."""
    _overflow(k, t, J, rhs)
    try:
        x = np.linalg.solve(J, rhs)
    except np.linalg.LinAlgError:
        return None
    return x if np.all(np.isfinite(x)) and np.linalg.cond(J) <= 1e12 else None


def _solve(f: Formulation, J: np.ndarray, rhs: np.ndarray, t: float,
           k: int | None = None) -> np.ndarray:
    x = _linear_solve(J, rhs, t, k)
    if x is None:
        raise KinematicsError(
            f"singular constraint Jacobian at {_where(k, t)}: dependent constraints "
            f"{_dependencies(f, J)}; remove a redundant joint or driver, or drive the "
            "motion the constraints leave free")
    return x


def assemble(f: Formulation, q_guess: np.ndarray, t: float,
             k: int | None = None) -> tuple[np.ndarray, int]:
    """Positions at time t (frame ``k``, for messages) by Newton-Raphson from ``q_guess``."""
    q = q_guess.copy()
    tt = np.array([t])
    for it in range(MAX_NEWTON + 1):
        phi = f.phi(q[None], tt)[0]
        res = float(np.max(np.abs(phi)))
        if res <= POSITION_TOL:
            return q, it
        if it == MAX_NEWTON or not np.isfinite(res):
            break
        J = f.phi_q(q[None], tt)[0]
        step = _linear_solve(J, phi, t, k)
        if step is None:
            raise KinematicsError(
                f"position analysis failed at {_where(k, t)}: residual max |Φ| = {res:.3g} "
                f"(largest in '{_worst(f, phi)}') where the constraint Jacobian is singular "
                f"(dependent: {_dependencies(f, J, most=3)}): the drivers move the joints to "
                "a pose they cannot reach (a dead point of a closed loop), or constraints "
                "are redundant")
        q = q - step
    if not np.isfinite(res):
        raise KinematicsError(
            f"position analysis diverged at {_where(k, t)} (non-finite positions after "
            f"{it} Newton iterations); check the magnitudes of the initial pose and the "
            "joint points")
    raise KinematicsError(
        f"position analysis did not converge at {_where(k, t)}: residual max |Φ| = "
        f"{res:.3g} (largest in '{_worst(f, phi)}') after {MAX_NEWTON} Newton iterations; "
        "the drivers contradict the joints, or the initial pose is far from an assembled one")


def _worst(f: Formulation, phi: np.ndarray) -> str:
    return f.constraints[int(np.argmax(np.abs(phi)))].name


def _check_branch(f: Formulation, q: np.ndarray, times: np.ndarray) -> None:
    """Refuse an assembly with a driver half a turn from its angle (sin(θ - θ(t)) = 0 there too)."""
    c = f.driver_cosines(q, times)
    bad = np.argwhere(c < 0.0)
    if bad.size:
        k, d = bad[0]
        name = f.constraints[f.driver_rows[d]].name
        raise KinematicsError(
            f"position analysis at {_where(int(k), float(times[k]))} assembled driver "
            f"'{name}' {np.degrees(np.arccos(np.clip(c[k, d], -1, 1))):.0f}° away from its "
            "prescribed angle: the initial pose is flipped; give body orientations close "
            "to the pose the drivers prescribe at t_start")


def analyse(f: Formulation, times: np.ndarray, closed_form: bool = True) -> Kinematics:
    """Positions, velocities and accelerations of formulation ``f`` at ``times``.

    ``closed_form=False`` solves every frame, even of a fully driven tree.
    """
    times = np.asarray(times, dtype=float)
    check_square(f, float(times[0]))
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
        guess = f.normalize(f.initial_guess())
    for k in todo:
        t = times[k]
        if bodies is not None:
            guess = q[k]
        elif k > 0:
            h = t - times[k - 1]
            guess = q[k - 1] + h * qd[k - 1] + 0.5 * h * h * qdd[k - 1]
        q[k], iterations[k] = assemble(f, guess, t, k)
        tt = np.array([t])
        J = f.phi_q(q[k][None], tt)[0]
        qd[k] = _solve(f, J, -f.phi_t(q[k][None], tt)[0], t, k)
        qdd[k] = _solve(f, J, f.gamma(q[k][None], qd[k][None], tt)[0], t, k)
    if len(todo):
        _check_branch(f, q, times)  # the closed form is on the prescribed angles by construction
        violation = _violation(f, q, qd, qdd, times)
        bodies = None  # some frames were corrected: the closed form no longer describes them
    return Kinematics(f, times, q, qd, qdd, violation, iterations, bodies)


def _violation(f: Formulation, q, qd, qdd, times) -> np.ndarray:
    """max |Φ|, |Φ_q q̇ + Φ_t|, |Φ_q q̈ - γ| per frame, (F, 3)."""
    if kernels.compiled():
        from .violation_numba import violation

        compiled = violation(f, q, qd, qdd, times)
        if compiled is not None:
            return compiled
    return np.stack([np.abs(x).max(axis=1) for x in f.constraint_derivatives(q, qd, qdd, times)],
                    axis=1)
