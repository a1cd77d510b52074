"""Joint reaction loads from the Lagrange multipliers, in either formulation.

The equations of motion M q̈ + Φ_qᵀ λ = Q hold the constraint forces −Φ_qᵀ λ; the rows
of one joint (its point and axis equations, and the equations of the drivers of its
angles, whose multipliers are the moments the drivers supply) give the generalized
force Q_j = −Φ_q,jᵀ λ_j that the joint applies to the bodies it connects. Its part on
one body is a force f and a moment n_C about the body's centre of mass C, which the
power of a rigid motion of that body alone (CoM velocity v, angular velocity ω, every
other body still) reads off: Q_jᵀ q̇(v, ω) = f·v + n_C·ω, which is the formulation's
adjoint of its velocity coordinates (:meth:`~.base.Formulation.body_wrenches`). Reported
at the joint point P fixed in the child: n_P = n_C + (r_C − r_P) × f. Every component is
in the ground frame (N, N·m), as OpenSim's JointReaction analysis gives "the reaction on
the child, expressed in ground, at the joint's child frame origin".

The child is the joint's ``body2`` (the parent, ``body1``, is on the ground side in a
model OpenSim can read); a joint whose body2 is the ground reports the reaction on the
ground, the opposite of the load it applies to body1, at the same point. Muscles pull on
the bodies at their path points and are not part of a joint's load; a moment applied along
a joint's angle (a reserve) is, as OpenSim's JointReaction counts a CoordinateActuator's:
the caller adds it to the multiplier of that angle's driver.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..geometry.rotations import cross
from ..model.schema import GROUND, Model
from .base import Formulation

COMPONENTS = ("fx", "fy", "fz", "mx", "my", "mz", "px", "py", "pz")


@dataclass(frozen=True)
class Reactions:
    """Per joint (model order) and frame: the force ``force`` (F, nj, 3) N and the moment
    ``moment`` (F, nj, 3) N·m the parent (body1) exerts on the child (body2) at the joint
    point ``point`` (F, nj, 3) m, all in ground components; ``joints``, ``children``:
    the joints' and their children's names."""

    joints: tuple[str, ...]
    children: tuple[str, ...]
    force: np.ndarray
    moment: np.ndarray
    point: np.ndarray


def joint_rows(model: Model, f: Formulation) -> list[np.ndarray]:
    """The constraint rows of each joint of ``model`` (model order): its own equations and
    those of the drivers of its angles."""
    joint_of = {d.name: d.joint for d in model.drivers}
    owner = [c.owner if c.kind == "joint" else joint_of.get(c.owner) if c.kind == "driver"
             else None for c in f.constraints]
    return [np.array([i for i, o in enumerate(owner) if o == j.name], dtype=int)
            for j in model.joints]


def joint_reactions(model: Model, f: Formulation, q: np.ndarray, qd: np.ndarray,
                    phi_q: np.ndarray, lam: np.ndarray) -> Reactions:
    """The reactions of every joint at coordinates q (F, n) with constraint Jacobians
    phi_q (F, m, n) and multipliers lam (F, m) (NaN rows give NaN loads)."""
    F = q.shape[0]
    A, _ = f.frames(q, qd)  # (F, nb, 3, 3)
    r, _ = f.com(q, qd)  # (F, nb, 3)
    rows = joint_rows(model, f)
    force, moment, point = (np.zeros((F, len(model.joints), 3)) for _ in range(3))
    for j, joint in enumerate(model.joints):
        on_ground = joint.body2 == GROUND
        body = model.body_index(joint.body1 if on_ground else joint.body2)
        local = joint.point1 if on_ground else joint.point2
        Q = -np.einsum("fin,fi->fn", phi_q[:, rows[j]], lam[:, rows[j]])
        on_bodies = f.body_wrenches(A, Q)
        load = np.concatenate([w[:, body] for w in on_bodies], axis=1)  # [f; n_C] on body
        P = f.point_map(np.array([body]), np.asarray(local, dtype=float)[None]).values(q)[:, 0]
        sign = -1.0 if on_ground else 1.0
        force[:, j] = sign * load[:, :3]
        moment[:, j] = sign * (load[:, 3:] + cross(r[:, body] - P, load[:, :3]))
        point[:, j] = P
    children = tuple(j.body2 for j in model.joints)
    return Reactions(tuple(j.name for j in model.joints), children, force, moment, point)
