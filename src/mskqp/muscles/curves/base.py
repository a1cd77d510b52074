"""What a curve set is: three dimensionless curves of a Hill-type muscle.

l̃ = l_M/l0 (normalised fibre length) and ṽ = v_M/v0 (normalised fibre velocity,
positive when lengthening) are dimensionless, and so are the curves:
f_l(l̃) active force-length, f_v(ṽ) force-velocity, f_PE(l̃) passive force-length.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

Curve = Callable[[np.ndarray], np.ndarray]


@dataclass(frozen=True)
class CurveSet:
    name: str
    reference: str
    f_l: Curve
    f_v: Curve
    f_pe: Curve
