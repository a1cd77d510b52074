"""What the solver chain, certification, the Result and the report ask of a problem.

A static-optimization problem poses one QP per frame over the variables
x = [a; r; t]: the activations a (``nm``, the objective's variables), then the variables
of actuators the problem adds (``nr``: mskqp's reserves, an OpenSim model's other
actuators), then an objective's epigraph variables (``ne``). Two sources pose one:
mskqp's own multibody formulations (:class:`~.static_optimization.StaticOptimization`,
full or reduced form) and OpenSim models (:class:`mskqp.osim.problem.OsimProblem`,
reduced form only). :class:`Problem` is what they share; the pipeline and the report
ask a problem for nothing else:

- ``form`` (the form it is solved in) and ``forms`` (those it poses);
- ``nm``, ``nr``, ``ne``; ``objective`` (:class:`~.objectives.Objective`) and ``muscles``
  (the :class:`~mskqp.muscles.hill.MuscleState` its objective and the report read);
- ``t`` (F,) s and ``mtu_names``, the frames and the activations' names;
- :meth:`batch` (the QPs of every frame), :meth:`unpack` and :meth:`reserve_moments`
  (answers read back), :meth:`multipliers_of`, ``star`` and :meth:`terms` (the full
  form's multipliers and equations, for certification and the report, whose residuals
  :meth:`eom_residuals` gives);
- ``activation_bounds`` (what the bounds check holds a to), and for the diagnosis of an
  infeasible frame the reduced rows ``X_star`` a = ``y_star`` with ``balance_rows``, the
  (coordinate, joint) of each row;
- :meth:`gradient`, :meth:`reduced_answer` and :meth:`exact_optimum`, which certification
  asks for and which this base class implements from :meth:`batch` and ``objective``.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..qp.exact import exact_solve
from ..qp.problem import QPBatch, QPSolution
from ..qp.separable import active_set_solve
from .objectives import Objective
from .terms import Block


def stack_blocks(blocks: Sequence[Block], b: np.ndarray) -> QPBatch:
    """The QPs of every frame from the variable blocks in order, with equality right-hand
    sides ``b`` (F, me) and, when a block has inequality columns, rows G x ≤ 0."""
    frames = b.shape[0]

    def stack(name: str) -> np.ndarray:  # C order: the batched solves read rows
        parts = [getattr(x, name) for x in blocks]
        return np.ascontiguousarray(parts[0] if len(parts) == 1 else
                                    np.concatenate(parts, axis=-1))

    G = h = None
    rows = next((x.inequalities.shape[1] for x in blocks if x.inequalities is not None), 0)
    if rows:
        G = np.ascontiguousarray(np.concatenate(
            [x.inequalities if x.inequalities is not None
             else np.zeros((frames, rows, x.size)) for x in blocks], axis=-1))
        h = np.zeros((frames, rows))
    return QPBatch(stack("p"), stack("q"), stack("columns"), b, stack("lb"), stack("ub"), G, h)


class Problem:
    """The static-optimization problem of every frame (module docstring): the attributes a
    problem source sets and the methods it defines, and those every problem shares."""

    form: str
    forms: tuple[str, ...]
    nm: int
    ne: int
    objective: Objective
    star: np.ndarray
    lambda_star: str
    # what the bounds check holds the activations to: scalars or (nm,) arrays
    activation_bounds: tuple[float | np.ndarray, float | np.ndarray]

    @property
    def nr(self) -> int:
        raise NotImplementedError

    def batch(self, form: str | None = None) -> QPBatch:
        raise NotImplementedError

    def eom_residuals(self, frames: np.ndarray, a: np.ndarray, lam: np.ndarray,
                      tau: np.ndarray) -> np.ndarray:
        """(len(frames),) each frame's residual of its equations of motion (:meth:`terms`;
        N, N·m on rotational rows) at the activations, multipliers and actuator values
        a, λ, τ of those frames (one row per frame)."""
        return np.array([self.terms(int(k)).eom_residual(a[i], lam[i], tau[i])
                         for i, k in enumerate(frames)], dtype=float)

    def gradient(self, x: np.ndarray, form: str, rows: slice | np.ndarray = slice(None)
                 ) -> np.ndarray:
        """∇ of the objective the problem poses (that of the QP, or the true objective of a
        sequence of QPs) at answers x (F', n) to the frames ``rows`` of :meth:`batch`."""
        Q = self.batch(form)
        g = Q.p[rows] * x + Q.q[rows]
        if not self.objective.quadratic:
            g[:, :self.nm] = self.objective.gradient(x[:, :self.nm])
        return g

    def reduced_answer(self, x: np.ndarray, form: str) -> np.ndarray:
        """The reduced-form variables [a; u; t] (F', n_reduced) of answers x to ``form``."""
        if form == "reduced":
            return x
        return np.concatenate([x[:, :self.nm], x[:, x.shape[1] - self.nr - self.ne:]], axis=1)

    def exact_optimum(self, k: int, guess: np.ndarray) -> QPSolution:
        """The exact optimum of frame k's reduced problem, found from the active set the
        reduced answer ``guess`` suggests and verified by the KKT conditions of the
        objective posed (:mod:`mskqp.qp.exact` for a QP with bounds and equalities only,
        :mod:`mskqp.qp.separable` otherwise)."""
        qp = self.batch("reduced").frame(k)
        if self.objective.quadratic and qp.G is None:
            return exact_solve(qp, guess=guess)
        p, q, nm = np.diag(qp.P), qp.q, self.nm
        if self.objective.quadratic:
            return active_set_solve(qp, lambda x: p * x + q, lambda x: p, guess)
        objective = self.objective

        def gradient(x: np.ndarray) -> np.ndarray:
            g = p * x + q
            g[:nm] = objective.gradient(x[:nm])
            return g

        def curvature(x: np.ndarray) -> np.ndarray:
            h = p.copy()
            h[:nm] = objective.curvature(x[:nm])
            return h

        interior = np.zeros(qp.n, dtype=bool)
        interior[:nm] = objective.P < 2.0  # a^P's curvature is infinite at a = 0
        return active_set_solve(qp, gradient, curvature, guess, interior)
