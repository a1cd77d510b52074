"""Checks of the arguments of mskqp's public functions, before any work.

A wrong type raises :class:`~mskqp.errors.ArgumentTypeError` (a ``TypeError``), a value
out of its set or range :class:`~mskqp.errors.ArgumentValueError` (a ``ValueError``);
both are :class:`~mskqp.errors.MskqpError`, so the command line prints them in one line.
Each message names the argument, what was given and what is allowed.
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterable
from typing import Any

from ..curves import CURVE_SETS
from ..errors import ArgumentTypeError, ArgumentValueError, given, positive
from ..kinematics.formulations import FORMULATIONS
from ..model.loader import ANGLE_UNITS
from ..model.objective import NAMES as OBJECTIVES
from ..model.objective import parse_objective
from ..motion.processing import METHODS
from ..problem.reserves import OPTIMAL_FORCE
from ..problem.static_optimization import FORMS, LAMBDA_STAR_MODES
from .certify import Tolerances

SPEC = "a solver specification 'backend[/path][:profile]' (a str) or a FrameSolver"


def _or(choices: Iterable[str]) -> str:
    quoted = [f"'{c}'" for c in choices]
    return quoted[0] if len(quoted) == 1 else f"{', '.join(quoted[:-1])} or {quoted[-1]}"


def choice(argument: str, value: Any, choices: Iterable[str], what: str,
           optional: bool = False) -> str | None:
    """``value`` if it is one of ``choices`` (the ``what`` of its argument), or None when
    ``optional``."""
    choices = tuple(choices)
    if optional and value is None:
        return None
    if not isinstance(value, str):
        raise ArgumentTypeError(f"{argument}={given(value)}: must be a str, one of "
                                f"{_or(choices)}{' (or None)' if optional else ''}")
    if value not in choices:
        raise ArgumentValueError(f"{argument}={value!r} is not {what}; choose {_or(choices)}")
    return value


def number(argument: str, value: Any, unit: str) -> float | None:
    """``value`` as a float if it is None or a finite number (in ``unit``)."""
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ArgumentTypeError(f"{argument}={given(value)}: must be a number ({unit}) or None")
    if not math.isfinite(value):
        raise ArgumentValueError(f"{argument}={value!r}: must be a finite number ({unit}) or "
                                 "None")
    return float(value)


def boolean(argument: str, value: Any, optional: bool = False) -> bool | None:
    if optional and value is None:
        return None
    if not isinstance(value, bool):
        default = " (or None for the model's default)" if optional else ""
        raise ArgumentTypeError(f"{argument}={given(value)}: must be True or False{default}")
    return value


def instance(argument: str, value: Any, types: type | tuple[type, ...], what: str) -> None:
    if not isinstance(value, types):
        raise ArgumentTypeError(f"{argument}={given(value)}: must be {what}")


def path(argument: str, value: Any, what: str, optional: bool = False) -> None:
    """A file-system path (str or os.PathLike), not empty; or None when ``optional``."""
    if optional and value is None:
        return
    if not isinstance(value, (str, os.PathLike)):
        raise ArgumentTypeError(f"{argument}={given(value)}: must be {what} (a str or a "
                                "pathlib.Path)")
    if not os.fspath(value).strip():
        raise ArgumentValueError(f"{argument}={value!r}: an empty path; give {what}")


def _is_solver(value: Any) -> bool:
    return isinstance(value, str) or callable(getattr(value, "solve_batch", None))


def case_options(motion: Any, lowpass: Any, loads: Any, start: Any, end: Any,
                 processing: Any, angles: Any) -> None:
    """The recorded-data arguments of :func:`mskqp.load_case`."""
    path("motion", motion, "a motion file (.mot, .sto or .csv)", optional=True)
    positive("lowpass", lowpass, "the low-pass cut-off, Hz")
    path("loads", loads, "an OpenSim ExternalLoads file (.xml)", optional=True)
    number("start", start, "the analysis window's start, s")
    number("end", end, "the analysis window's end, s")
    choice("processing", processing, METHODS, "a processing of recorded motions",
           optional=True)
    choice("angles", angles, ANGLE_UNITS, "a unit of angles", optional=True)


def problem_options(form: Any, formulation: Any, lambda_star: Any, reserves: Any,
                    objective: Any, curves: Any, passive: Any, cos_alpha: Any) -> None:
    """The arguments :func:`mskqp.prepare` and :func:`mskqp.solve` share."""
    choice("form", form, FORMS, "a QP form")
    choice("formulation", formulation, FORMULATIONS, "a multibody formulation")
    choice("lambda_star", lambda_star, LAMBDA_STAR_MODES, "a λ* mode")
    positive("reserves", reserves, OPTIMAL_FORCE)
    if objective is not None:
        if not isinstance(objective, str):
            raise ArgumentTypeError(f"objective={given(objective)}: must be a str, one of "
                                    f"{OBJECTIVES} (or None for the model's own)")
        try:
            parse_objective(objective)
        except ValueError as exc:
            raise ArgumentValueError(f"objective={objective!r}: {exc}") from None
    choice("curves", curves, CURVE_SETS, "a curve set", optional=True)
    boolean("passive", passive, optional=True)
    boolean("cos_alpha", cos_alpha, optional=True)


def solver_options(solver: Any, fallback: Any, tolerances: Any, time_limit: Any,
                   polish: Any) -> tuple[Any, ...]:
    """The arguments of :func:`mskqp.solve` about its solver chain; returns ``fallback`` as
    a tuple (it may be any iterable, read once)."""
    if solver is not None and not _is_solver(solver):
        raise ArgumentTypeError(f"solver={given(solver)}: must be {SPEC}, or None for the "
                                "default")
    if isinstance(solver, str) and not solver.strip():
        raise ArgumentValueError(f"solver={solver!r}: an empty specification; give "
                                 "'backend[/path][:profile]' (e.g. 'osqp:high'), or None for "
                                 "the default")
    if isinstance(fallback, (str, bytes)):
        raise ArgumentTypeError(f"fallback={given(fallback)}: must be a list of solvers, not "
                                f"one string; use fallback=[{fallback!r}]")
    if not isinstance(fallback, Iterable):
        raise ArgumentTypeError(f"fallback={given(fallback)}: must be a list (or tuple) of "
                                "solvers")
    fallback = tuple(fallback)
    for k, s in enumerate(fallback):
        if not _is_solver(s):
            raise ArgumentTypeError(f"fallback[{k}]={given(s)}: must be {SPEC}")
    if tolerances is not None:
        instance("tolerances", tolerances, Tolerances, "a mskqp.Tolerances or None")
    positive("time_limit", time_limit, "s per backend call")
    boolean("polish", polish)
    return fallback
