"""Reserve actuators: one ideal moment generator per muscle-driven coordinate.

When the muscles cannot produce a frame's motion, static optimization has no
solution. Reserves (as OpenSim's reserve actuators and biorbd's residual torques)
make every frame feasible: each muscle-driven angle θ_d gets a moment τ_d (N·m,
positive along θ_d), free in sign and size. A reserve is set by its optimal force
τ_opt (N·m), as an OpenSim CoordinateActuator is: the objective gains

    Σ_d (τ_d / τ_opt)²

next to the muscle term Σ ((a f̂ + F_PE)/F0)², so that a reserve moment of τ_opt
costs as much as one muscle at its full isometric force F0 — OpenSim's static
optimization weighs a reserve control u = τ/τ_opt against the muscles'
activations the same way. A small τ_opt makes reserves dear (OpenSim's usual
reserve is 1 N·m): they then take over only what the muscles cannot do. In the
QP a reserve is that control u, penalised u², a variable of the activations' scale
(:class:`~.terms.Reserves`).

A quadratic penalty always shares a little moment with the reserves, even where the
muscles alone could do all of it: at the optimum a further N·m costs the reserve and
the muscles the same, and for small τ_opt the reserve's share falls about as τ_opt².
:func:`flags` says when that share stops being negligible, and in how many of those
frames the muscles alone could not produce the motion (the frame is infeasible
without reserves, :mod:`mskqp.pipeline.diagnose`).
"""

from __future__ import annotations


import numpy as np


# A reserve is non-negligible when it exceeds this share of the largest active moment
# the motion needs about its coordinate (muscles and reserve together), and 1e-6 N·m.
NEGLIGIBLE_SHARE = 0.01
NEGLIGIBLE_FLOOR = 1e-6  # N·m
OPTIMAL_FORCE = "the reserves' optimal force, N·m"  # what the argument reserves=TAU_OPT is


def flags(tau: np.ndarray, required: np.ndarray, names: tuple[str, ...],
          infeasible: np.ndarray) -> dict[str, dict]:
    """Per coordinate: peak |τ| (N·m), its frame count above the negligible level, flag,
    and how many of those frames the muscles alone cannot produce.

    ``tau``: (F, nr) reserve moments (NaN on failed frames); ``required``: (F, nr) the
    net moment the motion needs about each coordinate (muscles + reserve, N·m);
    ``infeasible``: (F,) the frames infeasible without reserves (only those with a
    reserve above its level need to be known).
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
            "frames_above_infeasible_without": int(np.sum(above & infeasible)),
            "non_negligible": bool(np.any(above)),
        }
    return out


def above_negligible(tau: np.ndarray, required: np.ndarray) -> np.ndarray:
    """(F,) the frames where some reserve exceeds its negligible level (see :func:`flags`)."""
    peak = np.nanmax(np.abs(required), axis=0, initial=0.0)
    level = np.maximum(NEGLIGIBLE_SHARE * peak, NEGLIGIBLE_FLOOR)
    with np.errstate(invalid="ignore"):
        return np.any(np.abs(tau) > level, axis=1)
