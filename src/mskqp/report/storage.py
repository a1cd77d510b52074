"""A case's results as the OpenSim storage files OpenSim's own tools write and read.

``<case>_StaticOptimization_activation.sto``  activations a (-) of every MTU
``<case>_StaticOptimization_force.sto``       MTU (tendon) forces F_MT (N)
``<case>_coordinates.mot``                    the prescribed joint angles (degrees), with
                                              the coordinate names of the exported model
                                              (:mod:`.osim`), so it drives that model
``<case>_JointReaction_ReactionLoads.sto``    the joint reactions (:mod:`.loads`), named and
                                              laid out as OpenSim's JointReaction analysis
                                              writes them (N, N·m, m)
Rows of frames that failed certification hold ``nan``, as in the data report.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..model.schema import Case
from ..export.osim import coordinate_values
from ..io.storage import Storage, write_storage
from .loads import reaction_labels, reaction_values

if TYPE_CHECKING:
    from ..pipeline.result import Result


def storage_names(case: str) -> dict[str, str]:
    """File names of the storage files of case ``case``, by kind."""
    return {"activation": f"{case}_StaticOptimization_activation.sto",
            "force": f"{case}_StaticOptimization_force.sto",
            "coordinates": f"{case}_coordinates.mot",
            "reactions": f"{case}_JointReaction_ReactionLoads.sto"}


def motion_storage(case: Case, t: np.ndarray) -> Storage:
    """The coordinates of ``case`` at times ``t`` as a ``.mot`` table in degrees."""
    names, values = coordinate_values(case, t)
    return Storage(f"{case.name}_coordinates", names, np.asarray(t, float), np.degrees(values),
                   in_degrees=True)


def write_result_storage(result: "Result", folder: Path, comments: list[str] = ()) -> list[Path]:
    """Write the storage files of ``result`` into ``folder``; returns their paths."""
    name = result.case.name
    files = storage_names(name)
    note = ["This file contains static optimization results.", *comments]
    tables = [
        (files["activation"], Storage("Static Optimization", result.mtu_names, result.t, result.a)),
        (files["force"], Storage("Static Optimization", result.mtu_names, result.t, result.F_mt)),
        (files["coordinates"], motion_storage(result.case, result.t)),
    ]
    motion_note = [f"The prescribed coordinates of case {name} in degrees, named as in the "
                   f"model 'mskqp export-osim {name}' writes."]
    paths = [write_storage(folder / fname, table, note if fname.endswith(".sto") else motion_note)
             for fname, table in tables]
    reactions = Storage("Joint Reaction Loads", reaction_labels(result), result.t,
                        reaction_values(result))
    reaction_note = ["This file contains the reaction forces and moments applied to the child "
                     "body of each joint, expressed in ground, at the joint point.",
                     "Units are S.I. units (seconds, meters, Newtons, ...)", *comments]
    return paths + [write_storage(folder / files["reactions"], reactions, reaction_note)]
