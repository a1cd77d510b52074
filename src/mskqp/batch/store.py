"""A batch's folder: one folder per finished trial, and the tables and figures of them all.

``DIR/trials/<id>/`` holds a trial's data report, its ``values.parquet`` and
``trial.json`` (its row of trials.csv). It is written aside and swapped into place whole
(:mod:`mskqp.report.folder`, as ``mskqp run`` writes a case folder), so a trial folder
exists only once everything in it is written: its presence is the mark of a finished
trial, whatever killed an earlier run and whenever. ``DIR/batch.json`` records the
plan the tables were last made for; the tables (``trials.csv``, ``results.parquet``)
and the figures are made from the trial folders, in plan order, so they depend only
on what the trials computed, never on the order in which they finished.
``DIR/.lock`` keeps a second batch from writing into the same folder at once.
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import math
import os
import re
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from ..errors import MskqpError
from ..io.files import atomic_write, remove, temporary
from ..io.version import __version__
from ..report.folder import recover, staged
from . import figures
from .plan import Plan
from .trials import Trial
from .values import VALUES, activations, read_values, write_results
from .worker import Outcome, Task, run_trial, work

TRIALS = "trials"
TRIALS_CSV = "trials.csv"
RESULTS = "results.parquet"
FIGURES = "figures"
STATE = "batch.json"
LOCK = ".lock"
RECORD = "trial.json"
STAGING = re.compile(r"^\.([0-9a-f]+)\.[a-z]+-")  # a trial folder's temporaries


class BatchFolder:
    """The folder ``out`` of one batch (see the module's description)."""

    def __init__(self, out: Path) -> None:
        self.out = Path(out)
        self.trials = self.out / TRIALS

    # -- safety -----------------------------------------------------------------------
    def check(self) -> None:
        """Refuse a folder that is neither absent, empty nor a batch folder."""
        out = self.out
        if out.exists() and not out.is_dir():
            raise MskqpError(f"{out}: exists and is not a folder; choose another --out")
        if out.is_dir() and any(out.iterdir()) and not ((out / STATE).exists()
                                                        or (out / LOCK).exists()):
            raise MskqpError(f"{out}: exists and is not an mskqp batch folder; choose an "
                             "empty or new --out")

    @contextmanager
    def locked(self) -> Iterator[None]:
        """Hold the folder's lock (released by the system however the process ends)."""
        self.out.mkdir(parents=True, exist_ok=True)
        fd = os.open(self.out / LOCK, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            try:
                import fcntl
            except ImportError:  # no advisory locks on this platform: run unguarded
                fcntl = None
            if fcntl is not None:
                try:
                    fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                except BlockingIOError:
                    raise MskqpError(f"{self.out}: another mskqp batch is writing into this "
                                     "folder; wait for it to end or choose another --out"
                                     ) from None
            yield
        finally:
            os.close(fd)

    # -- trials -----------------------------------------------------------------------
    def record(self, trial_id: str) -> dict[str, Any] | None:
        """A finished trial's record, or None if the trial has not finished."""
        try:
            data = json.loads((self.trials / trial_id / RECORD).read_text(encoding="utf-8"))
        except (OSError, ValueError):
            return None
        return data if isinstance(data, dict) and data.get("id") == trial_id else None

    def records(self, trials: Sequence[Trial]) -> dict[str, dict[str, Any]]:
        found = {t.id: self.record(t.id) for t in trials}
        return {k: v for k, v in found.items() if v is not None}

    def begin(self, plan: Plan, trials: Sequence[Trial]) -> None:
        """Mark the tables stale and remove what a killed run left half-written."""
        self.trials.mkdir(parents=True, exist_ok=True)
        for name in {m[1] for p in self.trials.iterdir() if (m := STAGING.match(p.name))}:
            recover(self.trials, name)
        earlier = self._read_state().get("outputs")  # kept: aggregate removes stale figures
        self._state(plan, trials, "running", earlier if isinstance(earlier, list) else [])

    def write_trial(self, trial: Trial, outcome: Outcome) -> dict[str, Any]:
        """Write a finished trial's folder whole (:func:`mskqp.report.folder.staged`: staged
        aside, swapped into place in one step); returns its record."""
        record = trial_record(trial, outcome)
        target = self.trials / trial.id
        if os.path.lexists(target):
            # a folder of this trial without a readable record: the batch's own files go,
            # so the folder swap replaces what is left only if it is wholly mskqp's report
            for name in (RECORD, VALUES):
                remove(target / name)
        with staged(target) as stage:
            for name, data in outcome.files.items():
                path = stage / name
                path.parent.mkdir(parents=True, exist_ok=True)
                path.write_bytes(data)
            # trial.json last: a trial folder with it is a finished trial
            atomic_write(stage / RECORD, json.dumps(record, indent=1) + "\n")
        return record

    # -- tables and figures ----------------------------------------------------------
    def up_to_date(self, plan: Plan, trials: Sequence[Trial]) -> bool:
        """Whether the tables and figures were made for exactly these trials."""
        state = self._read_state()
        outputs = state.get("outputs")
        return (state.get("state") == "done" and state.get("digest") == _digest(trials)
                and isinstance(outputs, list) and bool(outputs)
                and all((self.out / p).exists() for p in outputs))

    def _read_state(self) -> dict[str, Any]:
        try:
            state = json.loads((self.out / STATE).read_text(encoding="utf-8"))
        except (OSError, ValueError):
            return {}
        return state if isinstance(state, dict) else {}

    def aggregate(self, plan: Plan, trials: Sequence[Trial], records: dict[str, dict[str, Any]],
                  arrivals: Iterator[str] | None = None) -> list[Path]:
        """trials.csv, results.parquet and the figures of every trial, in plan order.

        ``arrivals`` runs the trials not in ``records`` yet, yielding each one's id once its
        folder and record are written: the tables take every trial as soon as it and those
        before it in the plan are there, while later ones still run."""
        arrivals = iter(()) if arrivals is None else arrivals
        groups: dict[tuple[str, str], list] = {}

        def tables():
            for t in trials:
                while t.id not in records:
                    if next(arrivals, None) is None:
                        raise MskqpError(f"trial {t.id} of the plan came back from no engine")
                r = records[t.id]
                if r["status"] == "error":
                    continue
                table = read_values(self.trials / t.id / VALUES)
                mtus = tuple(r["peak_a"])
                groups.setdefault((t.model, t.motion), []).append((mtus,
                                                                   activations(table, mtus)))
                yield table
            for _ in arrivals:  # every trial run, whatever the plan's order
                pass

        with temporary(self.out, RESULTS, "tmp") as tmp:
            write_results(tmp, tables())
            os.replace(tmp, self.out / RESULTS)
        atomic_write(self.out / TRIALS_CSV, trials_csv([records[t.id] for t in trials]))
        outputs = [Path(TRIALS_CSV), Path(RESULTS)]
        (self.out / FIGURES).mkdir(exist_ok=True)
        names: set[str] = set()
        for (model, motion), series in groups.items():
            label = f"{model}, {motion}" if motion else model
            name = _figure_name(model, motion, names)
            figures.band_figure(self.out / FIGURES / name, plan.name, label, series)
            outputs.append(Path(FIGURES) / name)
        earlier = self._read_state().get("outputs") or []
        for stale in set(map(str, earlier)) - {p.as_posix() for p in outputs}:
            if stale.startswith(f"{FIGURES}/"):  # a figure of an earlier plan's model
                (self.out / stale).unlink(missing_ok=True)
        failed = sum(1 for t in trials if records[t.id]["status"] != "ok")
        self._state(plan, trials, "done", [p.as_posix() for p in outputs], failed)
        return [self.out / p for p in outputs]

    def _state(self, plan: Plan, trials: Sequence[Trial], state: str,
               outputs: list[str], failed: int | None = None) -> None:
        document = {"mskqp": __version__, "plan": plan.name, "plan_file": plan.source,
                    "state": state, "trials": len(trials), "digest": _digest(trials),
                    "failed": failed, "outputs": outputs}
        atomic_write(self.out / STATE, json.dumps(document, indent=1) + "\n")


def stored_chunk(trials: list[Trial], parent: int | None = None, *, out: str) -> list[Outcome]:
    """Every trial of a chunk (:func:`~.worker.run_trial`), each one's folder written into
    the batch folder ``out`` as it finishes, by the worker that ran it (one that shares
    this machine's file system): what goes back is the outcomes without their files."""
    folder = BatchFolder(Path(out))

    def run(trial: Trial) -> Outcome:
        outcome = run_trial(Task(trial.id, trial.case, trial.options))
        folder.write_trial(trial, outcome)
        outcome.files, outcome.stored = {}, True
        return outcome

    return work(run, trials, parent)


def _digest(trials: Sequence[Trial]) -> str:
    return hashlib.sha256("\n".join(t.id for t in trials).encode()).hexdigest()


def _finite(x: float) -> float | None:
    return x if math.isfinite(x) else None


def trial_record(trial: Trial, o: Outcome) -> dict[str, Any]:
    """A trial's row of trials.csv, as its folder's ``trial.json`` holds it."""
    record: dict[str, Any] = {
        "id": trial.id, "model": trial.model, "motion": trial.motion,
        "parameters": dict(trial.parameters), "status": o.status, "reason": o.reason,
        "frames": o.frames, "certified": o.certified, "failed": o.frames - o.certified,
        "peak_a": {m: _finite(v) for m, v in zip(o.mtus, o.peak_a)},
        "objective": o.objective, "objective_unit": o.objective_unit,
        "objective_max": _finite(o.objective_max), "solve_s": _finite(o.solve_s),
        "wall_s": _finite(o.wall_s), "solve_cpu_s": _finite(o.solve_cpu_s),
        "cpu_s": _finite(o.cpu_s), "mskqp": o.mskqp,
    }
    if o.detail:
        record["detail"] = o.detail
    return record


def _number(value: float | None) -> str:
    return "nan" if value is None else repr(float(value))  # repr: the exact double


def trials_csv(rows: Sequence[dict[str, Any]]) -> str:
    """trials.csv: one row per trial; every column but ``wall_s`` is bit-identical for the
    same trials; empty cells for what a trial has not (a parameter of another model, the
    frames and peaks of a trial that could not be solved)."""
    parameters = list(dict.fromkeys(c for r in rows for c in r["parameters"]))
    mtus = list(dict.fromkeys(m for r in rows for m in r["peak_a"]))
    header = ["id", "model", "motion", *parameters, "frames", "certified", "failed",
              *(f"peak_a[{m}]" for m in mtus), "objective", "objective_max",
              "objective_unit", "wall_s", "status",
              "reason"]
    text = io.StringIO()
    w = csv.writer(text, lineterminator="\n")
    w.writerow(header)
    for r in rows:
        solved = r["status"] != "error"
        w.writerow([r["id"], r["model"], r["motion"],
                    *(repr(r["parameters"][c]) if c in r["parameters"] else ""
                      for c in parameters),
                    *((r["frames"], r["certified"], r["failed"]) if solved else ("", "", "")),
                    *(_number(r["peak_a"][m]) if m in r["peak_a"] else "" for m in mtus),
                    *((r["objective"], _number(r["objective_max"]), r["objective_unit"])
                      if solved else ("", "", "")),
                    f"{r['wall_s']:.4f}" if r["wall_s"] is not None else "",
                    r["status"], r["reason"]])
    return text.getvalue()


def _figure_name(model: str, motion: str, taken: set[str]) -> str:
    """A file name of the figure of one model and motion, unique among ``taken``."""
    parts = [Path(model).stem if Path(model).suffix else model] + \
        ([Path(motion).stem] if motion else [])
    stem = re.sub(r"[^A-Za-z0-9_.-]+", "_", "-".join(parts)).strip("_") or "model"
    name, k = f"{stem}-activation.png", 2
    while name in taken:
        name, k = f"{stem}-{k}-activation.png", k + 1
    taken.add(name)
    return name
