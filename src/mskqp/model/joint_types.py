"""Joint types: everything mskqp knows about a kind of joint, in one place per type.

A joint type says which axes its model-file entry needs (and their defaults), which
coordinates a driver may prescribe, its equations beyond the coincidence of the joint
points (perpendicular body-fixed vectors, :mod:`mskqp.kinematics.joints` writes them),
how each driven angle is measured (the vectors of sin(θ_actual - θ(t)) = 0), how the
joint composes the orientation of a fully driven tree (:mod:`mskqp.kinematics.tree`),
the OpenSim joint class and frames it is exported as (:mod:`mskqp.export.osim`), and
its line in ``mskqp show``. Vectors are local components in body 1 ("1") or body 2
("2"), unit length.

Tree composition: body 2's orientation is A2 = A1 · R(axis_pre, θ_pre) · R0 ·
R(axis_post, θ_post), with the optional turn ``pre`` about an axis fixed in body 1 and
the optional turn ``post`` about an axis fixed in body 2, and R0 the relative rotation
at zero angles (body-2 components to body-1 components).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ..geometry.rotations import rotation_from_euler_parameters

if TYPE_CHECKING:
    from .schema import Joint

Vector = tuple[float, ...]
Fail = Callable[[str, str], None]  # fail(key, message): raises a located model error


@dataclass(frozen=True)
class Perpendicular:
    """One orientation equation: vector ``a`` of body ``side_a`` ⟂ vector ``b`` of ``side_b``."""

    label: str
    side_a: str
    a: np.ndarray
    side_b: str
    b: np.ndarray


@dataclass(frozen=True)
class AngleVectors:
    """The vectors of a driven angle θ about ``n`` fixed in body ``host``: ``a`` ⟂ ``n`` in the
    host, ``c`` the other body's vector that equals ``a`` at θ = 0. With b = n × a the driver
    equation is s_cos (b·c) cos θ(t) + s_sin (a·c) sin θ(t) = 0, equal to sin(θ_actual - θ(t))."""

    host: str
    n: np.ndarray
    a: np.ndarray
    c: np.ndarray
    s_cos: float
    s_sin: float


def _frame(a, b) -> np.ndarray:
    """Orthonormal columns [a, b, a × b] of perpendicular unit vectors."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return np.stack([a, b, np.cross(a, b)], axis=-1)


def _perpendicular_to(axis: Vector) -> Vector:
    """The local base vector least aligned with ``axis``, made perpendicular to it."""
    a = np.asarray(axis)
    e = np.eye(3)[int(np.argmin(np.abs(a)))]
    p = e - a * (a @ e)
    return tuple(float(v) for v in p / np.linalg.norm(p))


def _vec(v) -> str:
    return "(" + ", ".join(f"{x:.4g}" for x in v) + ")"


class JointType:
    """The common part; subclasses set the class attributes and override what differs."""

    name: str
    coordinates: tuple[str, ...] = ()  # what drivers may prescribe (model-file names)
    axes: tuple[str, ...] = ()  # the model-file axes it needs
    opensim_class: str
    opensim_coordinates: tuple[str, ...] = ()  # the exported model's coordinate axes
    takes_rotation = False
    pre: str | None = None  # the coordinate of the turn about an axis of body 1
    post: str | None = None  # the coordinate of the turn about an axis of body 2

    def resolve_axes(self, axes: dict[str, Vector | None], fail: Fail) -> None:
        """Check the axes a model file gives (``axis1``, ``axis2``, ``ref1``, ``ref2``, unit
        or None) and fill in their defaults, in place."""
        for key in self.axes:
            if axes[key] is None:
                fail(key, f"a {self.name} joint needs {key}")
        if not self.axes:
            for key, value in axes.items():
                if value is not None:
                    fail(key, f"a {self.name} joint takes no axes")

    def perpendiculars(self, joint: "Joint") -> list[Perpendicular]:
        return []

    def angle_vectors(self, joint: "Joint", coordinate: str) -> AngleVectors:
        raise NotImplementedError

    def zero_rotation(self, joint: "Joint") -> np.ndarray:
        """R0: body-2 components to body-1 components at zero angles."""
        raise NotImplementedError

    def tree_axis(self, joint: "Joint", coordinate: str) -> np.ndarray:
        """The axis of a turn of the tree composition, local to its body."""
        return np.asarray(getattr(joint, coordinate), dtype=float)

    def opensim_frames(self, joint: "Joint") -> tuple[np.ndarray, np.ndarray]:
        """Orientations (columns: frame axes in body components) of the exported parent and
        child joint frames, which coincide when every joint angle is zero."""
        return np.eye(3), np.eye(3)

    def text(self, joint: "Joint") -> str:
        axes = "".join(f", {k} {_vec(getattr(joint, k))}" for k in ("axis1", "axis2")
                       if getattr(joint, k) is not None)
        return (f"{joint.name}: {self.name} {joint.body1} {_vec(joint.point1)} m – {joint.body2} "
                f"{_vec(joint.point2)} m{axes}")


