"""What a curve set is: three dimensionless curves of a Hill-type muscle.

l̃ = l_M/l0 (normalised fibre length) and ṽ = v_M/v0 (normalised fibre velocity,
positive when lengthening) are dimensionless, and so are the curves:
f_l(l̃) active force-length, f_v(ṽ) force-velocity, f_PE(l̃) passive force-length.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Protocol

import numpy as np

Curve = Callable[[np.ndarray], np.ndarray]


class MuscleParameters(Protocol):
    """What a curve set needs of an MTU (:class:`mskqp.model.schema.MTU` is one): ``F0`` (N),
    ``l0``, ``l_s`` (m), ``alpha0`` (rad), ``v0`` (m/s)."""

    F0: float
    l0: float
    l_s: float
    alpha0: float
    v0: float


@dataclass(frozen=True)
class OpenSimMuscle:
    """An OpenSim 4.6 muscle that has a curve set's curves: the muscle class and the
    XML properties (name -> value; angles in rad, max_contraction_velocity in l0/s)
    to write for one MTU."""

    class_name: str
    properties: dict[str, float | bool]


@dataclass(frozen=True)
class CurveSet:
    """A named curve set. ``opensim`` gives, for an MTU, the OpenSim muscle whose curves
    at a rigid tendon are these; None when OpenSim has no such muscle."""

    name: str
    reference: str
    f_l: Curve
    f_v: Curve
    f_pe: Curve
    opensim: Callable[[MuscleParameters], OpenSimMuscle] | None = None


def mtu_properties(mtu: MuscleParameters) -> dict[str, float]:
    """The OpenSim Muscle properties of an MTU's parameters, common to every class
    (OpenSim's max_contraction_velocity is in optimal fibre lengths per second)."""
    return {"max_isometric_force": mtu.F0, "optimal_fiber_length": mtu.l0,
            "tendon_slack_length": mtu.l_s, "pennation_angle_at_optimal": mtu.alpha0,
            "max_contraction_velocity": mtu.v0 / mtu.l0}
