"""mskqp's exact active-set solve (:mod:`mskqp.qp.batch`) as a backend.

It solves QPs with a diagonal, positive Hessian and bounds and equalities only:
the reduced form of every frame. :meth:`ExactSolver.solve_frames` takes all frames
at once (how :func:`mskqp.solve` runs it); :meth:`ExactSolver.solve` takes one
frame, so that the bench and the fallback chain can use it like any backend.
Its one option is ``max_iter``, the Newton steps allowed per frame.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from ..qp.batch import FrameQPs, FrameSolutions, solve_frames
from ..qp.problem import QP, QPSolution
from .base import CHECKS, NATIVE, ProfiledSolver, check_names

NAME = "exact"


def check(path: str, options: dict[str, Any]) -> None:
    check_names(options, ("max_iter",))
    if "max_iter" in options and not (isinstance(options["max_iter"], int)
                                      and options["max_iter"] > 0):
        raise ValueError(f"option 'max_iter' = {options['max_iter']!r}: a positive integer")


class ExactSolver(ProfiledSolver):
    path = "native"

    def solve_frames(self, Q: FrameQPs) -> FrameSolutions:
        return solve_frames(Q, **self.options)

    def solve(self, qp: QP, x0: np.ndarray | None = None) -> QPSolution:
        start = time.perf_counter()
        p = np.diag(qp.P)
        if not (np.array_equal(qp.P, np.diag(p)) and np.all(p > 0)):
            return QPSolution(None, None, None, False, "not a reduced-form QP: the exact "
                              "backend needs a diagonal, positive Hessian", 0,
                              time.perf_counter() - start)
        sol = self.solve_frames(FrameQPs(p[None], qp.q[None], qp.A[None], qp.b[None],
                                         qp.lb[None], qp.ub[None]))
        found = bool(sol.converged[0])
        return QPSolution(sol.x[0] if found else None, sol.mu[0] if found else None,
                          sol.z[0] if found else None, found,
                          "optimal (KKT verified)" if found else "active set not found",
                          int(sol.iterations[0]), time.perf_counter() - start)


CHECKS[NAME] = check
NATIVE[NAME] = ExactSolver
