"""The "De Groote 2016" curve set: the Hill-type muscle of De Groote et al. (2016), as
OpenSim 4.6's DeGrooteFregly2016Muscle implements it.

F. De Groote, A.L. Kinney, A.V. Rao, B.J. Fregly, Evaluation of direct collocation optimal
control problem formulations for solving the muscle redundancy problem, Ann Biomed Eng
44(10):2922-2936, 2016, doi:10.1007/s10439-016-1591-9. Its supplementary material gives the
muscle's characteristics and their constants (to three decimals):

- active force-length, a sum of three Gaussian-like terms,
  f_l(l̃) = Σ_i b1i·exp(−½ (l̃ − b2i)² / (b3i + b4i·l̃)²);
- force-velocity, with ṽ = v_M/v0 (v0 the maximum contraction velocity),
  f_v(ṽ) = d1·ln(d2·ṽ + d3 + √((d2·ṽ + d3)² + 1)) + d4 = d1·asinh(d2·ṽ + d3) + d4;
- passive force-length, f_PE(l̃) = (exp(k_PE (l̃ − 1)/ε0) − 1)/(exp(k_PE) − 1), k_PE = 4,
  ε0 = 0.6 (f_PE = 1 at the strain ε0).

The constants here are OpenSim's, which are the paper's curves made to pass through the
points they are meant to (OpenSim's own derivation, re-checked by this module's tests):

- b21..b43 at full precision (the authors' released code; the supplement rounds them),
  and b11 solved so that f_l(1) = 1 (the rounded table gives f_l(1) = 0.99933);
- d2 = −8.149 and d3 = −0.374 as published, d1 and d4 solved so that f_v(−1) = 0 and
  f_v(0) = 1 (the rounded d1 = −0.318, d4 = 0.886 give f_v(−1) = 0.0121, f_v(0) = 1.0023);
- the passive curve shifted to be 0 at l̃ = 0.2 (OpenSim's minimum fibre length) instead
  of 1, so that it never pulls negative where fibres may operate:
  f_PE(l̃) = (exp(k_PE (l̃ − 1)/ε0) − c)/(exp(k_PE) − c), c = exp(k_PE (0.2 − 1)/ε0);
  it is 0.0182 at l̃ = 1 and still 1 at l̃ = 1 + ε0.

Neither OpenSim nor this module limits f_l; OpenSim lets f_v fall below 0 for ṽ < −1
(outside its stated domain), this module holds it at 0 there, as a muscle cannot push.
OpenSim's active_force_width_scale w (≥ 1) widens f_l: it is evaluated at (l̃ − 1)/w + 1.
"""

from __future__ import annotations

import numpy as np

from .base import CurveSet, MuscleParameters, OpenSimMuscle, mtu_properties

# (b1i, b2i, b3i, b4i) of the three terms of f_l; the table rounds them to
# (0.815, 1.055, 0.162, 0.063), (0.433, 0.717, −0.030, 0.200), (0.100, 1.000, 0.354, 0.000)
ACTIVE_FORCE_LENGTH = (
    (0.8150671134243542, 1.055033428970575, 0.162384573599574, 0.063303448465465),
    (0.433004984392647, 0.716775413397760, -0.029947116970696, 0.200356847296188),
    (0.1, 1.0, 0.353553390593274, 0.0),  # b33 = √2/4
)
# (d1, d2, d3, d4) of f_v; the table gives (−0.318, −8.149, −0.374, 0.886)
FORCE_VELOCITY = (-0.3211346127989808, -8.149, -0.374, 0.8825327733249912)
PASSIVE_SHAPE = 4.0  # k_PE
PASSIVE_STRAIN = 0.6  # ε0: fibre strain at which the passive force is F0
PASSIVE_ZERO_LENGTH = 0.2  # l̃ where OpenSim's passive curve is 0
WIDTH_SCALE = 1.0  # OpenSim's active_force_width_scale; 1 is the paper's curve

REFERENCE = ("F. De Groote, A.L. Kinney, A.V. Rao, B.J. Fregly, Evaluation of direct collocation "
             "optimal control problem formulations for solving the muscle redundancy problem, "
             "Ann Biomed Eng 44(10):2922-2936, 2016 (supplementary material); constants as in "
             "OpenSim 4.6's DeGrooteFregly2016Muscle")


def curve_set(width_scale: float = WIDTH_SCALE, passive_strain: float = PASSIVE_STRAIN) -> CurveSet:
    """The De Groote 2016 curves with OpenSim's active_force_width_scale ``width_scale``
    (≥ 1) and passive_fiber_strain_at_one_norm_force ``passive_strain`` (> 0)."""
    if not width_scale >= 1.0:
        raise ValueError(f"width_scale must be at least 1, not {width_scale}")
    if not passive_strain > 0.0:
        raise ValueError(f"passive_strain must be positive, not {passive_strain}")
    d1, d2, d3, d4 = FORCE_VELOCITY
    offset = np.exp(PASSIVE_SHAPE * (PASSIVE_ZERO_LENGTH - 1.0) / passive_strain)

    def f_l(l_tilde: np.ndarray) -> np.ndarray:
        x = (np.asarray(l_tilde, dtype=float) - 1.0) / width_scale + 1.0
        return sum(b1 * np.exp(-0.5 * (x - b2) ** 2 / (b3 + b4 * x) ** 2)
                   for b1, b2, b3, b4 in ACTIVE_FORCE_LENGTH)

    def f_v(v_tilde: np.ndarray) -> np.ndarray:
        v = np.asarray(v_tilde, dtype=float)
        return np.where(v < -1.0, 0.0, d1 * np.arcsinh(d2 * v + d3) + d4)

    def f_pe(l_tilde: np.ndarray) -> np.ndarray:
        l = np.asarray(l_tilde, dtype=float)
        return ((np.exp(PASSIVE_SHAPE * (l - 1.0) / passive_strain) - offset)
                / (np.exp(PASSIVE_SHAPE) - offset))

    def opensim(mtu: MuscleParameters) -> OpenSimMuscle:
        """A DeGrooteFregly2016Muscle with a rigid tendon, no activation dynamics and no
        fibre damping. OpenSim 4.6's static optimization takes its calcInextensible-
        TendonActiveFiberForce, F0·f_l·f_v along the fibre: without mskqp's cos α."""
        return OpenSimMuscle("DeGrooteFregly2016Muscle", {
            **mtu_properties(mtu), "min_control": 0.0, "max_control": 1.0,
            "ignore_tendon_compliance": True, "ignore_activation_dynamics": True,
            "fiber_damping": 0.0, "active_force_width_scale": width_scale,
            "passive_fiber_strain_at_one_norm_force": passive_strain,
            "ignore_passive_fiber_force": False})

    return CurveSet(name="degroote2016", reference=REFERENCE, f_l=f_l, f_v=f_v, f_pe=f_pe,
                    opensim=opensim)


CURVES = curve_set()
