"""mskqp's exact active-set solve (:mod:`mskqp.qp.dual_newton`) as a backend.

It solves QPs with a diagonal, positive Hessian and bounds and equalities only: the
reduced form of every frame, all frames of a batch in one call (the batched warm
start: a frame first tries its solved neighbour's multipliers). Its answers are the
exact optimum of their active set, verified by the KKT conditions, which
certification then bounds a posteriori. Its one option is ``max_iter``, the Newton
steps allowed per frame.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from ..qp.dual_newton import solve_frames
from ..qp.problem import QPBatch
from .base import CHECKS, NATIVE, Answers, ProfiledSolver, check_names

NAME = "exact"


def check(path: str, options: dict[str, Any]) -> None:
    check_names(options, ("max_iter",))
    if "max_iter" in options and not (isinstance(options["max_iter"], int)
                                      and options["max_iter"] > 0):
        raise ValueError(f"option 'max_iter' = {options['max_iter']!r}: a positive integer")


class ExactSolver(ProfiledSolver):
    path = "native"

    def solve_batch(self, batch: QPBatch, frames: np.ndarray,
                    warm: np.ndarray | None = None) -> Answers:
        """The frames ``frames`` of ``batch`` at once; ``warm`` is not needed (each frame
        starts from its solved neighbours). The call's time is shared evenly."""
        idx = np.asarray(frames, dtype=int)
        # its kind of QP: a positive curvature on every variable that can move, no rows G x ≤ h
        if batch.G is not None or np.any((batch.p[idx] <= 0) & ~batch.pinned[idx]):
            answers = Answers.empty(batch, idx, verified=True)
            for k in idx:
                answers.fail(int(k), "not a reduced-form QP: the exact backend needs a "
                             "diagonal, positive Hessian and no inequality rows", 0.0)
            return answers
        every = len(idx) == batch.frames  # (frames are sorted) then no copies of the batch
        start = time.perf_counter()
        sol = solve_frames(batch if every else batch.take(idx), **self.options)
        seconds = (time.perf_counter() - start) / max(len(idx), 1)
        status = ("active set not found", "optimal (KKT verified)")
        if every:
            return Answers(idx, sol.x, sol.mu, np.zeros((len(idx), 0)), sol.z,
                           sol.converged.copy(), [status[c] for c in sol.converged.tolist()],
                           sol.iterations, np.full(len(idx), seconds), verified=True)
        answers = Answers.empty(batch, idx, verified=True)
        answers.x[idx], answers.y[idx], answers.z_box[idx] = sol.x, sol.mu, sol.z
        answers.found[idx], answers.iterations[idx] = sol.converged, sol.iterations
        answers.seconds[idx] = seconds
        for k, converged in zip(idx.tolist(), sol.converged.tolist()):
            answers.status[k] = status[converged]
        return answers


CHECKS[NAME] = check
NATIVE[NAME] = ExactSolver
