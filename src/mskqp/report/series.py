"""The per-MTU time series of one case, from a :class:`~mskqp.Result` or from written files.

:class:`CaseSeries` is what the figures (:mod:`.plots`) and the tidy table (:mod:`.tidy`)
are made from, so a figure of written results and one of a fresh solve are the same.
Quantities and units are the data report's (:data:`~.writer.MTU_COLUMNS` after t).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from ..export.osim import coordinate_values
from ..pipeline.osim_result import OsimResult
from .writer import MTU_COLUMNS, mtu_quantities

if TYPE_CHECKING:
    from ..pipeline.result import Result

QUANTITIES: dict[str, str] = dict(MTU_COLUMNS[1:])  # name -> unit


@dataclass
class CaseSeries:
    """``t`` (F,) s; ``values[q]`` (F, nm) for every quantity q of :data:`QUANTITIES`,
    MTUs in ``mtu_names`` order; NaN on frames that failed certification.
    ``coordinates``: the motion's joint coordinates (F,) in rad, by the names of the
    exported model and of ``<case>_coordinates.mot`` (empty when not known)."""

    case: str
    description: str
    t: np.ndarray
    mtu_names: list[str]
    values: dict[str, np.ndarray]
    coordinates: dict[str, np.ndarray] = field(default_factory=dict)

    @property
    def failed_frames(self) -> int:
        a = self.values["a"]
        return int(np.isnan(a).any(axis=1).sum())


def series_of(result: "Result") -> CaseSeries:
    """The time series of a solved case."""
    from ..pipeline.arguments import instance
    from ..pipeline.result import Result

    instance("result", result, Result, "a mskqp.Result (what mskqp.solve returns; "
             "to_frame also takes a CaseSeries)")
    values = dict(zip(QUANTITIES, mtu_quantities(result)))
    if isinstance(result, OsimResult):  # an OpenSim model's processed coordinates
        names, (angles, _, _) = list(result.case.coordinates), result.case.kinematics()
    else:
        names, angles = coordinate_values(result.case, result.t)
    return CaseSeries(result.case.name, result.case.model.description, result.t, result.mtu_names,
                      values, dict(zip(names, angles.T)))
