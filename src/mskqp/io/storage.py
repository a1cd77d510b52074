"""OpenSim storage files (``.sto``, ``.mot``): the text format, read and written.

A file is a header, then a table::

    <name>                 one line: what the table is (version 1 only)
    version=1
    nRows=<rows>
    nColumns=<columns, time included>
    inDegrees=yes|no       whether rotational columns are in degrees
    <free text lines>
    endheader
    time<TAB>label1<TAB>…
    <rows, tab-separated>

OpenSim 4's ``STOFileAdapter`` and Moco write ``version=3`` headers: no name line and
no ``nRows``/``nColumns``, but ``key=value`` metadata (``inDegrees``, Moco's
``num_states``…), ``DataType=double``, ``version=3`` and ``OpenSimVersion=…``; their
column labels are component paths that may hold blanks (columns are split at tabs).
:func:`read_storage` reads both. mskqp writes version 1, every number with the
shortest text that reads back as the same double.

Column labels name coordinates. A state path such as ``/jointset/J1/theta_J1/value``
is matched by its coordinate name ``theta_J1``; ``…/theta_J1/speed`` and OpenSim 3's
``theta_J1_u`` are that coordinate's speed (:func:`coordinate_role`).
"""

from __future__ import annotations

import math
from collections.abc import Collection, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Literal

import numpy as np

from ..errors import ModelError, MskqpError
from .files import atomic_write

Role = Literal["value", "speed"]


@dataclass
class Storage:
    """One table: ``time`` (rows,) s and ``data`` (rows, labels), one column per label.

    ``in_degrees``: a storage file's flag, which says its rotational columns are in
    degrees (the others are in SI units). ``units``: the unit each column states
    (``"deg"``, ``"rad"``, ``"m"``…), as CSV tables give them; empty for storage
    files, whose columns all follow ``in_degrees`` (see :attr:`angle_units`).
    ``header``: every ``key=value`` line of the file's header, as text. ``source``:
    the file the table was read from (``None`` for a table made in memory).
    """

    name: str
    labels: list[str]
    time: np.ndarray
    data: np.ndarray
    in_degrees: bool = False
    header: dict[str, str] = field(default_factory=dict)
    source: Path | None = None
    units: tuple[str, ...] = ()

    def column(self, label: str) -> np.ndarray:
        try:
            return self.data[:, self.labels.index(label)]
        except ValueError:
            raise KeyError(f"no column '{label}'; columns: {', '.join(self.labels)}") from None

    @property
    def angle_units(self) -> tuple[str, ...]:
        """Per column: ``"deg"`` or ``"rad"``, the unit its values are in if the column is
        rotational, or the unit a CSV header states for a column that is not an angle."""
        if self.units:
            return self.units
        return ("deg" if self.in_degrees else "rad",) * len(self.labels)

    def value_columns(self) -> dict[str, int]:
        """Column index of every coordinate's values, by coordinate name (other columns,
        e.g. ``/forceset/m/activation``, by their label)."""
        return self._columns("value")

    def speed_columns(self) -> dict[str, int]:
        """Column index of every coordinate speed, by coordinate name."""
        return self._columns("speed")

    def _columns(self, role: Role) -> dict[str, int]:
        roles = [coordinate_role(lb) for lb in self.labels]
        return {name: j for j, (name, r) in enumerate(roles) if r == role}

    def where(self, row: int) -> str:
        """How an error names data row ``row`` (0-based): its number and time."""
        return f"data row {row + 1} (t = {self.time[row]:.9g} s)"

    def in_radians(self, rotational: Collection[str] | None = None) -> Storage:
        """This table with its rotational columns in radians (a new table).

        ``rotational``: the coordinate names (:func:`coordinate_role`) of the rotational
        columns; ``None``: every column in degrees or radians is rotational (mskqp's own
        ``.mot`` files hold only rotational coordinates). Columns in degrees are
        converted, the others kept (translations such as ``pelvis_tx`` stay in m). A
        rotational column whose value jumps by more than 180° between two rows (an angle
        wrapped into ±180°) raises :class:`~mskqp.errors.ModelError` naming the row.
        """
        units = list(self.angle_units)
        data = np.array(self.data, dtype=float)
        for j, label in enumerate(self.labels):
            if not _is_rotational(label, units[j], rotational):
                continue
            if units[j] == "deg":
                data[:, j] = np.radians(data[:, j])
            units[j] = "rad"
            _check_continuous(self, j, data[:, j])
        return replace(self, data=data, in_degrees=False,
                       units=tuple(units) if self.units else ())


