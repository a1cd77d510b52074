"""Constraints between body-fixed vectors, evaluated in any formulation's coordinates.

Every joint and driver equation (:mod:`.joints`), in both formulations, is

    Φ_c = Σ s·c(t)·(x_a·x_b) + Σ s·(x_a)_k + const_c,

with x body-fixed points r_P or body-fixed directions, in global components, and
c(t) = 1, cos θ_d(t) or sin θ_d(t) of a driver d. Written once this way, the
multipliers mean the same physical thing in either formulation (joint reaction
forces in N, global components; moments in N·m). A formulation only says how its
coordinates place those vectors, through a :class:`VectorMap`: x(q), X = ∂x/∂q and
the velocity term h = Ẋ q̇ (so that ẍ = X q̈ + h). Then, with ẋ = X q̇,

    Φ_q = Σ s·c·(x_bᵀ X_a + x_aᵀ X_b) + Σ s·(X_a)_k,      Φ_t = Σ s·c'·(x_a·x_b),
    γ   = -Σ s·[c''(x_a·x_b) + 2c'(ẋ_a·x_b + x_a·ẋ_b) + c(h_a·x_b + x_a·h_b + 2ẋ_a·ẋ_b)]
          - Σ s·(h_a)_k.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from ..motion.laws import Law
from .base import ConstraintInfo, VectorMap


@dataclass(frozen=True)
class VectorTable:
    """Body-fixed vectors: ``body`` (nv,) index (-1: ground), ``local`` (nv, 3)
    components in the body frame (m for points), ``point`` (nv,) True for points
    r + A s, False for directions A s."""

    body: np.ndarray
    local: np.ndarray
    point: np.ndarray

    @classmethod
    def points(cls, bodies, local) -> "VectorTable":
        bodies = np.asarray(bodies, dtype=int)
        return cls(bodies, np.asarray(local, dtype=float).reshape(-1, 3),
                   np.ones(len(bodies), dtype=bool))


@dataclass
class ConstraintTerms:
    """The terms of a set of constraints, as a formulation-independent description.

    ``coef_kind`` of a dot term: 0 for c = 1, 1 for cos θ_d(t), 2 for sin θ_d(t).
    """

    vectors: list[tuple[int, tuple[float, ...], bool]] = field(default_factory=list)
    info: list[ConstraintInfo] = field(default_factory=list)
    const: list[float] = field(default_factory=list)
    dot_terms: list[tuple[int, int, int, float, int, int]] = field(default_factory=list)
    lin_terms: list[tuple[int, int, int, float]] = field(default_factory=list)
    _keys: dict[tuple, int] = field(default_factory=dict)

    def vector(self, body: int, local, point: bool = False) -> int:
        """Index of the body-fixed point (or direction) ``local`` of body ``body``."""
        key = (int(body), tuple(float(v) for v in local), bool(point))
        if key not in self._keys:
            self._keys[key] = len(self.vectors)
            self.vectors.append(key)
        return self._keys[key]

    def add(self, info: ConstraintInfo, const: float = 0.0) -> int:
        self.info.append(info)
        self.const.append(const)
        return len(self.info) - 1

    def dot(self, c: int, a: int, b: int, scale: float = 1.0, kind: int = 0, driver: int = -1):
        self.dot_terms.append((c, a, b, scale, kind, driver))

    def lin(self, c: int, a: int, k: int, scale: float):
        self.lin_terms.append((c, a, k, scale))

    def table(self) -> VectorTable:
        body = np.array([v[0] for v in self.vectors], dtype=int)
        local = np.array([v[1] for v in self.vectors], dtype=float).reshape(-1, 3)
        point = np.array([v[2] for v in self.vectors], dtype=bool)
        return VectorTable(body, local, point)


class ConstraintBlock(Protocol):
    """Rows of Φ with their derivatives; a formulation stacks such blocks."""

    info: tuple[ConstraintInfo, ...]

    def phi(self, q: np.ndarray, t: np.ndarray) -> np.ndarray: ...
    def phi_q(self, q: np.ndarray, t: np.ndarray) -> np.ndarray: ...
    def phi_t(self, q: np.ndarray, t: np.ndarray) -> np.ndarray: ...
    def gamma(self, q: np.ndarray, qd: np.ndarray, t: np.ndarray) -> np.ndarray: ...
    def derivatives(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray,
                    t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Φ, dΦ/dt and d²Φ/dt² along the motion (q, q̇, q̈)."""


