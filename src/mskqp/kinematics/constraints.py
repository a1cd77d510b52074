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
from ..sums import GroupSums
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
    """:class:`ConstraintTerms` evaluated on batches of frames through a :class:`VectorMap`.

    Internally component-major: vectors as (nv, 3, F), term values as (nt, F), so that
    every product runs along contiguous frames. Each constraint is the sum of its own
    few terms, gathered by index (:meth:`_sum_terms`): no dense term-to-constraint or
    vector-to-constraint matrices.
    """

    def __init__(self, terms: ConstraintTerms, laws: tuple[Law, ...], vectors: VectorMap):
        self.info = tuple(terms.info)
        self.laws, self.map = laws, vectors
        self.const = np.array(terms.const)
        d = np.array(terms.dot_terms, dtype=float).reshape(-1, 6)
        self.t_a, self.t_b = d[:, 1].astype(int), d[:, 2].astype(int)
        self.t_s, self.t_kind, self.t_drv = d[:, 3], d[:, 4].astype(int), d[:, 5].astype(int)
        lin = np.array(terms.lin_terms, dtype=float).reshape(-1, 4)
        self.l_vector, self.l_component = lin[:, 1].astype(int), lin[:, 2].astype(int)
        self.l_s = lin[:, 3]
        # each constraint sums its own few terms (the constraint of each term, for compiled
        # kernels that read the tables: :mod:`.violation_numba`)
        self.t_c, self.l_c = d[:, 0].astype(int), lin[:, 0].astype(int)
        self._dot_groups = GroupSums(self.t_c)
        self._lin_groups = GroupSums(self.l_c)
        # the dot terms carrying cos θ_d and sin θ_d of each driver d
        self._cos, self._sin = ([np.flatnonzero((self.t_drv == d) & (self.t_kind == kind))
                                 for d in range(len(laws))] for kind in (1, 2))

    def _coefficients(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """s·c, s·c', s·c'' of every dot term at times t, (nt, F) each."""
        F, nt = len(t), len(self.t_s)
        c, c1, c2 = np.ones((nt, F)), np.zeros((nt, F)), np.zeros((nt, F))
        for d, law in enumerate(self.laws):
            th, th1, th2 = law.angles(t)
            cos_t, sin_t = np.cos(th), np.sin(th)
            i, j = self._cos[d], self._sin[d]
            c[i], c1[i], c2[i] = cos_t, -sin_t * th1, -cos_t * th1**2 - sin_t * th2
            c[j], c1[j], c2[j] = sin_t, cos_t * th1, -sin_t * th1**2 + cos_t * th2
        s = self.t_s[:, None]
        return s * c, s * c1, s * c2

    def _sum_terms(self, dots: np.ndarray, lins: np.ndarray | None = None) -> np.ndarray:
        """Per constraint, the sum of its dot-term values ``dots`` (nt, ...) and linear-term
        values ``lins`` (nl, ...; None: zero): (m, ...)."""
        out = np.zeros((len(self.info),) + dots.shape[1:])
        out[self._dot_groups.keys] = self._dot_groups(dots)
        if lins is not None:
            self._add_linear(out, lins)
        return out

    def _add_linear(self, out: np.ndarray, lins: np.ndarray) -> None:
        """Add the linear-term values ``lins`` (nl, ...) to their constraints' rows of ``out``
        (a gather and a scatter: numpy's in-place add at indices is slow on blocks)."""
        keys = self._lin_groups.keys
        out[keys] = out[keys] + self._lin_groups(lins)

    def _linear_terms(self, x: np.ndarray) -> np.ndarray:
        """s·(x_a)_k of every linear term from vectors x (nv, 3, ...): (nl, ...)."""
        return self.l_s.reshape((-1,) + (1,) * (x.ndim - 2)) * x[self.l_vector, self.l_component]

    def _columns(self, x: np.ndarray) -> np.ndarray:
        """Vectors (F, nv, 3) as (nv, 3, F)."""
        return np.moveaxis(x, 0, -1)

    def _rows(self, per_constraint: np.ndarray) -> np.ndarray:
        """(m, F) as (F, m): Φ's own layout."""
        return per_constraint.T

    def phi(self, q: np.ndarray, t: np.ndarray) -> np.ndarray:
        x = self._columns(self.map.values(q))
        c, _, _ = self._coefficients(t)
        return self._rows(self._sum_terms(c * _dot(x[self.t_a], x[self.t_b]),
                                          self._linear_terms(x))) + self.const

    def phi_t(self, q: np.ndarray, t: np.ndarray) -> np.ndarray:
        x = self._columns(self.map.values(q))
        _, c1, _ = self._coefficients(t)
        return self._rows(self._sum_terms(c1 * _dot(x[self.t_a], x[self.t_b])))

    def phi_q(self, q: np.ndarray, t: np.ndarray) -> np.ndarray:
        """Σ s·c·(x_bᵀ X_a + x_aᵀ X_b) + Σ s·(X_a)_k, (F, m, n)."""
        c, _, _ = self._coefficients(t)
        x = self.map.values(q)  # (F, nv, 3)
        G = self.map.constant_jacobians
        xa, xb = np.moveaxis(x[:, self.t_a], 0, 1), np.moveaxis(x[:, self.t_b], 0, 1)
        if G is not None:  # FCC-GRB: X is constant, (F, 3) @ (3, n) per term
            rows = np.matmul(xb, G[self.t_a]) + np.matmul(xa, G[self.t_b])  # (nt, F, n)
            X = G[:, :, None]  # (nv, 3, 1, n)
        else:  # (1, 3) @ (3, n) per term and frame
            J = np.moveaxis(self.map.jacobians(q), 0, 2)  # (nv, 3, F, n)
            Ja, Jb = np.moveaxis(J[self.t_a], 1, 2), np.moveaxis(J[self.t_b], 1, 2)
            rows = (np.matmul(xb[..., None, :], Ja)
                    + np.matmul(xa[..., None, :], Jb))[..., 0, :]
            X = J
        out = self._sum_terms(c[..., None] * rows)
        # the linear rows, constant over the frames in FCC-GRB: summed once, then broadcast
        self._add_linear(out, self._linear_terms(X))
        return np.moveaxis(out, 0, 1)

    def gamma(self, q: np.ndarray, qd: np.ndarray, t: np.ndarray) -> np.ndarray:
        """-Σ s·[c''(x_a·x_b) + 2c'(ẋ_a·x_b + x_a·ẋ_b) + c(h_a·x_b + x_a·h_b + 2ẋ_a·ẋ_b)]
        - Σ s·(h_a)_k."""
        c, c1, c2 = self._coefficients(t)
        x = self._columns(self.map.values(q))
        w = self._columns(self.map.velocities(q, qd))
        h = self._columns(self.map.velocity_terms(q, qd))
        (xa, xb), (wa, wb), (ha, hb) = ((v[self.t_a], v[self.t_b]) for v in (x, w, h))
        terms = (c2 * _dot(xa, xb) + 2 * c1 * (_dot(wa, xb) + _dot(xa, wb))
                 + c * (_dot(ha, xb) + _dot(xa, hb) + 2 * _dot(wa, wb)))
        return -self._rows(self._sum_terms(terms, self._linear_terms(h)))

    def derivatives(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, t: np.ndarray):
        """Φ, dΦ/dt = Φ_q q̇ + Φ_t and d²Φ/dt² = Φ_q q̈ - γ along a motion, without Φ_q.

        With ẋ = X q̇ and ẍ = X q̈ + h, a dot term s·c·(x_a·x_b) has first derivative
        s[c'(x_a·x_b) + c(ẋ_a·x_b + x_a·ẋ_b)] and second derivative
        s[c''(x_a·x_b) + 2c'(ẋ_a·x_b + x_a·ẋ_b) + c(ẍ_a·x_b + x_a·ẍ_b + 2ẋ_a·ẋ_b)].
        """
        c, c1, c2 = self._coefficients(t)
        X = self.map.levels(q, qd, qdd)  # (vector, component, level, frame)
        A, B = X[self.t_a], X[self.t_b]  # (nt, 3, 3, F)
        (Va, Wa, Aa), (Vb, Wb, Ab) = np.moveaxis(A, 2, 0), np.moveaxis(B, 2, 0)
        xx, vx = _dot(Va, Vb), _dot(Wa, Vb) + _dot(Va, Wb)
        ax = _dot(Aa, Vb) + _dot(Va, Ab) + 2 * _dot(Wa, Wb)
        dots = np.stack([c * xx, c1 * xx + c * vx, c2 * xx + 2 * c1 * vx + c * ax], axis=1)
        levels = self._sum_terms(dots, self._linear_terms(X))  # (m, 3, F)
        return (self._rows(levels[:, 0]) + self.const, self._rows(levels[:, 1]),
                self._rows(levels[:, 2]))


def _dot(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """x·y over the component axis of (nt, 3, ...) arrays: (nt, ...)."""
    return x[:, 0] * y[:, 0] + x[:, 1] * y[:, 1] + x[:, 2] * y[:, 2]
