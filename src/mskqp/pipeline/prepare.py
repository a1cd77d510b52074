"""Case → kinematics → muscles → the static-optimization problem of every frame."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np

from ..curves import CURVE_SETS
from ..errors import MskqpError
from ..kinematics.analysis import analyse
from ..kinematics.formulations import formulation_for
from ..model import Case
from ..model.objective import parse_objective
from ..muscles import muscle_state, path_kinematics
from ..problem.static_optimization import StaticOptimization, lambda_star_rows
from .arguments import problem_options
from .cases import load_case
from .checks import (
    check_drivers,
    check_equations,
    check_lengths,
    check_motion,
    check_paths,
    check_spans,
    located,
)

DEFAULT_FORM = "reduced"


def with_curves(case: Case, curves: str | None) -> Case:
    """``case`` with every MTU on the curve set ``curves`` (None: as the model gives)."""
    if curves is None:
        return case
    if curves not in CURVE_SETS:
        raise MskqpError(f"unknown curve set '{curves}'; known: {', '.join(CURVE_SETS)}")
    mtus = tuple(replace(m, curves=curves) for m in case.model.mtus)
    return replace(case, model=replace(case.model, mtus=mtus))


def objective_name(case: Case, objective: str | None) -> str:
    """The canonical name of the objective a run asks for (None: the model's own)."""
    try:
        return parse_objective(case.model.objective if objective is None else objective).name
    except ValueError as exc:
        raise MskqpError(str(exc)) from None


def prepare(case: Case | str | Path, form: str = DEFAULT_FORM, formulation: str = "fcc",
            lambda_star: str = "bound", reserves: float | None = None,
            objective: str | None = None, curves: str | None = None, passive: bool = True,
            cos_alpha: bool = True) -> StaticOptimization:
    """Kinematics and muscle states of every frame, and the problem built over them.

    ``objective``: its name (None: the model's); ``curves``: a curve set for every MTU
    (None: the model's); ``passive`` False: no passive muscle force; ``cos_alpha`` False:
    the fibre force taken along the path without the pennation's cos α
    (:func:`mskqp.muscles.hill.muscle_state`). Every user mistake the computation
    reveals raises a located :class:`MskqpError` here, before any QP is solved.
    """
    problem_options(form, formulation, lambda_star, reserves, objective, curves, passive,
                    cos_alpha)
    case = with_curves(load_case(case), curves)
    name = objective_name(case, objective)
    with np.errstate(all="ignore"), located(case):  # non-finite values are checked below
        check_lengths(case)
        check_spans(case)
        check_drivers(case)
        f = formulation_for(case, formulation)
        motion = analyse(f, case.motion.times)
        check_motion(case, motion)
        paths = path_kinematics(case, f, motion.q, motion.qd)
        check_paths(case, motion, paths)
        muscles = muscle_state(case, paths.l_mt, paths.v_mt, motion.t, passive=passive,
                               cos_alpha=cos_alpha)
        so = StaticOptimization(case, f, motion, paths, muscles, lambda_star_rows(case, f),
                                form=form, lambda_star=lambda_star, reserves=reserves,
                                objective=name)
        check_equations(case, f, motion, so.Q_known, so.R)
    return so
