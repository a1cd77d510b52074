"""The data files of every ``mskqp bench`` mode — their columns, readers and writers — and
the README blocks the reports regenerate. The runners write these files; the reports read
them; neither imports the other.

``solvers``: results.csv, frames/, reference.csv, meta.json (:mod:`.store`);
``peers``: times.csv, accuracy.csv, meta.json; ``scaling``: scaling.csv, stages.csv,
profile.txt, meta.json.
"""

from __future__ import annotations

import csv
import io
from pathlib import Path
from typing import Any

from ..io.files import atomic_write
from . import machine

PROFILE_ORDER = ("default", "low", "mid", "high", "tight")

TIME_COLUMNS = ("case", "peer", "stage", "repeat", "frames", "seconds")
ACCURACY_COLUMNS = (
    "case", "frames", "mskqp_certified_frames", "slsqp_max_activation_error",
    "slsqp_min_bound", "slsqp_frames_beyond_bound", "slsqp_max_objective_excess",
    "slsqp_max_eom_residual", "slsqp_median_iterations", "slsqp_max_iterations",
    "opensim_frames", "opensim_messages", "opensim_max_path_length_difference_m",
)
PEERS_TEXT = {"case", "peer", "stage"}

TARGET = (20, 10)  # 20 bodies, 10 MTUs per joint (200 MTUs) at ≤ TARGET_US per frame
TARGET_US = 1000.0
SCALING_COLUMNS = ("series", "spec", "bodies", "per_joint", "mtus", "frames", "coordinates",
                   "status", "repeats", "median_s", "min_s", "us_per_frame",
                   "certified_frames", "peak_mib", "generate_s")
STAGE_COLUMNS = ("spec", "stage", "seconds")
SCALING_TEXT = {"series", "spec", "status", "stage"}


def _typed(row: dict[str, str], text: set[str]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in row.items():
        if k in text:
            out[k] = v
        elif v in ("True", "False"):
            out[k] = v == "True"
        else:
            out[k] = float(v)
    return out


def csv_text(rows: list[dict[str, Any]], columns: tuple[str, ...], header: bool = True) -> str:
    """Rows as CSV text with ``columns`` in order (and a header line)."""
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=columns, lineterminator="\n")
    if header:
        w.writeheader()
    w.writerows(rows)
    return buf.getvalue()


def read_rows(path: Path, columns: tuple[str, ...], text: set[str]) -> list[dict[str, Any]]:
    """Rows of a CSV file, numbers as floats but the ``text`` columns; a row cut short by
    an interruption is dropped."""
    if not path.exists():
        return []
    with path.open(encoding="utf-8", newline="") as fh:
        rows = list(csv.DictReader(fh))
    return [_typed(r, text) for r in rows
            if list(r) == list(columns) and None not in r.values() and "" not in r.values()]


def profiles_in(rows: list[dict[str, Any]]) -> list[str]:
    """The profiles of ``rows``, in the order low to tight."""
    names = {r["profile"] for r in rows}
    return [p for p in PROFILE_ORDER if p in names] + sorted(names - set(PROFILE_ORDER))


def read_peers(out: str | Path) -> tuple[list[dict[str, Any]], list[dict[str, Any]],
                                         dict[str, Any]]:
    """times.csv rows, accuracy.csv rows and meta.json of a peers folder."""
    out = Path(out)
    meta = machine.read_meta(out, "times.csv", "peers")
    times = read_rows(out / "times.csv", TIME_COLUMNS, PEERS_TEXT)
    accuracy = read_rows(out / "accuracy.csv", ACCURACY_COLUMNS, PEERS_TEXT)
    return times, accuracy, meta


def read_scaling(out: str | Path) -> tuple[list[dict[str, Any]], list[dict[str, Any]],
                                           dict[str, Any], str]:
    """scaling.csv rows, stages.csv rows, meta.json and profile.txt ('' if none) of a folder."""
    out = Path(out)
    meta = machine.read_meta(out, "scaling.csv", "scaling")
    prof = out / "profile.txt"
    return (read_rows(out / "scaling.csv", SCALING_COLUMNS, SCALING_TEXT),
            read_rows(out / "stages.csv", STAGE_COLUMNS, SCALING_TEXT), meta,
            prof.read_text(encoding="utf-8") if prof.exists() else "")


def update_readme(readme: Path, block: str, start: str, end: str) -> None:
    """Replace the README's ``start`` … ``end`` block (markers included) by ``block``."""
    text = readme.read_text(encoding="utf-8")
    if start not in text or end not in text:
        raise ValueError(f"{readme}: no {start} … {end} block to replace")
    head, rest = text.split(start, 1)
    tail = rest.split(end, 1)[1]
    atomic_write(readme, head + block + tail)


