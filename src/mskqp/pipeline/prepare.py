"""Case → kinematics → muscles → the static-optimization problem of every frame; an
OpenSim model's problem from OpenSim's own computation of every frame (:mod:`mskqp.osim`)."""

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
from ..osim.case import OsimCase
from ..osim.problem import OPENSIM_OBJECTIVE, OsimProblem, osim_problem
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


def with_curves(case: Case | OsimCase, curves: str | None) -> Case | OsimCase:
    """``case`` with every MTU on the curve set ``curves`` (None: as the model gives); an
    OpenSim model's case as it is (its problem applies the curve set)."""
    if curves is None:
        return case
    if curves not in CURVE_SETS:
        raise MskqpError(f"unknown curve set '{curves}'; known: {', '.join(CURVE_SETS)}")
    if isinstance(case, OsimCase):
        return case
    mtus = tuple(replace(m, curves=curves) for m in case.model.mtus)
    return replace(case, model=replace(case.model, mtus=mtus))


def objective_name(case: Case | OsimCase, objective: str | None) -> str:
    """The canonical name of the objective a run asks for (None: the model's own; an
    OpenSim model's: ``activation``, as its StaticOptimization)."""
    default = OPENSIM_OBJECTIVE if isinstance(case, OsimCase) else case.model.objective
    try:
        return parse_objective(default if objective is None else objective).name
    except ValueError as exc:
        raise MskqpError(str(exc)) from None


def check_osim_settings(case: OsimCase, form: str, formulation: str, lambda_star: str) -> None:
    """Refuse the settings of mskqp's own formulations for an OpenSim model."""
    for option, value, allowed in (("form", form, DEFAULT_FORM), ("formulation", formulation,
                                                                   "fcc"),
                                   ("lambda_star", lambda_star, "bound")):
        if value != allowed:
            raise MskqpError(f"{case.source}: {option} '{value}' applies to mskqp's own models; "
                             "an OpenSim model is computed by OpenSim and solved in the "
                             "reduced form (one moment balance per free coordinate)")


def prepare(case: Case | OsimCase | str | Path, form: str = DEFAULT_FORM,
            formulation: str = "fcc", lambda_star: str = "bound",
            reserves: float | None = None, objective: str | None = None,
            curves: str | None = None, passive: bool | None = None,
            cos_alpha: bool | None = None) -> StaticOptimization | OsimProblem:
    """Kinematics and muscle states of every frame, and the problem built over them.

    ``objective``: its name (None: the model's); ``curves``: a curve set for every MTU
    (None: the model's); ``passive`` False: no passive muscle force; ``cos_alpha`` False:
    the fibre force taken along the path without the pennation's cos α
    (:func:`mskqp.muscles.hill.muscle_state`); None: the model's default (on and on for
    mskqp's models; an OpenSim model's as its StaticOptimization, :mod:`mskqp.osim.problem`).
    Every user mistake the computation reveals raises a located :class:`MskqpError` here,
    before any QP is solved.
    """
    problem_options(form, formulation, lambda_star, reserves, objective, curves, passive,
                    cos_alpha)
    case = with_curves(load_case(case), curves)
    name = objective_name(case, objective)
    if isinstance(case, OsimCase):
        check_osim_settings(case, form, formulation, lambda_star)
        return osim_problem(case, name, curves, passive, cos_alpha, reserves)
    passive = True if passive is None else passive
    cos_alpha = True if cos_alpha is None else cos_alpha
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
