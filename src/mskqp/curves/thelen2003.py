"""The "Thelen 2003" curve set: the Hill-type muscle of Thelen (2003) at full activation,
as OpenSim 4.6's Thelen2003Muscle computes it for a rigid tendon.

D.G. Thelen, Adjustment of muscle mechanics model parameters to simulate dynamic
contractions in older adults, J Biomech Eng 125(1):70-77, 2003, doi:10.1115/1.1531112,
with its parameters for young adults:

- active force-length, a Gaussian, f_l(l̃) = exp(−(l̃ − 1)²/γ), γ = 0.45;
- passive force-length, f_PE(l̃) = (exp(k_PE (l̃ − 1)/ε0) − 1)/(exp(k_PE) − 1), k_PE = 5,
  ε0 = 0.6 (0.5 for older adults); f_PE = 1 at the strain ε0. OpenSim, and this module,
  set it to 0 for l̃ ≤ 1, where the formula would go negative;
- force-velocity, the paper's eqs. 6-7, which give the fibre velocity for a muscle force
  F̄ (normalised by F0): ṽ = (0.25 + 0.75 a)(F̄ − a f_l)/b with b = a f_l + F̄/A_f when
  shortening (F̄ ≤ a f_l) and b = (2 + 2/A_f)(a f_l F̄_len − F̄)/(F̄_len − 1) when
  lengthening; A_f = 0.25, F̄_len = 1.4 (1.8 for older adults). The velocity scale falls
  with activation, so f_v = F̄/(a f_l) depends on a; mskqp's force a·F0·f_l·f_v is linear
  in a, and the curve here is the one at a = 1, the one OpenSim's static optimization
  uses (calcInextensibleTendonActiveFiberForce at activation 1). Inverted, with
  k = (2 + 2/A_f)/(F̄_len − 1):
  f_v = 0 for ṽ ≤ −1; (1 + ṽ)/(1 − ṽ/A_f) for −1 < ṽ ≤ 0; (1 + k F̄_len ṽ)/(1 + k ṽ)
  for lengthening up to f_v = 0.95 F̄_len, and beyond that OpenSim's linear extrapolation
  (its fv_linear_extrap_threshold 0.95: the slope of the curve at that point), which
  keeps the curve invertible below its asymptote F̄_len.
"""

from __future__ import annotations

import numpy as np

from .base import CurveSet, MuscleParameters, OpenSimMuscle, mtu_properties

ACTIVE_SHAPE = 0.45  # γ
PASSIVE_SHAPE = 5.0  # k_PE
PASSIVE_STRAIN = 0.6  # ε0 (young adults): fibre strain at which the passive force is F0
FV_SHAPE = 0.25  # A_f
FV_MAX_LENGTHENING = 1.4  # F̄_len (young adults): the lengthening force asymptote, in F0
FV_EXTRAPOLATION = 0.95  # OpenSim's fv_linear_extrap_threshold, as a fraction of F̄_len
MINIMUM_ACTIVATION = 0.01  # the least OpenSim 4.6 allows a Thelen2003Muscle (and its control)

REFERENCE = ("D.G. Thelen, Adjustment of muscle mechanics model parameters to simulate dynamic "
             "contractions in older adults, J Biomech Eng 125(1):70-77, 2003 (young adults; "
             "force-velocity at full activation, as OpenSim 4.6's Thelen2003Muscle)")


def curve_set(active_shape: float = ACTIVE_SHAPE, passive_shape: float = PASSIVE_SHAPE,
              passive_strain: float = PASSIVE_STRAIN, fv_shape: float = FV_SHAPE,
              max_lengthening: float = FV_MAX_LENGTHENING,
              extrapolation: float = FV_EXTRAPOLATION) -> CurveSet:
    """The Thelen 2003 curves with OpenSim's KshapeActive ``active_shape``, KshapePassive
    ``passive_shape``, FmaxMuscleStrain ``passive_strain``, Af ``fv_shape``, Flen
    ``max_lengthening`` and fv_linear_extrap_threshold ``extrapolation``."""
    for name, value in (("active_shape", active_shape), ("passive_shape", passive_shape),
                        ("passive_strain", passive_strain), ("fv_shape", fv_shape)):
        if not value > 0.0:
            raise ValueError(f"{name} must be positive, not {value}")
    if not max_lengthening > 1.0:
        raise ValueError(f"max_lengthening must exceed 1, not {max_lengthening}")
    if not 1.0 / max_lengthening < extrapolation < 1.0:
        raise ValueError(f"extrapolation must lie in (1/max_lengthening, 1), not {extrapolation}")
    k = (2.0 + 2.0 / fv_shape) / (max_lengthening - 1.0)
    f_star = extrapolation * max_lengthening  # where the linear extrapolation starts
    v_star = (f_star - 1.0) / (k * (max_lengthening - f_star))
    slope = k * (max_lengthening - f_star) ** 2 / (max_lengthening - 1.0)  # df_v/dṽ there

    def f_l(l_tilde: np.ndarray) -> np.ndarray:
        return np.exp(-(np.asarray(l_tilde, dtype=float) - 1.0) ** 2 / active_shape)

    def f_v(v_tilde: np.ndarray) -> np.ndarray:
        v = np.asarray(v_tilde, dtype=float)
        s = np.clip(v, -1.0, 0.0)  # clipped inputs keep every branch finite
        e = np.clip(v, 0.0, v_star)
        return np.where(v <= 0.0, (1.0 + s) / (1.0 - s / fv_shape),
                        np.where(v < v_star, (1.0 + k * max_lengthening * e) / (1.0 + k * e),
                                 f_star + slope * (v - v_star)))

    def f_pe(l_tilde: np.ndarray) -> np.ndarray:
        l = np.asarray(l_tilde, dtype=float)
        return np.where(l > 1.0, (np.exp(passive_shape * (l - 1.0) / passive_strain) - 1.0)
                        / (np.exp(passive_shape) - 1.0), 0.0)

    def opensim(mtu: MuscleParameters) -> OpenSimMuscle:
        """A Thelen2003Muscle. OpenSim 4.6 refuses ignore_tendon_compliance and
        ignore_activation_dynamics for this class, so the tendon stays compliant; its
        static optimization uses the rigid-tendon calcInextensibleTendonActiveFiberForce,
        F0·f_l·f_v·cos α, whatever the tendon. Its activation (and so its lower control
        bound) is at least 0.01."""
        return OpenSimMuscle("Thelen2003Muscle", {
            **mtu_properties(mtu), "min_control": MINIMUM_ACTIVATION, "max_control": 1.0,
            "minimum_activation": MINIMUM_ACTIVATION, "KshapeActive": active_shape,
            "KshapePassive": passive_shape, "FmaxMuscleStrain": passive_strain,
            "Af": fv_shape, "Flen": max_lengthening,
            "fv_linear_extrap_threshold": extrapolation})

    return CurveSet(name="thelen2003", reference=REFERENCE, f_l=f_l, f_v=f_v, f_pe=f_pe,
                    opensim=opensim)


CURVES = curve_set()
