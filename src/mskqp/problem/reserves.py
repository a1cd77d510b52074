"""Reserve actuators: one ideal moment generator per muscle-driven coordinate.

When the muscles cannot produce a frame's motion, static optimization has no
solution. Reserves (as OpenSim's reserve actuators and biorbd's residual torques)
make every frame feasible: each muscle-driven angle θ_d gets a moment τ_d (N·m,
positive along θ_d), free in sign and size, and the objective gains

    WEIGHT · Σ_d τ_d²      (τ in N·m; WEIGHT in 1/(N·m)²)

next to the dimensionless muscle term Σ ((a f̂ + F_PE)/F0)², where a muscle at
its full isometric force costs 1. WEIGHT = 1/τ_opt² matches an OpenSim reserve
of optimal force τ_opt. In the QP a reserve is OpenSim's control u = τ/τ_opt,
penalised u²: the same objective, with variables of the activations' scale (a
reserve of hundreds of N·m would otherwise sit beside activations of order 1 and
cost solvers their accuracy; the term itself is :class:`~.terms.Reserves`). A
quadratic penalty always shares a little moment with the reserves; :func:`flags`
says when that share stops being negligible.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import MskqpError

# A reserve is non-negligible when it exceeds this share of the largest active moment
# the motion needs about its coordinate (muscles and reserve together), and 1e-6 N·m.
NEGLIGIBLE_SHARE = 0.01
NEGLIGIBLE_FLOOR = 1e-6  # N·m


def check_weight(weight: float | None) -> float | None:
    """``weight`` if it is a usable reserve weight (positive, finite), else a clear error."""
    if weight is None:
        return None
    if isinstance(weight, bool) or not isinstance(weight, (int, float)) \
            or not (math.isfinite(weight) and weight > 0):
        raise MskqpError(f"reserve weight must be a positive finite number (1/(N·m)²), "
                         f"got {weight!r}")
    return float(weight)


def flags(tau: np.ndarray, required: np.ndarray, names: tuple[str, ...]) -> dict[str, dict]:
    """Per coordinate: peak |τ| (N·m), its frame count above the negligible level, flag.

    ``tau``: (F, nr) reserve moments (NaN on failed frames); ``required``: (F, nr) the
    net moment the motion needs about each coordinate (muscles + reserve, N·m).
    """
    out = {}
    for d, name in enumerate(names):
        peak_required = float(np.nanmax(np.abs(required[:, d]), initial=0.0))
        level = max(NEGLIGIBLE_SHARE * peak_required, NEGLIGIBLE_FLOOR)
        magnitude = np.abs(tau[:, d])
        above = magnitude > level
        out[name] = {
            "max_abs_Nm": float(np.nanmax(magnitude, initial=0.0)),
            "peak_required_Nm": peak_required,
            "negligible_below_Nm": level,
            "frames_above": int(np.sum(above)),
            "non_negligible": bool(np.any(above)),
        }
    return out
