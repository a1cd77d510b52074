"""Loads recorded over time: a force and/or torque on a body, from a table.

A :class:`TabulatedLoad` is what OpenSim calls an ``ExternalForce``: a force f (N) applied
at a point P (m) of a body, and a torque n (N·m), each given by three columns of a table.
f and n are expressed in ``force_frame`` (``ground`` or a body), P in ``point_frame``; a
load without a point acts at the body's origin (its centre of mass in mskqp). A point
expressed in the ground moves relative to the body: the force acts, at each time, on the
material point of the body that is at P then. Between the samples the columns are
interpolated as OpenSim's ExternalForce does: a natural cubic interpolating spline
(OpenSim's ``GCVSpline`` of degree 3 with error variance 0) when there are at least 4
rows, straight lines between 2 or 3 rows, a constant for one row (valid at any time).

Loads come from OpenSim's ExternalLoads ``.xml`` with its data file
(:func:`external_loads`) or from a table a model file names (:func:`table_load`).
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from scipy import interpolate

from ..errors import ModelError
from ..io.external_loads import GROUND, PARTS, identified_columns, read_external_loads
from ..io.tables import read_table
from .processing import TIME_TOLERANCE

# the units a CSV header may state for each part (loads are in SI units)
UNITS = {"force": ("N",), "point": ("m",), "torque": ("N*m", "N·m", "Nm", "N m")}
CUBIC_ROWS = 4  # OpenSim's ExternalForce splines 4 rows or more, joins fewer by lines


@dataclass(frozen=True, eq=False)
class TabulatedLoad:
    """A force and/or torque on ``body`` over ``time`` (rows,) s (see the module docstring).

    ``force`` (rows, 3) N and ``torque`` (rows, 3) N·m in ``force_frame``; ``point``
    (rows, 3) m in ``point_frame``; each None when not given. ``source``: the data file;
    ``loads_file``: the ExternalLoads ``.xml`` that named it, if any. Equal and hashed by
    content, as the case that holds it is.
    """

    name: str
    body: str
    time: np.ndarray
    force: np.ndarray | None = None
    point: np.ndarray | None = None
    torque: np.ndarray | None = None
    force_frame: str = GROUND
    point_frame: str = GROUND
    source: Path | None = None
    loads_file: Path | None = None
    _splines: dict[str, interpolate.BSpline] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        from scipy import interpolate  # loads only when a case has recorded loads

        rows = self.time.shape[0]
        splines = {}
        for part in PARTS:
            values = getattr(self, part)
            if values is None or rows == 1:
                continue
            k = 3 if rows >= CUBIC_ROWS else 1
            splines[part] = interpolate.make_interp_spline(
                self.time, values, k=k, bc_type="natural" if k == 3 else None, axis=0)
        object.__setattr__(self, "_splines", splines)

    @cached_property
    def digest(self) -> bytes:
        h = hashlib.blake2b(digest_size=20)
        h.update(repr((self.name, self.body, self.force_frame, self.point_frame,
                       str(self.source), str(self.loads_file))).encode())
        for values in (self.time, self.force, self.point, self.torque):
            h.update(b"-" if values is None else np.ascontiguousarray(values).tobytes())
        return h.digest()

    def __eq__(self, other: object) -> bool:
        return isinstance(other, TabulatedLoad) and self.digest == other.digest

    def __hash__(self) -> int:
        return hash(self.digest)

    @property
    def start(self) -> float:
        return float(self.time[0])

    @property
    def end(self) -> float:
        return float(self.time[-1])

    def at(self, t: np.ndarray) -> dict[str, np.ndarray]:
        """The parts given, each (len(t), 3), at times ``t`` (s) inside the data."""
        t = np.asarray(t, dtype=float)
        out = {}
        for part in PARTS:
            values = getattr(self, part)
            if values is None:
                continue
            spline = self._splines.get(part)
            out[part] = (np.broadcast_to(values[0], (t.size, 3)) if spline is None
                         else spline(t))
        return out

    def check_window(self, start: float, end: float) -> None:
        """Raise unless the analysis window ``start``–``end`` (s) lies inside the data (a
        table of one row holds at every time)."""
        if self.time.shape[0] > 1 and (start < self.start - TIME_TOLERANCE
                                       or end > self.end + TIME_TOLERANCE):
            raise ModelError(self.loads_file or self.source, f"load '{self.name}'",
                             f"the analysis window {start:.9g}–{end:.9g} s reaches outside "
                             f"its data, {self.start:.9g}–{self.end:.9g} s: choose a window "
                             "inside the data ([analysis] t_start and t_end, or --start and "
                             "--end)")

    def text(self) -> str:
        """The report's header line."""
        parts = [f"force in {self.force_frame}" if self.force is not None else "",
                 f"point in {self.point_frame}" if self.point is not None else
                 ("at the body's origin" if self.force is not None else ""),
                 f"torque in {self.force_frame}" if self.torque is not None else ""]
        named = f"{self.loads_file} (data {self.source})" if self.loads_file else self.source
        return (f"load {self.name} on {self.body}: {named}, {self.time.shape[0]} rows, t = "
                f"{self.start:.9g} to {self.end:.9g} s; " + ", ".join(p for p in parts if p)
                + "; natural cubic splines between the rows")


def external_loads(path: str | Path) -> tuple[TabulatedLoad, ...]:
    """The forces of an OpenSim ExternalLoads ``.xml`` and its data file, as loads.

    Its ``lowpass_cutoff_frequency_for_load_kinematics`` and
    ``external_loads_model_kinematics_file`` are ignored, as OpenSim 4 ignores them.
    """
    path = Path(path)
    loads = read_external_loads(path)
    return tuple(TabulatedLoad(f.name, f.applied_to_body, loads.time, f.force, f.point,
                               f.torque, f.force_expressed_in_body,
                               f.point_expressed_in_body, loads.datafile, path)
                 for f in loads.forces)


def table_load(path: Path, name: str, body: str, identifiers: dict[str, str],
               force_frame: str = GROUND, point_frame: str = GROUND) -> TabulatedLoad:
    """A load read from the table ``path``: ``identifiers`` maps force, point and torque
    (those given) to the prefix of their three columns (x, y, z in file order)."""
    data = read_table(path, min_rows=1, require_units=False)
    where = f"load '{name}'"
    values = {}
    for part, prefix in identifiers.items():
        values[part] = identified_columns(path, where, part, prefix, data)
        for j, label in enumerate(data.labels):
            unit = data.units[j] if data.units else ""
            if label.startswith(prefix) and unit and unit not in UNITS[part]:
                raise ModelError(path, f"column '{label} [{unit}]'",
                                 f"a {part} is in {UNITS[part][0]} (loads are in SI units)")
    return TabulatedLoad(name, body, np.asarray(data.time, dtype=float), force_frame=force_frame,
                         point_frame=point_frame, source=path, **values)
