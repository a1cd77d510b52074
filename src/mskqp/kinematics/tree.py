"""Body motion of a fully driven tree, straight from the driver laws.

When every body hangs from the ground through exactly one chain of joints, each
joint's relative rotation is a closed-form function of its driven angles, and the
poses, velocities and accelerations of all bodies follow by composing joints from
the ground outwards, for every frame at once. :mod:`.analysis` uses the result as
the Newton-Raphson starting point and as the velocities and accelerations, and
verifies all three levels against Φ = 0, Φ_q q̇ = -Φ_t and Φ_q q̈ = γ; any frame
that misses falls back to the solves.

Conventions follow :mod:`.joints`: a revolute joint turns ref2 about axis1 by θ
away from ref1; a universal joint turns arm 2 about axis1 by φ (coordinate
``axis1``, axis fixed in body 1) and body 2 about arm 2 by θ (``axis2``, axis
fixed in body 2). A (F, nb, 3, 3) has columns ξ, η, ζ in global axes.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from ..model.schema import GROUND, Case, Joint
from ..motion.laws import driver_angle
from .rotations import cross, rotation_from_euler_parameters, skew


@dataclass(frozen=True)
class BodyMotion:
    """Per frame and body: CoM r, v, a (m, m/s, m/s²) and A, ω, α (-, rad/s, rad/s²).

    Per frame and driver (in the case's order): ``axes`` (F, nd, 3), the unit axis
    its angle turns about, and ``centres`` (F, nd, 3), its joint's centre (m);
    ``distal`` (nd, nb) marks the bodies each driver's angle moves.
    """

    r: np.ndarray
    A: np.ndarray
    v: np.ndarray
    omega: np.ndarray
    a: np.ndarray
    alpha: np.ndarray
    axes: np.ndarray
    centres: np.ndarray
    distal: np.ndarray

    def driver_twists(self) -> tuple[np.ndarray, np.ndarray]:
        """Body velocities per unit rate of each driver's angle, θ̇_d = 1 rad/s:
        v (F, nd, nb, 3) m/s and ω (F, nd, nb, 3) rad/s (∂r/∂θ_d and ∂π/∂θ_d)."""
        mask = self.distal[None, :, :, None]
        omega = mask * self.axes[:, :, None, :]
        v = cross(omega, self.r[:, None] - self.centres[:, :, None])
        return v, omega


def _frame(a, b) -> np.ndarray:
    """Orthonormal columns [a, b, a × b] of perpendicular unit vectors (constant ones)."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return np.stack([a, b, np.cross(a, b)], axis=-1)


@dataclass(frozen=True)
class _AxisRotation:
    """Rotations about a fixed unit axis a: R(θ) = cos θ (I - aaᵀ) + sin θ [a]× + aaᵀ."""

    across: np.ndarray  # I - aaᵀ
    skew: np.ndarray  # [a]×
    along: np.ndarray  # aaᵀ

    @classmethod
    def about(cls, axis) -> "_AxisRotation":
        a = np.asarray(axis, dtype=float)
        return cls(np.eye(3) - np.outer(a, a), skew(a), np.outer(a, a))

    def at(self, theta: np.ndarray, then: np.ndarray | None = None) -> np.ndarray:
        """R(θ) (F, 3, 3), or R(θ)·``then`` for a constant matrix ``then``."""
        terms = ((self.across, self.skew, self.along) if then is None else
                 (self.across @ then, self.skew @ then, self.along @ then))
        c, s = np.cos(theta)[:, None, None], np.sin(theta)[:, None, None]
        return c * terms[0] + s * terms[1] + terms[2]


class TreeKinematics:
    """Closed-form body motion of a fully driven tree (see the module docstring).

    ``TreeKinematics.of(case)`` is None when the model is not such a tree (a closed
    loop, a joint with its distal body as ``body1``, a spherical joint, or a joint
    coordinate without a driver); the solves then do all the work.
    """

    def __init__(self, case: Case, order: list[Joint]):
        self.case, self.order = case, order
        self.drivers = {(d.joint, d.coordinate): d for d in case.drivers}
        self.fixed = {j.name: rotation_from_euler_parameters(np.asarray(j.rotation))
                      for j in order if j.type == "fixed"}
        # Relative rotation at zero angles, body-2 components to body-1 components: revolute
        # ref2 → ref1 about the shared axis; universal ref2 → axis1 and axis2 → ref1.
        self.zero = {j.name: (_frame(j.axis1, j.ref1) @ _frame(j.axis2, j.ref2).T
                              if j.type == "revolute" else
                              _frame(j.axis1, j.ref1) @ _frame(j.ref2, j.axis2).T)
                     for j in order if j.type in ("revolute", "universal")}
        self.turns = {j.name: tuple(_AxisRotation.about(a) for a in (j.axis1, j.axis2))
                      for j in order if j.type in ("revolute", "universal")}

    @classmethod
    @lru_cache(maxsize=32)
    def of(cls, case: Case) -> "TreeKinematics | None":
        names = [b.name for b in case.bodies]
        if len(case.joints) != len(names):
            return None
        placed, order = {GROUND}, []
        pending = list(case.joints)
        while pending:
            ready = [j for j in pending if j.body1 in placed and j.body2 not in placed]
            if not ready:
                return None
            for j in ready:
                placed.add(j.body2)
                order.append(j)
                pending.remove(j)
        driven = {(d.joint, d.coordinate) for d in case.drivers}
        needs = {"fixed": (), "revolute": ("axis1",), "universal": ("axis1", "axis2")}
        for j in order:
            if j.type not in needs or set(needs[j.type]) - {c for (n, c) in driven if n == j.name}:
                return None
        return cls(case, order)

    def _angles(self, joint: Joint, coordinate: str, t: np.ndarray):
        return driver_angle(self.drivers[(joint.name, coordinate)], t)

    def motion(self, t: np.ndarray) -> BodyMotion:
        """Body motion at times ``t`` (s)."""
        F, nb = len(t), len(self.case.bodies)
        zeros, eye = np.zeros((F, 3)), np.broadcast_to(np.eye(3), (F, 3, 3))
        state = {GROUND: (zeros, eye, zeros, zeros, zeros, zeros)}
        axes: dict[tuple[str, str], tuple[np.ndarray, np.ndarray]] = {}
        for joint in self.order:
            state[joint.body2] = self._child(joint, t, *state[joint.body1], axes)
        out = [np.zeros((F, nb, 3)), np.zeros((F, nb, 3, 3)),
               *(np.zeros((F, nb, 3)) for _ in range(4))]
        for i, body in enumerate(self.case.bodies):
            for array, value in zip(out, state[body.name]):
                array[:, i] = value
        keys = [(d.joint, d.coordinate) for d in self.case.drivers]
        per_driver = [np.stack([axes[k][i] for k in keys], axis=1) if keys
                      else np.zeros((F, 0, 3)) for i in (0, 1)]
        return BodyMotion(*out, axes=per_driver[0], centres=per_driver[1],
                          distal=self._distal().reshape(len(keys), nb))

    def _distal(self) -> np.ndarray:
        """(nd, nb): the bodies below each driver's joint."""
        names = [b.name for b in self.case.bodies]
        below = {name: {name} for name in names}
        for joint in reversed(self.order):  # children come after their parents in order
            if joint.body1 != GROUND:
                below[joint.body1] |= below[joint.body2]
        joint_child = {j.name: j.body2 for j in self.order}
        return np.array([[n in below[joint_child[d.joint]] for n in names]
                         for d in self.case.drivers], dtype=float)

    def _child(self, joint: Joint, t, r1, A1, v1, w1, a1, al1, axes):
        """(r, A, v, ω, a, α) of body 2 of ``joint`` from those of body 1; records
        each driven coordinate's global axis and joint centre in ``axes``."""
        s1 = A1 @ np.asarray(joint.point1)
        centre = r1 + s1
        if joint.type == "fixed":
            A2 = A1 @ self.fixed[joint.name]
            w2, al2 = w1, al1
        elif joint.type == "revolute":
            th, thd, thdd = self._angles(joint, "axis1", t)
            ax1 = np.asarray(joint.axis1)
            A2 = A1 @ self.turns[joint.name][0].at(th, then=self.zero[joint.name])
            n = A1 @ ax1
            axes[(joint.name, "axis1")] = (n, centre)
            w2 = w1 + thd[:, None] * n
            al2 = al1 + thdd[:, None] * n + thd[:, None] * cross(w1, n)
        else:  # universal
            ph, phd, phdd = self._angles(joint, "axis1", t)
            th, thd, thdd = self._angles(joint, "axis2", t)
            ax1, ax2 = np.asarray(joint.axis1), np.asarray(joint.axis2)
            # R = R1(φ) R0 R2(θ): it maps arm 1 (body-2 components, turned back by θ) to
            # axis1 and axis2 to arm 2 (body-1 components, turned by φ)
            first, second = self.turns[joint.name]
            A2 = A1 @ first.at(ph, then=self.zero[joint.name]) @ second.at(th)
            n1, n2 = A1 @ ax1, A2 @ ax2
            axes[(joint.name, "axis1")], axes[(joint.name, "axis2")] = (n1, centre), (n2, centre)
            w_cross = w1 + phd[:, None] * n1
            w2 = w_cross + thd[:, None] * n2
            al2 = (al1 + phdd[:, None] * n1 + phd[:, None] * cross(w1, n1)
                   + thdd[:, None] * n2 + thd[:, None] * cross(w2, n2))
        s2 = A2 @ np.asarray(joint.point2)
        r2 = centre - s2
        v2 = v1 + cross(w1, s1) - cross(w2, s2)
        a2 = (a1 + cross(al1, s1) + cross(w1, cross(w1, s1))
              - cross(al2, s2) - cross(w2, cross(w2, s2)))
        return r2, A2, v2, w2, a2, al2
