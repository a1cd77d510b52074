"""PIQP (proximal interior point): option check and native path.

Native path: a ``piqp.DenseSolver`` set up on the first frame with the bounds as
its own box constraints (infinite for free multipliers), then ``update`` of the
data per frame (interior point: no warm start, but no new allocation or setup).
Duals: P x + c + Aᵀ y + z_bu - z_bl = 0, so z_box = z_bu - z_bl.
Through qpsolvers, PIQP ignores unknown options; the check sets each one on PIQP's
own settings object, which refuses unknown names.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..qp.problem import QP, QPSolution
from .base import CHECKS, NATIVE, installed, set_attributes
from .native import NativeSolver

NAME = "piqp"


def check(path: str, options: dict[str, Any]) -> None:
    import piqp

    set_attributes(piqp.DenseSolver().settings, options)


class PiqpNative(NativeSolver):
    def setup(self, qp: QP) -> None:
        import piqp

        self._solver = piqp.DenseSolver()
        self._solver.settings.verbose = False
        set_attributes(self._solver.settings, self.options)
        self._solver.setup(qp.P, qp.q, qp.A, qp.b, None, None, None, qp.lb, qp.ub)

    def update(self, qp: QP) -> None:
        self._solver.update(P=qp.P, c=qp.q, A=qp.A, b=qp.b, x_l=qp.lb, x_u=qp.ub)

    def run(self, qp: QP) -> QPSolution:
        import piqp

        status = self._solver.solve()
        r = self._solver.result
        return QPSolution(np.array(r.x), np.array(r.y), np.asarray(r.z_bu) - np.asarray(r.z_bl),
                          status == piqp.PIQP_SOLVED, str(status).rsplit(".", 1)[-1],
                          int(r.info.iter))


CHECKS[NAME] = check
if installed("piqp"):
    NATIVE[NAME] = PiqpNative
