"""Terms of the static-optimization QP: each adds its part of the objective and its
variables to the QP of every frame.

A QP of the batch is assembled from :class:`Block` s of variables, in order: the
activations (always), the multipliers (full form), then the variables terms add (the
reserves). A block carries, for every frame, its diagonal curvature ``p`` and linear
objective ``q``, its bounds, and its columns in the equality rows.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..muscles.hill import MuscleState
from .reserves import check_weight


@dataclass(frozen=True)
class Block:
    """Variables of one kind, for every frame: ``p``, ``q``, ``lb``, ``ub`` (F, k) and
    ``columns`` (F, me, k), their columns in the equality rows."""

    name: str
    p: np.ndarray
    q: np.ndarray
    lb: np.ndarray
    ub: np.ndarray
    columns: np.ndarray

    @property
    def size(self) -> int:
        return self.q.shape[1]


class StressObjective:
    """Σ_i (F_M,i / PCSA_i)²: the total squared muscle stress, with the fibre force
    F_M = a f̂_CE + F_PE (N) and PCSA = F0/σ (m²), σ the specific tension (Pa).

    It equals σ² Σ_i ((a_i f̂_i + F_PE,i)/F0_i)²; the QP minimises the dimensionless sum
    Σ ((a_i f̂_i + F_PE,i)/F0_i)², in which a muscle at its full isometric force costs 1
    (the same optimum): ½ aᵀ diag(p) a + qᵀ a + const with p = 2 f̂²/F0², q = 2 f̂ F_PE/F0².
    :meth:`value` gives it back in ``unit``.
    """

    name = "stress"
    unit = "Pa^2"

    def __init__(self, specific_tension: float):
        self.sigma = np.float64(specific_tension)  # Pa; numpy's: σ² may overflow to inf

    def diagonal(self, s: MuscleState) -> tuple[np.ndarray, np.ndarray]:
        """p and q (F, nm) of the QP's activation block."""
        w = 1.0 / s.F0**2
        return 2.0 * w * s.f_hat_ce**2, 2.0 * w * s.f_hat_ce * s.F_pe

    def value(self, s: MuscleState, a: np.ndarray) -> np.ndarray:
        """The objective (``unit``) of activations a (F, nm) in every frame (F,)."""
        return self.sigma**2 * np.sum(((a * s.f_hat_ce + s.F_pe) / s.F0) ** 2, axis=1)


class Reserves:
    """One reserve moment τ (N·m, positive along the angle) per muscle-driven coordinate,
    penalised by ``weight``·Σ τ² (1/(N·m)²; weight = 1/τ_opt² for an OpenSim reserve of
    optimal force τ_opt). In the QP a reserve is the control u = τ/τ_opt, penalised u² —
    the same objective, with variables of the activations' scale."""

    name = "reserves"

    def __init__(self, weight: float, names: tuple[str, ...]):
        self.weight = check_weight(weight)
        self.names = names  # the drivers whose angles carry a reserve
        self.tau_opt = 1.0 / np.sqrt(self.weight)  # N·m per unit u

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
