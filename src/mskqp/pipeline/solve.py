"""The pipeline: case → kinematics → muscles → one QP per frame → certified result.

:func:`solve` is what analysis code calls: it prints nothing and writes no file.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from functools import lru_cache
from pathlib import Path

import numpy as np

from ..backends import FrameSolver
from .threads import single_threaded
from ..backends.base import SolverSpec
from .checks import check_drivers, check_equations, check_motion, check_paths, located
from .diagnose import diagnose_frame
from ..errors import MskqpError
from .chain import SolverChain, label
from ..kinematics.analysis import analyse
from ..kinematics.base import Formulation
from ..model import Case
from .cases import load_case
from ..muscles import muscle_state, path_kinematics
from ..problem.static_optimization import StaticOptimization, lambda_star_rows
from .certify import Tolerances
from .result import FrameMetrics, Result

DEFAULT_SOLVER = "exact"
DEFAULT_FORM = "reduced"
FORMULATIONS = ("fcc", "euler")


@lru_cache(maxsize=32)
def formulation_for(case: Case, name: str = "fcc") -> Formulation:
    """The multibody formulation ``name`` of a case: ``"fcc"`` (FCC-GRB) or ``"euler"``
    (Cartesian coordinates with Euler parameters).

    A formulation holds only what the (immutable) case fixes — constraint terms, mass
    matrix, point matrices — so one is built per case and reused by later solves."""
    if name == "fcc":
        from ..kinematics.fcc import FCCFormulation

        return FCCFormulation(case)
    if name == "euler":
        from ..kinematics.euler import EulerFormulation

        return EulerFormulation(case)
    raise ValueError(f"unknown formulation '{name}'; choose one of {', '.join(FORMULATIONS)}")


def prepare(case: Case | str | Path, form: str = DEFAULT_FORM, formulation: str = "fcc",
            lambda_star: str = "bound", reserves: float | None = None) -> StaticOptimization:
    """Kinematics and muscle states of every frame, and the QP builder over them.

    Every user mistake the computation reveals raises a located :class:`MskqpError`
    here, before any QP is solved.
    """
    case = load_case(case)
    with np.errstate(all="ignore"), located(case):  # non-finite values are checked below
        check_drivers(case)
        f = formulation_for(case, formulation)
        motion = analyse(f, case.motion.analysis.times)
        check_motion(case, motion)
        paths = path_kinematics(case, f, motion.q, motion.qd)
        check_paths(case, motion, paths)
        muscles = muscle_state(case, paths.l_mt, paths.v_mt, motion.t)
        so = StaticOptimization(case, f, motion, paths, muscles, lambda_star_rows(case, f),
                                form=form, lambda_star=lambda_star, reserves=reserves)
        check_equations(case, f, motion, so.Q_known, so.R)
    return so


def solve(case: Case | str | Path, solver: str | FrameSolver | None = None,
          form: str = DEFAULT_FORM, formulation: str = "fcc", lambda_star: str = "bound",
          tolerances: Tolerances | None = None, reserves: float | None = None,
          fallback: Sequence[str | FrameSolver] = (), time_limit: float | None = None,
          polish: bool = True) -> Result:
    """Muscle activations and forces of every frame of ``case``, each frame certified.

    ``solver``: ``backend[/path][:profile]`` (default :data:`DEFAULT_SOLVER`) or a
    :class:`~mskqp.backends.FrameSolver`; ``form``: ``"full"`` (activations and
    multipliers) or ``"reduced"`` (activations only); ``formulation``: one of
    :data:`FORMULATIONS`; ``lambda_star``: ``"bound"`` (|λ*| ≤ 1e-15, the benchmark's
    setting) or ``"fixed"`` (λ* removed, fixed at 0).
    ``reserves``: WEIGHT of one reserve moment per muscle-driven angle, penalised by
    WEIGHT·τ² (τ in N·m; :mod:`mskqp.qp.reserves`); None for none.
    ``fallback``: backends tried in order on a frame the previous ones fail;
    ``time_limit``: wall seconds per backend call, slower answers are rejected
    (:mod:`mskqp.fallback`). ``polish``: report each certified frame's exact optimum
    on the active set the backend found, the one certification verifies (accurate to
    rounding and bit-reproducible); False reports the backend's own answer, whose
    last digits may vary from run to run. Either way ``metrics`` measure the
    backend's own answer.
    Frames that fail a check are kept and listed in ``Result.failures``; frames the
    muscles cannot produce are diagnosed in ``Result.infeasible``.
    """
    with single_threaded():
        return _solve(case, solver, form, formulation, lambda_star, tolerances, reserves,
                      fallback, time_limit, polish)


def _solve(case, solver, form, formulation, lambda_star, tolerances, reserves, fallback,
           time_limit, polish) -> Result:
    chain = SolverChain.of(solver or DEFAULT_SOLVER, fallback, time_limit)
    primary = chain.solvers[0]
    if form != "reduced" and hasattr(primary, "solve_frames"):
        raise MskqpError(f"solver '{label(primary)}' solves the reduced form only; use "
                         "form 'reduced' or a QP backend such as proxqp:tight for the full form")
    spec = SolverSpec(primary.backend, primary.path, primary.profile)
    tol = tolerances or Tolerances()
    start = time.perf_counter()
    so = prepare(case, form=form, formulation=formulation, lambda_star=lambda_star,
                 reserves=reserves)
    prepared = time.perf_counter()
    F, nm = so.frames, so.nm
    if chain.batches(so):
        batch = chain.solve_batch(so, tol)
        ok, answers = batch.checks.ok, batch.checks.optimum
        activations = np.where(ok[:, None], answers[:, :nm], np.nan)
        tau = np.where(ok[:, None], so.reserve_moments(answers.T).T, np.nan)
        a_solver = batch.solution.x[:, :nm].copy()
        retried, outcome_of = batch.retried, batch.outcome
    else:
        outcomes = chain.solve_all(so, tol)
        ok = np.array([out.check.ok for out in outcomes])
        activations, tau = np.full((F, nm), np.nan), np.full((F, so.nr), np.nan)
        a_solver = np.full((F, nm), np.nan)
        retried, outcome_of = dict(enumerate(outcomes)), outcomes.__getitem__
    multipliers = None if polish else np.full((F, so.m), np.nan)
    for k, out in retried.items():  # frames answered one at a time
        ok[k] = out.check.ok
        if out.check.ok and polish:
            activations[k] = out.check.optimum[:nm]
            tau[k] = so.reserve_moments(out.check.optimum)
        elif out.a is not None:
            activations[k] = out.a
            tau[k] = out.tau if so.nr else tau[k]
            if multipliers is not None and out.lam is not None:
                multipliers[k] = out.lam
        a_solver[k] = out.a if out.a is not None else np.nan
    if multipliers is not None:  # unpolished: the backends' own λ, else from the answer
        derived = ~np.isfinite(multipliers).all(axis=1) & np.isfinite(activations).all(axis=1)
        if derived.any():
            multipliers[derived] = so.multipliers_of(activations, tau)[derived]
    infeasible = []
    for k in map(int, np.flatnonzero(~ok)):
        diagnosis = None if so.nr else diagnose_frame(so, k, tol.eom)
        if diagnosis is not None:
            outcome_of(k).check.failures.insert(0, str(diagnosis))  # the list metrics report
            infeasible.append(diagnosis)
    objective = so.case.model.specific_tension**2 * so.stress_objective(a_solver)
    times = so.motion.t

    def metrics() -> list[FrameMetrics]:
        out = []
        for k in range(F):
            o = outcome_of(k)
            out.append(FrameMetrics(k, float(times[k]), o.solver, str(o.solution.status),
                                    o.solution.iterations, o.seconds, float(objective[k]),
                                    o.check, o.rejected))
        return out

    timings = {"kinematics_s": prepared - start,
               "optimization_s": time.perf_counter() - prepared}
    return Result(so, activations, multipliers, metrics, spec, primary.options,
                  formulation, tol, timings, certified=ok, reserves=tau,
                  infeasible=tuple(infeasible),
                  fallback=tuple(chain.labels[1:]), time_limit=chain.time_limit, polished=polish)
