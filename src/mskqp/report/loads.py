"""The loads of the data report beyond the MTUs' own: joint reactions, net joint moments and
moment arms, as tables (columns with units, one row per frame).

``reactions.txt``       per joint, the force, moment and point of the parent's load on the
                        child, ground components, OpenSim's JointReaction column names
                        (``<joint>_on_<child>_in_ground_fx`` … ``_mz``, ``_px`` … ``_pz``)
``joint_moments.txt``   per driven coordinate, the net moment the motion needs (inverse
                        dynamics), ``<coordinate>_moment`` as OpenSim's inverse dynamics
``moment_arms.txt``     per MTU and driven coordinate, the moment arm, ``<MTU>.<coordinate>``
The same reactions are written as ``<case>_JointReaction_ReactionLoads.sto``
(:mod:`.storage`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ..kinematics.reactions import COMPONENTS

if TYPE_CHECKING:
    from ..pipeline.result import Result

REACTIONS = "reactions.txt"
JOINT_MOMENTS = "joint_moments.txt"
MOMENT_ARMS = "moment_arms.txt"
UNITS = {"f": "N", "m": "N*m", "p": "m"}
Table = tuple[list[tuple[str, str]], np.ndarray]


def reaction_labels(result: "Result") -> list[str]:
    """OpenSim's JointReaction column names (without time), joint by joint."""
    r = result.reactions
    return [f"{joint}_on_{child}_in_ground_{c}" for joint, child in zip(r.joints, r.children)
            for c in COMPONENTS]


def reaction_values(result: "Result") -> np.ndarray:
    """(F, 9 nj): per joint fx, fy, fz (N), mx, my, mz (N·m), px, py, pz (m)."""
    r = result.reactions
    return np.concatenate([np.concatenate([r.force[:, j], r.moment[:, j], r.point[:, j]],
                                          axis=1) for j in range(len(r.joints))], axis=1)


def reaction_table(result: "Result") -> Table:
    names = [("t", "s")] + [(n, UNITS[n[-2]]) for n in reaction_labels(result)]
    return names, np.column_stack([result.t, reaction_values(result)])


def joint_moment_table(result: "Result") -> Table:
    names = [("t", "s")] + [(f"{d}_moment", "N*m") for d in result.driver_names]
    return names, np.column_stack([result.t, result.joint_moments])


def moment_arm_table(result: "Result") -> Table:
    arms = result.moment_arms  # (F, nm, nd)
    names = [("t", "s")] + [(f"{m}.{d}", "m") for m in result.mtu_names
                            for d in result.driver_names]
    return names, np.column_stack([result.t, arms.reshape(arms.shape[0], -1)])


# file name -> (table, the header line that says what the file holds)
TABLES = {
    REACTIONS: (reaction_table, "joint reactions: the force, moment (about the joint point) and "
                "point of the load each joint's parent exerts on its child, ground components; "
                "nan on failed frames"),
    JOINT_MOMENTS: (joint_moment_table, "net joint moments: the moment about each driven "
                    "coordinate that muscles, reserves and drivers supply together (inverse "
                    "dynamics), positive along the angle"),
    MOMENT_ARMS: (moment_arm_table, "moment arms of every MTU about every driven coordinate, "
                  "positive when the MTU's tension turns the coordinate positive"),
}
