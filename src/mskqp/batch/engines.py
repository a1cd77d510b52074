"""Where trials run: in this process, in local worker processes (joblib), or on a Dask cluster.

Trials travel in chunks (:func:`chunks`): a chunk is one task of the engine, so the
cost of sending a task, starting it and returning its answer is paid once per chunk.
An engine yields each chunk's outcomes as the chunk finishes, in whatever order; what
the batch writes does not depend on that order.

Local workers are joblib's loky processes (mskqp's arrays are small and its work is
Python-bound: threads would share one interpreter lock); every chunk runs with one
BLAS thread (:func:`~.worker.work`), so workers do not oversubscribe the
cores. Another joblib backend (Ray's, for instance) runs the same chunks when the caller
selects it with ``joblib.parallel_config``; Dask clusters are reached directly by address.
"""

from __future__ import annotations

import math
import os
import threading
import warnings
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from typing import Any, Protocol

from ..errors import MskqpError
from .worker import ready, run_chunk

# what a worker runs: a chunk (and the batch's pid, for a local worker) -> its answers
Work = Callable[..., list[Any]]

CHUNKS_PER_WORKER = 4  # several chunks per worker: an uneven chunk delays the end less
MAX_CHUNK = 16  # trials per chunk at most: steady progress, little work lost on a kill


class Engine(Protocol):
    workers: int  # trials that run at once
    shares_files: bool  # the workers write into this machine's file system

    def results(self, chunks: Sequence[list[Any]], work: Work = run_chunk
                ) -> Iterator[list[Any]]: ...


def chunks(tasks: Sequence[Any], workers: int) -> list[list[Any]]:
    """``tasks`` in consecutive chunks of equal size: at least :data:`CHUNKS_PER_WORKER`
    chunks per worker where there are enough tasks, at most :data:`MAX_CHUNK` tasks each."""
    size = max(1, min(MAX_CHUNK, math.ceil(len(tasks) / (CHUNKS_PER_WORKER * workers))))
    return [list(tasks[i:i + size]) for i in range(0, len(tasks), size)]


def joblib():
    """joblib, or a one-line hint to install it."""
    try:
        import joblib
    except ImportError:
        raise MskqpError("mskqp batch needs joblib: pip install 'mskqp[batch]'") from None
    return joblib


def default_jobs() -> int:
    """Every core this process may use (joblib counts CPU affinity and container quotas)."""
    return joblib().cpu_count()


class InProcess:
    """One worker: this process (``--jobs 1``), no process started. Nothing travels, so
    each trial is handed back as it finishes (steady progress, a kill loses one trial)."""

    workers = 1
    shares_files = True

    def results(self, chunks: Sequence[list[Any]], work: Work = run_chunk
                ) -> Iterator[list[Any]]:
        for chunk in chunks:
            for task in chunk:
                yield work([task])


class Local:
    """``jobs`` loky worker processes on this machine."""

    def __init__(self, jobs: int) -> None:
        self.workers = jobs
        self.joblib = joblib()
        # joblib's own backends (loky's processes, threads) run here; another one, chosen
        # with joblib.parallel_config (Ray's, say), may run its workers elsewhere
        backend, _ = self.joblib.parallel.get_active_backend()
        self.shares_files = type(backend).__module__.startswith("joblib.")
        # joblib keeps loky's worker processes for the next call: started now, they import
        # mskqp while this process reads and samples the plan. Only for loky: the start
        # runs in a thread of its own, where a backend the caller chose (joblib holds
        # parallel_config per thread) would not apply, and loky workers would start for
        # nothing
        self._starting: threading.Thread | None = None
        if isinstance(backend, self.joblib.parallel.LokyBackend):
            self._starting = threading.Thread(target=self._start, daemon=True,
                                              name="mskqp-start-workers")
            self._starting.start()

    def _parallel(self):
        # joblib's active backend: loky processes unless the caller chose another with
        # joblib.parallel_config (Ray's, for instance). One chunk handed out per worker,
        # the next as one finishes: nothing waits in loky's queue when Ctrl-C stops the
        # workers (stopping them while it hands out queued work can trip loky's manager
        # thread, which then prints a traceback)
        return self.joblib.Parallel(n_jobs=self.workers, return_as="generator_unordered",
                                    batch_size=1, pre_dispatch="n_jobs")

    def _start(self) -> None:
        try:
            parent, delayed = os.getpid(), self.joblib.delayed
            for _ in self._parallel()(delayed(ready)(parent) for _ in range(self.workers)):
                pass
        except Exception:  # only a head start: results() meets and reports the same fault
            pass

    def results(self, chunks: Sequence[list[Any]], work: Work = run_chunk
                ) -> Iterator[list[Any]]:
        if self._starting is not None:
            self._starting.join()
        delayed, parallel = self.joblib.delayed, self._parallel()
        with warnings.catch_warnings():  # an interrupted batch cancels its chunks, as meant
            warnings.filterwarnings("ignore", r"\d+ tasks (have been successfully executed|"
                                    "which were still being processed)", UserWarning)
            yield from parallel(delayed(work)(chunk, os.getpid()) for chunk in chunks)


class Dask:
    """The workers of a running Dask distributed scheduler at ``address``."""

    def __init__(self, address: str) -> None:
        try:
            from distributed import Client
        except ImportError:
            raise MskqpError("--dask needs dask.distributed: pip install 'mskqp[dask]'"
                             ) from None
        self.address = address
        try:
            # waits distributed.comm.timeouts.connect (Dask's configuration) for the scheduler
            self.client = Client(address, set_as_default=False)
        except (OSError, TimeoutError, ValueError) as exc:
            raise MskqpError(f"--dask {address}: cannot reach the scheduler ({exc}); check "
                             "the address, or start one with 'dask scheduler'") from None
        self.workers = max(1, sum(self.client.nthreads().values()))
        self.shares_files = False  # the workers may be other machines

    def results(self, chunks: Sequence[list[Any]], work: Work = run_chunk
                ) -> Iterator[list[Any]]:
        from distributed import as_completed

        futures = self.client.map(work, chunks, pure=False)
        try:
            for future in as_completed(futures, loop=self.client.loop):
                try:
                    yield future.result()
                except Exception as exc:  # the chunk never ran: a worker died or lacks mskqp
                    raise MskqpError(f"--dask {self.address}: a worker could not run trials "
                                     f"({type(exc).__name__}: {exc}); the workers need mskqp "
                                     "installed, at the version of this process") from None
        finally:
            self.client.cancel(futures)

    def close(self) -> None:
        self.client.close()


def local(jobs: int | None) -> Engine:
    """``jobs`` local workers (default: every core), this process for one; local worker
    processes start at once, in the background."""
    n = default_jobs() if jobs is None else jobs
    return InProcess() if n == 1 else Local(n)


@contextmanager
def dask_cluster(address: str) -> Iterator[Engine]:
    """The workers of the Dask scheduler at ``address``, connected for the context."""
    cluster = Dask(address)
    try:
        yield cluster
    finally:
        cluster.close()
