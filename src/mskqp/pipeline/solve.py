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
from ..problem.objectives import adds_inequalities
from ..osim.case import OsimCase
from ..osim.problem import OsimProblem
from ..problem.base import Problem
from .arguments import problem_options, solver_options
from .cases import load_case
from .certify import Tolerances
from .chain import ChainRun, SolverChain
from .diagnose import Infeasibility, diagnose_frame
from .prepare import DEFAULT_FORM, objective_name, prepare, with_curves
from .osim_result import OsimResult
from .result import Result
from .threads import single_threaded

DEFAULT_SOLVER = "exact"
OSIM_FORMULATION = "opensim"  # an OpenSim model's mechanics: OpenSim's own (Simbody)
# the default for an objective with inequality rows (minmax), which the exact backend lacks
DEFAULT_INEQUALITY_SOLVER = "clarabel/native:tight"


def solve(case: Case | OsimCase | str | Path, solver: str | FrameSolver | None = None,
          form: str = DEFAULT_FORM, formulation: str = "fcc", lambda_star: str = "bound",
          tolerances: Tolerances | None = None, reserves: float | None = None,
          fallback: Sequence[str | FrameSolver] = (), time_limit: float | None = None,
          polish: bool = True, objective: str | None = None, curves: str | None = None,
          passive: bool | None = None, cos_alpha: bool | None = None) -> Result:
    """Muscle activations and forces of every frame of ``case``, each frame certified.

    ``solver``: ``backend[/path][:profile]`` (default :data:`DEFAULT_SOLVER`, and
    :data:`DEFAULT_INEQUALITY_SOLVER` for ``minmax``) or a
    :class:`~mskqp.backends.FrameSolver`; ``form``: ``"full"`` (activations and
    multipliers) or ``"reduced"`` (activations only); ``formulation``: ``"fcc"`` or
    ``"euler"``; ``lambda_star``: ``"bound"`` (|λ*| ≤ 1e-15, the benchmark's setting) or
    ``"fixed"`` (λ* removed, fixed at 0).
    ``reserves``: the optimal force τ_opt (N·m) of one reserve moment τ per muscle-driven
    angle, penalised by (τ/τ_opt)², as an OpenSim reserve actuator: a reserve of τ_opt costs
    as much as one muscle at full isometric force (:mod:`mskqp.problem.reserves`; OpenSim's
    usual reserve is 1 N·m); None for none.
    ``fallback``: backends tried in order on the frames the previous ones fail;
    ``time_limit``: wall seconds per backend call, slower answers are rejected
    (:mod:`mskqp.pipeline.chain`). ``polish``: report each certified frame's exact optimum
    on the active set the backend found, the one certification verifies (accurate to
    rounding and bit-reproducible); False reports the backend's own answer, whose
    last digits may vary from run to run. Either way ``metrics`` measure the
    backend's own answer.
    ``objective``: what to minimise — ``stress``, ``activation``, ``activation:P`` or
    ``minmax`` (:mod:`mskqp.problem.objectives`; None: the model's own, ``stress`` unless
    its file says otherwise, ``activation`` for an OpenSim model); ``curves``: a curve set
    for every MTU (``silva2003``, ``degroote2016``, ``thelen2003``; None: the model's);
    ``passive`` False drops the passive muscle force from the equations and the objective;
    ``cos_alpha`` False takes the fibre force along the path without the pennation's cos α
    (as OpenSim 4.6's StaticOptimization takes a DeGrooteFregly2016Muscle's). None: the
    model's default, on for mskqp's models; for an OpenSim model (a case
    :func:`load_case` made of a ``.osim`` file) OpenSim's StaticOptimization's: no passive
    force, each muscle class's own force (:mod:`mskqp.osim.problem`), and ``form``,
    ``formulation`` and ``lambda_star`` keep their defaults.
    Frames that fail a check are kept and listed in ``Result.failures``; frames the
    muscles cannot produce are diagnosed in ``Result.infeasible``.
    """
    # Extreme but valid numbers (F0 = 1e308 N) overflow inside the QP data and the backends:
    # every frame's answer is certified from its vectors, which turns such a frame into a
    # failed one with its reasons, so floating-point warnings would only repeat them.
    problem_options(form, formulation, lambda_star, reserves, objective, curves, passive,
                    cos_alpha)
    fallback = solver_options(solver, fallback, tolerances, time_limit, polish)
    with single_threaded(), np.errstate(all="ignore"):
        case = with_curves(load_case(case), curves)
        name = objective_name(case, objective)
        chain = solver_chain(case, name, solver, fallback, time_limit, form)
        tol = tolerances or Tolerances()
        start = time.perf_counter()
        problem = prepare(case, form=form, formulation=formulation, lambda_star=lambda_star,
                          reserves=reserves, objective=name, passive=passive,
                          cos_alpha=cos_alpha)
        prepared = time.perf_counter()
        run = chain.solve(problem, form, tol)
        infeasible = _diagnose(problem, run, tol)
        timings = {"kinematics_s": prepared - start,
                   "optimization_s": time.perf_counter() - prepared}
        primary = chain.solvers[0]
        if isinstance(problem, OsimProblem):
            formulation = OSIM_FORMULATION
        return _result(problem, run, polish, SolverSpec(primary.backend, primary.path,
                                                        primary.profile),
                       primary.options, formulation, tol, timings, infeasible,
                       tuple(chain.labels[1:]), chain.time_limit)


def solver_chain(case: Case | OsimCase, objective: str, solver: str | FrameSolver | None = None,
                 fallback: Sequence[str | FrameSolver] = (), time_limit: float | None = None,
                 form: str = DEFAULT_FORM) -> SolverChain:
    """The solver chain :func:`solve` runs for ``case`` and its objective (its name),
    refusing a form or an objective's inequality rows that a backend cannot take."""
    rows = adds_inequalities(objective)
    default = DEFAULT_INEQUALITY_SOLVER if rows else DEFAULT_SOLVER
    chain = SolverChain.of(solver or default, fallback, time_limit)
    chain.check_form(form)
    if rows:
        chain.check_inequalities(objective)
    return chain


def _diagnose(problem: Problem, run: ChainRun,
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


def _result(problem: Problem, run: ChainRun, polish: bool, spec: SolverSpec,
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
    kind = OsimResult if isinstance(problem, OsimProblem) else Result
    return kind(problem, formulation, spec, dict(options), fallback, time_limit, tol, timings,
                  ok, a, tau, multipliers, run, objective, infeasible, polish)