class Fixed(JointType):
    """Body 2 welded to body 1 with the relative orientation ``rotation`` (Euler parameters)."""

    name = "fixed"
    opensim_class = "WeldJoint"
    takes_rotation = True

    def perpendiculars(self, joint):
        R = rotation_from_euler_parameters(joint.rotation)
        e = np.eye(3)
        # body-2 vectors that must stay equal to body 1's ξ and η: Rᵀ e_x, Rᵀ e_y
        return [Perpendicular("v1.u", "1", e[1], "2", R.T @ e[0]),
                Perpendicular("w1.u", "1", e[2], "2", R.T @ e[0]),
                Perpendicular("w1.v", "1", e[2], "2", R.T @ e[1])]

    def zero_rotation(self, joint):
        return rotation_from_euler_parameters(np.asarray(joint.rotation))

    def opensim_frames(self, joint):
        return np.eye(3), rotation_from_euler_parameters(np.asarray(joint.rotation)).T


class Revolute(JointType):
    """A hinge about ``axis1`` (body 1) = ``axis2`` (body 2); θ turns ``ref2`` from ``ref1``."""

    name = "revolute"
    coordinates = ("axis1",)
    axes = ("axis1",)
    opensim_class = "PinJoint"
    opensim_coordinates = ("axis1",)
    pre = "axis1"

    def resolve_axes(self, axes, fail):
        super().resolve_axes(axes, fail)
        if axes["axis2"] is None:
            axes["axis2"] = axes["axis1"]
        if axes["ref1"] is None:
            axes["ref1"] = _perpendicular_to(axes["axis1"])
        if axes["ref2"] is None:
            if not np.allclose(axes["axis1"], axes["axis2"], atol=1e-12):
                fail("ref2", "give ref2 (the body-2 vector that matches ref1 at zero angle) "
                     "when axis2 differs from axis1")
            axes["ref2"] = axes["ref1"]
        _check_refs(axes, fail)

    def perpendiculars(self, joint):
        axis2, ref2 = np.asarray(joint.axis2), np.asarray(joint.ref2)
        return [Perpendicular("axis.ref", "1", joint.axis1, "2", ref2),
                Perpendicular("axis.normal", "1", joint.axis1, "2", np.cross(axis2, ref2))]

    def angle_vectors(self, joint, coordinate):
        return AngleVectors("1", np.asarray(joint.axis1), np.asarray(joint.ref1),
                            np.asarray(joint.ref2), 1.0, -1.0)

    def zero_rotation(self, joint):
        # ref2 → ref1 about the shared axis
        return _frame(joint.axis1, joint.ref1) @ _frame(joint.axis2, joint.ref2).T

    def opensim_frames(self, joint):
        # x = ref, z = hinge axis in each body: y = axis × ref
        return (_frame(joint.ref1, np.cross(joint.axis1, joint.ref1)),
                _frame(joint.ref2, np.cross(joint.axis2, joint.ref2)))


class Universal(JointType):
    """A cross with arm ``axis1`` fixed in body 1 and arm ``axis2`` fixed in body 2 (OpenSim's
    convention: parent x, then child y). Coordinate ``axis1`` turns arm 2 about arm 1 by φ,
    ``axis2`` turns body 2 about arm 2 by θ; ``ref1`` is the direction of arm 2 in body 1 at
    zero angles, ``ref2`` that of arm 1 in body 2."""

    name = "universal"
    coordinates = ("axis1", "axis2")
    axes = ("axis1", "axis2")
    opensim_class = "UniversalJoint"
    opensim_coordinates = ("axis1", "axis2")
    pre, post = "axis1", "axis2"

    def resolve_axes(self, axes, fail):
        super().resolve_axes(axes, fail)
        if axes["ref1"] is None:
            axes["ref1"] = axes["axis2"]
        if axes["ref2"] is None:
            axes["ref2"] = axes["axis1"]
        _check_refs(axes, fail)

    def perpendiculars(self, joint):
        return [Perpendicular("arms", "1", joint.axis1, "2", joint.axis2)]

    def angle_vectors(self, joint, coordinate):
        if coordinate == "axis1":
            return AngleVectors("1", np.asarray(joint.axis1), np.asarray(joint.ref1),
                                np.asarray(joint.axis2), 1.0, -1.0)
        # about arm 2, n lies in body 2 and body 1 turns by -θ: both terms change sign
        return AngleVectors("2", np.asarray(joint.axis2), np.asarray(joint.ref2),
                            np.asarray(joint.axis1), -1.0, -1.0)

    def zero_rotation(self, joint):
        # ref2 → axis1 and axis2 → ref1
        return _frame(joint.axis1, joint.ref1) @ _frame(joint.ref2, joint.axis2).T

    def opensim_frames(self, joint):
        return _frame(joint.axis1, joint.ref1), _frame(joint.ref2, joint.axis2)


class Spherical(JointType):
    """A ball joint: the joint points coincide, all three rotations free (not drivable)."""

    name = "spherical"
    opensim_class = "BallJoint"
    opensim_coordinates = ("rx", "ry", "rz")


def _check_refs(axes: dict[str, Vector | None], fail: Fail) -> None:
    for ref, axis in (("ref1", "axis1"), ("ref2", "axis2")):
        if abs(float(np.dot(axes[ref], axes[axis]))) > 1e-9:
            fail(ref, f"must be perpendicular to {axis}")


JOINT_TYPES: dict[str, JointType] = {t.name: t for t in (Fixed(), Revolute(), Universal(),
                                                         Spherical())}
