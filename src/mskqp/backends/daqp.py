"""DAQP (dual active set): option check and native path.

Native path: one ``daqp.Model`` set up on the first frame with simple bounds on
every variable (±1e30, DAQP's infinity, for free multipliers) and the equalities
as constraints of sense 5; later frames are ``update``s that keep the previous
working set, DAQP's warm start. The full form's zero Hessian block on the
multipliers is handled by DAQP's automatic proximal regularisation (``eps_prox``
< 0, its default). Duals: H x + f + [I; A]ᵀ λ = 0, so λ = [z_box; y].
DAQP ignores unknown settings; names are checked against its own list.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..qp.problem import QP, QPSolution
from .base import CHECKS, NATIVE, check_names, installed
from .native import NativeSolver

NAME = "daqp"
INFINITY = 1e30  # what DAQP treats as no bound
EQUALITY = 5  # DAQP's sense flag of an equality row


def check(path: str, options: dict[str, Any]) -> None:
    import daqp

    check_names(options, daqp.Model().settings)


def _bounds(qp: QP) -> tuple[np.ndarray, np.ndarray]:
    return (np.concatenate([np.minimum(qp.ub, INFINITY), qp.b]),
            np.concatenate([np.maximum(qp.lb, -INFINITY), qp.b]))


class DaqpNative(NativeSolver):
    def setup(self, qp: QP) -> None:
        import daqp

        self._model = daqp.Model()
        self._model.settings = self.options
        upper, lower = _bounds(qp)
        sense = np.concatenate([np.zeros(qp.n), np.full(qp.A.shape[0], EQUALITY)]).astype(np.intc)
        flag, _ = self._model.setup(qp.P, qp.q, qp.A, upper, lower, sense)
        if flag < 0:
            raise RuntimeError(f"DAQP setup failed with exit flag {flag}")

    def update(self, qp: QP) -> None:
        upper, lower = _bounds(qp)
        flag = self._model.update(H=qp.P, f=qp.q, A=qp.A, bupper=upper, blower=lower)
        if flag < 0:
            raise RuntimeError(f"DAQP update failed with exit flag {flag}")

    def run(self, qp: QP) -> QPSolution:
        x, _, flag, info = self._model.solve()
        lam = np.asarray(info["lam"])
        return QPSolution(np.array(x), lam[qp.n:].copy(), lam[:qp.n].copy(), flag > 0,
                          f"exit flag {flag}", int(info["iterations"]))


CHECKS[NAME] = check
if installed("daqp"):
    NATIVE[NAME] = DaqpNative
