"""What every native path shares: the solver object is built once and updated per frame.

A native path builds its solver on the first frame and hands later frames over as
data updates, so the solver starts from its previous answer (a warm start, where
the solver has one) and skips its setup. The *structure* of a frame's QP (sizes,
which bounds are finite) decides whether an update is allowed; sparse solvers also
need every nonzero inside the setup's pattern (:class:`Pattern`), and an entry that
is exactly zero in one frame may not be in the next. When either changes, the
solver is built anew (with the union of the patterns) and ``setups`` counts it.
"""

from __future__ import annotations

import time
from typing import TYPE_CHECKING

import numpy as np

from ..qp.problem import QP, QPSolution
from .base import BackendInfo, Profile, ProfiledSolver, failed

if TYPE_CHECKING:
    import scipy.sparse as sp


class NativeSolver(ProfiledSolver):
    """Base of the native paths: subclasses define ``setup``, ``update`` and ``run``."""

    path = "native"

    def __init__(self, info: BackendInfo, profile: Profile):
        super().__init__(info, profile)
        self.setups = 0
        self._structure: tuple | None = None

    def structure(self, qp: QP) -> tuple:
        return (qp.n, qp.A.shape[0], np.isfinite(qp.lb).tobytes(), np.isfinite(qp.ub).tobytes())

    def solve(self, qp: QP, x0: np.ndarray | None = None) -> QPSolution:
        """Solve one frame; ``x0`` is unused: the solver keeps its own previous answer."""
        start = time.perf_counter()
        try:
            structure = self.structure(qp)
            if structure != self._structure:
                self._structure = None
                self.rebuild(qp)
                self._structure = structure
            else:
                self.update(qp)
            sol = self.run(qp)
        except Exception as exc:  # noqa: BLE001 - a solver that raises fails this frame only
            self._structure = None  # rebuild on the next frame
            return failed(exc, time.perf_counter() - start)
        sol.solve_time = time.perf_counter() - start
        return sol

    def rebuild(self, qp: QP) -> None:
        self.setup(qp)
        self.setups += 1

    def setup(self, qp: QP) -> None:
        raise NotImplementedError

    def update(self, qp: QP) -> None:
        raise NotImplementedError

    def run(self, qp: QP) -> QPSolution:
        raise NotImplementedError


class Pattern:
    """A fixed CSC nonzero pattern, filled from dense matrices of the same structure.

    ``grown``: a previous pattern whose entries stay in (so a rebuilt solver
    keeps every position that was ever nonzero).
    """

    def __init__(self, dense: np.ndarray, grown: "Pattern | None" = None):
        self.mask = dense != 0
        if grown is not None and grown.shape == dense.shape:
            self.mask |= grown.mask
        import scipy.sparse as sp  # only the sparse backends' paths build patterns

        csc = sp.csc_matrix(self.mask.astype(float))
        csc.sort_indices()
        self.shape = dense.shape
        self.indices, self.indptr = csc.indices, csc.indptr
        self.cols = np.repeat(np.arange(dense.shape[1]), np.diff(csc.indptr))

    def covers(self, dense: np.ndarray) -> bool:
        """Whether every nonzero of ``dense`` lies in the pattern."""
        return not np.any(dense[~self.mask])

    def data(self, dense: np.ndarray) -> np.ndarray:
        return dense[self.indices, self.cols]

    def matrix(self, dense: np.ndarray) -> sp.csc_matrix:
        import scipy.sparse as sp

        return sp.csc_matrix((self.data(dense), self.indices, self.indptr), shape=self.shape)

