"""ProxQP (proxsuite, proximal augmented Lagrangian): option check and native path.

Native path: a dense ``proxqp.dense.QP`` with box constraints (infinite bounds for
free multipliers) and a diagonal Hessian type when P is diagonal (unreachable
through qpsolvers), ``init`` on the first frame, then ``update`` and ``solve``.
Initial guess ``COLD_START_WITH_PREVIOUS_RESULT``: each solve starts from the
previous x, y, z with fresh proximal parameters. ``WARM_START_WITH_PREVIOUS_RESULT``
is not used: in proxsuite 0.8 it returned "solved" after one iteration with x off
by up to 5e-2 on 4-17 % of such frames, and segfaults when ``update`` precedes the
first ``solve``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..qp.problem import QP, QPSolution
from .base import CHECKS, NATIVE, installed, probe, set_attributes
from .native import NativeSolver

NAME = "proxqp"


def check(path: str, options: dict[str, Any]) -> None:
    from proxsuite import proxqp

    if path == "native":
        set_attributes(proxqp.dense.QP(1, 0, 0).settings, options)
    else:  # qpsolvers hands options to proxqp.dense.solve as keywords
        probe(options, lambda o: proxqp.dense.solve(np.eye(1), np.zeros(1), None, None, None,
                                                    None, None, **o))


def _diagonal(P: np.ndarray) -> bool:
    return not np.any(P - np.diag(np.diagonal(P)))


class ProxqpNative(NativeSolver):
    def structure(self, qp: QP) -> tuple:
        return super().structure(qp) + (_diagonal(qp.P),)

    def setup(self, qp: QP) -> None:
        from proxsuite import proxqp

        dense = proxqp.dense
        hessian = dense.HessianType.Diagonal if _diagonal(qp.P) else dense.HessianType.Dense
        self._qp = dense.QP(qp.n, qp.A.shape[0], 0, True, hessian)
        set_attributes(self._qp.settings, self.options)
        self._qp.settings.initial_guess = proxqp.InitialGuess.COLD_START_WITH_PREVIOUS_RESULT
        self._qp.init(qp.P, qp.q, qp.A, qp.b, None, None, None, qp.lb, qp.ub)

    def update(self, qp: QP) -> None:
        self._qp.update(qp.P, qp.q, qp.A, qp.b, None, None, None, qp.lb, qp.ub)

    def run(self, qp: QP) -> QPSolution:
        from proxsuite import proxqp

        self._qp.solve()
        r = self._qp.results
        return QPSolution(np.array(r.x), np.array(r.y), np.array(r.z),
                          r.info.status == proxqp.QPSolverOutput.PROXQP_SOLVED,
                          str(r.info.status).rsplit(".", 1)[-1], int(r.info.iter))


CHECKS[NAME] = check
if installed("proxsuite"):
    NATIVE[NAME] = ProxqpNative
