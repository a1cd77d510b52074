"""The result of an OpenSim model's static optimization: a :class:`~.result.Result` whose
model is OpenSim's (:mod:`mskqp.osim`). Its rows are the free coordinates' moment
balances; it has no bodies, joints or multipliers of mskqp's formulations, so the report
holds, per muscle, the columns that apply, and no centre-of-mass columns or reactions.
``reserves`` holds the forces of the actuators that are not muscles (N or N·m: control ×
optimal force), in the order of ``reserve_names``."""

from __future__ import annotations

from functools import cached_property

import numpy as np

from ..osim.problem import OsimProblem
from .result import Result


class OsimResult(Result):
    """Everything :func:`mskqp.solve` computed for an OpenSim model's case."""

    problem: OsimProblem

    @property
    def mtu_names(self) -> list[str]:
        return self.problem.mtu_names

    @property
    def body_names(self) -> list[str]:
        return []

    @property
    def constraint_names(self) -> list[str]:
        return []

    @property
    def com(self) -> tuple[np.ndarray, np.ndarray]:
        """No bodies of mskqp's: (F, 0, 3) each."""
        empty = np.zeros((len(self.t), 0, 3))
        return empty, empty

    @property
    def reactions(self):
        raise AttributeError("an OpenSim model's result has no joint reactions of mskqp's")

    @property
    def driver_names(self) -> list[str]:
        """The free coordinates (the columns of :attr:`joint_moments`)."""
        return [name for name, _ in self.problem.balance_rows]

    @cached_property
    def moment_arms(self) -> np.ndarray:
        """(F, nm, nd) OpenSim's moment arm of every muscle about every free coordinate
        (m, or 1 for a translation)."""
        return self.problem.data.moment_arm

    @property
    def actuator_controls(self) -> np.ndarray:
        """(F, nr) the controls c of the actuators that are not muscles (force / optimal
        force); NaN on failed frames."""
        return self.reserves / self.problem.scale

    @property
    def added_reserves(self) -> tuple[np.ndarray, tuple[str, ...]]:
        """The reserves mskqp added (``reserves=TAU_OPT``), after the model's own actuators,
        which are not reserves: their forces (F, n) and names."""
        first = self.problem.nr - self.problem.added_reserves
        return self.reserves[:, first:], self.reserve_names[first:]

    @property
    def reserve_optimal_force(self) -> float | None:
        return self.problem.reserve_optimal_force
