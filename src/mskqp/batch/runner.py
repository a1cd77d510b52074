"""Run a plan: the trials not yet done, on the chosen engine, then the tables and figures."""

from __future__ import annotations

import time
from functools import partial
from collections.abc import Callable, Iterator
from contextlib import AbstractContextManager, ExitStack, nullcontext
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

from ..errors import MskqpError
from ..io.version import __version__
from . import figures
from .engines import Engine, chunks, dask_cluster, local
from .plan import Plan, load_plan
from .store import BatchFolder, stored_chunk, trial_record
from .trials import Trial, expand
from .values import arrow
from .worker import Task, run_chunk


class Progress(Protocol):
    def update(self, n: int = 1) -> None: ...


@dataclass
class BatchSummary:
    """What :func:`run` did. ``trials``: the plan's trials; ``ran``: run now; ``reused``:
    found finished in ``out``; ``failed``: the records of trials that are not ``ok``;
    ``nothing_to_do``: every trial and table was already there, nothing was written;
    ``seconds``: the wall time of the call; ``trials_s``: of running the trials (from
    reaching the engine to the last trial written); ``solve_s``: the summed solve wall
    time of the trials run now; ``workers``: trials that ran at once (0 if none ran)."""

    name: str
    out: Path
    trials: int
    ran: int
    reused: int
    failed: list[dict[str, Any]]
    nothing_to_do: bool
    seconds: float
    trials_s: float = 0.0
    solve_s: float = 0.0
    workers: int = 0
    outputs: list[Path] = field(default_factory=list)


def run(plan: str | Path | Plan, out: str | Path, jobs: int | None = None,
        dask: str | None = None,
        progress: Callable[[int], AbstractContextManager[Progress]] | None = None,
        on_trial: Callable[[dict[str, Any]], None] | None = None) -> BatchSummary:
    """Run every trial of ``plan`` (a plan file or a :class:`Plan`) not yet finished in
    ``out``, then write ``out/trials.csv``, ``out/results.parquet`` and ``out/figures/``.

    ``jobs``: local worker processes (default: every core; 1 runs here); ``dask``: the
    address of a Dask scheduler to run the trials on instead. ``progress(total)``: a
    context giving an object whose ``update()`` is called once per finished trial;
    ``on_trial(record)``: called with each finished trial's record (its trials.csv row).
    A plan that cannot run raises :class:`~.plan.PlanError` before anything is written.
    """
    start = time.perf_counter()
    if jobs is not None and dask is not None:
        raise MskqpError("--jobs and --dask exclude each other: a Dask cluster runs as many "
                         "trials at once as its workers have threads")
    if jobs is not None and jobs < 1:
        raise MskqpError(f"--jobs must be at least 1, got {jobs}")
    plan = plan if isinstance(plan, Plan) else load_plan(plan)
    here = local(jobs) if dask is None else None  # local workers start while trials are made
    arrow()  # what the batch needs, checked before it starts
    figures.require()
    trials = expand(plan)
    folder = BatchFolder(Path(out))
    folder.check()
    records = folder.records(trials)
    if len(records) == len(trials) and folder.up_to_date(plan, trials):
        return _summary(plan, folder, trials, records, 0, len(trials), True, start)
    with ExitStack() as stack:
        def engine() -> Engine:
            return here or stack.enter_context(dask_cluster(dask))

        # the engine first: a cluster that is not there leaves nothing written
        eng = engine() if len(records) < len(trials) else None
        stack.enter_context(folder.locked())
        records = folder.records(trials)  # again, now that no other batch writes here
        pending = [t for t in trials if t.id not in records]
        reused = len(trials) - len(pending)
        folder.begin(plan, trials)
        run = _Pending(time.perf_counter())
        arrivals = None
        if pending:
            if eng is None:  # a trial folder went missing since the first look
                eng = engine()
            figures.load_in_background()
            run.workers = eng.workers
            arrivals = run.arrivals(folder, eng, pending, records, progress, on_trial)
            stack.callback(arrivals.close)  # a failure while tables are made stops the trials
        # the tables take the trials in plan order as they come back (while later ones run)
        outputs = folder.aggregate(plan, trials, records, arrivals)
    summary = _summary(plan, folder, trials, records, len(pending), reused, False, start)
    summary.trials_s = run.seconds
    summary.solve_s, summary.workers, summary.outputs = run.solve_s, run.workers, outputs
    return summary


@dataclass
class _Pending:
    """The trials run now: when they started (perf_counter, s), how long until the last was
    written (``seconds``, s), their summed solve time (s) and the trials run at once."""

    started: float
    seconds: float = 0.0
    solve_s: float = 0.0
    workers: int = 0

    def arrivals(self, folder: BatchFolder, eng: Engine, pending: list[Trial],
                 records: dict[str, dict[str, Any]],
                 progress: Callable[[int], AbstractContextManager[Progress]] | None,
                 on_trial: Callable[[dict[str, Any]], None] | None) -> Iterator[str]:
        """Run the pending trials, writing each one's folder and record as its chunk comes
        back, and yield its id."""
        by_id = {t.id: t for t in pending}
        if eng.shares_files:  # each worker writes its trials' folders: no files travel
            # (to an absolute path: workers kept from an earlier batch may work in the
            # folder this process was in then)
            items, work = pending, partial(stored_chunk, out=str(folder.out.absolute()))
        else:
            items, work = [Task(t.id, t.case, t.options) for t in pending], run_chunk
        with (progress(len(pending)) if progress else nullcontext()) as bar:
            for outcomes in eng.results(chunks(items, eng.workers), work):
                for outcome in outcomes:
                    if outcome.mskqp != __version__:
                        raise MskqpError(f"a worker runs mskqp {outcome.mskqp}, this process "
                                         f"{__version__}: install the same version on the "
                                         "workers (results must not mix versions)")
                    trial = by_id[outcome.id]
                    record = (trial_record(trial, outcome) if outcome.stored
                              else folder.write_trial(trial, outcome))
                    records[outcome.id] = record
                    self.solve_s += record["solve_s"] or 0.0
                    if bar is not None:
                        bar.update()
                    if on_trial is not None:
                        on_trial(record)
                    yield outcome.id
        self.seconds = time.perf_counter() - self.started


def _summary(plan: Plan, folder: BatchFolder, trials: list[Trial],
             records: dict[str, dict[str, Any]], ran: int, reused: int, nothing: bool,
             start: float) -> BatchSummary:
    failed = [records[t.id] for t in trials if records[t.id]["status"] != "ok"]
    return BatchSummary(plan.name, folder.out, len(trials), ran, reused, failed, nothing,
                        time.perf_counter() - start)
