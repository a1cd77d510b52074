"""Convex QPs in the form every backend is handed: one frame (:class:`QP`), or the frames
of a motion at once (:class:`QPBatch`).

    minimise ½ xᵀ P x + qᵀ x   subject to   A x = b,   G x ≤ h,   lb ≤ x ≤ ub

``lb``/``ub`` may hold ±inf for free variables; backends must not turn those into
constraint rows. Dual convention (as qpsolvers): P x + q + Aᵀ y + Gᵀ z + z_box = 0 at
the optimum, with z ≥ 0, z_box ≤ 0 on active lower bounds and ≥ 0 on active upper bounds.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from .structure import DenseRows, SparseRows, equality_rows


@dataclass
class QP:
    P: np.ndarray
    q: np.ndarray
    A: np.ndarray
    b: np.ndarray
    lb: np.ndarray
    ub: np.ndarray
    G: np.ndarray | None = None  # (mi, n) general inequality rows, or None for none
    h: np.ndarray | None = None

    @property
    def n(self) -> int:
        return self.q.shape[0]

    @property
    def inequalities(self) -> int:
        """The number of rows of G."""
        return 0 if self.G is None else self.G.shape[0]

    @property
    def bounded(self) -> np.ndarray:
        """Indices of variables with at least one finite bound."""
        return np.flatnonzero(np.isfinite(self.lb) | np.isfinite(self.ub))

    def bound_rows(self) -> tuple[np.ndarray, np.ndarray]:
        """Indices of the variables with a finite upper bound and with a finite lower bound."""
        return np.flatnonzero(np.isfinite(self.ub)), np.flatnonzero(np.isfinite(self.lb))

    def box_inequalities(self, up: np.ndarray, low: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The rows G x ≤ h (and then the finite bounds as [I_up; -I_low] x ≤ [ub_up; -lb_low])."""
        eye = np.eye(self.n)
        G = [eye[up], -eye[low]]
        h = [self.ub[up], -self.lb[low]]
        if self.G is not None:
            G.insert(0, self.G)
            h.insert(0, self.h)
        return np.vstack(G), np.concatenate(h)

    def box_duals(self, up: np.ndarray, low: np.ndarray, z_up: np.ndarray,
                  z_low: np.ndarray) -> np.ndarray:
        """z_box of this module's convention from the (≥ 0) duals of the bound rows of
        :meth:`box_inequalities`."""
        z_box = np.zeros(self.n)
        z_box[up] += z_up
        z_box[low] -= z_low
        return z_box


@dataclass
class QPSolution:
    """What a backend returns: primal ``x``, duals ``y`` (equalities), ``z`` (inequality rows
    G x ≤ h) and ``z_box`` (bounds).

    ``found``: the solver's own claim of success; ``status``: its status text;
    ``iterations``: its iteration count (-1 when it does not say); ``solve_time``:
    wall time of the backend call, s. Duals are None when the backend gives none.
    """

    x: np.ndarray | None
    y: np.ndarray | None
    z_box: np.ndarray | None
    found: bool
    status: str
    iterations: int = -1
    solve_time: float = 0.0
    z: np.ndarray | None = None
    extras: dict = field(default_factory=dict)