class VectorConstraints:
    """:class:`ConstraintTerms` evaluated on batches of frames through a :class:`VectorMap`."""

    def __init__(self, terms: ConstraintTerms, laws: tuple[Law, ...], vectors: VectorMap):
        self.info = tuple(terms.info)
        self.laws, self.map = laws, vectors
        self.const = np.array(terms.const)
        m, nv = len(terms.info), len(terms.vectors)
        d = np.array(terms.dot_terms, dtype=float).reshape(-1, 6)
        self.t_a, self.t_b = d[:, 1].astype(int), d[:, 2].astype(int)
        self.t_s, self.t_kind, self.t_drv = d[:, 3], d[:, 4].astype(int), d[:, 5].astype(int)
        self.S = np.zeros((len(d), m))  # dot term -> constraint
        self.S[np.arange(len(d)), d[:, 0].astype(int)] = 1.0
        self.K = np.zeros((m, nv * 3))  # linear terms: Φ_lin = K · vec(x)
        for c, a, k, s in terms.lin_terms:
            self.K[c, 3 * a + k] += s
        # the dot terms carrying cos θ_d and sin θ_d of each driver d
        self._cos, self._sin = ([np.flatnonzero((self.t_drv == d) & (self.t_kind == kind))
                                 for d in range(len(laws))] for kind in (1, 2))
        G = vectors.constant_jacobians
        if G is not None:  # linear vectors: gathered terms and linear rows are matrix products
            n = G.shape[-1]
            self._g = vectors.values(np.zeros((1, n)))[0]  # the vectors at q = 0
            self._KG = self.K @ G.reshape(-1, n)  # the linear rows' Jacobian
            # one product gives every vector and every linear row of the three levels
            self._GK = np.vstack([G.reshape(-1, n), self._KG])
            self._Kg = self.K @ self._g.ravel()

    def _coefficients(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """s·c, s·c', s·c'' of every dot term at times t, (F, nt) each."""
        F, nt = len(t), len(self.t_s)
        c, c1, c2 = np.ones((F, nt)), np.zeros((F, nt)), np.zeros((F, nt))
        for d, law in enumerate(self.laws):
            th, th1, th2 = (x[:, None] for x in law.angles(t))
            cos_t, sin_t = np.cos(th), np.sin(th)
            i, j = self._cos[d], self._sin[d]
            c[:, i], c1[:, i], c2[:, i] = cos_t, -sin_t * th1, -cos_t * th1**2 - sin_t * th2
            c[:, j], c1[:, j], c2[:, j] = sin_t, cos_t * th1, -sin_t * th1**2 + cos_t * th2
        return self.t_s * c, self.t_s * c1, self.t_s * c2

    def _lin(self, x: np.ndarray) -> np.ndarray:
        return x.reshape(x.shape[0], -1) @ self.K.T

    def _dots(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """x_a·y_b of every dot term, (F, nt)."""
        return np.einsum("ftk,ftk->ft", x[:, self.t_a], y[:, self.t_b])

    def _jacobian(self, q: np.ndarray, V: np.ndarray, c: np.ndarray) -> np.ndarray:
        G = self.map.constant_jacobians
        if G is not None:  # FCC-GRB: X is constant, contract with its (nt, 3, n) slices
            rows = (np.einsum("ftk,tkn->ftn", V[:, self.t_b], G[self.t_a])
                    + np.einsum("ftk,tkn->ftn", V[:, self.t_a], G[self.t_b]))
            lin = self._KG
        else:
            X = self.map.jacobians(q)
            rows = (np.einsum("ftk,ftkn->ftn", V[:, self.t_b], X[:, self.t_a])
                    + np.einsum("ftk,ftkn->ftn", V[:, self.t_a], X[:, self.t_b]))
            lin = np.einsum("cj,fjn->fcn", self.K, X.reshape(X.shape[0], -1, X.shape[-1]))
        return np.matmul(self.S.T, c[..., None] * rows) + lin

    def _gamma(self, q, qd, V, c, c1, c2) -> np.ndarray:
        W, H = self.map.velocities(q, qd), self.map.velocity_terms(q, qd)
        terms = (c2 * self._dots(V, V) + 2 * c1 * (self._dots(W, V) + self._dots(V, W))
                 + c * (self._dots(H, V) + self._dots(V, H) + 2 * self._dots(W, W)))
        return -terms @ self.S - self._lin(H)

    def phi(self, q: np.ndarray, t: np.ndarray) -> np.ndarray:
        V = self.map.values(q)
        c, _, _ = self._coefficients(t)
        return (c * self._dots(V, V)) @ self.S + self._lin(V) + self.const

    def phi_q(self, q: np.ndarray, t: np.ndarray) -> np.ndarray:
        c, _, _ = self._coefficients(t)
        return self._jacobian(q, self.map.values(q), c)

    def phi_t(self, q: np.ndarray, t: np.ndarray) -> np.ndarray:
        _, c1, _ = self._coefficients(t)
        return (c1 * self._dots(*(2 * [self.map.values(q)]))) @ self.S

    def gamma(self, q: np.ndarray, qd: np.ndarray, t: np.ndarray) -> np.ndarray:
        return self._gamma(q, qd, self.map.values(q), *self._coefficients(t))

    def derivatives(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, t: np.ndarray):
        """Φ, dΦ/dt = Φ_q q̇ + Φ_t and d²Φ/dt² = Φ_q q̈ - γ along a motion, without Φ_q.

        With ẋ = X q̇ and ẍ = X q̈ + h, a dot term s·c·(x_a·x_b) has first derivative
        s[c'(x_a·x_b) + c(ẋ_a·x_b + x_a·ẋ_b)] and second derivative
        s[c''(x_a·x_b) + 2c'(ẋ_a·x_b + x_a·ẋ_b) + c(ẍ_a·x_b + x_a·ẍ_b + 2ẋ_a·ẋ_b)].
        """
        c, c1, c2 = self._coefficients(t)
        F = q.shape[0]
        if self.map.constant_jacobians is not None:
            # x = G q + g (h = 0): every vector and linear row of the three levels from one
            # product with [q, q̇, q̈]ᵀ, laid out (vector, component, level, frame)
            nv3 = self._g.size
            out = self._GK @ np.concatenate([q.T, qd.T, qdd.T], axis=1)
            X = out[:nv3].reshape(-1, 3, 3, F)
            X[:, :, 0] += self._g[:, :, None]
            rows = out[nv3:].reshape(-1, 3, F)
            lin = [rows[:, level].T for level in range(3)]
            lin[0] = lin[0] + self._Kg
            A, B = np.take(X, self.t_a, axis=0), np.take(X, self.t_b, axis=0)
            (Va, Wa, Aa), (Vb, Wb, Ab) = np.moveaxis(A, 2, 0), np.moveaxis(B, 2, 0)
            dot = lambda x, y: np.einsum("tkf,tkf->ft", x, y)  # noqa: E731
        else:
            V = self.map.values(q)
            W = self.map.velocities(q, qd)
            Acc = self.map.velocities(q, qdd) + self.map.velocity_terms(q, qd)
            Va, Vb, Wa, Wb = V[:, self.t_a], V[:, self.t_b], W[:, self.t_a], W[:, self.t_b]
            Aa, Ab = Acc[:, self.t_a], Acc[:, self.t_b]
            lin = (self._lin(V), self._lin(W), self._lin(Acc))
            dot = lambda x, y: np.einsum("ftk,ftk->ft", x, y)  # noqa: E731
        xx, vx = dot(Va, Vb), dot(Wa, Vb) + dot(Va, Wb)
        ax = dot(Aa, Vb) + dot(Va, Ab) + 2 * dot(Wa, Wb)
        return ((c * xx) @ self.S + lin[0] + self.const,
                (c1 * xx + c * vx) @ self.S + lin[1],
                (c2 * xx + 2 * c1 * vx + c * ax) @ self.S + lin[2])
