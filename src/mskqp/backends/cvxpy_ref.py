"""The independent reference: each frame's QP stated in cvxpy, solved by a named solver.

The problem is built once with cvxpy parameters (P = FᵀF, q, A, b and the finite
bounds), so later frames only set parameter values; cvxpy compiles it once. The
solver is named in the profile (``solver = "CLARABEL"``), never left to cvxpy's
default choice (OSQP here, at loose tolerances); the other options are that
solver's own. Duals: cvxpy's equality dual ν gives P x + q + Aᵀ ν + ... = 0 (y = ν);
the duals μ ≥ 0 of x ≤ ub and x ≥ lb give z_box = μ_ub - μ_lb.
"""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np

from ..qp.problem import QP, QPSolution
from .base import CHECKS, NATIVE, installed, probe
from .native import NativeSolver

NAME = "cvxpy"


def _split(options: dict[str, Any]) -> tuple[str, dict[str, Any]]:
    if "solver" not in options:
        raise ValueError("the cvxpy reference needs option 'solver' (e.g. \"CLARABEL\")")
    rest = dict(options)
    return str(rest.pop("solver")), rest


def check(path: str, options: dict[str, Any]) -> None:
    import cvxpy as cp

    solver, rest = _split(options)
    if solver not in cp.installed_solvers():
        raise ValueError(f"cvxpy solver '{solver}' is not installed; installed: "
                         f"{', '.join(cp.installed_solvers())}")
    x = cp.Variable(1)
    problem = cp.Problem(cp.Minimize(cp.sum_squares(x)), [x >= 1])
    try:
        probe(rest, lambda o: problem.solve(solver=solver, **o))
    except cp.error.SolverError as exc:
        raise ValueError(str(exc)) from None


def _factor(P: np.ndarray) -> np.ndarray:
    """F with FᵀF = P (P symmetric positive semidefinite)."""
    w, V = np.linalg.eigh(P)
    return np.sqrt(np.maximum(w, 0.0))[:, None] * V.T


class CvxpyReference(NativeSolver):
    def setup(self, qp: QP) -> None:
        import cvxpy as cp

        self._solver, self._kwargs = _split(self.options)
        n, me = qp.n, qp.A.shape[0]
        self._up, self._low = qp.bound_rows()
        self._x = x = cp.Variable(n)
        self._F, self._q = cp.Parameter((n, n)), cp.Parameter(n)
        self._A, self._b = cp.Parameter((me, n)), cp.Parameter(me)
        self._ub, self._lb = cp.Parameter(len(self._up)), cp.Parameter(len(self._low))
        self._eq = self._A @ x == self._b
        self._upper = x[self._up] <= self._ub
        self._lower = x[self._low] >= self._lb
        objective = cp.Minimize(0.5 * cp.sum_squares(self._F @ x) + self._q @ x)
        self._problem = cp.Problem(objective, [self._eq, self._upper, self._lower])
        self.update(qp)

    def update(self, qp: QP) -> None:
        self._F.value, self._q.value = _factor(qp.P), qp.q
        self._A.value, self._b.value = qp.A, qp.b
        self._ub.value, self._lb.value = qp.ub[self._up], qp.lb[self._low]

    def run(self, qp: QP) -> QPSolution:
        p = self._problem
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # "may be inaccurate": the status says so
            p.solve(solver=self._solver, **self._kwargs)
        if self._x.value is None:
            return QPSolution(None, None, None, False, str(p.status))
        z_box = qp.box_duals(self._up, self._low, self._upper.dual_value,
                             self._lower.dual_value)
        iterations = p.solver_stats.num_iters
        return QPSolution(np.array(self._x.value), np.array(self._eq.dual_value), z_box,
                          p.status == "optimal", f"{self._solver}: {p.status}",
                          -1 if iterations is None else int(iterations))


CHECKS[NAME] = check
if installed("cvxpy"):
    NATIVE[NAME] = CvxpyReference
