"""A convex QP in the form every backend is handed.

    minimise ½ xᵀ P x + qᵀ x   subject to   A x = b,   lb ≤ x ≤ ub

``lb``/``ub`` may hold ±inf for free variables; backends must not turn those into
constraint rows. Dual convention (as qpsolvers): P x + q + Aᵀ y + z_box = 0 at the
optimum, with z_box ≤ 0 on active lower bounds and ≥ 0 on active upper bounds.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class QP:
    P: np.ndarray
    q: np.ndarray
    A: np.ndarray
    b: np.ndarray
    lb: np.ndarray
    ub: np.ndarray

    @property
    def n(self) -> int:
        return self.q.shape[0]

    @property
    def bounded(self) -> np.ndarray:
        """Indices of variables with at least one finite bound."""
        return np.flatnonzero(np.isfinite(self.lb) | np.isfinite(self.ub))

    def bound_rows(self) -> tuple[np.ndarray, np.ndarray]:
        """Indices of the variables with a finite upper bound and with a finite lower bound."""
        return np.flatnonzero(np.isfinite(self.ub)), np.flatnonzero(np.isfinite(self.lb))

    def box_inequalities(self, up: np.ndarray, low: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The finite bounds as rows G x ≤ h: G = [I_up; -I_low], h = [ub_up; -lb_low]."""
        eye = np.eye(self.n)
        return np.vstack([eye[up], -eye[low]]), np.concatenate([self.ub[up], -self.lb[low]])

    def box_duals(self, up: np.ndarray, low: np.ndarray, z_up: np.ndarray,
                  z_low: np.ndarray) -> np.ndarray:
        """z_box of this module's convention from the (≥ 0) duals of the rows of
        :meth:`box_inequalities`."""
        z_box = np.zeros(self.n)
        z_box[up] += z_up
        z_box[low] -= z_low
        return z_box


@dataclass
class QPSolution:
    """What a backend returns: primal ``x``, duals ``y`` (equalities) and ``z_box``.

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
    extras: dict = field(default_factory=dict)


def residuals(qp: QP, sol: QPSolution) -> dict[str, float]:
    """Primal residual, dual residual and duality gap recomputed from the vectors.

    primal: max(|A x - b|, bound violation); dual: |P x + q + Aᵀ y + z_box|∞;
    gap: |xᵀP x + qᵀx + bᵀy + Σ (ub·z⁺ - lb·z⁻)| over finite bounds (the
    definitions qpbenchmark uses). Missing duals give NaN for dual and gap.
    """
    x = sol.x
    if x is None or not np.all(np.isfinite(x)):
        return {"primal": np.inf, "dual": np.inf, "gap": np.inf}
    primal = float(np.max(np.abs(qp.A @ x - qp.b), initial=0.0))
    primal = max(primal, bound_violation(qp, x))
    if sol.y is None or sol.z_box is None:
        return {"primal": primal, "dual": np.nan, "gap": np.nan}
    y, z = sol.y, sol.z_box
    dual = float(np.max(np.abs(qp.P @ x + qp.q + qp.A.T @ y + z), initial=0.0))
    z_up, z_low = np.maximum(z, 0.0), np.minimum(z, 0.0)
    support = (np.where(np.isfinite(qp.ub), qp.ub, 0.0) @ z_up
               + np.where(np.isfinite(qp.lb), qp.lb, 0.0) @ z_low)
    # An infinite bound with a nonzero dual has no finite support: the gap is infinite.
    if np.any((~np.isfinite(qp.ub)) & (z_up > 0)) or np.any((~np.isfinite(qp.lb)) & (z_low < 0)):
        support = np.inf
    gap = float(abs(x @ qp.P @ x + qp.q @ x + qp.b @ y + support))
    return {"primal": primal, "dual": dual, "gap": gap}


def bound_violation(qp: QP, x: np.ndarray) -> float:
    """max(lb - x, x - ub, 0) over all variables."""
    return float(max(np.max(qp.lb - x, initial=0.0), np.max(x - qp.ub, initial=0.0), 0.0))
