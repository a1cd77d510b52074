"""The result of one case, as data: every per-frame array, the run record and the failures.

Arrays are indexed (frame, MTU) or (frame, multiplier); every quantity of the data
report is a property here, in SI units (see :mod:`mskqp.muscles.hill` for names).
Activation-dependent values of frames that failed certification are NaN: a failed
frame never carries numbers that look good. Writers, readers and reports take a
Result (:mod:`mskqp.report`); a Result imports none of them.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np

from ..backends.base import SolverSpec, known_backends
from ..kinematics.reactions import Reactions, joint_reactions
from ..muscles.moment_arms import moment_arms
from ..problem.reserves import flags
from ..problem.static_optimization import StaticOptimization
from .certify import MEASURES, FrameCheck, Tolerances
from .chain import Attempt, ChainRun
from .diagnose import Infeasibility, required_moments


@dataclass(frozen=True)
class FrameMetrics:
    """One frame's optimization record: solver, status, cost and checks."""

    frame: int
    t: float
    solver: str
    status: str
    iterations: int
    solve_time: float  # s, wall time of the call that gave this answer, measured by mskqp
    objective: float  # of the backend's answer, in the objective's unit (reserves excluded)
    check: FrameCheck
    rejected: tuple[Attempt, ...] = ()  # earlier backends of the chain that failed this frame


@dataclass(frozen=True)
class Failure:
    frame: int
    t: float
    checks: tuple[str, ...]

    def __str__(self) -> str:
        return f"frame {self.frame} (t = {self.t:.2f} s): {'; '.join(self.checks)}"


