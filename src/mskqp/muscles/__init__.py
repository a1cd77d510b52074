"""Muscles: MTU paths, curves and the rigid-tendon Hill model."""

from .curves import CURVE_SETS, SILVA_2003, CurveSet
from .hill import MuscleState, muscle_state
from .path import PathKinematics, path_kinematics

__all__ = ["CURVE_SETS", "SILVA_2003", "CurveSet", "MuscleState", "muscle_state",
           "PathKinematics", "path_kinematics"]
