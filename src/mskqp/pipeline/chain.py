"""Frame after frame through a chain of backends; only certified answers are kept.

Each frame goes to the first backend of the chain. Its answer is accepted only when
certified (:mod:`mskqp.qp.certify`). Otherwise the next backend gets the same frame:
when the backend raised, returned no finite vector (or vectors of the wrong size),
failed a check (a wrong claim of success included), or took longer than the time
limit. A frame that no backend solves is reported failed with every attempt's
reason (the last backend's checks, and the earlier ones as rejected attempts), and
its values are NaN. Only certified solutions warm-start the next frame.

A backend that solves every frame at once (``solve_frames``, the exact backend on
the reduced form) gets them all in one call (:meth:`SolverChain.solve_batch`); the
frames it fails then go, one by one, to the rest of the chain, and its time is
shared evenly between the frames.

Time limit: each backend call is timed here (wall time) and an answer that took
longer is rejected after the call returns; a call is never interrupted and nothing
is killed. Backends with a wall-time option of their own (OSQP and Clarabel:
``time_limit``, s) also get the limit, so they stop near it; ProxQP has none (its
profiles' ``max_iter`` bounds it).
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..backends import FrameSolver, SolverSpec, make_solver
from ..errors import MskqpError
from ..problem.static_optimization import StaticOptimization
from ..qp.batch import FrameSolutions
from .certify import FrameCheck, FrameChecks, Tolerances, certify_frame, certify_frames
from ..qp.problem import QP, QPSolution

OWN_TIME_LIMIT = {"osqp": "time_limit", "clarabel": "time_limit"}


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
class FrameOutcome:
    """One frame: the accepted answer, or the last one tried when every backend failed."""

    a: np.ndarray | None
    lam: np.ndarray | None
    tau: np.ndarray | None
    x: np.ndarray | None
    solution: QPSolution
    check: FrameCheck
    solver: str
    seconds: float
    rejected: tuple[Attempt, ...]


@dataclass
class BatchOutcome:
    """Every frame from one batched call: the backend's answers and their checks as
    columns, with the frames the rest of the chain re-solved in ``retried``."""

    solver: str
    solution: FrameSolutions
    checks: FrameChecks
    seconds: float  # per frame: the call's wall time shared evenly
    retried: dict[int, FrameOutcome]
    nm: int  # activations lead each x

    def outcome(self, k: int) -> FrameOutcome:
        """Frame k as a :class:`FrameOutcome` (a retried frame's own outcome)."""
        if k in self.retried:
            return self.retried[k]
        sol, check = self.solution, self.checks.frame(k)
        x = sol.x[k] if np.all(np.isfinite(sol.x[k])) else None
        status = "optimal (KKT verified)" if sol.converged[k] else "active set not found"
        return FrameOutcome(None if x is None else x[:self.nm], None, None, x,
                            QPSolution(x, sol.mu[k], sol.z[k], bool(sol.converged[k]), status,
                                       int(sol.iterations[k]), self.seconds),
                            check, self.solver, self.seconds, ())


def _one_line(exc: BaseException, limit: int = 200) -> str:
    text = " ".join(f"{type(exc).__name__}: {exc}".split())
    return text if len(text) <= limit else text[:limit - 1] + "…"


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
                option = OWN_TIME_LIMIT.get(s.backend)
                if option is not None:
                    s.options.setdefault(option, self.time_limit)

    @classmethod
    def of(cls, solver: str | FrameSolver, fallback: Sequence[str | FrameSolver] = (),
           time_limit: float | None = None) -> "SolverChain":
        """A chain from solver specifications (``backend[/path][:profile]``) or solvers."""
        return cls([make_solver(s) if isinstance(s, str) else s for s in (solver, *fallback)],
                   time_limit)

    def batches(self, so: StaticOptimization) -> bool:
        """Whether the primary backend takes every frame of ``so`` at once."""
        return so.form == "reduced" and hasattr(self.solvers[0], "solve_frames")

    def solve_all(self, so: StaticOptimization, tol: Tolerances) -> list[FrameOutcome]:
        """Every frame of ``so`` in order, each warm-started from the last certified answer."""
        outcomes, x0 = [], None
        for k in range(so.frames):
            outcomes.append(self.solve(so, k, x0, tol))
            if outcomes[-1].check.ok:
                x0 = outcomes[-1].x  # only certified answers warm-start the next frame
        return outcomes

    def solve_batch(self, so: StaticOptimization, tol: Tolerances) -> "BatchOutcome":
        """Every frame of ``so`` at once by the primary backend (see :meth:`batches`); the
        frames it fails go one by one to the rest of the chain."""
        Q = so.reduced_frames()
        start = time.perf_counter()
        sol = self.solvers[0].solve_frames(Q)
        seconds = (time.perf_counter() - start) / so.frames
        checks = certify_frames(Q, sol, so.nm, tol)
        if self.time_limit is not None and seconds > self.time_limit:
            for k in range(so.frames):
                checks.failures.setdefault(k, []).append(
                    f"time limit: {seconds:.3g} s > {self.time_limit:g} s")
        retried: dict[int, FrameOutcome] = {}
        if len(self.solvers) > 1:
            rest = SolverChain(self.solvers[1:], self.time_limit)
            for k, reasons in checks.failures.items():
                retry = rest.solve(so, k, None, tol)
                retry.rejected = (Attempt(self.labels[0], "; ".join(reasons), seconds),
                                  *retry.rejected)
                retried[k] = retry
        return BatchOutcome(self.labels[0], sol, checks, seconds, retried, so.nm)

    def solve(self, so: StaticOptimization, k: int, x0: np.ndarray | None,
              tol: Tolerances) -> FrameOutcome:
        """Frame k of ``so``, warm-started from ``x0``."""
        qp = so.build(k)
        rejected: list[Attempt] = []
        last: FrameOutcome | None = None
        for name, solver in zip(self.labels, self.solvers):
            start = time.perf_counter()
            try:
                sol = solver.solve(qp, x0)
            except Exception as exc:  # noqa: BLE001 - any backend fault sends the frame on
                rejected.append(Attempt(name, f"raised {_one_line(exc)}",
                                        time.perf_counter() - start))
                last = None
                continue
            seconds = time.perf_counter() - start
            outcome = self._judge(so, k, qp, sol, tol, name, seconds)
            if outcome.check.ok:
                outcome.rejected = tuple(rejected)
                return outcome
            rejected.append(Attempt(name, "; ".join(outcome.check.failures), seconds))
            last = outcome
        if last is None:  # the last backend raised
            reason = rejected[-1].reason
            check = FrameCheck.failed(False, [reason])
            last = FrameOutcome(None, None, None, None,
                                QPSolution(None, None, None, False, reason.split(":")[0]),
                                check, rejected[-1].solver, rejected[-1].seconds, ())
        last.rejected = tuple(rejected[:-1])
        return last

    def _judge(self, so: StaticOptimization, k: int, qp: QP, sol: QPSolution, tol: Tolerances,
               name: str, seconds: float) -> FrameOutcome:
        a, lam, check = certify_frame(so, k, qp, sol, tol)
        x = None if a is None else np.asarray(sol.x, dtype=float)
        tau = so.reserve_moments(x) if so.nr and x is not None else None
        if self.time_limit is not None and seconds > self.time_limit:
            check.failures.append(f"time limit: {seconds:.3g} s > {self.time_limit:g} s")
        return FrameOutcome(a, lam, tau, x, sol, check, name, seconds, ())
