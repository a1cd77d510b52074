"""Everything the batch layer asks of the rest of mskqp, each in one small function.

A batch loads models, varies their parameters, solves them and writes their data
reports only through the functions here, so a change of the model schema or of the
pipeline's entry points is a change of one function in this module.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .. import DEFAULT_FORM, Case, MskqpError, Result, load_case, solve, write_report

# Parameters a plan may vary: plan name -> (schema field, factor from plan units to SI).
# Plan units are the model file's (docs/model-format.md): N, m, degrees, m/s, Pa; the
# pennation angle also as alpha0 in rad, the field's own name and unit.
MTU_PARAMETERS: dict[str, tuple[str, float]] = {
    "F0": ("F0", 1.0), "l0": ("l0", 1.0), "l_s": ("l_s", 1.0), "alpha0": ("alpha0", 1.0),
    "alpha0_deg": ("alpha0", math.pi / 180.0), "v0": ("v0", 1.0), "weight": ("weight", 1.0),
}
MODEL_PARAMETERS: dict[str, tuple[str, float]] = {"specific_tension": ("specific_tension", 1.0)}
# Parameters of the processing of a recorded motion (Hz), applied by loading it again.
MOTION_PARAMETERS = ("lowpass",)
# Bounds of each parameter in plan units (lower exclusive unless listed as inclusive).
PARAMETER_BOUNDS: dict[str, tuple[float, float]] = {
    "F0": (0.0, math.inf), "l0": (0.0, math.inf), "l_s": (0.0, math.inf),
    "alpha0": (0.0, math.pi / 2), "alpha0_deg": (0.0, 90.0), "v0": (0.0, math.inf),
    "weight": (0.0, math.inf), "specific_tension": (0.0, math.inf), "lowpass": (0.0, math.inf),
}
INCLUSIVE_LOWER = {"alpha0", "alpha0_deg"}  # a pennation angle of 0 is a parallel-fibred muscle

# The per-MTU time series a batch keeps in results.parquet: name -> unit (the data
# report's column names).
QUANTITIES: dict[str, str] = {"a": "-", "F_MT": "N", "F_CE": "N", "F_PE": "N"}

# The recorded-data options of a plan (keyword arguments of load_case), and the options of
# mskqp.solve, with their defaults: every option of mskqp run that a trial can take.
INPUT_OPTIONS = ("lowpass", "processing", "angles", "loads", "start", "end")
SOLVE_DEFAULTS: dict[str, Any] = {
    "solver": None, "fallback": (), "form": DEFAULT_FORM, "formulation": "fcc",
    "reserves": None, "time_limit": None, "objective": None, "curves": None,
    "passive": True, "cos_alpha": True,
}


@dataclass(frozen=True)
class Setting:
    """One parameter of one trial: ``mtu`` (None for a parameter of the whole model),
    ``parameter`` (a key of :data:`MTU_PARAMETERS`, :data:`MODEL_PARAMETERS` or one of
    :data:`MOTION_PARAMETERS`) and
    ``value``, a factor on the model's own value if ``scale`` else a value in plan units."""

    mtu: str | None
    parameter: str
    value: float
    scale: bool


def load_model(spec: str, base: Path, motion: str | None = None,
               inputs: dict[str, Any] | None = None) -> Case:
    """The model a plan names (a file relative to the plan's folder, a shipped case name or
    a generated chain spec ``chain:…``), driven by ``motion`` (a file relative to the
    plan's folder, None: the model's own) and the recorded-data ``inputs``."""
    def local(name: str) -> str | Path:
        return base / name if (base / name).exists() else name

    given = {k: (local(v) if k == "loads" else v) for k, v in (inputs or {}).items()}
    model = spec if spec.startswith("chain:") else local(spec)
    case = load_case(model, motion=local(motion) if motion else None, **given)
    if not isinstance(case, Case):  # OpenSim's objects neither travel to workers nor vary
        raise MskqpError(f"{spec}: an OpenSim model; a batch runs mskqp's own models (case "
                         "files, shipped cases, chains): solve it with mskqp run MODEL.osim "
                         "--motion FILE")
    return case


def mtu_names(case: Case) -> list[str]:
    return [m.name for m in case.model.mtus]


def option_choices() -> dict[str, tuple[str, ...]]:
    """The choices of the options of :func:`mskqp.solve` and :func:`mskqp.load_case`
    that take a name from a list."""
    from ..curves import CURVE_SETS
    from ..kinematics.formulations import FORMULATIONS
    from ..model.loader import ANGLE_UNITS
    from ..motion.processing import METHODS
    from ..problem.static_optimization import FORMS

    return {"form": tuple(FORMS), "formulation": tuple(FORMULATIONS),
            "curves": tuple(CURVE_SETS), "processing": tuple(METHODS),
            "angles": tuple(ANGLE_UNITS)}


def canonical_solver(spec: str) -> str:
    """``backend/path:profile`` of a solver specification; raises
    :class:`~mskqp.errors.SolverUnavailable` for one that is unknown or not installed."""
    from ..backends import parse_spec

    return str(parse_spec(spec))


