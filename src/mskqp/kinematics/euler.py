"""Cartesian coordinates with Euler parameters (Nikravesh 1988).

Each body i has 7 coordinates q_i = [r; p]: its CoM r (m, global) and the Euler
parameters p = (e0, e1, e2, e3) of its frame, with one normalisation condition
pᵀp - 1 = 0. Its rotation matrix is A(p) = G(p) L(p)ᵀ (columns ξ, η, ζ in global
axes; :mod:`.rotations`), a body-fixed point is r + A(p) s' and a body-fixed
direction A(p) s', both quadratic in p; the joint and driver equations are those
of FCC-GRB (:mod:`.joints`), evaluated through these vectors.

Dynamics: Newton-Euler with mass m and the principal body-frame inertia
J' = diag(I_ξξ, I_ηη, I_ζζ) at the CoM. The body-frame angular velocity is
ω' = 2 L(p) ṗ and, since L̇ ṗ = 0, ω̇' = 2 L p̈. A virtual rotation δπ' = 2 L δp
makes the generalized inertia forces (N for r, N·m for p)

    Q_r = m r̈,   Q_p = 2 Lᵀ (J' ω̇' + ω' × J' ω')   (= 4 LᵀJ'L p̈ + 2 Lᵀ ω̃'J'ω'),

and a point force f at s' contributes (∂r_P/∂p)ᵀ f = 2 Lᵀ (s' × Aᵀ f) plus a
multiple of p, which the normalisation multiplier takes up.
"""

from __future__ import annotations

import numpy as np

from .base import ConstraintInfo
from .constraints import ConstraintTerms, VectorTable
from .rigid import RigidBodyFormulation
from ..geometry.rotations import (
    euler_L, euler_parameters_from_rotation, rotated_vector_jacobian,
    rotation_from_euler_parameters,
)

COORDS_PER_BODY = 7
_GROUND_P = np.array([1.0, 0.0, 0.0, 0.0])


