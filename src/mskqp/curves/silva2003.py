"""The "Silva 2003" curve set: mskqp's default (formulation.md §4).

M.T. Silva, Human motion analysis using multibody dynamics and optimization tools,
PhD thesis, IST Lisbon, 2003; the curves this group's published codes use:

- active force-length f_l(l̃) = exp(-x⁴ - x²/4), x = (9/4)(l̃ - 19/20); peak 1 at l̃ = 0.95;
- force-velocity f_v(ṽ) = 0 for ṽ < -1; 1 - atan(-5ṽ)/atan(5) for -1 ≤ ṽ ≤ 0.2;
  1 + π/(4·atan 5) ≈ 1.5719 for ṽ > 0.2 (continuous at 0.2);
- passive f_PE(l̃) = 0 for l̃ < 1; 8(l̃ - 1)³ for 1 ≤ l̃ ≤ 1.63; 2 beyond.
"""

from __future__ import annotations

import numpy as np

from .base import CurveSet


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


CURVES = CurveSet(
    name="silva2003",
    reference="M.T. Silva, Human motion analysis using multibody dynamics and "
              "optimization tools, PhD thesis, IST Lisbon, 2003",
    f_l=_silva_f_l,
    f_v=_silva_f_v,
    f_pe=_silva_f_pe,
)

