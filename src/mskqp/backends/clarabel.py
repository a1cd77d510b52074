"""Clarabel (interior point): option check and native path.

Clarabel has no warm start; its native path saves the setup: the solver is built
once and later frames are data updates (``update`` of P, q, A, b). Constraints are
A x + s = h with s in cones: the equalities (zero cone), then the QP's rows G x ≤ h,
x ≤ ub and -x ≤ -lb (nonnegative cone), for finite bounds only. Clarabel refuses
data updates once its presolve has removed rows, which it does for any infinite bound row, so free
multipliers get no row at all. Duals: P x + q + Mᵀ z = 0 with z ≥ 0 on the cone,
so y = z_eq and z_box = z_ub - z_lb.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..qp.problem import QP, QPSolution
from .base import CHECKS, NATIVE, installed, set_attributes
from .native import NativeSolver, Pattern

NAME = "clarabel"


def settings(options: dict[str, Any]) -> Any:
    """Clarabel settings with ``options`` applied (unknown names and bad values raise)."""
    import clarabel

    s = clarabel.DefaultSettings()
    s.verbose = False
    set_attributes(s, options)
    return s


def check(path: str, options: dict[str, Any]) -> None:
    settings(options)  # qpsolvers sets the same attributes on the same object


class ClarabelNative(NativeSolver):
    _P = _M = None

    def _rows(self, qp: QP) -> tuple[np.ndarray, np.ndarray]:
        G, h = qp.box_inequalities(self._up, self._low)
        return np.vstack([qp.A, G]), np.concatenate([qp.b, h])

    def setup(self, qp: QP) -> None:
        import clarabel

        self._up, self._low = qp.bound_rows()
        M, h = self._rows(qp)
        P = np.triu(qp.P)
        self._P, self._M = Pattern(P, self._P), Pattern(M, self._M)
        sizes = ((clarabel.ZeroConeT, qp.A.shape[0]),
                 (clarabel.NonnegativeConeT, qp.inequalities + len(self._up) + len(self._low)))
        self._solver = clarabel.DefaultSolver(self._P.matrix(P), qp.q, self._M.matrix(M), h,
                                              [cone(k) for cone, k in sizes if k],
                                              settings(self.options))
        self._updatable = self._solver.is_data_update_allowed()

    def update(self, qp: QP) -> None:
        M, h = self._rows(qp)
        P = np.triu(qp.P)
        # not updatable: presolve or chordal decomposition changed the rows
        if not (self._updatable and self._P.covers(P) and self._M.covers(M)):
            self.rebuild(qp)
            return
        self._solver.update(P=self._P.data(P), q=qp.q, A=self._M.data(M), b=h)

    def run(self, qp: QP) -> QPSolution:
        import clarabel

        sol = self._solver.solve()
        z = np.asarray(sol.z)
        me, mi, nu = qp.A.shape[0], qp.inequalities, len(self._up)
        bounds = z[me + mi:]
        z_box = qp.box_duals(self._up, self._low, bounds[:nu], bounds[nu:])
        return QPSolution(np.asarray(sol.x), z[:me].copy(), z_box,
                          sol.status == clarabel.SolverStatus.Solved,
                          str(sol.status).rsplit(".", 1)[-1], int(sol.iterations),
                          z=z[me:me + mi].copy() if mi else None)


CHECKS[NAME] = check
if installed("clarabel"):
    NATIVE[NAME] = ClarabelNative