@dataclass
class QPBatch:
    """The QPs of F frames, all of one shape, with a diagonal Hessian P = diag(p) (every
    objective of mskqp's static optimization is separable): ``p``, ``q``, ``lb``, ``ub``
    (F, n), bounds ±inf allowed; ``A`` (F, me, n), ``b`` (F, me); ``G`` (F, mi, n) and
    ``h`` (F, mi), or None for no inequality rows."""

    p: np.ndarray
    q: np.ndarray
    A: np.ndarray
    b: np.ndarray
    lb: np.ndarray
    ub: np.ndarray
    G: np.ndarray | None = None
    h: np.ndarray | None = None

    @classmethod
    def of(cls, qp: QP) -> "QPBatch":
        """A batch of the one frame ``qp`` (whose Hessian must be diagonal)."""
        p = np.diag(qp.P).copy()
        if np.any(qp.P - np.diag(p)):
            raise ValueError("a QPBatch holds diagonal Hessians only")
        one = lambda a: None if a is None else np.asarray(a, dtype=float)[None]  # noqa: E731
        return cls(p[None], *(one(getattr(qp, f)) for f in ("q", "A", "b", "lb", "ub", "G", "h")))

    @property
    def frames(self) -> int:
        return self.q.shape[0]

    @property
    def n(self) -> int:
        return self.q.shape[1]

    def take(self, frames: np.ndarray) -> "QPBatch":
        """The batch of the frames ``frames`` (indices) only."""
        pick = lambda a: None if a is None else a[frames]  # noqa: E731
        return QPBatch(*(pick(getattr(self, f)) for f in ("p", "q", "A", "b", "lb", "ub", "G",
                                                             "h")))

    def frame(self, k: int) -> QP:
        """Frame k as a general :class:`QP`."""
        return QP(np.diag(self.p[k]), self.q[k], self.A[k], self.b[k], self.lb[k], self.ub[k],
                  None if self.G is None else self.G[k], None if self.h is None else self.h[k])

    @cached_property
    def pinned(self) -> np.ndarray:
        """(F, n): variables with lb = ub, which never move."""
        return self.lb == self.ub

    @cached_property
    def support(self) -> tuple[np.ndarray, np.ndarray]:
        """(F, n) each: the finite upper and lower bounds, 0 where a bound is infinite (the
        support function of the box, as the duality gap takes it)."""
        return (np.where(np.isfinite(self.ub), self.ub, 0.0),
                np.where(np.isfinite(self.lb), self.lb, 0.0))

    @cached_property
    def rows(self) -> DenseRows | SparseRows:
        """Products with the equality rows A over their structural nonzeros
        (:mod:`.structure`), found once per batch."""
        return equality_rows(self.A)

    @property
    def dense_rows(self) -> bool:
        """Whether the equality rows are dense (few, or mostly structural nonzeros): where the
        compiled kernels (:mod:`mskqp.kernels`), which loop over every entry of A, pay. On
        sparse rows (long chains) the numpy path's products over the nonzeros are faster
        (20 bodies × 200 MTUs: the compiled dual Newton solve 2.3 times slower)."""
        return isinstance(self.rows, DenseRows)

    @cached_property
    def inverse_p(self) -> np.ndarray:
        """(F, n): 1/p, and 1 on pinned variables (their curvature may be 0)."""
        return 1.0 / np.where(self.pinned, 1.0, self.p)


def residuals(qp: QP, sol: QPSolution) -> dict[str, float]:
    """Primal residual, dual residual and duality gap recomputed from the vectors.

    primal: max(|A x - b|, G x - h, bound violation); dual: |P x + q + Aᵀ y + Gᵀ z + z_box|∞;
    gap: |xᵀP x + qᵀx + bᵀy + hᵀz + Σ (ub·z⁺ - lb·z⁻)| over finite bounds (the
    definitions qpbenchmark uses). Missing duals give NaN for dual and gap.
    """
    x = sol.x
    if x is None or not np.all(np.isfinite(x)):
        return {"primal": np.inf, "dual": np.inf, "gap": np.inf}
    primal = float(np.max(np.abs(qp.A @ x - qp.b), initial=0.0))
    if qp.G is not None:
        primal = max(primal, float(np.max(qp.G @ x - qp.h, initial=0.0)))
    primal = max(primal, bound_violation(qp, x))
    if sol.y is None or sol.z_box is None or (qp.G is not None and sol.z is None):
        return {"primal": primal, "dual": np.nan, "gap": np.nan}
    y, z = sol.y, sol.z_box
    stationarity = qp.P @ x + qp.q + qp.A.T @ y + z
    gap_terms = x @ qp.P @ x + qp.q @ x + qp.b @ y
    if qp.G is not None:
        stationarity = stationarity + qp.G.T @ sol.z
        gap_terms = gap_terms + qp.h @ sol.z
    dual = float(np.max(np.abs(stationarity), initial=0.0))
    z_up, z_low = np.maximum(z, 0.0), np.minimum(z, 0.0)
    support = (np.where(np.isfinite(qp.ub), qp.ub, 0.0) @ z_up
               + np.where(np.isfinite(qp.lb), qp.lb, 0.0) @ z_low)
    # An infinite bound with a nonzero dual has no finite support: the gap is infinite.
    if np.any((~np.isfinite(qp.ub)) & (z_up > 0)) or np.any((~np.isfinite(qp.lb)) & (z_low < 0)):
        support = np.inf
    gap = float(abs(gap_terms + support))
    return {"primal": primal, "dual": dual, "gap": gap}


def bound_violation(qp: QP, x: np.ndarray) -> float:
    """max(lb - x, x - ub, 0) over all variables."""
    return float(max(np.max(qp.lb - x, initial=0.0), np.max(x - qp.ub, initial=0.0), 0.0))