def canonical_objective(name: str) -> str:
    """The canonical name of an objective; ValueError for one that is unknown."""
    from ..model.objective import parse_objective

    return parse_objective(name).name


def settled(case: Case, options: dict[str, Any]) -> tuple[Case, dict[str, Any]]:
    """``case`` and ``options`` with every default an option leaves to the model made
    explicit (the curve set applied to the MTUs, the objective and solver named), so that
    the same computation always has the same case and options, however the plan says it."""
    from ..pipeline.prepare import objective_name, with_curves
    from ..pipeline.solve import DEFAULT_INEQUALITY_SOLVER, DEFAULT_SOLVER
    from ..problem.objectives import adds_inequalities

    settled = dict(options, curves=None)
    settled["objective"] = objective_name(case, options["objective"])
    if options["solver"] is None:
        rows = adds_inequalities(settled["objective"])
        settled["solver"] = canonical_solver(DEFAULT_INEQUALITY_SOLVER if rows
                                             else DEFAULT_SOLVER)
    return with_curves(case, options["curves"]), settled


def apply_parameters(case: Case, settings: Sequence[Setting]) -> Case:
    """``case`` with every setting of its model applied: a new model made with the schema's
    own types (``case`` is unchanged; settings of :data:`MOTION_PARAMETERS` are the
    loading's, :func:`load_model`)."""
    settings = [s for s in settings if s.parameter not in MOTION_PARAMETERS]
    if not settings:
        return case
    model = case.model
    mtu_changes: dict[str, dict[str, float]] = {}
    model_changes: dict[str, float] = {}
    by_name = {m.name: m for m in model.mtus}
    for s in settings:
        if s.mtu is None:
            field, unit = MODEL_PARAMETERS[s.parameter]
            base = getattr(model, field)
            model_changes[field] = base * s.value if s.scale else s.value * unit
        else:
            field, unit = MTU_PARAMETERS[s.parameter]
            base = getattr(by_name[s.mtu], field)
            mtu_changes.setdefault(s.mtu, {})[field] = base * s.value if s.scale \
                else s.value * unit
    mtus = tuple(dataclasses.replace(m, **mtu_changes[m.name]) if m.name in mtu_changes else m
                 for m in model.mtus)
    varied = dataclasses.replace(model, mtus=mtus, **model_changes,
                                 description=f"{model.description} (parameters varied by a "
                                             "batch plan: see trial.json)")
    return dataclasses.replace(case, model=varied)


def _canonical(value: Any) -> Any:
    """A JSON value standing for ``value``: dataclasses field by field (with their type),
    arrays and recorded data by a digest of their content, floats exactly."""
    digest = getattr(value, "digest", None)
    if isinstance(digest, bytes):  # recorded tables and loads: equal by their content
        return {"digest": digest.hex()}
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {"type": type(value).__name__,
                **{f.name: _canonical(getattr(value, f.name)) for f in dataclasses.fields(value)}}
    if isinstance(value, np.ndarray):
        data = np.ascontiguousarray(value)
        return {"array": hashlib.sha256(data.tobytes()).hexdigest(), "shape": data.shape,
                "dtype": str(data.dtype)}
    if isinstance(value, (tuple, list)):
        return [_canonical(v) for v in value]
    if isinstance(value, dict):
        return {str(k): _canonical(v) for k, v in value.items()}
    if isinstance(value, Path):
        return str(value)
    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    return value


def case_text(case: Case) -> str:
    """A canonical text of everything a case holds except where its model was read from,
    for naming trials by content: the same case gives the same text in any process (floats
    are written exactly, keys sorted)."""
    content = _canonical(dataclasses.replace(case, model=dataclasses.replace(case.model,
                                                                             source=None)))
    return json.dumps(content, sort_keys=True, separators=(",", ":"))


def solve_case(case: Case, options: dict[str, Any]) -> Result:
    """One trial's solve; ``options`` are keyword arguments of :func:`mskqp.solve`."""
    return solve(case, **options)


def report_files(result: Result) -> dict[str, bytes]:
    """The data report of a solved case as file name -> content, written by
    :func:`mskqp.write_report` into a private temporary folder (a worker need not see the
    batch's folder: the process that gathers the results writes them)."""
    with tempfile.TemporaryDirectory(prefix="mskqp-trial-") as tmp:
        folder = write_report(result, tmp)
        return {p.relative_to(folder).as_posix(): p.read_bytes()
                for p in sorted(folder.rglob("*")) if p.is_file()}


def quantities(result: Result) -> dict[str, np.ndarray]:
    """The :data:`QUANTITIES` of a solved case, (frames, MTUs) each, NaN on failed frames."""
    return {"a": result.a, "F_MT": result.F_mt, "F_CE": result.F_ce, "F_PE": result.F_pe}


def objective(result: Result) -> tuple[str, str, np.ndarray]:
    """The objective's name, its unit and its value (frames,) at the reported
    activations (NaN on failed frames)."""
    term = result.problem.objective
    with np.errstate(invalid="ignore"):
        return term.name, term.unit, np.asarray(term.value(result.muscles, result.a), float)


def failure_lines(result: Result) -> list[str]:
    """One line per frame that failed certification."""
    return [str(f) for f in result.failures]