@dataclass(eq=False)
class Result:
    """Everything :func:`mskqp.solve` computed for one case.

    ``certified`` (F,): the frames that passed certification; ``a`` (F, nm) activations
    and ``reserves`` (F, nr) reserve moments (N·m along each driven angle), NaN on failed
    frames; ``run``: what the solver chain did with every frame; ``objective`` (F,): the
    objective of each backend's own answer, in ``problem.objective.unit``; ``polished``:
    the arrays hold the verified exact optimum of each certified frame rather than the
    backend's own answer.
    """

    problem: StaticOptimization
    formulation: str
    spec: SolverSpec
    options: dict[str, Any]
    fallback: tuple[str, ...]  # the solver chain after ``spec``
    time_limit: float | None
    tolerances: Tolerances
    timings: dict[str, float]  # s: "kinematics_s", "optimization_s"
    certified: np.ndarray
    a: np.ndarray
    reserves: np.ndarray
    given_multipliers: np.ndarray | None  # the backends' own λ (unpolished), else None
    run: ChainRun
    objective: np.ndarray
    infeasible: tuple[Infeasibility, ...]  # frames whose muscles lack capacity (no reserves)
    polished: bool

    # -- identification ----------------------------------------------------------
    @property
    def case(self):
        return self.problem.case

    @property
    def form(self) -> str:
        return self.problem.form

    @property
    def mtu_names(self) -> list[str]:
        return [m.name for m in self.case.model.mtus]

    @property
    def body_names(self) -> list[str]:
        return [b.name for b in self.case.model.bodies]

    @property
    def constraint_names(self) -> list[str]:
        return [c.name for c in self.problem.formulation.constraints]

    def solver_version(self) -> str:
        info = known_backends().get(self.spec.backend)
        return f"{info.distribution} {info.version()}" if info else "version unknown"

    def frames_by_solver(self) -> dict[str, int]:
        """How many certified frames each backend of the chain produced."""
        counts: dict[str, int] = {}
        for k in np.flatnonzero(self.certified):
            counts[self.run.solver[k]] = counts.get(self.run.solver[k], 0) + 1
        return counts

    # -- per-frame arrays ------------------------------------------------------------
    @property
    def t(self) -> np.ndarray:
        return self.problem.motion.t

    @cached_property
    def multipliers(self) -> np.ndarray:
        """Lagrange multipliers λ (F, m) in constraint order; λ* included."""
        if self.given_multipliers is not None:
            return self.given_multipliers
        return self.problem.multipliers_of(self.a, self.reserves)

    @property
    def lambda_star(self) -> np.ndarray:
        return self.multipliers[:, self.problem.star]

    @property
    def eom_residual(self) -> np.ndarray:
        """(F,) |B a + Φ_qᵀ λ + R τ - c|∞ of the reported arrays (N; N·m rows), NaN on
        failed frames: the equations of motion checked on what the report holds."""
        so, out = self.problem, np.full(len(self.t), np.nan)
        for k in np.flatnonzero(self.certified):
            out[k] = so.terms(k).eom_residual(self.a[k], self.multipliers[k], self.reserves[k])
        return out

    @property
    def reserve_names(self) -> tuple[str, ...]:
        """The drivers whose angles carry reserves, in column order of :attr:`reserves`."""
        return self.problem.reserve_names

    def reserve_flags(self) -> dict[str, dict]:
        """Per reserve: peak |τ|, the negligible level and whether it is exceeded."""
        if not self.problem.nr:
            return {}
        return flags(self.reserves, required_moments(self.problem), self.reserve_names)

    @property
    def muscles(self):
        return self.problem.muscles

    @property
    def F_ce(self) -> np.ndarray:
        return self.a * self.muscles.f_hat_ce

    @property
    def F_pe(self) -> np.ndarray:
        return self.muscles.F_pe

    @property
    def F_mt(self) -> np.ndarray:
        return (self.F_ce + self.F_pe) * self.muscles.cos_alpha

    @property
    def com(self) -> tuple[np.ndarray, np.ndarray]:
        """CoM positions (m) and velocities (m/s) of every body, (F, nb, 3) each."""
        m = self.problem.motion
        return self.problem.formulation.com(m.q, m.qd)

    @cached_property
    def reactions(self) -> Reactions:
        """The load (force N, moment N·m, at the joint point, ground components) each
        joint's parent exerts on its child, from the multipliers and the reserve moments,
        which act across the joints of their angles (NaN on failed frames)."""
        so, m = self.problem, self.problem.motion
        # a reserve τ about θ* applies Φ_q*ᵀ τ: the constraint force of a multiplier −τ
        across = self.multipliers.copy()
        across[:, so.star[:so.nr]] -= self.reserves
        return joint_reactions(self.case.model, so.formulation, m.q, m.qd, m.phi_q, across)

    @property
    def driver_names(self) -> list[str]:
        """The driven coordinates, in driver order (the columns of :attr:`joint_moments`)."""
        return [d.name for d in self.case.model.drivers]

    @property
    def joint_moments(self) -> np.ndarray:
        """(F, nd) the net moment about each driven coordinate, N·m (inverse dynamics: what
        muscles, reserves and drivers supply together; independent of the solution)."""
        return self.problem.net_moments

    @cached_property
    def moment_arms(self) -> np.ndarray:
        """(F, nm, nd) moment arm of every MTU about every driven coordinate, m (positive
        when the MTU's tension turns the coordinate positive)."""
        so = self.problem
        return moment_arms(so.formulation, so.motion, so.paths.L)[1]

    @property
    def kinematic_violation(self) -> np.ndarray:
        """(F, 3): max |Φ|, max |Φ_q q̇ + Φ_t|, max |Φ_q q̈ - γ|."""
        return self.problem.motion.violation

    # -- certification -------------------------------------------------------------
    @cached_property
    def metrics(self) -> list[FrameMetrics]:
        """One :class:`FrameMetrics` per frame."""
        run, t = self.run, self.t
        return [FrameMetrics(k, float(t[k]), run.solver[k], run.status[k],
                             int(run.iterations[k]), float(run.seconds[k]),
                             float(self.objective[k]), run.checks.frame(k),
                             run.rejected.get(k, ()))
                for k in range(len(t))]

    @property
    def failures(self) -> list[Failure]:
        failures, t = self.run.checks.failures, self.t
        return [Failure(k, float(t[k]), tuple(failures[k])
                        + tuple(f"earlier {a}" for a in self.run.rejected.get(k, ())))
                for k in sorted(failures)]

    @property
    def ok(self) -> bool:
        return bool(self.certified.all())

    def max_metric(self, name: str) -> float:
        """The largest of a :class:`FrameCheck` quantity (a :data:`MEASURES` name) over
        frames, of the backends' own answers; nan when none is finite."""
        values = self.run.checks.values[:, MEASURES.index(name)]
        return float(np.nanmax(values)) if np.any(np.isfinite(values)) else float("nan")

    def peak_activation(self) -> dict[str, float]:
        return {n: float(np.nanmax(self.a[:, i])) if self.certified.any() else float("nan")
                for i, n in enumerate(self.mtu_names)}
