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
from ..muscles.hill import MuscleState
from ..problem.reserves import above_negligible, flags
from ..problem.static_optimization import StaticOptimization
from .certify import MEASURES, FrameCheck, Tolerances
from .chain import Attempt, ChainRun
from .diagnose import Infeasibility, diagnose_frame, required_moments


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
        """The MTUs' names in model order: the column order of every (F, nm) array."""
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
        """(F,) the frames' time stamps, s."""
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

    @cached_property
    def eom_residual(self) -> np.ndarray:
        """(F,) |B a + Φ_qᵀ λ + R τ - c|∞ of the reported arrays (N; N·m rows), NaN on
        failed frames: the equations of motion checked on what the report holds."""
        out, k = np.full(len(self.t), np.nan), np.flatnonzero(self.certified)
        out[k] = self.problem.eom_residuals(k, self.a[k], self.multipliers[k], self.reserves[k])
        return out

    @property
    def reserve_names(self) -> tuple[str, ...]:
        """The drivers whose angles carry reserves, in column order of :attr:`reserves`."""
        return self.problem.reserve_names

    @property
    def added_reserves(self) -> tuple[np.ndarray, tuple[str, ...]]:
        """The reserves mskqp added: their moments (F, n) N·m and names."""
        return self.reserves, self.reserve_names

    @property
    def reserve_optimal_force(self) -> float | None:
        """τ_opt (N·m) of the reserves mskqp added (``reserves=``), None without."""
        return self.problem.reserves.tau_opt if self.problem.nr else None

    @cached_property
    def without_reserves(self) -> tuple[Infeasibility, ...]:
        """With reserves: the frames where a reserve is above its negligible level and the
        muscles alone cannot produce the motion (the diagnosis of those frames without
        reserves, :func:`~mskqp.pipeline.diagnose.diagnose_frame`); () without reserves."""
        tau, _ = self.added_reserves
        if not tau.shape[1]:
            return ()
        above = above_negligible(tau, required_moments(self.problem))
        found = (diagnose_frame(self.problem, int(k), self.tolerances.eom)
                 for k in np.flatnonzero(above))
        return tuple(d for d in found if d is not None)

    @cached_property
    def _reserve_flags(self) -> dict[str, dict]:
        tau, names = self.added_reserves
        infeasible = np.zeros(len(self.t), dtype=bool)
        infeasible[[d.frame for d in self.without_reserves]] = True
        return flags(tau, required_moments(self.problem), names, infeasible)

    def reserve_flags(self) -> dict[str, dict]:
        """Per reserve: peak |τ| (N·m), the negligible level, the frames above it and how
        many of those the muscles alone cannot produce (:func:`mskqp.problem.reserves.flags`);
        {} without reserves."""
        return self._reserve_flags if self.added_reserves[1] else {}

    @property
    def muscles(self) -> MuscleState:
        """The activation-independent MTU state, (F, nm) arrays: ``l_mt`` (m), ``v_mt``
        (m/s), ``l_tilde`` = l_M/l0, ``alpha`` (rad), ``f_l``, ``f_v``, ``f_hat_ce`` (N),
        ``F_pe`` (N), … (:class:`~mskqp.muscles.hill.MuscleState`)."""
        return self.problem.muscles

    @property
    def F_ce(self) -> np.ndarray:
        """(F, nm) contractile-element force a·f̂_CE, N; NaN on failed frames."""
        return self.a * self.muscles.f_hat_ce

    @property
    def F_pe(self) -> np.ndarray:
        """(F, nm) passive-element force F0·f_PE(l_M/l0), N; it depends on the motion only,
        so it is given on failed frames too."""
        return self.muscles.F_pe

    @property
    def F_mt(self) -> np.ndarray:
        """(F, nm) musculotendon force (F_CE + F_PE)·cos α along the path, N; NaN on failed
        frames."""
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
        so = self.problem  # -∂l_MT/∂θ: the length rates, without L or D on a tree
        return -so.paths.length_rates(so.motion, np.arange(len(so.formulation.driver_rows)))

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
        """The frames that failed certification, in frame order, each with the checks it
        failed (and the earlier backends of the chain that failed it)."""
        failures, t = self.run.checks.failures, self.t
        return [Failure(k, float(t[k]), tuple(failures[k])
                        + tuple(f"earlier {a}" for a in self.run.rejected.get(k, ())))
                for k in sorted(failures)]

    @property
    def ok(self) -> bool:
        """True when every frame passed certification."""
        return bool(self.certified.all())

    def max_metric(self, name: str) -> float:
        """The largest of a :class:`FrameCheck` quantity (a :data:`MEASURES` name) over
        frames, of the backends' own answers; nan when none is finite."""
        values = self.run.checks.values[:, MEASURES.index(name)]
        return float(np.nanmax(values)) if np.any(np.isfinite(values)) else float("nan")

    @property
    def peak_activation(self) -> dict[str, float]:
        """The largest activation of each MTU over the certified frames; nan when none is."""
        return {n: float(np.nanmax(self.a[:, i])) if self.certified.any() else float("nan")
                for i, n in enumerate(self.mtu_names)}

    # -- in a notebook ---------------------------------------------------------------
    def summary(self) -> Any:
        """Per MTU (rows, model order): peak activation and when, peak F_MT, F_CE and F_PE
        (N) over the certified frames (nan when none is). A pandas DataFrame when pandas is
        installed, else a :class:`Table` (printed as text)."""
        ok, rows = self.certified, []
        for i in range(len(self.mtu_names)):
            a = self.a[:, i]
            k = int(np.nanargmax(a)) if ok.any() else None
            rows.append((float("nan") if k is None else float(a[k]),
                         float("nan") if k is None else float(self.t[k]),
                         *(_peak(x[ok, i]) for x in (self.F_mt, self.F_ce, self.F_pe))))
        return Table(("peak_a", "t_peak_a_s", "peak_F_MT_N", "peak_F_CE_N", "peak_F_PE_N"),
                     tuple(self.mtu_names), tuple(rows), index_name="mtu").to_pandas_if_any()

    def __repr__(self) -> str:
        frames = len(self.t)
        ok = int(self.certified.sum())
        state = "all certified" if ok == frames else f"{frames - ok} FAILED"
        chain = " -> ".join((str(self.spec), *self.fallback))
        peaks = ", ".join(f"{n} {v:.4g}" for n, v in self.peak_activation.items())
        reserves = f", reserves on {', '.join(self.reserve_names)}" if self.problem.nr else ""
        return (f"<mskqp.Result {self.case.name}: {frames} frames, {state}; solver {chain}, "
                f"{self.form} form, {self.formulation}{reserves}; peak activation: {peaks}>")


