"""Fully Cartesian coordinates with a generic rigid body (FCC-GRB).

Each body i has 12 coordinates q_i = [r; u; v; w]: its CoM r (m) and the unit
vectors u, v, w of its local frame (ξ, η, ζ). A body-fixed point with local
coordinates (ξ, η, ζ) is r + ξu + ηv + ζw = C_P q_i and a body-fixed direction
is ξu + ηv + ζw: both are linear in q, so the joint and driver equations
(:mod:`.joints`) are bilinear in q and their velocity terms h vanish. The six
rigid-body conditions of each body are dot products of its own u, v, w, written
in the same terms. The mass matrix is constant, diag(m, J_ξ, J_η, J_ζ) ⊗ I3 with
J_ξ = ∫ξ² dm, and there are no velocity-dependent inertia terms.
"""

from __future__ import annotations

from functools import cached_property

import numpy as np

from .base import ConstraintInfo
from .constraints import ConstraintTerms, VectorTable
from .rigid import RigidBodyFormulation
from ..geometry.rotations import cross, rotation_from_euler_parameters

COORDS_PER_BODY = 12


def _stack(r: np.ndarray, e: np.ndarray) -> np.ndarray:
    """Per-body [r; u; v; w] from r (..., nb, 3) and e (..., nb, 3, 3), flattened to (..., n)."""
    out = np.concatenate([r[..., None, :], e], axis=-2)
    return out.reshape(out.shape[:-3] + (out.shape[-3] * COORDS_PER_BODY,))


