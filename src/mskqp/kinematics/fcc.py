"""Fully Cartesian coordinates with a generic rigid body (FCC-GRB).

Each body i has 12 coordinates q_i = [r; u; v; w] (m): its CoM r and the unit
vectors u, v, w of its local frame (ξ, η, ζ). A body-fixed point with local
coordinates (ξ, η, ζ) is r + ξu + ηv + ζw = C_P q_i and a body-fixed direction
is ξu + ηv + ζw: both are linear in q. Every constraint is then a sum of terms
c(t)·(x·y) and linear components of x, with x, y such vectors, and its Jacobian,
∂Φ/∂t and γ follow in closed form (:class:`BilinearConstraints`). The mass
matrix is constant, diag(m, J_ξ, J_η, J_ζ) ⊗ I3 with J_ξ = ∫ξ² dm, and there
are no velocity-dependent inertia terms.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..model.schema import GROUND, Case, Driver, Joint
from .base import ConstraintInfo
from .drivers import driver_angle
from .rotations import rotation_from_euler_parameters

COORDS_PER_BODY = 12
_AXIS_NAMES = ("r", "u", "v", "w")


@dataclass
class BilinearConstraints:
    """Constraints Φ_c = Σ s·c(t)·(x_a·x_b) + Σ s·(x_a)_k + const_c.

    The vectors x_v = G_v q + g_v (3 components each) are linear in q. ``c(t)`` is
    1, cos θ_d(t) or sin θ_d(t) of a driver d (``coef_kind`` 0, 1, 2).
    """

    n: int
    G: list[np.ndarray] = field(default_factory=list)  # per vector, (3, n)
    g: list[np.ndarray] = field(default_factory=list)  # per vector, (3,)
    info: list[ConstraintInfo] = field(default_factory=list)
    const: list[float] = field(default_factory=list)
    dot_terms: list[tuple[int, int, int, float, int, int]] = field(default_factory=list)
    lin_terms: list[tuple[int, int, int, float]] = field(default_factory=list)
    _keys: dict[tuple, int] = field(default_factory=dict)

    def vector(self, G: np.ndarray, g: np.ndarray) -> int:
        key = (G.tobytes(), g.tobytes())
        if key not in self._keys:
            self._keys[key] = len(self.G)
            self.G.append(G)
            self.g.append(g)
        return self._keys[key]

    def add(self, info: ConstraintInfo, const: float = 0.0) -> int:
        self.info.append(info)
        self.const.append(const)
        return len(self.info) - 1

    def dot(self, c: int, a: int, b: int, scale: float = 1.0, kind: int = 0, driver: int = -1):
        self.dot_terms.append((c, a, b, scale, kind, driver))

    def lin(self, c: int, a: int, k: int, scale: float):
        self.lin_terms.append((c, a, k, scale))

    def freeze(self, drivers: tuple[Driver, ...]) -> "FrozenConstraints":
        return FrozenConstraints(self, drivers)


class FrozenConstraints:
    """Array form of :class:`BilinearConstraints`, evaluated on batches of frames."""

    def __init__(self, b: BilinearConstraints, drivers: tuple[Driver, ...]):
        self.drivers = drivers
        self.G = np.array(b.G)  # (nv, 3, n)
        self.g = np.array(b.g)  # (nv, 3)
        self.const = np.array(b.const)
        m = len(b.info)
        d = np.array(b.dot_terms, dtype=float).reshape(-1, 6)
        self.t_c, self.t_a, self.t_b = (d[:, i].astype(int) for i in range(3))
        self.t_s, self.t_kind, self.t_drv = d[:, 3], d[:, 4].astype(int), d[:, 5].astype(int)
        self.S = np.zeros((len(d), m))
        self.S[np.arange(len(d)), self.t_c] = 1.0
        self.Ga, self.Gb = self.G[self.t_a], self.G[self.t_b]
        lin = np.array(b.lin_terms, dtype=float).reshape(-1, 4)
        self.l_c, self.l_a, self.l_k = (lin[:, i].astype(int) for i in range(3))
        self.l_s = lin[:, 3]
        self.J_lin = np.zeros((m, b.n))
        np.add.at(self.J_lin, self.l_c, self.l_s[:, None] * self.G[self.l_a, self.l_k])
        self.g_lin = np.zeros(m)
        np.add.at(self.g_lin, self.l_c, self.l_s * self.g[self.l_a, self.l_k])

    def vectors(self, q: np.ndarray) -> np.ndarray:
        return np.einsum("vkn,fn->fvk", self.G, q) + self.g

    def _coefficients(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """c, c', c'' of every dot term at times t, (F, nt) each."""
        F, nt = len(t), len(self.t_s)
        c, c1, c2 = np.ones((F, nt)), np.zeros((F, nt)), np.zeros((F, nt))
        for d, driver in enumerate(self.drivers):
            th, th1, th2 = (x[:, None] for x in driver_angle(driver, t))
            cos_t, sin_t = np.cos(th), np.sin(th)
            m_cos = (self.t_drv == d) & (self.t_kind == 1)
            m_sin = (self.t_drv == d) & (self.t_kind == 2)
            c = np.where(m_cos, cos_t, np.where(m_sin, sin_t, c))
            c1 = np.where(m_cos, -sin_t * th1, np.where(m_sin, cos_t * th1, c1))
            c2 = np.where(m_cos, -cos_t * th1**2 - sin_t * th2,
                          np.where(m_sin, -sin_t * th1**2 + cos_t * th2, c2))
        return self.t_s * c, self.t_s * c1, self.t_s * c2

    def phi(self, q: np.ndarray, t: np.ndarray) -> np.ndarray:
        V = self.vectors(q)
        c, _, _ = self._coefficients(t)
        dots = np.einsum("ftk,ftk->ft", V[:, self.t_a], V[:, self.t_b])
        return (c * dots) @ self.S + q @ self.J_lin.T + self.g_lin + self.const

    def phi_q(self, q: np.ndarray, t: np.ndarray) -> np.ndarray:
        V = self.vectors(q)
        c, _, _ = self._coefficients(t)
        rows = (np.einsum("ftk,tkn->ftn", V[:, self.t_b], self.Ga)
                + np.einsum("ftk,tkn->ftn", V[:, self.t_a], self.Gb))
        return np.einsum("ft,ftn,tc->fcn", c, rows, self.S) + self.J_lin

    def phi_t(self, q: np.ndarray, t: np.ndarray) -> np.ndarray:
        V = self.vectors(q)
        _, c1, _ = self._coefficients(t)
        return (c1 * np.einsum("ftk,ftk->ft", V[:, self.t_a], V[:, self.t_b])) @ self.S

    def gamma(self, q: np.ndarray, qd: np.ndarray, t: np.ndarray) -> np.ndarray:
        V = self.vectors(q)
        W = np.einsum("vkn,fn->fvk", self.G, qd)
        c, c1, c2 = self._coefficients(t)
        Va, Vb, Wa, Wb = V[:, self.t_a], V[:, self.t_b], W[:, self.t_a], W[:, self.t_b]
        dot = lambda x, y: np.einsum("ftk,ftk->ft", x, y)  # noqa: E731
        terms = c2 * dot(Va, Vb) + 2 * c1 * (dot(Wa, Vb) + dot(Va, Wb)) + 2 * c * dot(Wa, Wb)
        return -terms @ self.S