def _join(r: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Per-body [r; p] from r (..., nb, 3) and p (..., nb, 4), flattened to (..., n)."""
    out = np.concatenate([r, p], axis=-1)
    return out.reshape(out.shape[:-2] + (out.shape[-2] * COORDS_PER_BODY,))


class EulerVectors:
    """Body-fixed vectors x = r + A(p) s (points) or A(p) s (directions).

    ∂(A(p) s)/∂p = D(p) is linear in p, D(p) = Σ_j p_j D(e_j), and A(p) s = ½ D(p) p
    (:func:`~.rotations.rotated_vector_jacobian`), so everything is a contraction
    with the constant tensors T_v = [D(e_j) for each j] of each vector. Sp and Sr
    pick each vector's p and (points only) r out of q; ground vectors have neither
    and keep p = (1, 0, 0, 0), so x = s there and X = 0.
    """

    def __init__(self, table: VectorTable, n: int):
        nv = len(table.body)
        Sp, self.Sr = np.zeros((nv, 4, n)), np.zeros((nv, 3, n))
        self.p_fixed = np.zeros((nv, 4))
        for v, (body, point) in enumerate(zip(table.body, table.point)):
            if body < 0:
                self.p_fixed[v] = _GROUND_P
                continue
            o = COORDS_PER_BODY * body
            Sp[v, :, o + 3:o + 7] = np.eye(4)
            if point:
                self.Sr[v, :, o:o + 3] = np.eye(3)
        self.Sp = Sp
        T = rotated_vector_jacobian(np.eye(4)[None, :, :], table.local[:, None, :])
        self.T = T  # (nv, 4, 3, 4): D(e_j) of each vector
        self.TS = np.einsum("vjkl,vln->vjkn", T, Sp)  # D(e_j) composed with the p pick

    def _p(self, q: np.ndarray) -> np.ndarray:
        return np.einsum("vjn,fn->fvj", self.Sp, q) + self.p_fixed

    def values(self, q: np.ndarray) -> np.ndarray:
        P = self._p(q)
        return (0.5 * np.einsum("fvj,vjkl,fvl->fvk", P, self.T, P)
                + np.einsum("vkn,fn->fvk", self.Sr, q))

    def jacobians(self, q: np.ndarray) -> np.ndarray:
        return np.einsum("fvj,vjkn->fvkn", self._p(q), self.TS) + self.Sr

    def velocities(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        return np.einsum("fvkn,fn->fvk", self.jacobians(q), qd)

    constant_jacobians = None

    def levels(self, q, qd, qdd=None):
        X = self.jacobians(q)
        out = [self.values(q), np.einsum("fvkn,fn->fvk", X, qd)]
        if qdd is not None:
            out.append(np.einsum("fvkn,fn->fvk", X, qdd) + self.velocity_terms(q, qd))
        return np.stack([np.moveaxis(y, 0, -1) for y in out], axis=2)

    def velocity_terms(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        # A(p) s is a quadratic form in p: d²/dt² (A s) = D(p) p̈ + D(ṗ) ṗ.
        Pd = np.einsum("vjn,fn->fvj", self.Sp, qd)
        return np.einsum("fvj,vjkl,fvl->fvk", Pd, self.T, Pd)


class Normalisation:
    """pᵀp - 1 = 0 of every body: Φ_q = 2pᵀ, Φ_t = 0, γ = -2 ṗᵀṗ."""

    def __init__(self, bodies, n: int):
        self.info = tuple(ConstraintInfo(f"{b.name}.p.p", "body", b.name, "N·m") for b in bodies)
        self.nb, self.n = len(bodies), n

    def _p(self, q: np.ndarray) -> np.ndarray:
        return q.reshape(q.shape[0], self.nb, COORDS_PER_BODY)[:, :, 3:]

    def phi(self, q, t):
        return np.einsum("fbj,fbj->fb", self._p(q), self._p(q)) - 1.0

    def phi_q(self, q, t):
        J = np.zeros((q.shape[0], self.nb, self.nb, COORDS_PER_BODY))
        b = np.arange(self.nb)
        J[:, b, b, 3:] = 2.0 * self._p(q)
        return J.reshape(q.shape[0], self.nb, self.n)

    def phi_t(self, q, t):
        return np.zeros((q.shape[0], self.nb))

    def gamma(self, q, qd, t):
        return -2.0 * np.einsum("fbj,fbj->fb", self._p(qd), self._p(qd))

    def derivatives(self, q, qd, qdd, t):
        p, pd, pdd = self._p(q), self._p(qd), self._p(qdd)
        dot = lambda x, y: np.einsum("fbj,fbj->fb", x, y)  # noqa: E731
        return dot(p, p) - 1.0, 2.0 * dot(p, pd), 2.0 * (dot(pd, pd) + dot(p, pdd))


def _rates(L: np.ndarray, A: np.ndarray, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """w' = Aᵀ w in body axes and ½ Lᵀ w': ṗ for w = ω, the α part of p̈ for w = α."""
    w_body = np.einsum("...kl,...k->...l", A, w)
    return w_body, 0.5 * np.einsum("...kj,...k->...j", L, w_body)


class EulerFormulation(RigidBodyFormulation):
    """Cartesian coordinates with Euler parameters of a :class:`Case`
    (implements :class:`~.base.Formulation`)."""

    name = "euler"
    coordinate_labels = ("x", "y", "z", "e0", "e1", "e2", "e3")

    def __init__(self, case):
        super().__init__(case)
        self._mass = np.array([b.mass for b in case.model.bodies])  # kg
        self._inertia = np.array([b.inertia for b in case.model.bodies], dtype=float)  # J', kg·m²

    def vector_map(self, table: VectorTable) -> EulerVectors:
        return EulerVectors(table, self.n)

    def _body_constraints(self, terms: ConstraintTerms) -> tuple[Normalisation]:
        return (Normalisation(self.case.model.bodies, self.n),)

    def _split(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        x = q.reshape(q.shape[0], self.nb, COORDS_PER_BODY)
        return x[:, :, :3], x[:, :, 3:]

    def body_angular_velocity(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """ω' = 2 L(p) ṗ (F, nb, 3), rad/s in body axes."""
        return 2.0 * np.einsum("fbkj,fbj->fbk", euler_L(self._split(q)[1]), self._split(qd)[1])

    def inertia_forces(self, q, qd, qdd):
        _, p = self._split(q)
        r_dd, p_dd = self._split(qdd)
        L = euler_L(p)
        w = self.body_angular_velocity(q, qd)
        w_dot = 2.0 * np.einsum("fbkj,fbj->fbk", L, p_dd)
        moment = self._inertia * w_dot + np.cross(w, self._inertia * w)  # N·m, body axes
        Q_p = 2.0 * np.einsum("fbkj,fbk->fbj", L, moment)
        Q_r = self._mass[:, None] * r_dd
        return np.concatenate([Q_r, Q_p], axis=2).reshape(q.shape[0], self.n)

    def coordinates(self, motion):
        # p from A; p̈ = ½ Lᵀω̇' - ¼|ω'|² p, with ω' = Aᵀω and ω̇' = Aᵀα
        p = euler_parameters_from_rotation(motion.A)
        L = euler_L(p)
        w_body, pd = _rates(L, motion.A, motion.omega)
        pdd = (_rates(L, motion.A, motion.alpha)[1]
               - 0.25 * np.sum(w_body**2, axis=-1, keepdims=True) * p)
        return (_join(motion.r, p), _join(motion.v, pd), _join(motion.a, pdd))

    def velocity_coordinates(self, A, v, omega):
        _, pd = _rates(euler_L(euler_parameters_from_rotation(A)), A, omega)
        return _join(v, np.broadcast_to(pd, v.shape[:-1] + (4,)))

    def body_wrenches(self, A, Q):
        # ṗ = ½ Lᵀ Aᵀ ω, so Q_p·ṗ = ω·(½ A L Q_p)
        x = Q.reshape(Q.shape[:-1] + (self.nb, COORDS_PER_BODY))
        L = euler_L(euler_parameters_from_rotation(A))
        return x[..., :3], 0.5 * np.einsum("...kl,...lj,...j->...k", A, L, x[..., 3:])

    def initial_guess(self) -> np.ndarray:
        return np.concatenate([np.concatenate([b.position, b.orientation])
                               for b in self.case.model.bodies])

    def normalize(self, q: np.ndarray) -> np.ndarray:
        x = np.array(q, dtype=float).reshape(q.shape[:-1] + (self.nb, COORDS_PER_BODY))
        x[..., 3:] /= np.linalg.norm(x[..., 3:], axis=-1, keepdims=True)
        return x.reshape(q.shape)

    def com(self, q, qd):
        return self._split(q)[0], self._split(qd)[0]

    def frames(self, q, qd):
        A = rotation_from_euler_parameters(self._split(q)[1])
        return A, np.einsum("fbkl,fbl->fbk", A, self.body_angular_velocity(q, qd))
