"""Muscles: MTU paths and the rigid-tendon Hill model (its curves: :mod:`mskqp.curves`)."""

from .hill import MuscleState, muscle_state
from .path import PathKinematics, path_kinematics

__all__ = ["MuscleState", "muscle_state",
           "PathKinematics", "path_kinematics"]
