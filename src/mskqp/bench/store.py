"""The comparison's data files in one folder; every report is generated from them.

``results.csv``  one row per run (case × solver × path × profile × form × objective), appended as
                 each run finishes, so an interrupted bench keeps its finished rows;
``frames/<key>.csv``  the judged frames of that run (written before its row);
``reference.csv``  per case, the accuracy of the reference optimum (exact active set);
``meta.json``    the machine, package versions and command of each bench session.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from ..io.files import atomic_write
from .files import csv_text, read_rows

RESULT_COLUMNS = (
    "case", "solver", "path", "profile", "form", "objective", "tolerance", "frames",
    "success_rate",
    "claimed_but_failed", "failed_frames", "max_activation_error", "max_primal_residual",
    "max_dual_residual", "max_duality_gap", "median_solve_us", "p95_solve_us", "total_s",
    "median_iterations", "setups", "repeat",
)
FRAME_COLUMNS = (
    "frame", "t", "status", "found", "iterations", "solve_us", "eom_residual",
    "primal_residual", "dual_residual", "duality_gap", "bound_violation", "lambda_star_max",
    "activation_error", "success", "failures",
)
REFERENCE_COLUMNS = ("case", "frames", "max_error_bound", "median_error_bound")
TEXT = {"case", "solver", "path", "profile", "form", "objective", "status", "failures"}
KEY = ("case", "solver", "path", "profile", "form", "objective")


def row_key(row: dict[str, Any]) -> str:
    return "__".join(str(row[k]) for k in KEY)


class Store:
    """The data files of one comparison folder."""

    def __init__(self, out: str | Path):
        self.out = Path(out)
        self.results_path = self.out / "results.csv"
        self.frames_dir = self.out / "frames"
        self.reference_path = self.out / "reference.csv"
        self.meta_path = self.out / "meta.json"

    def create(self) -> None:
        self.frames_dir.mkdir(parents=True, exist_ok=True)
        rows = self.rows()  # rewrite without any row an interruption cut short
        atomic_write(self.results_path, csv_text(rows, RESULT_COLUMNS))

    def rows(self) -> list[dict[str, Any]]:
        return read_rows(self.results_path, RESULT_COLUMNS, TEXT)

    def done(self) -> set[str]:
        return {row_key(r) for r in self.rows()}

    def add(self, row: dict[str, Any], frames: list[dict[str, Any]]) -> None:
        """Store one finished run: its frames file first, then its row."""
        atomic_write(self.frames_dir / f"{row_key(row)}.csv", csv_text(frames, FRAME_COLUMNS))
        with self.results_path.open("a", encoding="utf-8", newline="") as fh:
            fh.write(csv_text([row], RESULT_COLUMNS, header=False))
            fh.flush()

    def frames(self, row: dict[str, Any]) -> list[dict[str, Any]]:
        return read_rows(self.frames_dir / f"{row_key(row)}.csv", FRAME_COLUMNS, TEXT)

    def references(self) -> dict[str, dict[str, Any]]:
        return {r["case"]: r for r in read_rows(self.reference_path, REFERENCE_COLUMNS, TEXT)}

    def add_reference(self, row: dict[str, Any]) -> None:
        refs = self.references()
        refs[row["case"]] = row
        atomic_write(self.reference_path, csv_text(list(refs.values()), REFERENCE_COLUMNS))

    def sessions(self) -> list[dict[str, Any]]:
        if not self.meta_path.exists():
            return []
        return json.loads(self.meta_path.read_text(encoding="utf-8"))["sessions"]

    def add_session(self, meta: dict[str, Any]) -> None:
        sessions = self.sessions() + [meta]
        atomic_write(self.meta_path, json.dumps({"sessions": sessions}, indent=2) + "\n")
