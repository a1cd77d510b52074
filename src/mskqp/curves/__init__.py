"""Named muscle curve sets, one module per paper (its constants, its reference).

A curve set is registered here by name; an MTU (or a case) names the set it uses.
"""

from __future__ import annotations

from . import degroote2016, silva2003, thelen2003
from .base import Curve, CurveSet, OpenSimMuscle

SILVA_2003 = silva2003.CURVES
DE_GROOTE_2016 = degroote2016.CURVES
THELEN_2003 = thelen2003.CURVES
CURVE_SETS: dict[str, CurveSet] = {s.name: s for s in (SILVA_2003, DE_GROOTE_2016, THELEN_2003)}

__all__ = ["CURVE_SETS", "DE_GROOTE_2016", "SILVA_2003", "THELEN_2003", "Curve", "CurveSet",
           "OpenSimMuscle"]
