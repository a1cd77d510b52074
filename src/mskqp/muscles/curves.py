"""Normalised Hill-type muscle curves.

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


def _silva_f_l(l_tilde: np.ndarray) -> np.ndarray:
    x = 2.25 * (np.asarray(l_tilde, dtype=float) - 0.95)
    return np.exp(-x**4 - 0.25 * x**2)


_SILVA_FV_MAX = 1.0 + np.pi / (4.0 * np.arctan(5.0))


def _silva_f_v(v_tilde: np.ndarray) -> np.ndarray:
    v = np.asarray(v_tilde, dtype=float)
    middle = 1.0 - np.arctan(-5.0 * v) / np.arctan(5.0)
    return np.where(v < -1.0, 0.0, np.where(v <= 0.2, middle, _SILVA_FV_MAX))


def _silva_f_pe(l_tilde: np.ndarray) -> np.ndarray:
    l = np.asarray(l_tilde, dtype=float)
    return np.where(l < 1.0, 0.0, np.where(l <= 1.63, 8.0 * (l - 1.0) ** 3, 2.0))


SILVA_2003 = CurveSet(
    name="silva2003",
    reference="M.T. Silva, Human motion analysis using multibody dynamics and "
              "optimization tools, PhD thesis, IST Lisbon, 2003",
    f_l=_silva_f_l,
    f_v=_silva_f_v,
    f_pe=_silva_f_pe,
)

CURVE_SETS: dict[str, CurveSet] = {SILVA_2003.name: SILVA_2003}
