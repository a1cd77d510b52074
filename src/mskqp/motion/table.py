"""Driven coordinates that follow a recorded table.

:func:`record` reads a motion file (OpenSim ``.mot``/``.sto`` of version 1 or 3, or CSV:
:mod:`mskqp.io.tables`), matches its columns to the drivers by name, converts them to
radians and makes them functions of time (:mod:`.processing`); each matched driver gets a
:class:`TableLaw`, one column of the processed motion, whose θ, θ̇, θ̈ are those of the
spline (exact derivatives for ``spline`` and ``smoothing``). Matching: a column label is a
driver's name (``theta_J1``, as ``mskqp export-osim`` names the coordinates), or a state
path ending in it (``/jointset/J1/theta_J1/value``). Speed columns (``theta_J1_u``,
``…/theta_J1/speed``) are ignored: the speeds are the derivative of the angles' spline, so
θ̇ always agrees with θ. Columns that drive nothing are listed in the :class:`Recording`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from ..errors import ModelError
from ..io.tables import AngleUnit, read_table
from .laws import AnalyticLaw
from .processing import TIME_TOLERANCE, Method, ProcessedMotion, process


@dataclass(frozen=True)
class TableLaw(AnalyticLaw):
    """θ(t) of one driven coordinate: column ``column`` of a processed recording (rad).

    A pure function of the (immutable) recording and the times, so its values are kept
    per time grid as an analytic law's are; equal and hashed by the recording's content.
    """

    motion: ProcessedMotion = field(repr=False)
    column: int = 0

    @property
    def label(self) -> str:
        return self.motion.labels[self.column]

    def evaluate(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return tuple(np.ascontiguousarray(level[:, self.column]) for level in self.motion.at(t))

    def text(self) -> str:
        source = self.motion.source.name if self.motion.source else "a table"
        return f"recorded: column '{self.label}' of {source} ({self.motion.method})"


@dataclass(frozen=True)
class TimeStamps:
    """The report grid of a recorded motion: its time ``stamps`` (s) inside the window
    [``t_start``, ``t_end``] (s), used when the model gives no ``[analysis]`` rate."""

    t_start: float
    t_end: float
    stamps: tuple[float, ...]

    @property
    def times(self) -> np.ndarray:
        return np.array(self.stamps, dtype=float)

    @classmethod
    def inside(cls, stamps: np.ndarray, start: float, end: float,
               source: Path | str | None) -> TimeStamps:
        """The ``stamps`` (s) inside ``start``–``end`` (s); an error if there are none."""
        inside = stamps[(stamps >= start - TIME_TOLERANCE) & (stamps <= end + TIME_TOLERANCE)]
        if inside.size == 0:
            raise ModelError(source, "analysis window",
                             f"{start:.9g}–{end:.9g} s holds none of the motion's time "
                             "stamps: widen the window or give [analysis] a rate")
        return cls(start, end, tuple(float(t) for t in inside))

    def text(self) -> str:
        return f"the motion's {len(self.stamps)} time stamps"


@dataclass(frozen=True)
class Recording:
    """Where a case's recorded motion comes from (for the report and the command line):
    the file, its data ``rows`` and time range ``start``–``end`` (s), the ``processing``
    that made θ, θ̇, θ̈ of it, the ``drivers`` its columns drive, and its columns that
    drive nothing (``ignored``)."""

    source: Path
    rows: int
    start: float
    end: float
    processing: str
    drivers: tuple[str, ...]
    ignored: tuple[str, ...]

    def text(self) -> str:
        """The report's header line."""
        return (f"motion: {self.source}, {self.rows} rows, t = {self.start:.9g} to "
                f"{self.end:.9g} s; drives {', '.join(self.drivers)}; processing: "
                f"{self.processing}")

    def note(self) -> str | None:
        """One line naming the ignored columns, or None."""
        if not self.ignored:
            return None
        return (f"{self.source}: {len(self.ignored)} column(s) drive no driver and are "
                f"ignored: {', '.join(self.ignored)} (speeds are the derivative of the "
                "angles' spline)")


@dataclass(frozen=True)
class Recorded:
    """A motion file read for a model: the law of each driver it drives (by driver name),
    its :class:`Recording`, and its time stamps (s)."""

    laws: dict[str, TableLaw]
    recording: Recording
    stamps: np.ndarray


def record(path: str | Path, drivers: Sequence[str], lowpass: float | None = None,
           processing: Method | None = None, angles: AngleUnit | None = None) -> Recorded:
    """Read the motion file ``path`` for a model whose drivers are named ``drivers``.

    ``lowpass``: OpenSim's low-pass cut-off (Hz); ``processing``: ``spline`` (default),
    ``opensim`` (implied by ``lowpass``) or ``smoothing`` (:func:`.processing.process`);
    ``angles``: the unit (``"deg"``/``"rad"``) of CSV columns whose header states none.
    Raises :class:`~mskqp.errors.ModelError` naming the file for every bad input: those
    of the readers and of :func:`~.processing.process`, no column naming a driver, a
    driver's column in a unit that is no angle, an angle wrapped into ±180°.
    """
    table = read_table(path, angles)
    values = table.value_columns()
    used = [name for name in drivers if name in values]
    if not used:
        raise ModelError(table.source, "columns",
                         f"no column names a driver of the model (drivers: "
                         f"{', '.join(drivers) or 'none'}; columns: {', '.join(table.labels)})"
                         ": name the columns after the drivers")
    index = [values[name] for name in used]
    units = table.angle_units
    for j in index:
        if units[j] not in ("deg", "rad"):
            raise ModelError(table.source, f"column '{table.labels[j]}'",
                             f"drives an angle but is in '{units[j]}': give it in deg or rad")
    ignored = tuple(label for j, label in enumerate(table.labels) if j not in index)
    driven = replace(table, labels=[table.labels[j] for j in index],
                     data=table.data[:, index],
                     units=tuple(units[j] for j in index) if table.units else ())
    motion = process(driven.in_radians(rotational=used), lowpass, processing)
    laws = {name: TableLaw(motion, k) for k, name in enumerate(used)}
    rows = int(table.time.shape[0])
    recording = Recording(Path(table.source), rows, float(table.time[0]),
                          float(table.time[-1]), motion.description, tuple(used), ignored)
    return Recorded(laws, recording, np.asarray(table.time, dtype=float))

