"""Batch runs: every model × parameter sample of a study, on all cores or on a Dask cluster.

::

    import mskqp.batch
    summary = mskqp.batch.run("f0-sweep.toml", out="study", jobs=2)

A plan (TOML, :mod:`.plan`, ``docs/batch.md``) names models, solver options and
parameter samples (:mod:`.sampling`); each trial is named by its content
(:mod:`.trials`), run by a worker (:mod:`.worker`) on an engine (:mod:`.engines`) and
kept in its own folder, from which the tables and figures are made (:mod:`.store`,
:mod:`.values`, :mod:`.figures`). Everything it needs of the rest of mskqp goes through
:mod:`.adapter`. :func:`solve_cases` runs several cases on the same engines (``mskqp run
CASE CASE …``).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from ..lazy import lazy_getattr
from .cases import solve_cases

if TYPE_CHECKING:
    from .plan import Plan, PlanError, load_plan, parse_plan
    from .runner import BatchSummary, run
    from .trials import Trial, expand

# the plan machinery loads on first use: ``mskqp run CASE CASE …`` needs solve_cases only
__getattr__ = lazy_getattr(__name__, {
    "Plan": ("plan", "Plan"), "PlanError": ("plan", "PlanError"),
    "load_plan": ("plan", "load_plan"), "parse_plan": ("plan", "parse_plan"),
    "BatchSummary": ("runner", "BatchSummary"), "run": ("runner", "run"),
    "Trial": ("trials", "Trial"), "expand": ("trials", "expand")}, globals())

__all__ = ["BatchSummary", "Plan", "PlanError", "Trial", "expand", "load_plan", "parse_plan",
           "run", "solve_cases"]
