"""The result of one case: every per-frame array, the metrics and the failures.

Arrays are indexed (frame, MTU) or (frame, multiplier); every quantity of the data
report is a property here, in SI units (see :mod:`mskqp.muscles.hill` for names).
Activation-dependent values of frames that failed certification are NaN: a failed
frame never carries numbers that look good.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np

from ..backends.base import SolverSpec, known_backends
from .diagnose import Infeasibility, required_moments
from .chain import Attempt
from .certify import FrameCheck, Tolerances
from ..problem.reserves import flags

if TYPE_CHECKING:
    from ..problem.static_optimization import StaticOptimization


@dataclass
class FrameMetrics:
    """One frame's optimization record: solver, status, cost and checks."""

    frame: int
    t: float
    solver: str
    status: str
    iterations: int
    solve_time: float  # s, wall time of the call that gave this answer, measured by mskqp
    objective: float  # Pa², Σ (F_M/PCSA)² (the muscle term; reserve penalties excluded)
    check: FrameCheck
    rejected: tuple[Attempt, ...] = ()  # earlier backends of the chain that failed this frame


@dataclass(frozen=True)
class Failure:
    frame: int
    t: float
    checks: tuple[str, ...]

    def __str__(self) -> str:
        return f"frame {self.frame} (t = {self.t:.2f} s): {'; '.join(self.checks)}"


class Result:
    """Everything :func:`mskqp.solve` computed for one case."""

    def __init__(self, so: "StaticOptimization", activations: np.ndarray,
                 multipliers: np.ndarray | None,
                 metrics: list[FrameMetrics] | Callable[[], list[FrameMetrics]],
                 spec: SolverSpec, options: dict[str, Any], formulation: str,
                 tolerances: Tolerances, timings: dict[str, float],
                 certified: np.ndarray | None = None, reserves: np.ndarray | None = None,
                 infeasible: tuple[Infeasibility, ...] = (), fallback: tuple[str, ...] = (),
                 time_limit: float | None = None, polished: bool = False):
        self.problem = so
        self.case = so.case
        self.spec, self.options, self.formulation = spec, options, formulation
        self.tolerances = tolerances
        self.timings = timings  # s: "kinematics_s", "optimization_s"
        self._metrics = metrics  # a list, or what builds it on first use
        ok = (np.array([m.check.ok for m in self.metrics]) if certified is None
              else np.asarray(certified, dtype=bool))
        self.certified = ok
        self._activations = np.where(ok[:, None], activations, np.nan)
        tau = np.zeros((len(ok), so.nr)) if reserves is None else reserves
        self._reserves = np.where(ok[:, None], tau, np.nan)
        # None: derived from the reported activations and reserves on first use
        self._multipliers = None if multipliers is None else np.where(ok[:, None], multipliers,
                                                                      np.nan)
        self.infeasible = infeasible  # frames whose muscles lack capacity (no reserves)
        self.fallback, self.time_limit = fallback, time_limit  # solver chain after spec
        self.polished = polished  # arrays hold the verified exact optimum, not the backend's x

    @property
    def metrics(self) -> list[FrameMetrics]:
        """One :class:`FrameMetrics` per frame."""
        if callable(self._metrics):
            self._metrics = self._metrics()
        return self._metrics

    # -- identification ----------------------------------------------------------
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
        for m in self.metrics:
            if m.check.ok:
                counts[m.solver] = counts.get(m.solver, 0) + 1
        return counts

    # -- per-frame arrays ------------------------------------------------------------
    @property
    def t(self) -> np.ndarray:
        return self.problem.motion.t

    @property
    def a(self) -> np.ndarray:
        """Activations (F, nm), NaN on failed frames."""
        return self._activations

    @property
    def multipliers(self) -> np.ndarray:
        """Lagrange multipliers λ (F, m) in constraint order; λ* included."""
        if self._multipliers is None:
            self._multipliers = self.problem.multipliers_of(self.a, self.reserves)
        return self._multipliers

    @property
    def lambda_star(self) -> np.ndarray:
        return self.multipliers[:, self.problem.star]

    @property
    def eom_residual(self) -> np.ndarray:
        """(F,) |B a + Φ_qᵀ λ + R τ - c|∞ of the reported arrays (N; N·m rows), NaN on
        failed frames: the equations of motion checked on what the report holds."""
        so, out = self.problem, np.full(len(self.metrics), np.nan)
        for k in np.flatnonzero(self.certified):
            out[k] = so.terms(k).eom_residual(self.a[k], self.multipliers[k], self.reserves[k])
        return out

    @property
    def reserves(self) -> np.ndarray:
        """Reserve moments τ (F, nr), N·m along each driven angle; NaN on failed frames,
        no columns without reserves."""
        return self._reserves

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

    @property
    def kinematic_violation(self) -> np.ndarray:
        """(F, 3): max |Φ|, max |Φ_q q̇ + Φ_t|, max |Φ_q q̈ - γ|."""
        return self.problem.motion.violation

    # -- certification -------------------------------------------------------------
    @property
    def failures(self) -> list[Failure]:
        return [Failure(m.frame, m.t, tuple(m.check.failures)
                        + tuple(f"earlier {a}" for a in m.rejected))
                for m in self.metrics if not m.check.ok]

    @property
    def ok(self) -> bool:
        return bool(self.certified.all())

    def max_metric(self, name: str) -> float:
        values = np.array([getattr(m.check, name) for m in self.metrics], dtype=float)
        return float(np.nanmax(values)) if np.any(np.isfinite(values)) else float("nan")

    def peak_activation(self) -> dict[str, float]:
        return {n: float(np.nanmax(self.a[:, i])) if self.certified.any() else float("nan")
                for i, n in enumerate(self.mtu_names)}

    def to_frame(self):
        """The results as one long pandas DataFrame: case, time, mtu, quantity, value, unit
        (see :mod:`mskqp.report.tidy`; needs pandas, the ``[pandas]`` extra)."""
        from ..report.series import series_of
        from ..report.tidy import to_frame

        return to_frame(series_of(self))

    def write(self, directory: str | Path) -> Path:
        """Write the data report of this case into ``directory/<case>/``; returns that folder."""
        from ..report.writer import write_case

        return write_case(self, Path(directory))