class LinearVectors:
    """Body-fixed vectors x = G q + g, linear in the FCC-GRB coordinates.

    A vector of body b is w_0 r + w_1 u + w_2 v + w_3 w with weights w = [point, ξ, η, ζ]:
    each is evaluated from its own body's 12 coordinates (one product per body),
    not through the dense G (3 rows per vector over all n coordinates), which is formed
    only when asked for (:attr:`constant_jacobians`). Ground vectors have weights 0 and
    the constant g = their local components.
    """

    def __init__(self, table: VectorTable, n: int):
        self.n = n
        on_body = table.body >= 0
        self.body = np.maximum(table.body, 0)  # ground vectors read body 0 with weights 0
        self.weights = (np.concatenate([table.point[:, None].astype(float), table.local], axis=1)
                        * on_body[:, None])  # (nv, 4)
        self.g = np.where(on_body[:, None], 0.0, table.local)
        # the vectors of each body together: one (vectors, 4) @ (4, 3K) product per body
        order = np.argsort(self.body, kind="stable")
        bounds = np.flatnonzero(np.diff(self.body[order])) + 1
        self._groups = [(int(self.body[idx[0]]), idx, self.weights[idx])
                        for idx in np.split(order, bounds) if idx.size]

    def values(self, q: np.ndarray) -> np.ndarray:
        return self.linear(q) + self.g

    def linear(self, q: np.ndarray) -> np.ndarray:
        """G q for a batch of q (F, n): (F, nv, 3)."""
        return np.moveaxis(self.linear_columns(q.T), -1, 0)

    def linear_columns(self, qT: np.ndarray) -> np.ndarray:
        """G q for the columns of qT (n, K): (nv, 3, K), component-major. Each vector is read
        from its body's four 3-vectors r, u, v, w (rows of qT, contiguous in K)."""
        K = qT.shape[1]
        per_body = np.ascontiguousarray(qT).reshape(-1, 4, 3 * K)
        out = np.empty((len(self.body), 3 * K))
        for body, idx, weights in self._groups:
            out[idx] = weights @ per_body[body]
        return out.reshape(len(self.body), 3, K)

    def levels(self, q, qd, qdd=None):
        # one gather of [q, q̇, q̈]; h = 0
        rates = [q, qd] if qdd is None else [q, qd, qdd]
        X = self.linear_columns(np.concatenate(rates).T).reshape(-1, 3, len(rates), q.shape[0])
        X[:, :, 0] += self.g[:, :, None]
        return X

    def jacobians(self, q: np.ndarray) -> np.ndarray:
        return np.broadcast_to(self.G, (q.shape[0],) + self.G.shape)

    def velocities(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        return self.linear(qd)

    @cached_property
    def G(self) -> np.ndarray:
        """∂x/∂q (nv, 3, n): per vector the 4×3 block [point, ξ, η, ζ] ⊗ I3 over its body's
        r, u, v, w."""
        nv = len(self.body)
        G = np.zeros((nv, 3, self.n))
        blocks = np.einsum("vw,kl->vkwl", self.weights, np.eye(3)).reshape(nv, 3, 12)
        columns = COORDS_PER_BODY * self.body[:, None] + np.arange(12)
        G[np.arange(nv)[:, None, None], np.arange(3)[None, :, None], columns[:, None, :]] = blocks
        G.flags.writeable = False
        return G

    @property
    def constant_jacobians(self) -> np.ndarray:
        return self.G

    def velocity_terms(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        return np.zeros((q.shape[0],) + self.g.shape)


class FCCFormulation(RigidBodyFormulation):
    """FCC-GRB model of a :class:`Case` (implements :class:`~.base.Formulation`)."""

    name = "fcc"
    coordinate_labels = tuple(f"{a}_{k}" for a in ("r", "u", "v", "w") for k in "xyz")

    def __init__(self, case):
        super().__init__(case)
        self.mass_matrix = self._mass_matrix()

    def vector_map(self, table: VectorTable) -> LinearVectors:
        return LinearVectors(table, self.n)

    def _body_constraints(self, terms: ConstraintTerms) -> tuple:
        """u·u = v·v = w·w = 1 and u·v = u·w = v·w = 0, as terms over each body's u, v, w."""
        for i, body in enumerate(self.case.model.bodies):
            e = [terms.vector(i, np.eye(3)[k]) for k in range(3)]
            for a, b in ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2)):
                name = f"{body.name}.{'uvw'[a]}.{'uvw'[b]}"
                c = terms.add(ConstraintInfo(name, "body", body.name, "N·m"),
                              -1.0 if a == b else 0.0)
                terms.dot(c, e[a], e[b])
        return ()

    def _mass_matrix(self) -> np.ndarray:
        M = np.zeros((self.n, self.n))
        for i, body in enumerate(self.case.model.bodies):
            I = np.asarray(body.inertia)
            J = 0.5 * (I.sum() - 2 * I)  # J_ξ = (-I_ξξ + I_ηη + I_ζζ)/2, cyclic
            diag = np.repeat([body.mass, *J], 3)
            o = COORDS_PER_BODY * i
            M[o:o + 12, o:o + 12] = np.diag(diag)
        return M

    # -- Formulation interface ---------------------------------------------------
    def initial_guess(self) -> np.ndarray:
        q = np.zeros(self.n)
        for i, body in enumerate(self.case.model.bodies):
            A = rotation_from_euler_parameters(np.asarray(body.orientation))
            q[12 * i:12 * i + 12] = np.concatenate([body.position, A.T.reshape(-1)])
        return q

    def coordinates(self, motion):
        # q_i = [r; u; v; w] with u, v, w the columns of A; ė = ω × e, ë = α × e + ω × ė
        e = np.swapaxes(motion.A, -1, -2)  # (F, nb, 3 vectors, 3 components)
        omega = motion.omega[:, :, None]
        e_dot = cross(omega, e)
        e_ddot = cross(motion.alpha[:, :, None], e) + cross(omega, e_dot)
        return _stack(motion.r, e), _stack(motion.v, e_dot), _stack(motion.a, e_ddot)

    def velocity_coordinates(self, A, v, omega):
        # ė = ω × e for each of u, v, w (the columns of A)
        return _stack(v, cross(omega[..., None, :], np.swapaxes(A, -1, -2)))

    def body_wrenches(self, A, Q):
        # Q·q̇ = Q_r·v + Σ_k Q_k·(ω × e_k) = Q_r·v + ω·Σ_k (e_k × Q_k) over u, v, w
        per_body = Q.reshape(Q.shape[:-1] + (self.nb, 4, 3))
        return per_body[..., 0, :], cross(np.swapaxes(A, -1, -2), per_body[..., 1:, :]).sum(-2)

    def normalize(self, q: np.ndarray) -> np.ndarray:
        q = np.array(q, dtype=float)
        frames = q.reshape(q.shape[:-1] + (self.nb, 4, 3))
        U, _, Vt = np.linalg.svd(frames[..., 1:, :])
        frames[..., 1:, :] = U @ Vt
        return frames.reshape(q.shape)

    def inertia_forces(self, q, qd, qdd):
        return qdd @ self.mass_matrix

    def com(self, q, qd):
        r = q.reshape(q.shape[0], self.nb, 4, 3)[:, :, 0]
        v = qd.reshape(qd.shape[0], self.nb, 4, 3)[:, :, 0]
        return r, v

    def frames(self, q, qd):
        e = q.reshape(q.shape[0], self.nb, 4, 3)[:, :, 1:]
        ed = qd.reshape(qd.shape[0], self.nb, 4, 3)[:, :, 1:]
        omega = 0.5 * cross(e, ed).sum(axis=2)  # ω = ½ Σ e × ė over u, v, w
        return np.swapaxes(e, -1, -2), omega
