"""Body motion of a fully driven tree, straight from the driver laws.

When every body hangs from the ground through exactly one chain of joints, each
joint's relative rotation is a closed-form function of its driven angles, and the
poses, velocities and accelerations of all bodies follow by composing joints from
the ground outwards, for every frame at once. :mod:`.analysis` uses the result as
the Newton-Raphson starting point and as the velocities and accelerations, and
verifies all three levels against Φ = 0, Φ_q q̇ = -Φ_t and Φ_q q̈ = γ; any frame
that misses falls back to the solves.

Conventions follow the joint types (:mod:`mskqp.model.joint_types`): a revolute
joint turns ref2 about axis1 by θ away from ref1; a universal joint turns arm 2
about axis1 by φ (coordinate ``axis1``, axis fixed in body 1) and body 2 about arm 2
by θ (``axis2``, axis fixed in body 2). A (F, nb, 3, 3) has columns ξ, η, ζ in
global axes.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from ..geometry.rotations import cross, skew
from ..model.joint_types import JOINT_TYPES
from ..model.schema import GROUND, Case, Joint
from ..model.tree import tree_order
from .topology import joint_sides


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


@dataclass(frozen=True)
class _Turn:
    """A driven turn of a joint: its coordinate, local axis and rotation, and the driver
    (index in the case's order) that prescribes it."""

    coordinate: str
    axis: np.ndarray
    rotation: _AxisRotation
    driver: int


class TreeKinematics:
    """Closed-form body motion of a fully driven tree (see the module docstring).

    ``TreeKinematics.of(case)`` is None when the model is not such a tree (a closed
    loop, a joint with its distal body as ``body1``, a joint type the tree cannot
    compose (spherical), or a joint coordinate without a driver); the solves then do
    all the work. Each joint composes body 2's orientation from body 1's as its type
    says (:mod:`mskqp.model.joint_types`): A2 = A1 · R_pre(θ) · R0 · R_post(θ).
    """

    def __init__(self, case: Case, order: tuple[Joint, ...]):
        self.case, self.order = case, order
        model = case.model
        driver_of = {(d.joint, d.coordinate): k for k, d in enumerate(model.drivers)}
        self.zero = {j.name: JOINT_TYPES[j.type].zero_rotation(j) for j in order}
        self.turns: dict[str, tuple[_Turn | None, _Turn | None]] = {}
        for j in order:
            kind = JOINT_TYPES[j.type]
            self.turns[j.name] = tuple(
                None if c is None else _Turn(c, kind.tree_axis(j, c),
                                             _AxisRotation.about(kind.tree_axis(j, c)),
                                             driver_of[(j.name, c)])
                for c in (kind.pre, kind.post))
        self.distal = self._distal()

    @classmethod
    @lru_cache(maxsize=32)
    def of(cls, case: Case) -> "TreeKinematics | None":
        model = case.model
        order = tree_order(model)
        if order.problem is not None:
            return None
        driven = {(d.joint, d.coordinate) for d in model.drivers}
        for j in order.joints:
            kind = JOINT_TYPES[j.type]
            composable = kind.takes_rotation or kind.pre is not None
            if not composable or set(kind.coordinates) - {c for (n, c) in driven if n == j.name}:
                return None
        return cls(case, order.joints)

    def motion(self, t: np.ndarray) -> BodyMotion:
        """Body motion at times ``t`` (s), the drivers following the case's motion laws."""
        laws = self.case.motion.laws
        return self.compose([law.angles(t) for law in laws], len(t))

    def compose(self, levels: list[tuple[np.ndarray, np.ndarray, np.ndarray]],
                frames: int) -> BodyMotion:
        """Body motion of ``frames`` frames at the driven angles ``levels[d]`` = (θ, θ̇, θ̈),
        each (frames,), of every driver d (rad, rad/s, rad/s²), in the case's driver order."""
        model = self.case.model
        F, nb = frames, len(model.bodies)
        zeros, eye = np.zeros((F, 3)), np.broadcast_to(np.eye(3), (F, 3, 3))
        state = {GROUND: (zeros, eye, zeros, zeros, zeros, zeros)}
        axes: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        for joint in self.order:
            state[joint.body2] = self._child(joint, levels, *state[joint.body1], axes)
        out = [np.zeros((F, nb, 3)), np.zeros((F, nb, 3, 3)),
               *(np.zeros((F, nb, 3)) for _ in range(4))]
        for i, body in enumerate(model.bodies):
            for array, value in zip(out, state[body.name]):
                array[:, i] = value
        nd = len(model.drivers)
        per_driver = [np.stack([axes[k][i] for k in range(nd)], axis=1) if nd
                      else np.zeros((F, 0, 3)) for i in (0, 1)]
        return BodyMotion(*out, axes=per_driver[0], centres=per_driver[1], distal=self.distal)

    def _distal(self) -> np.ndarray:
        """(nd, nb), read-only: the bodies below each driver's joint (its side away from the
        ground)."""
        model = self.case.model
        below = {joint.name: side for joint, side, _ in joint_sides(model)}
        distal = np.array([[b.name in below[d.joint] for b in model.bodies]
                           for d in model.drivers], dtype=float).reshape(len(model.drivers),
                                                                         len(model.bodies))
        distal.flags.writeable = False
        return distal

    def _child(self, joint: Joint, angles, r1, A1, v1, w1, a1, al1, axes):
        """(r, A, v, ω, a, α) of body 2 of ``joint`` from those of body 1 at the driven
        ``angles``; records each driven coordinate's global axis and joint centre in ``axes``."""
        s1 = A1 @ np.asarray(joint.point1)
        centre = r1 + s1
        pre, post = self.turns[joint.name]
        zero = self.zero[joint.name]
        A2 = A1 @ (zero if pre is None else pre.rotation.at(angles[pre.driver][0], then=zero))
        if post is not None:
            A2 = A2 @ post.rotation.at(angles[post.driver][0])
        w2, al2 = w1, al1
        # the pre axis turns with body 1 (rate ω1), the post axis with body 2 (rate ω2)
        for turn, frame in ((pre, A1), (post, A2)):
            if turn is None:
                continue
            _, thd, thdd = angles[turn.driver]
            n = frame @ turn.axis
            axes[turn.driver] = (n, centre)
            w2 = w2 + thd[:, None] * n
            al2 = al2 + thdd[:, None] * n + thd[:, None] * cross(w1 if turn is pre else w2, n)
        s2 = A2 @ np.asarray(joint.point2)
        r2 = centre - s2
        v2 = v1 + cross(w1, s1) - cross(w2, s2)
        a2 = (a1 + cross(al1, s1) + cross(w1, cross(w1, s1))
              - cross(al2, s2) - cross(w2, cross(w2, s2)))
        return r2, A2, v2, w2, a2, al2