class FCCFormulation:
    """FCC-GRB model of a :class:`Case` (implements :class:`~.base.Formulation`)."""

    name = "fcc"

    def __init__(self, case: Case):
        self.case = case
        self.nb = len(case.bodies)
        self.n = COORDS_PER_BODY * self.nb
        self.coordinate_names = tuple(
            f"{b.name}.{a}_{k}" for b in case.bodies for a in _AXIS_NAMES for k in "xyz"
        )
        self._build = BilinearConstraints(self.n)
        self._driver_terms: list[tuple[int, int, int, float]] = []  # a, b, c, sign of b·c sin θ
        self._body_constraints()
        for joint in case.joints:
            self._joint(joint)
        for d, driver in enumerate(case.drivers):
            self._driver(d, driver)
        self.constraints = tuple(self._build.info)
        self._c = self._build.freeze(case.drivers)
        self.mass_matrix = self._mass_matrix()
        self._q_applied = self._applied_forces()

    # -- building blocks -------------------------------------------------------
    def point_matrix(self, body: int, local, point: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """(G, g) with x = G q + g for a body-fixed point (or direction if not ``point``)."""
        local = np.asarray(local, dtype=float)
        G = np.zeros((3, self.n))
        if body < 0:
            return G, local.copy()
        o = COORDS_PER_BODY * body
        if point:
            G[:, o:o + 3] = np.eye(3)
        for k in range(3):
            G[:, o + 3 * (k + 1):o + 3 * (k + 2)] = local[k] * np.eye(3)
        return G, np.zeros(3)

    def _vec(self, body_name: str, local, point: bool = False) -> int:
        return self._build.vector(*self.point_matrix(self.case.body_index(body_name), local, point))

    def _body_constraints(self) -> None:
        b = self._build
        for body in self.case.bodies:
            e = [self._vec(body.name, np.eye(3)[k]) for k in range(3)]
            for i, j in ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2)):
                name = f"{body.name}.{'uvw'[i]}.{'uvw'[j]}"
                c = b.add(ConstraintInfo(name, "body", body.name, "-"), -1.0 if i == j else 0.0)
                b.dot(c, e[i], e[j])

    def _point_coincidence(self, joint: Joint) -> None:
        p1 = self._vec(joint.body1, joint.point1, point=True)
        p2 = self._vec(joint.body2, joint.point2, point=True)
        for k in range(3):
            c = self._build.add(ConstraintInfo(f"{joint.name}.{'xyz'[k]}", "joint", joint.name, "N"))
            self._build.lin(c, p1, k, 1.0)
            self._build.lin(c, p2, k, -1.0)

    def _perpendicular(self, joint: Joint, label: str, body_a: str, a, body_b: str, b_,
                       value: float = 0.0) -> None:
        c = self._build.add(ConstraintInfo(f"{joint.name}.{label}", "joint", joint.name, "N·m"),
                            -value)
        self._build.dot(c, self._vec(body_a, a), self._vec(body_b, b_))

    def _joint(self, joint: Joint) -> None:
        self._point_coincidence(joint)
        j1, j2 = joint.body1, joint.body2
        if joint.type == "fixed":
            R = rotation_from_euler_parameters(joint.rotation)
            e = np.eye(3)
            # Body-2 vectors that must stay equal to body 1's u and v: R^T e_x, R^T e_y.
            self._perpendicular(joint, "v1.u", j1, e[1], j2, R.T @ e[0])
            self._perpendicular(joint, "w1.u", j1, e[2], j2, R.T @ e[0])
            self._perpendicular(joint, "w1.v", j1, e[2], j2, R.T @ e[1])
        elif joint.type == "revolute":
            axis2, ref2 = np.asarray(joint.axis2), np.asarray(joint.ref2)
            self._perpendicular(joint, "axis.ref", j1, joint.axis1, j2, ref2)
            self._perpendicular(joint, "axis.normal", j1, joint.axis1, j2, np.cross(axis2, ref2))
        elif joint.type == "universal":
            self._perpendicular(joint, "arms", j1, joint.axis1, j2, joint.axis2)

    def _driver(self, d: int, driver: Driver) -> None:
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
        va, vb = self._vec(host, a), self._vec(host, np.cross(n, a))
        vc = self._vec(other, c_local)
        c = self._build.add(ConstraintInfo(driver.name, "driver", driver.name, "N·m"))
        self._build.dot(c, vb, vc, s_cos, kind=1, driver=d)
        self._build.dot(c, va, vc, s_sin, kind=2, driver=d)
        self._driver_terms.append((va, vb, vc, -s_cos * s_sin))

    def driver_cosines(self, q: np.ndarray, t: np.ndarray) -> np.ndarray:
        """cos(θ_actual - θ(t)) of every driver (F, nd): 1 on the assembled branch, -1
        half a turn away, where sin(θ_actual - θ(t)) = 0 holds as well.

        About axis 1 it is (a·c)cos θ + (b·c)sin θ; about a universal joint's arm 2,
        where body 1 turns by -θ, (a·c)cos θ - (b·c)sin θ.
        """
        V = self._c.vectors(q)
        out = np.empty((q.shape[0], len(self._driver_terms)))
        for d, (va, vb, vc, sign) in enumerate(self._driver_terms):
            theta = driver_angle(self.case.drivers[d], t)[0]
            ac = np.einsum("fk,fk->f", V[:, va], V[:, vc])
            bc = np.einsum("fk,fk->f", V[:, vb], V[:, vc])
            out[:, d] = ac * np.cos(theta) + sign * bc * np.sin(theta)
        return out

    def _mass_matrix(self) -> np.ndarray:
        M = np.zeros((self.n, self.n))
        for i, body in enumerate(self.case.bodies):
            I = np.asarray(body.inertia)
            J = 0.5 * (I.sum() - 2 * I)  # J_ξ = (-I_ξξ + I_ηη + I_ζζ)/2, cyclic
            diag = np.repeat([body.mass, *J], 3)
            o = COORDS_PER_BODY * i
            M[o:o + 12, o:o + 12] = np.diag(diag)
        return M

    def _applied_forces(self) -> np.ndarray:
        """Generalized forces of gravity and the external point forces (constant here)."""
        Q = np.zeros(self.n)
        g = np.asarray(self.case.gravity)
        for i, body in enumerate(self.case.bodies):
            Q[COORDS_PER_BODY * i:COORDS_PER_BODY * i + 3] += body.mass * g
        for force in self.case.forces:
            G, _ = self.point_matrix(self.case.body_index(force.body), force.point)
            Q += G.T @ np.asarray(force.vector)
        return Q

    # -- Formulation interface ---------------------------------------------------
    def initial_guess(self) -> np.ndarray:
        q = np.zeros(self.n)
        for i, body in enumerate(self.case.bodies):
            A = rotation_from_euler_parameters(np.asarray(body.orientation))
            q[12 * i:12 * i + 12] = np.concatenate([body.position, A.T.reshape(-1)])
        return q

    def normalize(self, q: np.ndarray) -> np.ndarray:
        q = np.array(q, dtype=float)
        frames = q.reshape(q.shape[:-1] + (self.nb, 4, 3))
        U, _, Vt = np.linalg.svd(frames[..., 1:, :])
        frames[..., 1:, :] = U @ Vt
        return frames.reshape(q.shape)

    def phi(self, q, t):
        return self._c.phi(q, t)

    def phi_q(self, q, t):
        return self._c.phi_q(q, t)

    def phi_t(self, q, t):
        return self._c.phi_t(q, t)

    def gamma(self, q, qd, t):
        return self._c.gamma(q, qd, t)

    def known_forces(self, q, qd, qdd):
        return self._q_applied - qdd @ self.mass_matrix

    def point_jacobians(self, q, bodies, local):
        C = np.array([self.point_matrix(int(b), p)[0] for b, p in zip(bodies, local)])
        return np.broadcast_to(C, (q.shape[0],) + C.shape)

    def points(self, q, bodies, local):
        C = np.array([self.point_matrix(int(b), p)[0] for b, p in zip(bodies, local)])
        g = np.array([np.asarray(p, float) if b < 0 else np.zeros(3) for b, p in zip(bodies, local)])
        return np.einsum("pkn,fn->fpk", C, q) + g

    def com(self, q, qd):
        r = q.reshape(q.shape[0], self.nb, 4, 3)[:, :, 0]
        v = qd.reshape(qd.shape[0], self.nb, 4, 3)[:, :, 0]
        return r, v

    def frames(self, q, qd):
        e = q.reshape(q.shape[0], self.nb, 4, 3)[:, :, 1:]
        ed = qd.reshape(qd.shape[0], self.nb, 4, 3)[:, :, 1:]
        omega = 0.5 * np.cross(e, ed).sum(axis=2)  # ω = ½ Σ e × ė over u, v, w
        return np.swapaxes(e, -1, -2), omega
