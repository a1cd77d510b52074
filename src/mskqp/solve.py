"""The pipeline: case → kinematics → muscles → one QP per frame → certified result.

:func:`solve` is what analysis code calls: it prints nothing and writes no file.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from .backends import make_solver, parse_spec
from .kinematics.analysis import analyse
from .kinematics.base import Formulation
from .model import Case, load_case
from .muscles import muscle_state, path_kinematics
from .qp.build import StaticOptimization, lambda_star_rows
from .qp.certify import Tolerances, certify_frame
from .result import FrameMetrics, Result

DEFAULT_SOLVER = "proxqp:tight"
FORMULATIONS = ("fcc", "euler")


def formulation_for(case: Case, name: str = "fcc") -> Formulation:
    """The multibody formulation ``name`` of a case: ``"fcc"`` (FCC-GRB) or ``"euler"``
    (Cartesian coordinates with Euler parameters)."""
    if name == "fcc":
        from .kinematics.fcc import FCCFormulation

        return FCCFormulation(case)
    if name == "euler":
        from .kinematics.euler import EulerFormulation

        return EulerFormulation(case)
    raise ValueError(f"unknown formulation '{name}'; choose one of {', '.join(FORMULATIONS)}")


def prepare(case: Case | str | Path, form: str = "full", formulation: str = "fcc",
            lambda_star: str = "bound") -> StaticOptimization:
    """Kinematics and muscle states of every frame, and the QP builder over them."""
    case = load_case(case)
    f = formulation_for(case, formulation)
    motion = analyse(f, case.analysis.times)
    paths = path_kinematics(case, f, motion.q, motion.qd)
    muscles = muscle_state(case, paths.l_mt, paths.v_mt, motion.t)
    return StaticOptimization(case, f, motion, paths, muscles, lambda_star_rows(case, f),
                              form=form, lambda_star=lambda_star)


def solve(case: Case | str | Path, solver: str | None = None, form: str = "full",
          formulation: str = "fcc", lambda_star: str = "bound",
          tolerances: Tolerances | None = None) -> Result:
    """Muscle activations and forces of every frame of ``case``, each frame certified.

    ``solver``: ``backend[/path][:profile]`` (default :data:`DEFAULT_SOLVER`);
    ``form``: ``"full"`` (activations and multipliers) or ``"reduced"``
    (activations only); ``formulation``: one of :data:`FORMULATIONS`; ``lambda_star``: ``"bound"`` (|λ*| ≤ 1e-15, the
    benchmark's setting) or ``"fixed"`` (λ* removed, fixed at 0).
    Frames that fail a check are kept and listed in ``Result.failures``.
    """
    spec = parse_spec(solver or DEFAULT_SOLVER)
    backend = make_solver(spec)
    tol = tolerances or Tolerances()
    start = time.perf_counter()
    so = prepare(case, form=form, formulation=formulation, lambda_star=lambda_star)
    prepared = time.perf_counter()
    F, nm, m = so.frames, so.nm, so.m
    activations = np.full((F, nm), np.nan)
    multipliers = np.full((F, m), np.nan)
    metrics: list[FrameMetrics] = []
    x0 = None
    for k in range(F):
        qp = so.build(k)
        sol = backend.solve(qp, x0)
        a, lam, check = certify_frame(so, k, qp, sol, tol)
        if a is not None:
            activations[k], multipliers[k] = a, lam
            x0 = sol.x
        _, _, const = so.objective(k)
        objective = (np.nan if a is None else
                     so.case.specific_tension**2 * float(0.5 * a @ qp.P[:nm, :nm] @ a
                                                         + qp.q[:nm] @ a + const))
        metrics.append(FrameMetrics(k, float(so.motion.t[k]), str(spec), sol.status,
                                    sol.iterations, sol.solve_time, objective, check))
    timings = {"kinematics_s": prepared - start,
               "optimization_s": time.perf_counter() - prepared}
    return Result(so, activations, multipliers, metrics, spec, backend.options,
                  formulation, tol, timings)
