"""Joint and driver equations of a case, written once for every formulation.

Joint points coincide in global components (3 equations, multipliers in N);
orientation conditions are perpendicularities between body-fixed vectors
(multipliers in N·m), as each joint type gives them (:mod:`mskqp.model.joint_types`);
each driver is sin(θ_actual - θ(t)) = 0, regular at every angle (multiplier: the
driver moment, N·m). The set has no redundant equation.
"""

from __future__ import annotations

import numpy as np

from ..model.joint_types import JOINT_TYPES
from ..model.schema import Case, Driver, Joint
from .base import ConstraintInfo
from .constraints import ConstraintTerms


class _Writer:
    def __init__(self, case: Case, terms: ConstraintTerms):
        self.model, self.terms = case.model, terms
        self.driver_vectors: list[tuple[int, int, int, float]] = []

    def vec(self, body_name: str, local, point: bool = False) -> int:
        return self.terms.vector(self.model.body_index(body_name), local, point)

    def point_coincidence(self, joint: Joint) -> None:
        p1 = self.vec(joint.body1, joint.point1, point=True)
        p2 = self.vec(joint.body2, joint.point2, point=True)
        for k in range(3):
            c = self.terms.add(ConstraintInfo(f"{joint.name}.{'xyz'[k]}", "joint", joint.name, "N"))
            self.terms.lin(c, p1, k, 1.0)
            self.terms.lin(c, p2, k, -1.0)

    def joint(self, joint: Joint) -> None:
        self.point_coincidence(joint)
        sides = {"1": joint.body1, "2": joint.body2}
        for eq in JOINT_TYPES[joint.type].perpendiculars(joint):
            c = self.terms.add(ConstraintInfo(f"{joint.name}.{eq.label}", "joint", joint.name,
                                              "N·m"))
            self.terms.dot(c, self.vec(sides[eq.side_a], eq.a), self.vec(sides[eq.side_b], eq.b))

    def driver(self, d: int, driver: Driver) -> None:
        """sin(θ_actual - θ(t)) = s_cos (b·c) cos θ + s_sin (a·c) sin θ, regular for every
        angle, with the vectors of the joint type
        (:class:`~mskqp.model.joint_types.AngleVectors`)."""
        joint = next(j for j in self.model.joints if j.name == driver.joint)
        v = JOINT_TYPES[joint.type].angle_vectors(joint, driver.coordinate)
        host, other = (joint.body1, joint.body2) if v.host == "1" else (joint.body2, joint.body1)
        va, vb = self.vec(host, v.a), self.vec(host, np.cross(v.n, v.a))
        vc = self.vec(other, v.c)
        c = self.terms.add(ConstraintInfo(driver.name, "driver", driver.name, "N·m"))
        self.terms.dot(c, vb, vc, v.s_cos, kind=1, driver=d)
        self.terms.dot(c, va, vc, v.s_sin, kind=2, driver=d)
        # cos(θ_actual - θ) = (a·c)cos θ + (b·c)sin θ; about arm 2, (a·c)cos θ - (b·c)sin θ
        self.driver_vectors.append((va, vb, vc, -v.s_cos * v.s_sin))


def add_joints_and_drivers(case: Case, terms: ConstraintTerms) -> list[tuple[int, int, int, float]]:
    """Append the equations of every joint, then of every driver, of ``case`` to ``terms``.

    Returns per driver the vectors (a, b, c) of its equation and the sign of the b·c
    term of cos(θ_actual - θ(t)) (see :func:`driver_cosines`).
    """
    w = _Writer(case, terms)
    for joint in case.model.joints:
        w.joint(joint)
    for d, driver in enumerate(case.model.drivers):
        w.driver(d, driver)
    return w.driver_vectors


def driver_cosines(case: Case, vectors: np.ndarray,
                   terms: list[tuple[int, int, int, float]], t: np.ndarray) -> np.ndarray:
    """cos(θ_actual - θ(t)) per driver (F, nd), from the vectors x (F, nv, 3) of the
    equations: 1 on the assembled branch, -1 half a turn away, where
    sin(θ_actual - θ(t)) = 0 holds as well."""
    out = np.empty((vectors.shape[0], len(terms)))
    for d, (va, vb, vc, sign) in enumerate(terms):
        theta = case.law(d).angles(t)[0]
        ac = np.einsum("fk,fk->f", vectors[:, va], vectors[:, vc])
        bc = np.einsum("fk,fk->f", vectors[:, vb], vectors[:, vc])
        out[:, d] = ac * np.cos(theta) + sign * bc * np.sin(theta)
    return out
