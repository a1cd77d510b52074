"""MTU moment arms about the driven joint angles.

Every driver d prescribes an angle θ_d through Φ_d = sin(θ_actual - θ_d) = 0, so
at an assembled pose ∂Φ/∂θ_d = -e_d and, from Φ(q(θ), θ) = 0, ∂q/∂θ_d = Φ_q⁻¹ e_d
(Φ_q is square for an inverse-dynamics model). The moment arm of an MTU about θ_d
is then r = -∂l_MT/∂θ_d = -L Φ_q⁻¹ e_d (m/rad): positive when the MTU's tension
turns the joint towards +θ_d, OpenSim's sign convention.
"""

from __future__ import annotations

import numpy as np

from ..kinematics.analysis import Motion
from ..kinematics.base import Formulation


def moment_arms(f: Formulation, motion: Motion, L: np.ndarray) -> tuple[list[str], np.ndarray]:
    """Driver names and moment arms (F, nm, nd) in m/rad, from path Jacobians ``L`` (F, nm, n)."""
    rows = [i for i, c in enumerate(f.constraints) if c.kind == "driver"]
    E = np.zeros((len(f.constraints), len(rows)))
    E[rows, np.arange(len(rows))] = 1.0
    dq_dtheta = np.linalg.solve(motion.phi_q, np.broadcast_to(E, (motion.t.size,) + E.shape))
    return [f.constraints[i].name for i in rows], -np.einsum("fin,fnd->fid", L, dq_dtheta)
