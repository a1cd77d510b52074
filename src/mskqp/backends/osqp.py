"""OSQP (operator splitting, ADMM): option check and native path.

Native path: ``setup`` once with the constraint rows [A; I_b] (I_b: one row per
variable with a finite bound, none for free multipliers), then per frame
``update`` of q, the bounds and the nonzero values of P and A in the setup's
pattern (rebuilt with a grown pattern if a new nonzero appears); OSQP starts each
solve from its previous primal and dual answer (``warm_starting``, on by default).
Duals: OSQP's y satisfies P x + q + Mᵀ y = 0, so its first rows are the equality
duals and the others z_box directly.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..qp.problem import QP, QPSolution
from .base import CHECKS, NATIVE, installed, probe
from .native import NativeSolver, Pattern

NAME = "osqp"


def check(path: str, options: dict[str, Any]) -> None:
    """OSQP's ``setup`` refuses unknown settings and bad values; both paths pass them there."""
    import osqp
    import scipy.sparse as sp

    one = sp.csc_matrix(np.eye(1))
    probe(options, lambda o: osqp.OSQP().setup(P=one, q=np.zeros(1), A=one, l=-np.ones(1),
                                               u=np.ones(1), verbose=False, **o))


class OsqpNative(NativeSolver):
    _P = _M = None

    def _rows(self, qp: QP) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        n = qp.n
        M = np.vstack([qp.A, np.eye(n)[self._bounded]])
        return M, np.concatenate([qp.b, qp.lb[self._bounded]]), np.concatenate(
            [qp.b, qp.ub[self._bounded]])

    def setup(self, qp: QP) -> None:
        import osqp

        self._bounded = qp.bounded
        M, low, up = self._rows(qp)
        P = np.triu(qp.P)
        self._P, self._M = Pattern(P, self._P), Pattern(M, self._M)
        self._solver = osqp.OSQP()
        self._solver.setup(P=self._P.matrix(P), q=qp.q, A=self._M.matrix(M), l=low, u=up,
                           verbose=False, **self.options)

    def update(self, qp: QP) -> None:
        M, low, up = self._rows(qp)
        P = np.triu(qp.P)
        if not (self._P.covers(P) and self._M.covers(M)):
            self.rebuild(qp)
            return
        self._solver.update(q=qp.q, l=low, u=up, Px=self._P.data(P), Ax=self._M.data(M))

    def run(self, qp: QP) -> QPSolution:
        import osqp

        res = self._solver.solve(raise_error=False)
        me = qp.A.shape[0]
        z = np.zeros(qp.n)
        z[self._bounded] = res.y[me:]
        return QPSolution(np.array(res.x), np.array(res.y[:me]), z,
                          res.info.status_val == osqp.SolverStatus.OSQP_SOLVED,
                          str(res.info.status), int(res.info.iter))


CHECKS[NAME] = check
if installed("osqp"):
    NATIVE[NAME] = OsqpNative
