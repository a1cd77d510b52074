"""A batch plan (TOML): the models, the solver options and the parameter samples of a study.

Every key is documented in ``docs/batch.md``. Every mistake raises :class:`PlanError`,
located as ``PLAN: ITEM: what is wrong``, before anything is solved or written.
"""

from __future__ import annotations

import difflib
import math
import tomllib
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..errors import MskqpError
from . import adapter

METHODS = ("lhs", "random", "grid")
OPTION_KEYS = tuple(adapter.SOLVE_DEFAULTS)
PLAN_KEYS = ("name", "models", "motions", *OPTION_KEYS, *adapter.INPUT_OPTIONS, "sample")
SAMPLE_KEYS = ("method", "n", "seed", "vary")
VARY_KEYS = ("mtus", "parameter", "scale", "range", "values", "per_mtu")
RANGE_KINDS = ("scale", "range", "values")
PARAMETERS = (*adapter.MTU_PARAMETERS, *adapter.MODEL_PARAMETERS, *adapter.MOTION_PARAMETERS)


class PlanError(MskqpError):
    """A plan that cannot be run: ``PLAN: ITEM: what is wrong``."""

    def __init__(self, source: str, item: str, message: str) -> None:
        super().__init__(f"{source}: {item}: {message}" if item else f"{source}: {message}")


@dataclass(frozen=True)
class Vary:
    """One ``[[sample.vary]]`` table.

    ``mtus``: a glob over MTU names (None for a parameter of the whole model). ``kind``:
    ``"scale"`` (factors on the model's values in ``bounds``), ``"range"`` (values in
    ``bounds``, plan units) or ``"values"`` (the listed ``values``, plan units).
    ``per_mtu``: each matched MTU gets its own sampled number, else all share one.
    """

    item: str  # where it is in the plan, for messages: "sample.vary[0]"
    parameter: str
    mtus: str | None
    kind: str
    bounds: tuple[float, float] = (math.nan, math.nan)
    values: tuple[float, ...] = ()
    per_mtu: bool = True


@dataclass(frozen=True)
class Sample:
    """``[sample]``: ``n`` samples (lhs, random) or levels per dimension (grid)."""

    method: str
    n: int | None
    seed: int
    vary: tuple[Vary, ...]


@dataclass(frozen=True)
class Plan:
    """A parsed plan. ``motions``: motion files driving every model (empty: each model's
    own motion); ``inputs``: the other recorded-data keyword arguments of
    :func:`mskqp.load_case`; ``options``: keyword arguments of :func:`mskqp.solve` for
    every trial, defaults filled in and names canonical (so equal settings name equal
    trials)."""

    name: str
    source: str  # the plan file as given, for messages
    folder: Path  # model and motion paths are relative to it
    models: tuple[str, ...]
    options: dict[str, Any] = field(default_factory=dict)
    sample: Sample | None = None
    motions: tuple[str, ...] = ()
    inputs: dict[str, Any] = field(default_factory=dict)

    def error(self, item: str, message: str) -> PlanError:
        return PlanError(self.source, item, message)


