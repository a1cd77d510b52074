"""Everything the batch layer asks of the rest of mskqp, each in one small function.

A batch loads models, varies their parameters, solves them and writes their data
reports only through the functions here, so a change of the model schema or of the
pipeline's entry points is a change of one function in this module.
"""

from __future__ import annotations

import dataclasses
import json
import math
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .. import DEFAULT_FORM, DEFAULT_SOLVER, Case, Result, load_case, solve

# Parameters a plan may vary: plan name -> (schema field, factor from plan units to SI).
# Plan units are the model file's (docs/model-format.md): N, m, degrees, m/s, Pa.
MTU_PARAMETERS: dict[str, tuple[str, float]] = {
    "F0": ("F0", 1.0), "l0": ("l0", 1.0), "l_s": ("l_s", 1.0),
    "alpha0_deg": ("alpha0", math.pi / 180.0), "v0": ("v0", 1.0),
}
CASE_PARAMETERS: dict[str, tuple[str, float]] = {"specific_tension": ("specific_tension", 1.0)}
# Bounds of each parameter in plan units (lower exclusive unless listed as inclusive).
PARAMETER_BOUNDS: dict[str, tuple[float, float]] = {
    "F0": (0.0, math.inf), "l0": (0.0, math.inf), "l_s": (0.0, math.inf),
    "alpha0_deg": (0.0, 90.0), "v0": (0.0, math.inf), "specific_tension": (0.0, math.inf),
}
INCLUSIVE_LOWER = {"alpha0_deg"}  # a pennation angle of 0 is a parallel-fibred muscle

# The per-MTU time series a batch keeps in results.parquet: name -> unit (the data
# report's column names).
QUANTITIES: dict[str, str] = {"a": "-", "F_MT": "N", "F_CE": "N", "F_PE": "N"}


@dataclass(frozen=True)
class Setting:
    """One parameter of one trial: ``mtu`` (None for a parameter of the whole model),
    ``parameter`` (a key of :data:`MTU_PARAMETERS` or :data:`CASE_PARAMETERS`) and
    ``value``, a factor on the model's own value if ``scale`` else a value in plan units."""

    mtu: str | None
    parameter: str
    value: float
    scale: bool


def load_model(spec: str, base: Path) -> Case:
    """The model a plan names: a file relative to the plan's folder, a shipped case name or
    a generated chain spec (``chain:…``)."""
    if not spec.startswith("chain:") and (base / spec).exists():
        return load_case(base / spec)
    return load_case(spec)


def mtu_names(case: Case) -> list[str]:
    return [m.name for m in case.mtus]


def solver_choices() -> tuple[tuple[str, ...], tuple[str, ...]]:
    """The QP forms and the multibody formulations :func:`mskqp.solve` accepts."""
    from ..pipeline.solve import FORMULATIONS
    from ..problem.static_optimization import FORMS

    return tuple(FORMS), tuple(FORMULATIONS)


def solve_defaults() -> dict[str, Any]:
    """The options of :func:`mskqp.solve` a plan may set, with their default values."""
    return {"solver": DEFAULT_SOLVER, "fallback": (), "form": DEFAULT_FORM,
            "formulation": "fcc", "reserves": None, "time_limit": None}


def canonical_solver(spec: str) -> str:
    """``backend/path:profile`` of a solver specification; raises
    :class:`~mskqp.errors.SolverUnavailable` for one that is unknown or not installed."""
    from ..backends import parse_spec

    return str(parse_spec(spec))


def apply_parameters(case: Case, settings: Sequence[Setting]) -> Case:
    """``case`` with every setting applied (a new case; ``case`` is unchanged)."""
    if not settings:
        return case
    mtu_changes: dict[str, dict[str, float]] = {}
    case_changes: dict[str, float] = {}
    by_name = {m.name: m for m in case.mtus}
    for s in settings:
        if s.mtu is None:
            field, unit = CASE_PARAMETERS[s.parameter]
            base = getattr(case, field)
            case_changes[field] = base * s.value if s.scale else s.value * unit
        else:
            field, unit = MTU_PARAMETERS[s.parameter]
            base = getattr(by_name[s.mtu], field)
            mtu_changes.setdefault(s.mtu, {})[field] = base * s.value if s.scale \
                else s.value * unit
    mtus = tuple(dataclasses.replace(m, **mtu_changes[m.name]) if m.name in mtu_changes else m
                 for m in case.mtus)
    return dataclasses.replace(case, mtus=mtus, **case_changes,
                               description=f"{case.description} (parameters varied by a batch "
                                           "plan: see trial.json)")


def model_text(case: Case) -> str:
    """A canonical text of everything a case holds except where it was read from, for
    naming trials by content: the same model gives the same text in any process on any
    machine (floats are written exactly, keys sorted)."""
    content = dataclasses.asdict(dataclasses.replace(case, source=None))
    return json.dumps(content, sort_keys=True, separators=(",", ":"))


def solve_case(case: Case, options: dict[str, Any]) -> Result:
    """One trial's solve; ``options`` are keyword arguments of :func:`mskqp.solve`."""
    return solve(case, **options)


def report_files(result: Result) -> dict[str, bytes]:
    """The data report of a solved case as file name -> content, written by
    :meth:`Result.write` into a private temporary folder (a worker need not see the
    batch's folder: the process that gathers the results writes them)."""
    with tempfile.TemporaryDirectory(prefix="mskqp-trial-") as tmp:
        folder = result.write(tmp)
        return {p.relative_to(folder).as_posix(): p.read_bytes()
                for p in sorted(folder.rglob("*")) if p.is_file()}


def quantities(result: Result) -> dict[str, np.ndarray]:
    """The :data:`QUANTITIES` of a solved case, (frames, MTUs) each, NaN on failed frames."""
    return {"a": result.a, "F_MT": result.F_mt, "F_CE": result.F_ce, "F_PE": result.F_pe}


def objective(result: Result) -> np.ndarray:
    """(frames,) Σ ((F_CE + F_PE)/PCSA)² in Pa², PCSA = F0/σ: the stress objective of the
    reported answer (NaN on failed frames)."""
    case = result.case
    F0 = np.array([m.F0 for m in case.mtus])
    return np.sum(((result.F_ce + result.F_pe) * case.specific_tension / F0) ** 2, axis=1)


def failure_lines(result: Result) -> list[str]:
    """One line per frame that failed certification."""
    return [str(f) for f in result.failures]
