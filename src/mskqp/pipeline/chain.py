"""The solver chain: a primary backend and its fallbacks, every one answering batches.

The primary backend answers every frame of the batch; certification
(:mod:`.certify`) accepts or rejects each answer. The frames it fails — a call that
raised, no finite vector (or vectors of the wrong size), a failed check (a wrong
claim of success included), or longer than the time limit — go, as one batch, to the
next backend, warm-started from the accepted answers around them; and so on down the
chain. A frame that no backend solves is reported failed with every attempt's reason
(the last backend's checks, and the earlier ones as rejected attempts), and its values
are NaN.

Time limit: each frame's wall time is measured around its backend call (a batched
call's time shared evenly between its frames), and an answer that took longer is
rejected after the call returns; a call is never interrupted and nothing is killed.
Backends with a wall-time option of their own (their record's ``time_limit_option``:
OSQP and Clarabel) also get the limit, so they stop near it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..backends import BackendInfo, FrameSolver, SolverSpec, known_backends, make_solver
from ..backends.base import Answers
from ..errors import MskqpError
from ..problem.base import Problem
from .certify import Checks, Tolerances, certify
from .sequence import SequenceSolver


def _record(solver: FrameSolver) -> BackendInfo:
    """The capabilities of a solver: its backend's record, or, for a solver of the caller's
    own that no record describes, none of the restrictions a record can state."""
    return known_backends().get(solver.backend) or BackendInfo(
        solver.backend, package="", distribution="", extra=None, profiles={})


def label(solver: FrameSolver) -> str:
    """``backend/path:profile`` of a frame solver."""
    return str(SolverSpec(solver.backend, solver.path, solver.profile))


@dataclass(frozen=True)
class Attempt:
    """A backend's answer that was not accepted, and why; ``seconds`` of wall time."""

    solver: str
    reason: str
    seconds: float

    def __str__(self) -> str:
        return f"{self.solver}: {self.reason}"


@dataclass
class ChainRun:
    """What the chain did with every frame: the checks of the answer each frame kept (the
    accepted one, or the last backend's), and per frame the backend that gave it
    (``solver``), its primal answer ``x`` (F, n, NaN where none), ``status``,
    ``iterations``, ``seconds`` and the earlier attempts ``rejected``."""

    checks: Checks
    x: np.ndarray
    solver: list[str]
    status: list[str]
    iterations: np.ndarray
    seconds: np.ndarray
    rejected: dict[int, tuple[Attempt, ...]]


class SolverChain:
    """A primary backend and its fallbacks, with an optional per-frame time limit (s)."""

    def __init__(self, solvers: Sequence[FrameSolver], time_limit: float | None = None):
        if not solvers:
            raise MskqpError("the solver chain is empty")
        if time_limit is not None and not (isinstance(time_limit, (int, float))
                                           and math.isfinite(time_limit) and time_limit > 0):
            raise MskqpError(f"time limit must be a positive number of seconds, got {time_limit!r}")
        self.solvers = list(solvers)
        self.labels = [label(s) for s in self.solvers]
        self.time_limit = None if time_limit is None else float(time_limit)
        if self.time_limit is not None:
            for s in self.solvers:
                option = _record(s).time_limit_option
                if option is not None:
                    s.options.setdefault(option, self.time_limit)

    @classmethod
    def of(cls, solver: str | FrameSolver, fallback: Sequence[str | FrameSolver] = (),
           time_limit: float | None = None) -> "SolverChain":
        """A chain from solver specifications (``backend[/path][:profile]``) or solvers."""
        return cls([make_solver(s) if isinstance(s, str) else s for s in (solver, *fallback)],
                   time_limit)

    def check_form(self, form: str) -> None:
        """Refuse a form some backend of the chain does not solve (its record's ``forms``)."""
        for name, s in zip(self.labels, self.solvers):
            forms = _record(s).forms
            if form not in forms:
                raise MskqpError(f"solver '{name}' solves the {' and '.join(forms)} form only; "
                                 f"use form '{forms[0]}' or a QP backend such as proxqp:tight "
                                 f"for the {form} form")

    def check_inequalities(self, objective: str) -> None:
        """Refuse an objective with inequality rows (``objective`` names it) if a backend of
        the chain cannot take them on its path (its record's ``inequalities``)."""
        takes = [name for name, info in known_backends().items() if info.inequalities]
        for name, s in zip(self.labels, self.solvers):
            if s.path not in _record(s).inequalities:
                raise MskqpError(f"solver '{name}' cannot take the inequality rows objective "
                                 f"'{objective}' needs; use a backend that takes them: "
                                 f"{', '.join(takes)} (e.g. --solver clarabel/native:tight)")

    def solve(self, problem: Problem, form: str, tol: Tolerances) -> ChainRun:
        """Every frame of ``problem`` in ``form`` down the chain (see the module docstring);
        an objective that is not quadratic through each backend as a sequence of QPs
        (:mod:`.sequence`)."""
        batch = problem.batch(form)
        solvers = self.solvers if problem.objective.quadratic else [
            SequenceSolver(s, problem) for s in self.solvers]
        F = batch.frames
        todo = np.arange(F)
        warm = None  # accepted answers, the warm starts of the retries
        run = None
        for i, (name, solver) in enumerate(zip(self.labels, solvers)):
            answers = solver.solve_batch(batch, todo, warm)
            checks = certify(problem, form, answers, tol)
            if self.time_limit is not None:
                for k in map(int, todo[answers.seconds[todo] > self.time_limit]):
                    checks.failures.setdefault(k, []).append(
                        f"time limit: {answers.seconds[k]:.3g} s > {self.time_limit:g} s")
            if run is None:
                run = ChainRun(checks, answers.x, [name] * F, answers.status,
                               answers.iterations, answers.seconds, {})
            else:
                self._take(run, todo, name, answers, checks)
            rejected = ~checks.ok[todo]
            failed, accepted = todo[rejected], todo[~rejected]
            if i + 1 == len(self.solvers) or not len(failed):
                break
            if warm is None:
                warm = np.full((F, batch.n), np.nan)
            warm[accepted] = answers.x[accepted]
            for k in map(int, failed):
                run.rejected[k] = (*run.rejected.get(k, ()),
                                   Attempt(name, "; ".join(checks.failures[k]),
                                           float(answers.seconds[k])))
            todo = failed
        return run

    @staticmethod
    def _take(run: ChainRun, frames: np.ndarray, name: str, answers: Answers,
              checks: Checks) -> None:
        """Record a later backend's answers to ``frames`` as the frames' current ones."""
        run.checks.take(frames, checks)
        run.x[frames] = answers.x[frames]
        run.iterations[frames], run.seconds[frames] = answers.iterations[frames], \
            answers.seconds[frames]
        for k in map(int, frames):
            run.solver[k], run.status[k] = name, answers.status[k]
