"""Joint and driver equations of a case, written once for every formulation.

Joint points coincide in global components (3 equations, multipliers in N);
orientation conditions are perpendicularities between body-fixed vectors
(multipliers in N·m); each driver is sin(θ_actual - θ(t)) = 0, regular at every
angle (multiplier: the driver moment, N·m). The set has no redundant equation.
"""

from __future__ import annotations

import numpy as np

from ..model.schema import Case, Driver, Joint
from .base import ConstraintInfo
from .constraints import ConstraintTerms
from ..motion.laws import driver_angle
from .rotations import rotation_from_euler_parameters


class _Writer:
    def __init__(self, case: Case, terms: ConstraintTerms):
        self.case, self.terms = case, terms
        self.driver_vectors: list[tuple[int, int, int, float]] = []

    def vec(self, body_name: str, local, point: bool = False) -> int:
        return self.terms.vector(self.case.body_index(body_name), local, point)

    def point_coincidence(self, joint: Joint) -> None:
        p1 = self.vec(joint.body1, joint.point1, point=True)
        p2 = self.vec(joint.body2, joint.point2, point=True)
        for k in range(3):
            c = self.terms.add(ConstraintInfo(f"{joint.name}.{'xyz'[k]}", "joint", joint.name, "N"))
            self.terms.lin(c, p1, k, 1.0)
            self.terms.lin(c, p2, k, -1.0)

    def perpendicular(self, joint: Joint, label: str, body_a: str, a, body_b: str, b) -> None:
        c = self.terms.add(ConstraintInfo(f"{joint.name}.{label}", "joint", joint.name, "N·m"))
        self.terms.dot(c, self.vec(body_a, a), self.vec(body_b, b))

    def joint(self, joint: Joint) -> None:
        self.point_coincidence(joint)
        j1, j2 = joint.body1, joint.body2
        if joint.type == "fixed":
            R = rotation_from_euler_parameters(joint.rotation)
            e = np.eye(3)
            # Body-2 vectors that must stay equal to body 1's ξ and η: Rᵀ e_x, Rᵀ e_y.
            self.perpendicular(joint, "v1.u", j1, e[1], j2, R.T @ e[0])
            self.perpendicular(joint, "w1.u", j1, e[2], j2, R.T @ e[0])
            self.perpendicular(joint, "w1.v", j1, e[2], j2, R.T @ e[1])
        elif joint.type == "revolute":
            axis2, ref2 = np.asarray(joint.axis2), np.asarray(joint.ref2)
            self.perpendicular(joint, "axis.ref", j1, joint.axis1, j2, ref2)
            self.perpendicular(joint, "axis.normal", j1, joint.axis1, j2, np.cross(axis2, ref2))
        elif joint.type == "universal":
            self.perpendicular(joint, "arms", j1, joint.axis1, j2, joint.axis2)

    def driver(self, d: int, driver: Driver) -> None:
        """sin(θ_actual - θ(t)) = (b·c)cos θ - (a·c)sin θ, regular for every angle.

        The rotation is about n, fixed in one body with a ⊥ n and b = n × a in that
        body; c is the other body's vector that equals a at zero angle. About a
        universal joint's arm 2, n lies in body 2 and the angle of body 1 is -θ, so
        both terms change sign and Φ is again sin(θ_actual - θ).
        """
        joint = next(j for j in self.case.joints if j.name == driver.joint)
        if driver.coordinate == "axis1":
            host, other = joint.body1, joint.body2
            n, a = np.asarray(joint.axis1), np.asarray(joint.ref1)
            c_local = joint.ref2 if joint.type == "revolute" else joint.axis2
            s_cos, s_sin = 1.0, -1.0
        else:
            host, other = joint.body2, joint.body1
            n, a = np.asarray(joint.axis2), np.asarray(joint.ref2)
            c_local = joint.axis1
            s_cos, s_sin = -1.0, -1.0
        va, vb = self.vec(host, a), self.vec(host, np.cross(n, a))
        vc = self.vec(other, c_local)
        c = self.terms.add(ConstraintInfo(driver.name, "driver", driver.name, "N·m"))
        self.terms.dot(c, vb, vc, s_cos, kind=1, driver=d)
        self.terms.dot(c, va, vc, s_sin, kind=2, driver=d)
        # cos(θ_actual - θ) = (a·c)cos θ + (b·c)sin θ; about arm 2, (a·c)cos θ - (b·c)sin θ
        self.driver_vectors.append((va, vb, vc, -s_cos * s_sin))


def add_joints_and_drivers(case: Case, terms: ConstraintTerms) -> list[tuple[int, int, int, float]]:
    """Append the equations of every joint, then of every driver, of ``case`` to ``terms``.

    Returns per driver the vectors (a, b, c) of its equation and the sign of the b·c
    term of cos(θ_actual - θ(t)) (see :func:`driver_cosines`).
    """
    w = _Writer(case, terms)
    for joint in case.joints:
        w.joint(joint)
    for d, driver in enumerate(case.drivers):
        w.driver(d, driver)
    return w.driver_vectors


def driver_cosines(drivers: tuple[Driver, ...], vectors: np.ndarray,
                   terms: list[tuple[int, int, int, float]], t: np.ndarray) -> np.ndarray:
    """cos(θ_actual - θ(t)) per driver (F, nd), from the vectors x (F, nv, 3) of the
    equations: 1 on the assembled branch, -1 half a turn away, where
    sin(θ_actual - θ(t)) = 0 holds as well."""
    out = np.empty((vectors.shape[0], len(terms)))
    for d, (va, vb, vc, sign) in enumerate(terms):
        theta = driver_angle(drivers[d], t)[0]
        ac = np.einsum("fk,fk->f", vectors[:, va], vectors[:, vc])
        bc = np.einsum("fk,fk->f", vectors[:, vb], vectors[:, vc])
        out[:, d] = ac * np.cos(theta) + sign * bc * np.sin(theta)
    return out