def load_plan(path: str | Path) -> Plan:
    """Read and check a plan file."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise PlanError(str(path), "", f"cannot read the plan: {exc.strerror or exc}") from None
    try:
        table = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise PlanError(str(path), "", f"not valid TOML: {exc}") from None
    return parse_plan(table, str(path), path.parent, default_name=path.stem)


def parse_plan(table: dict[str, Any], source: str = "<plan>", folder: Path = Path("."),
               default_name: str = "batch") -> Plan:
    """A plan from its parsed TOML table; ``source`` names it in messages, model paths are
    relative to ``folder``."""
    r = _Reader(source)
    r.keys("", table, PLAN_KEYS)
    name = r.string("name", table.get("name", default_name))
    models = table.get("models", None)
    if models is None:
        raise r.error("models", "missing: list the models to solve, e.g. models = [\"case5\"]")
    if not isinstance(models, list) or not models:
        raise r.error("models", f"must be a non-empty array of model names or files, got "
                                f"{_kind(models)}")
    models = tuple(r.string(f"models[{i}]", m) for i, m in enumerate(models))
    motions: tuple[str, ...] = ()
    if "motions" in table:
        value = table["motions"]
        if not isinstance(value, list) or not value:
            raise r.error("motions", f"must be a non-empty array of motion files, got "
                                     f"{_kind(value)}")
        motions = tuple(r.string(f"motions[{i}]", m) for i, m in enumerate(value))
        for i, m in enumerate(motions):
            if not ((folder / m).is_file() or Path(m).is_file()):
                raise r.error(f"motions[{i}]", f"{m}: no such file (a motion file's path is "
                                               f"relative to the plan's folder, {folder})")
    sample = _sample(r, table["sample"]) if "sample" in table else None
    return Plan(name, source, folder, models, _options(r, table), sample, motions,
                _inputs(r, table))


def _inputs(r: "_Reader", table: dict[str, Any]) -> dict[str, Any]:
    choices = adapter.option_choices()
    inputs: dict[str, Any] = {}
    for key in adapter.INPUT_OPTIONS:
        if key not in table:
            continue
        value = table[key]
        if key in choices:
            inputs[key] = r.choice(key, value, choices[key])
        elif key == "loads":
            inputs[key] = r.string(key, value)
        elif key == "lowpass":
            inputs[key] = r.positive(key, value)
        else:
            inputs[key] = r.number(key, value)
    return inputs


def _options(r: "_Reader", table: dict[str, Any]) -> dict[str, Any]:
    options = dict(adapter.SOLVE_DEFAULTS)
    choices = adapter.option_choices()
    if "solver" in table:
        options["solver"] = r.solver("solver", table["solver"])
    if "fallback" in table:
        value = table["fallback"]
        names = value.split(",") if isinstance(value, str) else value
        if not isinstance(names, list):
            raise r.error("fallback", f"must be an array of solver names, got {_kind(value)}")
        options["fallback"] = tuple(r.solver(f"fallback[{i}]", s.strip() if isinstance(s, str)
                                             else s) for i, s in enumerate(names))
    for key in ("form", "formulation", "curves"):
        if key in table:
            options[key] = r.choice(key, table[key], choices[key])
    for key in ("reserves", "time_limit"):
        if key in table:
            options[key] = r.positive(key, table[key])
    for key in ("passive", "cos_alpha"):
        if key in table:
            options[key] = r.boolean(key, table[key])
    if "objective" in table:
        try:
            options["objective"] = adapter.canonical_objective(r.string("objective",
                                                                        table["objective"]))
        except ValueError as exc:
            raise r.error("objective", str(exc)) from None
    return options


def _sample(r: "_Reader", table: Any) -> Sample:
    r.keys("sample", table, SAMPLE_KEYS)
    method = r.choice("sample.method", table.get("method", "lhs"), METHODS)
    vary = table.get("vary")
    if not isinstance(vary, list) or not vary:
        raise r.error("sample.vary", "missing: give at least one [[sample.vary]] table "
                                     "(mtus, parameter, and scale, range or values)")
    varies = tuple(_vary(r, f"sample.vary[{i}]", v) for i, v in enumerate(vary))
    continuous = any(v.kind != "values" for v in varies)
    n = None
    if "n" in table:
        n = r.integer("sample.n", table["n"])
        if n < 1:
            raise r.error("sample.n", f"must be at least 1, got {n}")
    elif method != "grid" or continuous:
        what = "samples of each model" if method != "grid" else \
            "levels of each scale or range on the grid"
        raise r.error("sample.n", f"missing: the number of {what}")
    seed = r.integer("sample.seed", table.get("seed", 0))
    if seed < 0:
        raise r.error("sample.seed", f"must be a non-negative integer, got {seed}")
    return Sample(method, n, seed, varies)


def _vary(r: "_Reader", item: str, table: Any) -> Vary:
    r.keys(item, table, VARY_KEYS)
    if "parameter" not in table:
        raise r.error(f"{item}.parameter", f"missing: one of {', '.join(PARAMETERS)}")
    parameter = r.choice(f"{item}.parameter", table["parameter"], PARAMETERS, "parameter")
    if parameter in adapter.MODEL_PARAMETERS or parameter in adapter.MOTION_PARAMETERS:
        whole = "model" if parameter in adapter.MODEL_PARAMETERS else "recorded motion"
        if "mtus" in table:
            raise r.error(f"{item}.mtus", f"{parameter} is a parameter of the whole {whole}, "
                                          "not of an MTU: remove 'mtus'")
        if parameter in adapter.MOTION_PARAMETERS and "scale" in table:
            raise r.error(f"{item}.scale", f"{parameter} takes values in Hz: give range = "
                                           "[lo, hi] or values = [...]")
        mtus = None
    else:
        if "mtus" not in table:
            raise r.error(f"{item}.mtus", "missing: a glob over MTU names, e.g. \"*\"")
        mtus = r.string(f"{item}.mtus", table["mtus"])
    kinds = [k for k in RANGE_KINDS if k in table]
    if len(kinds) != 1:
        raise r.error(item, "give exactly one of scale = [lo, hi] (factors), range = [lo, hi] "
                            "or values = [...]" + (f"; got {', '.join(kinds)}" if kinds else ""))
    kind = kinds[0]
    per_mtu = r.boolean(f"{item}.per_mtu", table.get("per_mtu", True))
    where = f"{item}.{kind}"
    if kind == "values":
        values = table["values"]
        if not isinstance(values, list) or not values:
            raise r.error(where, f"must be a non-empty array of numbers, got {_kind(values)}")
        numbers = tuple(r.number(f"{where}[{i}]", v) for i, v in enumerate(values))
        for i, v in enumerate(numbers):
            r.within(f"{where}[{i}]", parameter, v)
        return Vary(item, parameter, mtus, kind, values=numbers, per_mtu=per_mtu)
    lo, hi = r.pair(where, table[kind])
    if kind == "scale" and not lo > 0:
        raise r.error(where, f"factors must be positive, got [{lo:g}, {hi:g}]")
    if kind == "range":
        r.within(where, parameter, lo)
        r.within(where, parameter, hi)
    return Vary(item, parameter, mtus, kind, bounds=(lo, hi), per_mtu=per_mtu)


def _kind(value: Any) -> str:
    return {dict: "a table", list: "an array", str: "a string", bool: "a boolean",
            int: "an integer", float: "a float"}.get(type(value), type(value).__name__)


def _suggestion(name: str, choices: Iterable[str]) -> str:
    hint = difflib.get_close_matches(name, list(choices), n=1)
    return f" (did you mean '{hint[0]}'?)" if hint else ""


class _Reader:
    """Checks of plan values, each failing as a located :class:`PlanError`."""

    def __init__(self, source: str) -> None:
        self.source = source

    def error(self, item: str, message: str) -> PlanError:
        return PlanError(self.source, item, message)

    def keys(self, where: str, table: Any, allowed: tuple[str, ...]) -> None:
        if not isinstance(table, dict):
            raise self.error(where, f"must be a table, got {_kind(table)}")
        for key in table:
            if key not in allowed:
                item = f"{where}.{key}" if where else key
                raise self.error(item, f"unknown key{_suggestion(key, allowed)}; allowed keys: "
                                       f"{', '.join(allowed)}")

    def string(self, item: str, value: Any) -> str:
        if not isinstance(value, str) or not value.strip():
            raise self.error(item, f"must be a non-empty string, got {_kind(value)}")
        return value

    def boolean(self, item: str, value: Any) -> bool:
        if not isinstance(value, bool):
            raise self.error(item, f"must be true or false, got {_kind(value)}")
        return value

    def number(self, item: str, value: Any) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.error(item, f"must be a number, got {_kind(value)}")
        if not math.isfinite(value):
            raise self.error(item, f"must be a finite number, got {value}")
        return float(value)

    def integer(self, item: str, value: Any) -> int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.error(item, f"must be an integer, got {_kind(value)}")
        return value

    def positive(self, item: str, value: Any) -> float:
        number = self.number(item, value)
        if not number > 0:
            raise self.error(item, f"must be positive, got {number:g}")
        return number

    def pair(self, item: str, value: Any) -> tuple[float, float]:
        if not isinstance(value, list) or len(value) != 2:
            raise self.error(item, f"must be [lo, hi], got {_kind(value)}"
                                   + (f" of length {len(value)}" if isinstance(value, list)
                                      else ""))
        lo, hi = (self.number(f"{item}[{i}]", v) for i, v in enumerate(value))
        if lo > hi:
            raise self.error(item, f"lo must not exceed hi, got [{lo:g}, {hi:g}]")
        return lo, hi

    def choice(self, item: str, value: Any, choices: tuple[str, ...], what: str = "value") -> str:
        if not isinstance(value, str) or value not in choices:
            shown = f"'{value}'" if isinstance(value, str) else _kind(value)
            hint = _suggestion(value, choices) if isinstance(value, str) else ""
            raise self.error(item, f"unknown {what} {shown}{hint}; choose one of "
                                   f"{', '.join(choices)}")
        return value

    def solver(self, item: str, value: Any) -> str:
        try:
            return adapter.canonical_solver(self.string(item, value))
        except MskqpError as exc:
            if isinstance(exc, PlanError):
                raise
            raise self.error(item, str(exc)) from None

    def within(self, item: str, parameter: str, value: float) -> None:
        lo, hi = adapter.PARAMETER_BOUNDS[parameter]
        low_ok = value >= lo if parameter in adapter.INCLUSIVE_LOWER else value > lo
        if not (low_ok and value < hi):
            bound = f"[{lo:g}, {hi:g})" if parameter in adapter.INCLUSIVE_LOWER else \
                (f"({lo:g}, {hi:g})" if math.isfinite(hi) else f"> {lo:g}")
            raise self.error(item, f"{parameter} must be {bound}, got {value:g}")
