"""Several cases solved on the batch's engines: what ``mskqp run CASE CASE …`` runs.

The cases travel in chunks to the same workers as a plan's trials (:mod:`.engines`),
each solved with one BLAS thread (:func:`~.worker.solve_chunk`); a result is the one
:func:`mskqp.solve` gives in this process, whichever worker solved it.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from typing import Any

from ..model import Case
from ..pipeline.result import Result
from ..pipeline.solve import solve as mskqp_solve
from .engines import chunks, local
from .worker import solve_chunk


def solve_cases(cases: Sequence[Case], jobs: int | None = 1,
                solve: Callable[..., Result] = mskqp_solve,
                **options: Any) -> Iterator[tuple[int, Result]]:
    """(index in ``cases``, result) of every case as each is solved, by ``solve``
    (:func:`mskqp.solve`; a module-level function, which worker processes find by its
    name) with ``options``; ``jobs``: local worker processes (None: every core; 1: in this
    process, one case after the other, in order)."""
    if jobs is not None and jobs < 1:
        from ..errors import MskqpError

        raise MskqpError(f"--jobs must be at least 1, got {jobs}")
    engine = local(min(jobs, len(cases)) if jobs is not None else None)
    work = [(i, case, solve, options) for i, case in enumerate(cases)]
    for solved in engine.results(chunks(work, engine.workers), solve_chunk):
        yield from solved
