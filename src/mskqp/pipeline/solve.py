"""The pipeline: case → kinematics → muscles → problem → solver chain → certified Result.

:func:`solve` is what analysis code calls: it prints nothing and writes no file.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ..backends import FrameSolver, SolverSpec
from ..model import Case
from ..problem.static_optimization import StaticOptimization
from .arguments import problem_options, solver_options
from .certify import Tolerances
from .chain import ChainRun, SolverChain
from .diagnose import Infeasibility, diagnose_frame
from .prepare import DEFAULT_FORM, prepare
from .result import Result
from .threads import single_threaded

DEFAULT_SOLVER = "exact"


def solve(case: Case | str | Path, solver: str | FrameSolver | None = None,
          form: str = DEFAULT_FORM, formulation: str = "fcc", lambda_star: str = "bound",
          tolerances: Tolerances | None = None, reserves: float | None = None,
          fallback: Sequence[str | FrameSolver] = (), time_limit: float | None = None,
          polish: bool = True) -> Result:
    """Muscle activations and forces of every frame of ``case``, each frame certified.

    ``solver``: ``backend[/path][:profile]`` (default :data:`DEFAULT_SOLVER`) or a
    :class:`~mskqp.backends.FrameSolver`; ``form``: ``"full"`` (activations and
    multipliers) or ``"reduced"`` (activations only); ``formulation``: ``"fcc"`` or
    ``"euler"``; ``lambda_star``: ``"bound"`` (|λ*| ≤ 1e-15, the benchmark's setting) or
    ``"fixed"`` (λ* removed, fixed at 0).
    ``reserves``: WEIGHT of one reserve moment per muscle-driven angle, penalised by
    WEIGHT·τ² (τ in N·m; :class:`mskqp.problem.terms.Reserves`); None for none.
    ``fallback``: backends tried in order on the frames the previous ones fail;
    ``time_limit``: wall seconds per backend call, slower answers are rejected
    (:mod:`mskqp.pipeline.chain`). ``polish``: report each certified frame's exact optimum
    on the active set the backend found, the one certification verifies (accurate to
    rounding and bit-reproducible); False reports the backend's own answer, whose
    last digits may vary from run to run. Either way ``metrics`` measure the
    backend's own answer.
    Frames that fail a check are kept and listed in ``Result.failures``; frames the
    muscles cannot produce are diagnosed in ``Result.infeasible``.
    """
    # Extreme but valid numbers (F0 = 1e308 N) overflow inside the QP data and the backends:
    # every frame's answer is certified from its vectors, which turns such a frame into a
    # failed one with its reasons, so floating-point warnings would only repeat them.
    problem_options(form, formulation, lambda_star, reserves)
    fallback = solver_options(solver, fallback, tolerances, time_limit, polish)
    with single_threaded(), np.errstate(all="ignore"):
        chain = SolverChain.of(solver or DEFAULT_SOLVER, fallback, time_limit)
        chain.check_form(form)
        tol = tolerances or Tolerances()
        start = time.perf_counter()
        problem = prepare(case, form=form, formulation=formulation, lambda_star=lambda_star,
                          reserves=reserves)
        prepared = time.perf_counter()
        run = chain.solve(problem, form, tol)
        infeasible = _diagnose(problem, run, tol)
        timings = {"kinematics_s": prepared - start,
                   "optimization_s": time.perf_counter() - prepared}
        primary = chain.solvers[0]
        return _result(problem, run, polish, SolverSpec(primary.backend, primary.path,
                                                        primary.profile),
                       primary.options, formulation, tol, timings, infeasible,
                       tuple(chain.labels[1:]), chain.time_limit)


def _diagnose(problem: StaticOptimization, run: ChainRun,
              tol: Tolerances) -> tuple[Infeasibility, ...]:
    """Diagnose every failed frame (without reserves, which make every frame feasible);
    the diagnosis leads the frame's reasons."""
    if problem.nr:
        return ()
    out = []
    for k in sorted(run.checks.failures):
        diagnosis = diagnose_frame(problem, k, tol.eom)
        if diagnosis is not None:
            run.checks.failures[k].insert(0, str(diagnosis))
            out.append(diagnosis)
    return tuple(out)


def _result(problem: StaticOptimization, run: ChainRun, polish: bool, spec: SolverSpec,
            options: dict, formulation: str, tol: Tolerances, timings: dict[str, float],
            infeasible: tuple[Infeasibility, ...], fallback: tuple[str, ...],
            time_limit: float | None) -> Result:
    """The Result of a chain run: the polished optimum (or the backends' own answers) on
    certified frames, NaN on the others."""
    nm = problem.nm
    ok = run.checks.ok
    a_solver, lam_solver, tau_solver = problem.unpack(run.x)
    answer = run.checks.optimum if polish else run.x
    a = np.where(ok[:, None], answer[:, :nm], np.nan)
    tau = np.where(ok[:, None], problem.reserve_moments(answer), np.nan)
    multipliers = None
    if not polish:  # the backends' own λ where they give them, else from the activations
        derived = problem.multipliers_of(a, tau)
        multipliers = derived if lam_solver is None else np.where(
            np.isfinite(lam_solver).all(axis=1)[:, None], lam_solver, derived)
        multipliers = np.where(ok[:, None], multipliers, np.nan)
    objective = problem.objective.value(problem.muscles, a_solver)
    return Result(problem, formulation, spec, dict(options), fallback, time_limit, tol, timings,
                  ok, a, tau, multipliers, run, objective, infeasible, polish)
