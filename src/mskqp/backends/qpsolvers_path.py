"""The qpsolvers path: every call hands the whole problem to ``qpsolvers.solve_problem``.

Finite bounds become inequality rows after the QP's own rows G x ≤ h, so no backend
ever sees an infinite bound (Clarabel's presolve and quadprog both dislike them);
their duals are mapped back to ``z_box`` (and ``z``). ``solve_time`` covers the whole
call, these rows and qpsolvers' own conversions included; a backend that raises fails
that frame.
"""

from __future__ import annotations

import time
import warnings
from typing import Any

import numpy as np

from ..qp.problem import QP, QPSolution
from .base import PATHS, BackendInfo, Profile, ProfiledSolver, failed


class QpsolversSolver(ProfiledSolver):
    path = "qpsolvers"

    def __init__(self, info: BackendInfo, profile: Profile):
        import qpsolvers

        super().__init__(info, profile)
        self._qpsolvers = qpsolvers
        self._name = info.qpsolvers_name
        if self._name not in qpsolvers.available_solvers:
            raise RuntimeError(f"qpsolvers does not see '{self._name}' here")

    def solve(self, qp: QP, x0: np.ndarray | None = None) -> QPSolution:
        start = time.perf_counter()
        up, low = qp.bound_rows()
        G, h = qp.box_inequalities(up, low)
        problem = self._qpsolvers.Problem(qp.P, qp.q, G, h, qp.A, qp.b)
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # status is read from the solution, not warnings
                sol = self._qpsolvers.solve_problem(problem, self._name, initvals=x0,
                                                    **self.options)
        except Exception as exc:  # noqa: BLE001
            # e.g. quadprog's singular Hessian: this frame fails, the next ones go on
            return failed(exc, time.perf_counter() - start)
        elapsed = time.perf_counter() - start
        z_box = z = None
        mi = qp.inequalities
        if sol.z is not None and len(sol.z) == mi + len(up) + len(low):
            z = np.asarray(sol.z[:mi], dtype=float) if mi else None
            z_box = qp.box_duals(up, low, sol.z[mi:mi + len(up)], sol.z[mi + len(up):])
        x = None if sol.x is None else np.asarray(sol.x, dtype=float)
        y = None if sol.y is None else np.asarray(sol.y, dtype=float)
        info = sol.extras.get("info") if isinstance(sol.extras, dict) else None
        return QPSolution(
            x=x, y=y, z_box=z_box, found=bool(sol.found),
            status=_status(sol), iterations=_iterations(sol, info), solve_time=elapsed, z=z,
        )


def _status(sol: Any) -> str:
    extras = sol.extras if isinstance(sol.extras, dict) else {}
    for key in ("status",):
        if key in extras:
            return str(extras[key])
    # each solver's own info object names its status differently
    for attr in ("status", "status_val"):
        value = getattr(extras.get("info"), attr, None)
        if value is not None:
            return str(value)
    return "found" if sol.found else "not found"


def _iterations(sol: Any, info: Any) -> int:
    for attr in ("iter", "iterations", "iter_ext"):
        value = getattr(info, attr, None)
        if value is not None:
            return int(value)
    extras = sol.extras if isinstance(sol.extras, dict) else {}
    for key in ("iterations", "iter"):
        if key in extras:  # quadprog gives an array (iterations, constraints dropped)
            return int(np.asarray(extras[key]).flat[0])
    return -1


PATHS["qpsolvers"] = QpsolversSolver
