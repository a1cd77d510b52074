"""MTU moment arms about the driven joint angles.

Every driver d prescribes an angle θ_d through Φ_d = sin(θ_actual - θ_d) = 0, so
at an assembled pose ∂Φ/∂θ_d = -e_d and, from Φ(q(θ), θ) = 0, ∂q/∂θ_d = Φ_q⁻¹ e_d
(Φ_q is square for an inverse-dynamics model). The moment arm of an MTU about θ_d
is then r = -∂l_MT/∂θ_d = -L Φ_q⁻¹ e_d (m/rad): positive when the MTU's tension
turns the joint towards +θ_d, OpenSim's sign convention. Φ_q⁻¹ e_d is
:attr:`~mskqp.kinematics.analysis.Kinematics.driver_jacobian` (closed form on trees).
"""

from __future__ import annotations

import numpy as np

from ..kinematics.analysis import Kinematics
from ..kinematics.base import Formulation


def moment_arms(f: Formulation, motion: Kinematics, L: np.ndarray) -> tuple[list[str], np.ndarray]:
    """Driver names and moment arms (F, nm, nd) in m/rad, from path Jacobians ``L`` (F, nm, n)."""
    names = [f.constraints[i].name for i in f.driver_rows]
    return names, -np.einsum("fin,fnd->fid", L, motion.driver_jacobian)
