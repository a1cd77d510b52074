"""Read a data report back (the files :mod:`.writer` writes) as :class:`~.series.CaseSeries`."""

from __future__ import annotations

import json
import re
from dataclasses import replace
from pathlib import Path

import numpy as np

from ..errors import MskqpError
from ..io.storage import read_storage
from .series import QUANTITIES, CaseSeries
from .storage import storage_names

_COLUMN = re.compile(r"^(?P<name>.+) \[(?P<unit>[^\]]*)\]$")


def read_mtu_file(path: Path) -> tuple[list[str], list[tuple[str, str]], np.ndarray]:
    """Header lines (without '# '), columns (name, unit) and rows of one ``<MTU>.txt``."""
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except OSError as exc:
        raise MskqpError(f"{path}: cannot read the data report file ({exc.strerror})") from None
    header = [ln[2:] for ln in lines if ln.startswith("#")]
    if not header:
        raise MskqpError(f"{path}: not an mskqp data report file (no '#' header)")
    columns = []
    for text in header[-1].split("\t"):
        m = _COLUMN.match(text)
        if not m:
            raise MskqpError(f"{path}: column '{text}' is not 'name [unit]'")
        columns.append((m["name"], m["unit"]))
    try:
        rows = np.array([[float(v) for v in ln.split("\t")]
                         for ln in lines if ln and not ln.startswith("#")], dtype=float)
    except ValueError as exc:
        raise MskqpError(f"{path}: a value is not a number ({exc})") from None
    if rows.ndim != 2 or rows.shape[1] != len(columns):
        raise MskqpError(f"{path}: the rows do not have the {len(columns)} columns of the header")
    return header, columns, rows


def case_folders(directory: str | Path) -> list[Path]:
    """The case folders in ``directory``: itself if it holds a report, else its subfolders
    that do (as ``mskqp run --out DIR`` leaves them)."""
    directory = Path(directory)
    if (directory / "summary.json").is_file():
        return [directory]
    found = sorted(p.parent for p in directory.glob("*/summary.json"))
    if not found:
        raise MskqpError(f"{directory}: no mskqp results here (no summary.json in it or in its "
                         "subfolders); write some with 'mskqp run CASE --out DIR'")
    return found


def read_case(folder: str | Path) -> CaseSeries:
    """The time series of the case whose data report is in ``folder``."""
    folder = Path(folder)
    try:
        summary = json.loads((folder / "summary.json").read_text(encoding="utf-8"))
        names = list(summary["peak_activation"])
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise MskqpError(f"{folder / 'summary.json'}: cannot read the case summary "
                         f"({exc})") from None
    t, values = None, {q: [] for q in QUANTITIES}
    for name in names:
        path = folder / f"{name}.txt"
        _, columns, rows = read_mtu_file(path)
        index = {c: k for k, (c, _) in enumerate(columns)}
        missing = [q for q in ("t", *QUANTITIES) if q not in index]
        if missing:
            raise MskqpError(f"{path}: missing columns {', '.join(missing)}")
        if t is None:
            t = rows[:, index["t"]]
        elif rows.shape[0] != t.size or not np.array_equal(rows[:, index["t"]], t):
            raise MskqpError(f"{path}: its times differ from those of {names[0]}.txt")
        for q in QUANTITIES:
            values[q].append(rows[:, index[q]])
    if t is None:
        raise MskqpError(f"{folder}: the summary lists no MTU")
    case = summary.get("case", folder.name)
    return CaseSeries(case, summary.get("description", ""), t, names,
                      {q: np.column_stack(v) for q, v in values.items()},
                      _coordinates(folder / storage_names(case)["coordinates"], t))


def _coordinates(path: Path, t: np.ndarray) -> dict[str, np.ndarray]:
    """The joint coordinates (rad) of the motion file beside the report, on the report's
    times; {} when there is none (a report written without it)."""
    if not path.is_file():
        return {}
    # the report's own angles, unchecked: a motion may turn by more than 180° a frame
    table = read_storage(path, to_radians=False)
    if table.in_degrees:
        table = replace(table, data=np.radians(table.data))
    if table.time.shape != t.shape or not np.allclose(table.time, t, rtol=0, atol=1e-9):
        raise MskqpError(f"{path}: its times differ from those of the data report")
    return {name: table.data[:, j] for j, name in enumerate(table.labels)}
