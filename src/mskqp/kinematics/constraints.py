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

from ..model.schema import Driver
from .base import ConstraintInfo
from .drivers import driver_angle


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


class VectorMap(Protocol):
    """The vectors of a :class:`VectorTable` as functions of a formulation's q (F, n)."""

    def values(self, q: np.ndarray) -> np.ndarray:
        """x (F, nv, 3)."""

    def jacobians(self, q: np.ndarray) -> np.ndarray:
        """X = ∂x/∂q (F, nv, 3, n)."""

    def velocity_terms(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """h = Ẋ q̇ (F, nv, 3): the part of ẍ that q̈ does not give."""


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


class VectorConstraints:
    """:class:`ConstraintTerms` evaluated on batches of frames through a :class:`VectorMap`."""

    def __init__(self, terms: ConstraintTerms, drivers: tuple[Driver, ...], vectors: VectorMap):
        self.info = tuple(terms.info)
        self.drivers, self.map = drivers, vectors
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

    def _coefficients(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """s·c, s·c', s·c'' of every dot term at times t, (F, nt) each."""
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

    def _lin(self, x: np.ndarray) -> np.ndarray:
        return x.reshape(x.shape[0], -1) @ self.K.T

    def phi(self, q: np.ndarray, t: np.ndarray) -> np.ndarray:
        V = self.map.values(q)
        c, _, _ = self._coefficients(t)
        dots = np.einsum("ftk,ftk->ft", V[:, self.t_a], V[:, self.t_b])
        return (c * dots) @ self.S + self._lin(V) + self.const

    def phi_q(self, q: np.ndarray, t: np.ndarray) -> np.ndarray:
        V, X = self.map.values(q), self.map.jacobians(q)
        c, _, _ = self._coefficients(t)
        rows = (np.einsum("ftk,ftkn->ftn", V[:, self.t_b], X[:, self.t_a])
                + np.einsum("ftk,ftkn->ftn", V[:, self.t_a], X[:, self.t_b]))
        lin = np.einsum("cj,fjn->fcn", self.K, X.reshape(X.shape[0], -1, X.shape[-1]))
        return np.einsum("ft,ftn,tc->fcn", c, rows, self.S) + lin

    def phi_t(self, q: np.ndarray, t: np.ndarray) -> np.ndarray:
        V = self.map.values(q)
        _, c1, _ = self._coefficients(t)
        return (c1 * np.einsum("ftk,ftk->ft", V[:, self.t_a], V[:, self.t_b])) @ self.S

    def gamma(self, q: np.ndarray, qd: np.ndarray, t: np.ndarray) -> np.ndarray:
        V = self.map.values(q)
        W = np.einsum("fvkn,fn->fvk", self.map.jacobians(q), qd)  # ẋ
        H = self.map.velocity_terms(q, qd)
        c, c1, c2 = self._coefficients(t)
        Va, Vb, Wa, Wb = V[:, self.t_a], V[:, self.t_b], W[:, self.t_a], W[:, self.t_b]
        Ha, Hb = H[:, self.t_a], H[:, self.t_b]
        dot = lambda x, y: np.einsum("ftk,ftk->ft", x, y)  # noqa: E731
        terms = (c2 * dot(Va, Vb) + 2 * c1 * (dot(Wa, Vb) + dot(Va, Wb))
                 + c * (dot(Ha, Vb) + dot(Va, Hb) + 2 * dot(Wa, Wb)))
        return -terms @ self.S - self._lin(H)
