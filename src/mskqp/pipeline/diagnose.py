"""Why a frame has no solution: the degrees of freedom whose muscles lack capacity.

The reduced QP's equality rows are one moment balance per muscle-driven angle θ_d
(N·m; for an OpenSim model, per free coordinate): X*_d a - τ_d = y*_d, where a are the
activations and τ_d a reserve moment (zero without reserves). Written as moments along θ_d:

    T_d  = -y*_d              the active moment the motion needs (passive forces counted)
    μ_d  = -X*_d a            the moment the muscles produce at activations a
    μ_d ∈ [Σ min(lo_i μ_di, hi_i μ_di), Σ max(…)] over lo ≤ a ≤ hi, one θ_d at a time

with [lo, hi] the problem's activation bounds ([0, 1]; an OpenSim muscle's min and max
control). A frame is infeasible when no a in [lo, hi] gives μ = T for all θ_d at once.
The missing moments are the smallest reserves that would make it feasible, in the
least-squares sense: τ = T - μ(a_ls) with a_ls = argmin |μ(a) - T| over lo ≤ a ≤ hi
(a bounded least-squares problem, solved exactly by BVLS). A coordinate can lack
capacity even when its own range contains T_d: its muscles are needed elsewhere.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..problem.base import Problem


@dataclass(frozen=True)
class Shortfall:
    """One muscle-driven angle of an infeasible frame; moments in N·m along the angle."""

    coordinate: str  # the driver's name
    joint: str
    required: float  # T_d
    low: float  # smallest μ_d over 0 ≤ a ≤ 1
    high: float  # largest μ_d
    missing: float  # least-squares reserve moment T_d - μ_d(a_ls)

    def __str__(self) -> str:
        return (f"{self.coordinate} ({self.joint}) lacks {abs(self.missing):.4g} N·m "
                f"(needs {self.required:.4g} N·m, its muscles reach {self.low:.4g} to "
                f"{self.high:.4g} N·m)")


@dataclass(frozen=True)
class Infeasibility:
    """A frame whose motion the muscles cannot produce at 0 ≤ a ≤ 1."""

    frame: int
    t: float
    shortfalls: tuple[Shortfall, ...]  # only the coordinates that lack capacity

    @property
    def missing(self) -> float:
        """Largest missing moment over the coordinates, N·m."""
        return max(abs(s.missing) for s in self.shortfalls)

    def __str__(self) -> str:
        return ("infeasible: the muscles cannot produce this frame's motion: "
                + "; ".join(map(str, self.shortfalls)))


def moment_balance(so: Problem, k: int) -> tuple[np.ndarray, np.ndarray]:
    """(-X*, T) of frame k: muscle moments per unit activation (nd, nm) and required T (nd,)."""
    return -so.X_star[k], -so.y_star[k]


def required_moments(so: Problem) -> np.ndarray:
    """T (F, nd): the active moment about each muscle-driven angle, N·m, per frame."""
    return -so.y_star


def diagnose_frame(so: Problem, k: int, tol: float = 1e-8) -> Infeasibility | None:
    """The shortfall of frame k when its muscles cannot produce its motion (missing
    moment above ``tol`` N·m on some angle), else None."""
    from scipy.optimize import lsq_linear  # only failed frames need it

    mu, T = moment_balance(so, k)
    if T.size == 0 or not (np.isfinite(mu).all() and np.isfinite(T).all()):
        return None  # no diagnosis of numbers that overflow: certification names them
    lo, hi = so.activation_bounds
    try:
        fit = lsq_linear(mu, T, bounds=(lo, hi), method="bvls", tol=1e-14)
    except np.linalg.LinAlgError:  # magnitudes near the float64 limit defeat the SVD
        return None
    missing = T - mu @ fit.x
    if not np.max(np.abs(missing)) > tol:
        return None
    ends = np.stack(np.broadcast_arrays(mu * lo, mu * hi))  # μ_d at each bound of each a_i
    shortfalls = tuple(
        Shortfall(name, joint, float(T[d]), float(ends[:, d].min(axis=0).sum()),
                  float(ends[:, d].max(axis=0).sum()), float(missing[d]))
        for d, (name, joint) in enumerate(so.balance_rows) if abs(missing[d]) > tol)
    return Infeasibility(k, float(so.t[k]), shortfalls)