def _peak(x: np.ndarray) -> float:
    return float(np.nanmax(x)) if np.any(np.isfinite(x)) else float("nan")


@dataclass(frozen=True)
class Table:
    """A small table of numbers: ``columns`` names, one row of ``rows`` per ``index`` label.
    Printed as aligned text; :meth:`to_pandas` gives a DataFrame (the [pandas] extra)."""

    columns: tuple[str, ...]
    index: tuple[str, ...]
    rows: tuple[tuple[float, ...], ...]
    index_name: str = ""

    def to_pandas(self) -> Any:
        import pandas

        frame = pandas.DataFrame(list(self.rows), index=list(self.index),
                                 columns=list(self.columns))
        frame.index.name = self.index_name or None
        return frame

    def to_pandas_if_any(self) -> Any:
        """A DataFrame when pandas is installed, else this table."""
        try:
            return self.to_pandas()
        except ImportError:
            return self

    def __str__(self) -> str:
        cells = [[self.index_name, *self.columns]]
        cells += [[name, *(f"{v:.6g}" for v in row)] for name, row in zip(self.index, self.rows)]
        widths = [max(len(row[j]) for row in cells) for j in range(len(cells[0]))]
        return "\n".join("  ".join(c.ljust(w) if j == 0 else c.rjust(w)
                                   for j, (c, w) in enumerate(zip(row, widths)))
                         for row in cells)

    __repr__ = __str__