def _is_rotational(label: str, unit: str, rotational: Collection[str] | None) -> bool:
    if rotational is None:
        return unit in ("deg", "rad")
    name, _ = coordinate_role(label)
    return name in rotational or label in rotational


def _check_continuous(table: Storage, j: int, radians: np.ndarray) -> None:
    steps = np.abs(np.diff(radians))
    if steps.size and np.nanmax(steps, initial=0.0) > math.pi:
        row = int(np.argmax(steps > math.pi)) + 1
        raise ModelError(
            table.source, f"{table.where(row)}, column '{table.labels[j]}'",
            f"the angle jumps by {math.degrees(steps[row - 1]):.1f}° from the row before, past "
            "±180°: the angle is wrapped; unwrap it (add or subtract 360°) so that it changes "
            "continuously")


def coordinate_role(label: str) -> tuple[str, Role]:
    """The coordinate a column label is about, and whether it holds values or speeds.

    ``/jointset/J1/theta_J1/value`` -> (``theta_J1``, value); ``…/theta_J1/speed`` and
    ``theta_J1_u`` -> (``theta_J1``, speed); any other label is a value column named by
    itself (``theta_J1``, ``/forceset/m/activation``).
    """
    if label.startswith("/"):
        parts = label.rsplit("/", 2)
        if len(parts) == 3 and parts[1] and parts[2] in ("value", "speed"):
            return parts[1], "speed" if parts[2] == "speed" else "value"
        return label, "value"
    if label.endswith("_u") and len(label) > 2:
        return label[:-2], "speed"
    return label, "value"


def check_labels(source: Path | None, labels: Sequence[str]) -> None:
    """Raise for a label that is empty or that holds the same coordinate as another."""
    seen: dict[tuple[str, Role], str] = {}
    for j, label in enumerate(labels):
        if not label:
            raise ModelError(source, f"column {j + 2}", "the column label is empty")
        role = coordinate_role(label)
        if role in seen:
            other = seen[role]
            what = (f"the column label '{label}' appears twice" if other == label else
                    f"columns '{other}' and '{label}' both hold the {role[1]}s of '{role[0]}'")
            raise ModelError(source, "column labels", f"{what}: keep one")
        seen[role] = label


def parse_rows(source: Path | None, labels: Sequence[str],
               rows: Sequence[tuple[int, Sequence[str]]]) -> np.ndarray:
    """The numbers of text ``rows`` (line number, cells with time first), (rows, labels).

    ``nan`` is read as NaN; a blank cell, a cell that is not a number or a row with
    too few or too many cells raises :class:`~mskqp.errors.ModelError` naming the line.
    """
    width = len(labels)
    for line, cells in rows:
        if len(cells) != width:
            raise ModelError(source, f"line {line}",
                             f"{len(cells)} values, but the header names {width} columns")
    if not rows:
        return np.zeros((0, width))
    text = np.char.strip(np.array([cells for _, cells in rows], dtype=str))
    blank = text == ""
    if blank.any():
        j = int(np.argmax(blank.any(axis=0)))
        if blank[:, j].all():
            raise ModelError(source, f"column '{labels[j]}'",
                             "every value is blank: fill the column or remove it")
        i = int(np.argmax(blank[:, j]))
        raise ModelError(source, f"line {rows[i][0]}, column '{labels[j]}'",
                         "the value is blank")
    try:
        return text.astype(float)
    except ValueError:
        for line, cells in rows:
            for j, cell in enumerate(cells):
                try:
                    float(cell)
                except ValueError:
                    raise ModelError(source, f"line {line}, column '{labels[j]}'",
                                     f"'{cell.strip()}' is not a number") from None
        raise


def number_text(value: float) -> str:
    """A number as OpenSim files hold it: shortest round-trip repr, nan, never -0.0."""
    return "nan" if math.isnan(value) else repr(float(value) + 0.0)  # + 0.0: no "-0.0"


