"""Model files → :class:`Case`: the first layer of mskqp."""

from __future__ import annotations

from .loader import load_case_file, parse_case
from .schema import GROUND, MTU, Analysis, Body, Case, Driver, Joint, PathPoint, PointForce

__all__ = [
    "GROUND", "MTU", "Analysis", "Body", "Case", "Driver", "Joint", "PathPoint",
    "PointForce", "load_case_file", "parse_case",
]
