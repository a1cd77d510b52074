"""Recorded tables (motions, loads) read from OpenSim storage files or CSV, and checked.

A CSV table has one header row and one row per sample; a ``time`` column (s) and one
column per coordinate (or load component). Every column states its unit in brackets,
``theta_J1 [deg]``, ``theta_J1 [rad]``, ``pelvis_tx [m]``, or :func:`read_csv` is told
the angle unit of every column without one (``angles="deg"``). Both kinds of file give
a :class:`~mskqp.io.storage.Storage`; :func:`read_table` reads either and checks that the
samples can drive an analysis (:func:`check_samples`).
"""

from __future__ import annotations

import csv
import re
from pathlib import Path
from typing import Literal

import numpy as np

from ..errors import ModelError
from .storage import Storage, check_labels, parse_rows, read_lines, read_storage

AngleUnit = Literal["deg", "rad"]

_UNIT = re.compile(r"^(?P<name>.*?)\s*\[(?P<unit>[^\[\]]*)\]$")
_ANGLE_UNITS = {"deg": "deg", "degree": "deg", "degrees": "deg", "°": "deg",
                "rad": "rad", "radian": "rad", "radians": "rad"}


def read_csv(path: str | Path, angles: AngleUnit | None = None,
             require_units: bool = True) -> Storage:
    """Read a CSV table: a header row, then rows of numbers; columns split at commas.

    ``angles``: the unit of every column whose header states none (``"deg"`` or
    ``"rad"``); ``None``: every column must state its unit, unless ``require_units`` is
    false (tables of loads, in SI units), which leaves the unit of such columns empty.
    Units in the header,
    ``name [unit]``: ``deg``/``degrees``/``°`` or ``rad``/``radians`` for angles, any
    other text (``m``, ``N``…) for a column that is not an angle. The time column is
    named ``time`` (unit ``s``, if stated) and may stand anywhere. Returns the table
    with the labels (units removed) and ``units`` per column; values are as written.
    """
    path = Path(path)
    lines = read_lines(path, "CSV file")
    numbered = [(i + 1, cells) for i, cells in enumerate(csv.reader(lines))
                if any(c.strip() for c in cells)]
    if not numbered:
        raise ModelError(path, "header", "the file holds no header row and no data")
    (_, head), rows = numbered[0], numbered[1:]
    names, units = zip(*(_name_unit(cell.strip()) for cell in head))
    times = [j for j, n in enumerate(names) if n.lower() == "time"]
    if len(times) != 1:
        raise ModelError(path, "header", "one column must be named 'time' (the time in s)"
                         if not times else "two columns are named 'time'")
    t = times[0]
    if units[t] not in ("", "s"):
        raise ModelError(path, f"column '{head[t].strip()}'", "time must be in seconds [s]")
    order = [t] + [j for j in range(len(names)) if j != t]
    labels = [names[j] for j in order]
    check_labels(path, labels[1:])
    stated = [units[j] for j in order[1:]]
    missing = [lb for lb, u in zip(labels[1:], stated) if not u]
    if missing and angles is None and require_units:
        raise ModelError(path, f"column '{missing[0]}'",
                         f"degrees or radians not stated: write '{missing[0]} [deg]' or "
                         f"'{missing[0]} [rad]' in the header, or give the angle unit of "
                         "every column (angles='deg' or 'rad')")
    values = parse_rows(path, labels, [(n, [cells[j] for j in order] if len(cells) == len(head)
                                        else cells) for n, cells in rows])
    return Storage(path.stem, labels[1:], values[:, 0], values[:, 1:], source=path,
                   units=tuple(_ANGLE_UNITS.get(u.lower(), u) if u else (angles or "")
                               for u in stated))


def _name_unit(cell: str) -> tuple[str, str]:
    match = _UNIT.match(cell)
    return (match["name"], match["unit"].strip()) if match else (cell, "")


def read_table(path: str | Path, angles: AngleUnit | None = None,
               min_rows: int = 2, require_units: bool = True) -> Storage:
    """Read a recorded table, ``.csv`` (:func:`read_csv`) or an OpenSim storage file
    (values as written: convert with :meth:`Storage.in_radians`), and check its samples
    (:func:`check_samples`)."""
    path = Path(path)
    table = (read_csv(path, angles, require_units) if path.suffix.lower() == ".csv"
             else read_storage(path, to_radians=False))
    check_samples(table, min_rows)
    return table


def check_samples(table: Storage, min_rows: int = 2) -> None:
    """Raise :class:`~mskqp.errors.ModelError` unless ``table`` has at least ``min_rows``
    rows, finite values only, and strictly increasing time; each error names the file and
    the row or column."""
    rows = table.time.shape[0]
    if rows < min_rows:
        raise ModelError(table.source, "rows",
                         f"{rows} data rows; a recorded table needs at least {min_rows}")
    bad = ~np.isfinite(table.time)
    if bad.any():
        raise ModelError(table.source, f"data row {int(np.argmax(bad)) + 1}, column 'time'",
                         f"the time is {table.time[bad][0]}")
    finite = np.isfinite(table.data)
    if not finite.all():
        j = int(np.argmax(~finite.all(axis=0)))
        label = table.labels[j]
        if not finite[:, j].any():
            raise ModelError(table.source, f"column '{label}'",
                             "no row holds a number (all NaN): fill the column or remove it")
        i = int(np.argmax(~finite[:, j]))
        raise ModelError(table.source, f"{table.where(i)}, column '{label}'",
                         f"the value is {table.data[i, j]}; a recorded table needs a number "
                         "in every row")
    steps = np.diff(table.time)
    if (steps <= 0).any():
        i = int(np.argmax(steps <= 0)) + 1
        raise ModelError(table.source, table.where(i),
                         f"time does not increase (the row before is at t = "
                         f"{table.time[i - 1]:.9g} s): times must be strictly increasing")
