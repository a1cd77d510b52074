"""An objective that is not quadratic (Σ w a^P, P ≠ 1, 2), solved as a sequence of QPs.

Each step k poses, for every frame still running, the QP whose activation block is the
objective's second-order model at the current activations a_k (p = f''(a_k),
q = f'(a_k) − f''(a_k) a_k, :meth:`~mskqp.problem.objectives.ActivationObjective.model`;
the other blocks as the problem poses them), solved by the chosen backend through its
batch interface; the step from the current answer to the QP's answer is then searched
exactly along the line (the objective is convex along it, and every point between two
feasible answers is feasible: the constraints are linear). The first step's QP is the
problem's own batch (Σ w a²), so the sequence starts from a feasible answer.

A frame stops when the full step was taken and the model's gradient at the new answer
is the objective's own to :data:`MODEL_AGREEMENT` (relative: Σ w a^P with P = 8 has
gradients of 1e-25 at activations of 1e-4): the QP's KKT conditions, with its duals,
are then the true problem's to that accuracy. Certification judges the answer by
the true problem's KKT conditions (:mod:`.certify`), not by the last QP's.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..backends.base import Answers, FrameSolver
from ..problem.base import Problem
from ..qp.problem import QPBatch

MAX_QPS = 100  # QPs per frame at most
MODEL_AGREEMENT = 1e-12  # |∇f(x) − ∇model(x)|∞ / |∇f(x)|∞ at the QP's answer to stop
LINE_SEARCH_STEPS = 60  # bisections of the step length in [0, 1]


class SequenceSolver:
    """``inner`` (any frame solver) driven through the sequence of QPs of ``problem``'s
    objective; answers a batch of the problem (in either form) as a frame solver does."""

    def __init__(self, inner: FrameSolver, problem: Problem):
        self.inner, self.problem = inner, problem
        self.backend, self.path, self.profile = inner.backend, inner.path, inner.profile
        self.tolerance = inner.tolerance

    @property
    def options(self) -> dict[str, Any]:
        return self.inner.options

    def solve_batch(self, batch: QPBatch, frames: np.ndarray,
                    warm: np.ndarray | None = None) -> Answers:
        """The frames ``frames`` of ``batch`` (the problem's own, in one of its forms)."""
        objective, nm = self.problem.objective, self.problem.nm
        answers = self.inner.solve_batch(batch, frames, warm)
        out = Answers.empty(batch, answers.frames)
        out.problems.update(answers.problems)
        qps = np.zeros(batch.frames, dtype=int)
        qps[answers.frames] = 1
        x = answers.x.copy()  # the current answer of every frame
        iterations, seconds = answers.iterations.clip(0), answers.seconds.copy()
        running = answers.frames[[answers.usable(int(k)) and bool(answers.found[k])
                                  for k in answers.frames]]
        self._keep(out, answers, np.setdiff1d(answers.frames, running))
        p, q = batch.p.copy(), batch.q.copy()
        for _ in range(MAX_QPS):
            if not len(running):
                break
            p[running, :nm], q[running, :nm] = objective.model(x[running, :nm])
            model = QPBatch(p, q, batch.A, batch.b, batch.lb, batch.ub, batch.G, batch.h)
            step = self.inner.solve_batch(model, running, x)
            qps[running] += 1
            iterations[running] += step.iterations[running].clip(0)
            seconds[running] += step.seconds[running]
            ok = np.array([step.usable(int(k)) and bool(step.found[k]) for k in running],
                          dtype=bool)
            self._keep(out, step, running[~ok])
            out.problems.update({k: v for k, v in step.problems.items() if k in running[~ok]})
            running = running[ok]
            if not len(running):
                break
            new = step.x[running]
            d = new - x[running]
            s = self._line_search(batch, running, x[running], d)
            x[running] = x[running] + s[:, None] * d
            gradient = objective.gradient(new[:, :nm])
            agreement = np.abs(gradient - p[running, :nm] * new[:, :nm]
                               - q[running, :nm]).max(axis=1)
            done = (s == 1.0) & (agreement <= MODEL_AGREEMENT * np.abs(gradient).max(axis=1))
            finished = running[done]
            self._keep(out, step, finished)
            out.status = [f"{out.status[k]} (after {qps[k]} QPs)" if k in set(finished.tolist())
                          else out.status[k] for k in range(batch.frames)]
            running = running[~done]
        for k in map(int, running):  # out of QPs: the last answer, not claimed optimal
            out.x[k], out.found[k] = x[k], False
            out.status[k] = f"no convergence after {MAX_QPS} QPs"
        out.iterations[out.frames], out.seconds[out.frames] = (iterations[out.frames],
                                                               seconds[out.frames])
        return out

    @staticmethod
    def _keep(out: Answers, answers: Answers, frames: np.ndarray) -> None:
        """Take ``answers``' vectors, claim and status of ``frames`` as the final ones."""
        for name in ("x", "y", "z", "z_box"):
            getattr(out, name)[frames] = getattr(answers, name)[frames]
        out.found[frames] = answers.found[frames]
        for k in map(int, frames):
            out.status[k] = answers.status[k]

    def _line_search(self, batch: QPBatch, frames: np.ndarray, x: np.ndarray,
                     d: np.ndarray) -> np.ndarray:
        """The step s ∈ [0, 1] (per frame) minimising the objective along x + s d: 1 where
        its slope there is not positive (or where it does not fall at 0: d is rounding
        noise at the optimum), else the zero of the slope found by bisection."""
        objective, nm = self.problem.objective, self.problem.nm
        p, q = batch.p[frames], batch.q[frames]  # the blocks other than the activations

        def slope(s: np.ndarray) -> np.ndarray:
            y = x + s[:, None] * d
            rest = ((p[:, nm:] * y[:, nm:] + q[:, nm:]) * d[:, nm:]).sum(axis=1)
            return (objective.gradient(y[:, :nm]) * d[:, :nm]).sum(axis=1) + rest

        s = np.ones(len(frames))
        search = (slope(s) > 0.0) & (slope(np.zeros(len(frames))) < 0.0)
        low, high = np.zeros(int(search.sum())), np.ones(int(search.sum()))
        for _ in range(LINE_SEARCH_STEPS if search.any() else 0):
            mid = 0.5 * (low + high)
            trial = s.copy()
            trial[search] = mid
            rising = slope(trial)[search] > 0.0
            high, low = np.where(rising, mid, high), np.where(rising, low, mid)
        s[search] = low
        return s
