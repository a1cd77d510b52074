"""OpenSim storage files (``.sto``, ``.mot``): the old-style text format, read and written.

A file is a header, then a table::

    <name>                 one line: what the table is
    version=1
    nRows=<rows>
    nColumns=<columns, time included>
    inDegrees=yes|no       whether rotational columns are in degrees
    endheader
    time<TAB>label1<TAB>…
    <rows, tab-separated>

OpenSim also reads newer headers (``DataType=``, ``OpenSimVersion=``) and free
comment lines before ``endheader``; :func:`read_storage` accepts both. Every
number is written with 17 significant digits, so a file read back gives the
same doubles.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import MskqpError
from .files import atomic_write


@dataclass
class Storage:
    """One storage table: ``time`` (rows,) s and ``data`` (rows, labels).

    ``in_degrees``: the file's flag, which says the rotational columns are in
    degrees. ``header``: every ``key=value`` line of the header, as text.
    """

    name: str
    labels: list[str]
    time: np.ndarray
    data: np.ndarray
    in_degrees: bool = False
    header: dict[str, str] = field(default_factory=dict)

    def column(self, label: str) -> np.ndarray:
        try:
            return self.data[:, self.labels.index(label)]
        except ValueError:
            raise KeyError(f"no column '{label}'; columns: {', '.join(self.labels)}") from None


def number_text(value: float) -> str:
    """A number as OpenSim files hold it: shortest round-trip repr, nan, never -0.0."""
    return "nan" if math.isnan(value) else repr(float(value) + 0.0)  # + 0.0: no "-0.0"


def storage_text(table: Storage, comments: list[str] = ()) -> str:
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
    body = np.column_stack([table.time, table.data])
    lines += ["\t".join(number_text(v) for v in row) for row in body]
    return "\n".join(lines) + "\n"


def write_storage(path: str | Path, table: Storage, comments: list[str] = ()) -> Path:
    """Write ``table`` as an OpenSim storage file (atomically); returns the path."""
    path = Path(path)
    atomic_write(path, storage_text(table, comments))
    return path


def read_storage(path: str | Path, to_radians: bool = True) -> Storage:
    """Read an OpenSim ``.sto``/``.mot`` file.

    When the file says ``inDegrees=yes`` and ``to_radians`` is true, every data
    column is converted to radians and ``in_degrees`` of the result is false; mskqp's
    own ``.mot`` files hold only rotational coordinates, so this is exact for them.
    For files that mix translations in, read with ``to_radians=False`` and convert
    the rotational columns yourself.
    """
    path = Path(path)
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except OSError as exc:
        raise MskqpError(f"{path}: cannot read the storage file ({exc.strerror})") from None
    try:
        end = next(i for i, ln in enumerate(lines) if ln.strip().lower() == "endheader")
    except StopIteration:
        raise MskqpError(f"{path}: not an OpenSim storage file (no 'endheader' line)") from None
    header: dict[str, str] = {}
    for ln in lines[1 if "=" not in lines[0] else 0:end]:
        key, sep, value = ln.partition("=")
        if sep:
            header[key.strip()] = value.strip()
    name = lines[0].strip() if "=" not in lines[0] else header.get("name", path.stem)
    if end + 1 >= len(lines):
        raise MskqpError(f"{path}: the column labels after 'endheader' are missing")
    labels = lines[end + 1].split("\t")
    if labels[0].strip().lower() != "time":
        raise MskqpError(f"{path}: the first column must be 'time', got '{labels[0]}'")
    try:
        values = np.array([[float(v) for v in ln.split("\t")]
                           for ln in lines[end + 2:] if ln.strip()], dtype=float)
    except ValueError as exc:
        raise MskqpError(f"{path}: a value is not a number ({exc})") from None
    values = values.reshape(-1, len(labels))
    n_rows = header.get("nRows")
    if n_rows is not None and int(n_rows) != values.shape[0]:
        raise MskqpError(f"{path}: nRows={n_rows} but the file has {values.shape[0]} rows")
    in_degrees = header.get("inDegrees", "no").lower() == "yes"
    data = values[:, 1:]
    if in_degrees and to_radians:
        data, in_degrees = np.radians(data), False
    return Storage(name, [lb.strip() for lb in labels[1:]], values[:, 0], data, in_degrees,
                   header)
