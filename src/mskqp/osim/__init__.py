"""OpenSim models (``.osim``) as a source of static-optimization problems.

:class:`~mskqp.osim.engine.OsimModel` loads a model with OpenSim 4.6 (the ``[opensim]``
extra, imported only when a model is loaded) and computes, frame by frame from the
model itself, the data of each frame's static optimization: muscle-tendon lengths and
speeds, moment arms about the free coordinates, rigid-tendon capacities and passive
forces, the generalized forces of the other actuators, and the generalized forces the
actuators must supply (inverse dynamics with gravity and external loads).
"""

from __future__ import annotations

from .engine import (
    ActuatorInfo,
    CoordinateInfo,
    FrameData,
    MuscleInfo,
    OsimModel,
    RIGID_TENDON_CLASSES,
)

__all__ = ["RIGID_TENDON_CLASSES", "ActuatorInfo", "CoordinateInfo", "FrameData", "MuscleInfo",
           "OsimModel"]
