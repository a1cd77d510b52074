"""Named muscle curve sets, one module per paper (its constants, its reference).

A curve set is registered here by name; an MTU (or a case) names the set it uses.
"""

from __future__ import annotations

from . import silva2003
from .base import Curve, CurveSet

SILVA_2003 = silva2003.CURVES
CURVE_SETS: dict[str, CurveSet] = {s.name: s for s in (SILVA_2003,)}

__all__ = ["CURVE_SETS", "SILVA_2003", "Curve", "CurveSet"]
