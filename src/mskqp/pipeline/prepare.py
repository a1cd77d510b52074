"""Case → kinematics → muscles → the static-optimization problem of every frame."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..kinematics.analysis import analyse
from ..kinematics.formulations import formulation_for
from ..model import Case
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


def prepare(case: Case | str | Path, form: str = DEFAULT_FORM, formulation: str = "fcc",
            lambda_star: str = "bound", reserves: float | None = None) -> StaticOptimization:
    """Kinematics and muscle states of every frame, and the problem built over them.

    Every user mistake the computation reveals raises a located :class:`MskqpError`
    here, before any QP is solved.
    """
    problem_options(form, formulation, lambda_star, reserves)
    case = load_case(case)
    with np.errstate(all="ignore"), located(case):  # non-finite values are checked below
        check_lengths(case)
        check_spans(case)
        check_drivers(case)
        f = formulation_for(case, formulation)
        motion = analyse(f, case.motion.times)
        check_motion(case, motion)
        paths = path_kinematics(case, f, motion.q, motion.qd)
        check_paths(case, motion, paths)
        muscles = muscle_state(case, paths.l_mt, paths.v_mt, motion.t)
        so = StaticOptimization(case, f, motion, paths, muscles, lambda_star_rows(case, f),
                                form=form, lambda_star=lambda_star, reserves=reserves)
        check_equations(case, f, motion, so.Q_known, so.R)
    return so
