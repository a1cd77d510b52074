"""Terms of the static-optimization QP: each adds its part of the objective and its
variables to the QP of every frame.

A QP of the batch is assembled from :class:`Block` s of variables, in order: the
activations (always), the multipliers (full form), then the variables terms add (the
reserves, an objective's epigraph variable). A block carries, for every frame, its
diagonal curvature ``p`` and linear objective ``q``, its bounds, its columns in the
equality rows and, when the objective adds inequality rows, its columns in those. The
objectives themselves are in :mod:`.objectives`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import positive
from .reserves import OPTIMAL_FORCE


@dataclass(frozen=True)
class Block:
    """Variables of one kind, for every frame: ``p``, ``q``, ``lb``, ``ub`` (F, k),
    ``columns`` (F, me, k), their columns in the equality rows, and ``inequalities``
    (F, mi, k), their columns in the rows G x ≤ h (None: none there)."""

    name: str
    p: np.ndarray
    q: np.ndarray
    lb: np.ndarray
    ub: np.ndarray
    columns: np.ndarray
    inequalities: np.ndarray | None = None

    @property
    def size(self) -> int:
        return self.q.shape[1]


class Reserves:
    """One reserve moment τ (N·m, positive along the angle) per muscle-driven coordinate,
    set by its optimal force τ_opt (N·m) and penalised by Σ (τ/τ_opt)²: a reserve moment
    of τ_opt costs as much as one muscle at its full isometric force, as an OpenSim
    reserve of that optimal force does (:mod:`.reserves`). In the QP a reserve is the
    control u = τ/τ_opt, penalised u², a variable of the activations' scale."""

    name = "reserves"

    def __init__(self, optimal_force: float, names: tuple[str, ...]):
        self.tau_opt = positive("reserves", optimal_force, OPTIMAL_FORCE)  # N·m per unit u
        self.names = names  # the drivers whose angles carry a reserve

    @property
    def size(self) -> int:
        return len(self.names)

    def block(self, columns_per_moment: np.ndarray) -> Block:
        """The reserve variables, with ``columns_per_moment`` (F, me, nr) the equality
        columns of unit reserve moments."""
        F, nr = columns_per_moment.shape[0], self.size
        return Block(self.name, np.full((F, nr), 2.0), np.zeros((F, nr)),
                     np.full((F, nr), -np.inf), np.full((F, nr), np.inf),
                     self.tau_opt * columns_per_moment)

    def moments(self, u: np.ndarray) -> np.ndarray:
        """τ (N·m) of the reserve controls u (..., nr)."""
        return self.tau_opt * u