def storage_text(table: Storage, comments: Sequence[str] = ()) -> str:
    """The file text of ``table``; ``comments`` go between the header keys and ``endheader``."""
    rows, cols = table.data.shape
    if table.time.shape != (rows,) or len(table.labels) != cols:
        raise ValueError("time, labels and data of a storage table disagree in size")
    bad = [lb for lb in table.labels if not lb or any(c in lb for c in "\t\n ")]
    if bad:
        raise ValueError(f"storage column labels may not be empty or hold blanks: {bad}")
    lines = [table.name, "version=1", f"nRows={rows}", f"nColumns={cols + 1}",
             f"inDegrees={'yes' if table.in_degrees else 'no'}", *comments, "endheader",
             "\t".join(["time", *table.labels])]
    # every number as number_text writes it, the whole table by one % operation
    body = np.column_stack([table.time, table.data]).astype(float) + 0.0  # + 0.0: no "-0.0"
    row = "\t".join(["%r"] * (cols + 1)) + "\n"
    return "\n".join(lines) + "\n" + (row * rows) % tuple(body.ravel().tolist())


def write_storage(path: str | Path, table: Storage, comments: Sequence[str] = ()) -> Path:
    """Write ``table`` as an OpenSim storage file (atomically); returns the path."""
    path = Path(path)
    atomic_write(path, storage_text(table, comments))
    return path


def read_lines(path: Path, what: str) -> list[str]:
    """The lines of a text file; one clear error when it cannot be read or is empty."""
    try:
        text = path.read_text(encoding="utf-8-sig")
    except OSError as exc:
        raise MskqpError(f"{path}: cannot read the {what} ({exc.strerror})") from None
    except UnicodeDecodeError:
        raise MskqpError(f"{path}: not a text file (it is not UTF-8)") from None
    if not text.strip():
        raise MskqpError(f"{path}: the file is empty")
    return text.splitlines()


def read_storage(path: str | Path, to_radians: bool = True) -> Storage:
    """Read an OpenSim ``.sto``/``.mot`` file (version 1 or 3).

    When the file says ``inDegrees=yes`` and ``to_radians`` is true, every data column
    is converted to radians (:meth:`Storage.in_radians`) and ``in_degrees`` of the result
    is false; mskqp's own ``.mot`` files hold only rotational coordinates, so this is
    exact for them. For files that mix translations in (OpenSim's inverse kinematics),
    read with ``to_radians=False`` and call ``in_radians(rotational)``.

    Raises :class:`~mskqp.errors.MskqpError` (one line, naming the file and the line)
    for a file that is empty, has no ``endheader``, no ``time`` column, duplicate
    columns, a cell that is not a number, or ``nRows``/``nColumns`` that disagree with
    the table. NaN values are read as they are (result files hold them).
    """
    path = Path(path)
    lines = read_lines(path, "storage file")
    try:
        end = next(i for i, ln in enumerate(lines) if ln.strip().lower() == "endheader")
    except StopIteration:
        raise MskqpError(f"{path}: not an OpenSim storage file (no 'endheader' line)") from None
    header: dict[str, str] = {}
    named = "=" not in lines[0] and end > 0
    for ln in lines[1 if named else 0:end]:
        key, sep, value = ln.partition("=")
        if sep and key.strip():
            header[key.strip()] = value.strip()
    name = lines[0].strip() if named else header.get("name", path.stem)
    data_type = header.get("DataType", "double")
    if data_type != "double":
        raise ModelError(path, f"DataType={data_type}",
                         "mskqp reads tables of numbers (DataType=double) only")
    flag = header.get("inDegrees", "no").lower()
    if flag not in ("yes", "no"):
        raise ModelError(path, f"inDegrees={header['inDegrees']}", "say yes or no")
    body = [(i + 1, ln) for i, ln in enumerate(lines) if i > end and ln.strip()]
    if not body:
        raise MskqpError(f"{path}: the column labels after 'endheader' are missing")
    (_, label_line), rows = body[0], body[1:]
    sep = "\t" if "\t" in label_line else None  # old SIMM files separate with blanks
    labels = [lb.strip() for lb in label_line.split(sep)]
    if labels[0].lower() != "time":
        raise MskqpError(f"{path}: the first column must be 'time', got '{labels[0]}'")
    check_labels(path, labels[1:])
    values = parse_rows(path, labels, [(n, ln.split(sep)) for n, ln in rows])
    for key, count in (("nRows", values.shape[0]), ("nColumns", len(labels))):
        stated = header.get(key)
        if stated is not None and stated != str(count):
            what = "rows" if key == "nRows" else "columns (time included)"
            raise MskqpError(f"{path}: {key}={stated} but the file has {count} {what}")
    table = Storage(name, labels[1:], values[:, 0], values[:, 1:], flag == "yes", header, path)
    return table.in_radians() if table.in_degrees and to_radians else table
