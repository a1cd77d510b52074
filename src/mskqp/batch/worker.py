"""What a worker does: solve trials and hand back everything their folders hold.

A worker returns each trial's data report, its long-form values (Parquet) and its
numbers as an :class:`Outcome`. Where the worker shares this machine's file system (this
process, local worker processes) it also writes the trial's folder itself, whole and at
once (:func:`~.store.stored_chunk`), and only the numbers travel back; a Dask worker,
possibly on another machine, writes nothing the batch keeps: the process that runs the
batch writes what it returns. Either way the same trial gives the same bytes, and a worker
killed mid-trial leaves no trial folder behind.
"""

from __future__ import annotations

import gc
import math
import os
import signal
import threading
import time
import traceback
from contextlib import suppress
from dataclasses import dataclass, field
from collections.abc import Callable, Sequence
from functools import cache
from typing import Any, TypeVar

import numpy as np

from ..errors import MskqpError
from ..io.version import __version__
from ..model import Case
from ..pipeline.result import Result
from ..pipeline.threads import single_threaded
from . import adapter
from .values import VALUES, arrow, table_bytes, values_table

T = TypeVar("T")
U = TypeVar("U")
STATUSES = ("ok", "failed", "error")  # all frames certified; some not; no answer at all


@dataclass(frozen=True)
class Task:
    """A trial as a worker gets it: its id, the model with its parameters, and the keyword
    arguments of :func:`mskqp.solve`."""

    id: str
    case: Case
    options: dict[str, Any]


@dataclass
class Outcome:
    """One trial's answer. ``status``: one of :data:`STATUSES`; ``reason``: one line for
    a failed or refused trial; ``peak_a``: peak activation per MTU over certified frames;
    ``objective``: the objective's name, ``objective_max`` its largest value over certified
    frames, in ``objective_unit``; ``solve_s``: wall time of the solve, ``wall_s`` of the whole
    trial (solve, report and values), ``solve_cpu_s`` and ``cpu_s`` the CPU time of the
    same (of the thread that ran them: on a busy machine wall time includes waiting for a
    core, CPU time does not), s; ``files``: the trial folder's files (emptied once
    ``stored``)."""

    id: str
    status: str
    reason: str = ""
    frames: int = 0
    certified: int = 0
    mtus: tuple[str, ...] = ()
    peak_a: tuple[float, ...] = ()
    objective: str = ""
    objective_unit: str = ""
    objective_max: float = math.nan
    solve_s: float = math.nan
    wall_s: float = math.nan
    solve_cpu_s: float = math.nan
    cpu_s: float = math.nan
    files: dict[str, bytes] = field(default_factory=dict)
    mskqp: str = __version__
    detail: str = ""  # the traceback of an unexpected error, for a bug report
    stored: bool = False  # its folder is written (by the worker, :func:`~.store.stored_chunk`)


def ready(parent: int) -> int:
    """What a local worker does first, while the batch reads and samples its plan: what
    unpickling this does (import mskqp), :func:`_serve`, and the import of what a trial
    writes its values with (pyarrow). Then what is imported is moved out of the
    collector's reach (:func:`gc.freeze`, as the ``mskqp`` command does before it exits,
    :func:`mskqp.cli.console`): the collections of the worker's exit, which the batch
    waits for, skip it."""
    if _serve(parent):
        with suppress(MskqpError):  # the workers of `mskqp run` need no pyarrow
            arrow()
        gc.freeze()
    return os.getpid()


def work(fn: Callable[[T], U], items: Sequence[T], parent: int | None = None) -> list[U]:
    """``fn`` of every item of a chunk, in order (the unit of work an engine sends to a
    worker), with one BLAS thread: the engine runs one chunk per core. ``parent``: the pid
    of the batch process, when the worker is a local process it started."""
    if parent is not None:
        _serve(parent)
    with single_threaded():
        return [fn(item) for item in items]


def run_chunk(tasks: list[Task], parent: int | None = None) -> list[Outcome]:
    """Every trial of a chunk (:func:`run_trial`)."""
    return work(run_trial, tasks, parent)


Solving = tuple[int, Case, Callable[..., Result], dict[str, Any]]


def solve_chunk(cases: list[Solving], parent: int | None = None) -> list[tuple[int, Result]]:
    """Every (index, case, function, keyword arguments) of a chunk: (index, the function
    of the case with the arguments) each."""
    return work(_solve, cases, parent)


def _solve(item: Solving) -> tuple[int, Result]:
    index, case, solve, options = item
    return index, solve(case, **options)


@cache
def _serve(parent: int) -> bool:
    """Whether this is a worker process the batch process ``parent`` started, and if so:

    - leave Ctrl-C to the batch, which stops its workers itself (a worker stopped by the
      terminal's SIGINT halfway through sending an answer leaves loky waiting for the rest);
    - end once the batch is gone, killed without the chance to stop its workers (which
      would otherwise wait for work forever)."""
    if os.getppid() != parent:
        return False
    signal.signal(signal.SIGINT, signal.SIG_IGN)

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(0.5)
        os._exit(1)

    threading.Thread(target=watch, name="mskqp-follow-parent", daemon=True).start()
    return True


def run_trial(task: Task) -> Outcome:
    """One trial; a trial mskqp refuses or cannot solve is an outcome, not an exception."""
    start, cpu = time.perf_counter(), time.thread_time()
    try:
        result = adapter.solve_case(task.case, task.options)
        solve_s, solve_cpu_s = time.perf_counter() - start, time.thread_time() - cpu
        files = adapter.report_files(result)
        names = tuple(adapter.mtu_names(task.case))
        files[VALUES] = table_bytes(values_table(task.id, result.t, names,
                                                 adapter.quantities(result)))
    except MemoryError:
        raise
    except MskqpError as exc:
        return Outcome(task.id, "error", _one_line(str(exc)),
                       wall_s=time.perf_counter() - start, cpu_s=time.thread_time() - cpu)
    except Exception as exc:  # a bug: the batch goes on, the trial says what happened
        return Outcome(task.id, "error", _one_line(f"internal error: {type(exc).__name__}: "
                                                   f"{exc}"),
                       wall_s=time.perf_counter() - start, cpu_s=time.thread_time() - cpu,
                       detail=traceback.format_exc())
    ok = np.asarray(result.certified, dtype=bool)
    frames, certified = int(ok.size), int(ok.sum())
    objective, unit, values = adapter.objective(result)
    if certified:
        peak = tuple(float(v) for v in np.nanmax(result.a[ok], axis=0))
        objective_max = float(np.nanmax(values[ok]))
    else:
        peak, objective_max = tuple(math.nan for _ in names), math.nan
    reason = ""
    if certified < frames:
        first = adapter.failure_lines(result)[0]
        reason = _one_line(f"{frames - certified} of {frames} frames failed certification; "
                           f"first: {first}")
    return Outcome(task.id, "ok" if certified == frames else "failed", reason, frames,
                   certified, names, peak, objective, unit, objective_max, solve_s,
                   time.perf_counter() - start, solve_cpu_s, time.thread_time() - cpu, files)


def _one_line(text: str) -> str:
    return " ".join(text.split())
