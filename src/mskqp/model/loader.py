"""Read and validate a case file (TOML) into a :class:`~mskqp.model.schema.Case`.

Every user mistake becomes a :class:`~mskqp.errors.ModelError` that names the
file, the key and what is wrong; nothing here lets a traceback through.
The format is documented key by key in ``docs/model-format.md``.
"""

from __future__ import annotations

import difflib
import math
import os
import re
import stat
import tomllib
from collections.abc import Callable, Iterable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, get_args

import numpy as np

from ..curves import CURVE_SETS
from ..errors import ModelError
from ..io.tables import AngleUnit
from ..motion.laws import Constant, HalfSine, Law, Sine
from ..motion.loads import TabulatedLoad, table_load
from ..motion.processing import METHODS
from .joint_types import JOINT_TYPES
from .recorded import MAX_FRAMES, Inputs, drive
from .objective import DEFAULT_OBJECTIVE, parse_objective
from .schema import (
    GROUND,
    MTU,
    RESERVED_MTU_NAMES,
    Analysis,
    Body,
    Case,
    Driver,
    Joint,
    Model,
    Motion,
    PathPoint,
    PointForce,
)

_MISSING = object()
# A model file is a few kB of text; reading stops here, so that a device or a runaway file
# (``/dev/zero``, a log written into) cannot fill the memory.
MAX_FILE_BYTES = 64 * 2**20
# OpenSim refuses these in component names (and blanks, line breaks); blanks and control
# characters would also split the column labels of the report and of OpenSim storage files.
NAME_FORBIDDEN = "\\/*+"
# and these in names that become file names, on some file system or other
FILE_NAME_FORBIDDEN = ':?"<>|'


@dataclass(frozen=True)
class _Key:
    kind: str  # a key of _CONVERT
    required: bool = False
    default: Any = None


def _suggestion(name: str, choices: Iterable[str]) -> str:
    """`` (did you mean 'x'?)`` for the closest of ``choices``, or nothing."""
    hint = difflib.get_close_matches(name, list(choices), n=1)
    return f" (did you mean '{hint[0]}'?)" if hint else ""


class _Reader:
    """Checks one table against its allowed keys and converts its values."""

    def __init__(self, source: str, where: str, table: Any, keys: dict[str, _Key]):
        self.source, self.where, self.keys = source, where, keys
        if not isinstance(table, dict):
            self.fail("", f"must be a table, got {_type_name(table)}")
        self.table = table
        for key in table:
            if key not in keys:
                allowed = ", ".join(keys)
                self.fail(key, f"unknown key{_suggestion(key, keys)}; allowed keys: {allowed}")

    def fail(self, key: str, message: str) -> None:
        full = f"{self.where}.{key}" if self.where and key else (self.where or key)
        raise ModelError(self.source, full, message)

    def get(self, key: str) -> Any:
        spec = self.keys[key]
        if key not in self.table:
            if spec.required:
                self.fail(key, "missing required key")
            return spec.default
        value = self.table[key]
        return _CONVERT[spec.kind](self, key, value)


def _type_name(value: Any) -> str:
    if value == "":
        return "an empty string"
    return {dict: "a table", list: "an array", str: "a string", bool: "a boolean",
            int: "an integer", float: "a float"}.get(type(value), f"a {type(value).__name__}")


def _number(r: _Reader, key: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        r.fail(key, f"must be a number, got {_type_name(value)}")
    try:
        number = float(value)
    except OverflowError:  # an integer beyond the float64 range
        digits = math.floor(value.bit_length() * math.log10(2)) + 1
        r.fail(key, f"an integer of about {digits} digits is beyond the range of float64 "
               "numbers (about ±1.8e308); give the value in SI units")
    if not math.isfinite(number):
        r.fail(key, f"must be a finite number, got {value} (inf or nan, or a number beyond "
               "±1.8e308)")
    return number


def _vector(length: int) -> Callable[[_Reader, str, Any], tuple[float, ...]]:
    def convert(r: _Reader, key: str, value: Any) -> tuple[float, ...]:
        if not isinstance(value, list) or len(value) != length:
            r.fail(key, f"must be an array of {length} numbers, got {_type_name(value)}"
                   + (f" of length {len(value)}" if isinstance(value, list) else ""))
        return tuple(_number(r, f"{key}[{i}]", v) for i, v in enumerate(value))

    return convert


def _string(r: _Reader, key: str, value: Any) -> str:
    if not isinstance(value, str) or not value.strip():
        r.fail(key, f"must be a non-empty string, got {_type_name(value)}")
    return value


def _bool(r: _Reader, key: str, value: Any) -> bool:
    if not isinstance(value, bool):
        r.fail(key, f"must be true or false, got {_type_name(value)}")
    return value


def _table(r: _Reader, key: str, value: Any) -> dict[str, Any]:
    if not isinstance(value, dict):
        r.fail(key, f"must be a table, got {_type_name(value)}")
    return value


def _table_list(r: _Reader, key: str, value: Any) -> list[Any]:
    if not isinstance(value, list):
        r.fail(key, f"must be an array of tables, got {_type_name(value)}")
    return value


_CONVERT: dict[str, Callable[[_Reader, str, Any], Any]] = {
    "number": _number,
    "string": _string,
    "bool": _bool,
    "vec3": _vector(3),
    "quat": _vector(4),
    "table": _table,
    "table-list": _table_list,
}

_TOP = {
    "name": _Key("string"),
    "description": _Key("string", default=""),
    "gravity": _Key("vec3", default=(0.0, 0.0, -9.81)),
    "specific_tension": _Key("number", default=0.6e6),
    "analysis": _Key("table", default={}),
    "motion": _Key("table"),
    "bodies": _Key("table-list", required=True),
    "joints": _Key("table-list", required=True),
    "drivers": _Key("table-list", default=[]),
    "forces": _Key("table-list", default=[]),
    "mtus": _Key("table-list", default=[]),
    "objective": _Key("string", default=DEFAULT_OBJECTIVE),
    "curves": _Key("string", default="silva2003"),
    "weights": _Key("string"),
}
# the weights a model file may name for all its MTUs at once (``weights = "volume"``)
WEIGHT_RULES = {"volume": lambda m: m.F0 * m.l0}  # F0·l0, N·m: volume-weighted criteria
_ANALYSIS = {
    "t_start": _Key("number", default=0.0),
    "t_end": _Key("number", default=2.0),
    "rate": _Key("number", default=100.0),
}
_BODY = {
    "name": _Key("string", required=True),
    "mass": _Key("number", required=True),
    "inertia": _Key("vec3", required=True),
    "position": _Key("vec3", default=(0.0, 0.0, 0.0)),
    "orientation": _Key("quat", default=(1.0, 0.0, 0.0, 0.0)),
    "length": _Key("number"),
    "radius": _Key("number"),
}
_JOINT = {
    "name": _Key("string", required=True),
    "type": _Key("string", required=True),
    "body1": _Key("string", required=True),
    "body2": _Key("string", required=True),
    "point1": _Key("vec3", default=(0.0, 0.0, 0.0)),
    "point2": _Key("vec3", default=(0.0, 0.0, 0.0)),
    "axis1": _Key("vec3"),
    "axis2": _Key("vec3"),
    "ref1": _Key("vec3"),
    "ref2": _Key("vec3"),
    "rotation": _Key("quat", default=(1.0, 0.0, 0.0, 0.0)),
}
_DRIVER = {
    "name": _Key("string", required=True),
    "joint": _Key("string", required=True),
    "law": _Key("string", required=True),
    "coordinate": _Key("string", default="axis1"),
    "amplitude_deg": _Key("number", default=0.0),
    "period": _Key("number", default=1.0),
    "offset_deg": _Key("number", default=0.0),
    "phase_deg": _Key("number", default=0.0),
    "muscle_driven": _Key("bool"),
}
_FORCE = {
    "name": _Key("string", required=True),
    "body": _Key("string", required=True),
    "point": _Key("vec3", required=True),
    "vector": _Key("vec3", required=True),
}
# a force read from a table: the prefixes of its columns, and the frames they are in
_TABLE_FORCE = {
    "name": _Key("string", required=True),
    "body": _Key("string", required=True),
    "file": _Key("string", required=True),
    "force_identifier": _Key("string"),
    "point_identifier": _Key("string"),
    "torque_identifier": _Key("string"),
    "force_expressed_in": _Key("string", default=GROUND),
    "point_expressed_in": _Key("string", default=GROUND),
}
_MOTION = {
    "file": _Key("string", required=True),
    "lowpass": _Key("number"),
    "processing": _Key("string"),
    "angles": _Key("string"),
}
ANGLE_UNITS: tuple[AngleUnit, ...] = get_args(AngleUnit)
_MTU = {
    "name": _Key("string", required=True),
    "F0": _Key("number", required=True),
    "l_ref": _Key("number"),
    "l0": _Key("number"),
    "l_s": _Key("number"),
    "alpha0_deg": _Key("number", required=True),
    "v0": _Key("number"),
    "curves": _Key("string"),
    "weight": _Key("number"),
    "points": _Key("table-list", required=True),
}
_POINT = {"body": _Key("string", required=True), "local": _Key("vec3", required=True)}

# the motion laws of model files, by the name of their ``law`` key
LAWS = {"sine": Sine, "half_sine": HalfSine, "constant": Constant}


def load_case_file(path: str | Path, inputs: Inputs | None = None) -> Case:
    """Read the case file at ``path``, driven by recorded ``inputs`` over its own
    ``[motion]`` (:func:`~.recorded.drive`); raise :class:`ModelError` for any mistake."""
    path = Path(path)
    source = str(path)
    text = _read_text(path, source)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ModelError(source, "", f"malformed TOML: {exc}") from None
    except RecursionError:
        raise ModelError(source, "", "malformed TOML: arrays or tables nested too deeply to "
                         "read (a model file nests a few levels at most)") from None
    except ValueError:  # an integer with more digits than Python converts
        long = re.search(r"\d{1000,}", text)
        line = text.count("\n", 0, long.start()) + 1 if long else None
        raise ModelError(source, f"line {line}" if line else "", "malformed TOML: a number "
                         "with thousands of digits; model files hold float64 numbers (up to "
                         "about ±1.8e308)") from None
    return parse_case(data, source=source, default_name=path.stem, path=path, inputs=inputs)


def _read_text(path: Path, source: str) -> str:
    """The text of a model file: a regular file of at most :data:`MAX_FILE_BYTES`, UTF-8
    (a leading byte-order mark, as some editors write, is dropped)."""
    def fail(message: str) -> None:
        raise ModelError(source, "", message)

    try:  # non-blocking: opening a named pipe must not wait for a writer
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    except OSError as exc:
        fail(f"cannot read the file ({exc.strerror})")
    mode = os.fstat(fd).st_mode
    if not stat.S_ISREG(mode):
        os.close(fd)
        fail("is a folder, not a model file (.toml)" if stat.S_ISDIR(mode) else
             "is not a regular file (a device, pipe or socket); give a model file (.toml)")
    with os.fdopen(fd, "rb") as fh:
        try:
            raw = fh.read(MAX_FILE_BYTES + 1)
        except OSError as exc:
            fail(f"cannot read the file ({exc.strerror})")
    if len(raw) > MAX_FILE_BYTES:
        fail(f"is larger than {MAX_FILE_BYTES // 2**20} MiB, far more than a model file; "
             "is it the right file?")
    try:
        return raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = raw.count(b"\n", 0, exc.start) + 1
        fail(f"is not UTF-8 text (line {line}: byte 0x{raw[exc.start]:02x}); save it as UTF-8")


def parse_case(
    data: dict[str, Any], source: str = "<model>", default_name: str = "model",
    path: Path | None = None, inputs: Inputs | None = None,
) -> Case:
    """Validate an already-parsed TOML document into a :class:`Case`; files it names
    (``[motion]``, tables of ``[[forces]]``) are relative to ``path``'s folder."""
    top = _Reader(source, "", data, _TOP)
    a = _Reader(source, "analysis", top.get("analysis"), _ANALYSIS)
    analysis = Analysis(a.get("t_start"), a.get("t_end"), a.get("rate"))
    if analysis.t_end <= analysis.t_start:
        a.fail("t_end", f"must be greater than t_start ({analysis.t_start} s)")
    if analysis.rate <= 0:
        a.fail("rate", "must be positive (Hz)")
    _check_grid(a, analysis)
    sigma = top.get("specific_tension")
    if sigma <= 0:
        top.fail("specific_tension", "must be positive (Pa)")

    bodies = tuple(_body(source, i, t) for i, t in enumerate(top.get("bodies")))
    if not bodies:
        top.fail("bodies", "at least one body is needed")
    names = _unique(source, "bodies", [b.name for b in bodies], reserved={GROUND})

    joints = tuple(parse_joint(source, i, t, names) for i, t in enumerate(top.get("joints")))
    joint_by_name = {j.name: j for j in joints}
    _unique(source, "joints", [j.name for j in joints])

    prescribed = [_driver(source, i, t, joint_by_name) for i, t in enumerate(top.get("drivers"))]
    drivers = tuple(d for d, _ in prescribed)
    _unique(source, "drivers", [d.name for d in drivers])
    driven = [(d.joint, d.coordinate) for d in drivers]
    for i, key in enumerate(driven):
        if key in driven[:i]:
            raise ModelError(source, f"drivers.{drivers[i].name}",
                             f"coordinate {key[1]} of joint '{key[0]}' is driven twice")

    folder = path.parent if path is not None else Path()
    entries = [_force(source, i, t, names, folder) for i, t in enumerate(top.get("forces"))]
    _unique(source, "forces", [f.name for f in entries])
    forces = tuple(f for f in entries if isinstance(f, PointForce))
    table_loads = tuple(f for f in entries if isinstance(f, TabulatedLoad))
    objective = top.get("objective")
    try:
        parse_objective(objective)
    except ValueError as exc:
        top.fail("objective", str(exc))
    curves = _curve_set(top, top.get("curves"))
    weights = top.get("weights")
    if weights is not None and weights not in WEIGHT_RULES:
        top.fail("weights", f"unknown weights '{weights}'; available: {', '.join(WEIGHT_RULES)} "
                 "(or a weight key on each MTU)")
    mtus = tuple(_mtu(source, i, t, names, curves, weights)
                 for i, t in enumerate(top.get("mtus")))
    if not mtus:
        top.fail("mtus", "at least one MTU is needed: static optimization shares the joint "
                 "moments among muscles")
    _unique(source, "mtus", [m.name for m in mtus])
    _file_names(source, "mtus", [m.name for m in mtus], RESERVED_MTU_NAMES)
    name = top.get("name") or default_name
    _file_names(source, "name", [name], (),
                note="" if "name" in data else " (the case is named after its file: give it "
                                               "a name = \"...\")")

    model = Model(
        name=name,
        description=top.get("description"),
        bodies=bodies,
        joints=joints,
        drivers=drivers,
        forces=forces,
        mtus=mtus,
        gravity=top.get("gravity"),
        specific_tension=sigma,
        source=path,
        objective=objective,
    )
    own = _motion(source, top.get("motion"), folder)
    case = Case(model, Motion(tuple(law for _, law in prescribed), analysis))
    return drive(case, inputs.over(own) if inputs else own, frozenset(a.table), table_loads)


def _motion(source: str, table: dict[str, Any] | None, folder: Path) -> Inputs:
    """The recorded motion a model file's ``[motion]`` table names (empty without one)."""
    if table is None:
        return Inputs()
    r = _Reader(source, "motion", table, _MOTION)
    lowpass = r.get("lowpass")
    if lowpass is not None and lowpass <= 0:
        r.fail("lowpass", f"the cut-off must be a frequency above 0 Hz, got {lowpass:g}")
    processing, angles = r.get("processing"), r.get("angles")
    if processing is not None and processing not in METHODS:
        r.fail("processing", f"unknown processing '{processing}'; choose one of "
               f"{', '.join(METHODS)}")
    if angles is not None and angles not in ANGLE_UNITS:
        r.fail("angles", f"'{angles}': say deg or rad")
    return Inputs(motion=_data_file(r, "file", folder), lowpass=lowpass,
                  processing=processing, angles=angles)


def _data_file(r: _Reader, key: str, folder: Path) -> Path:
    path = folder / r.get(key)
    if not path.is_file():
        r.fail(key, f"'{r.get(key)}' not found (looked in {path.parent.resolve()})")
    return path


def _check_grid(a: _Reader, analysis: Analysis) -> None:
    """A report grid of at most MAX_FRAMES frames, t_end among them, whose time stamps the
    report tells apart."""
    steps = analysis.steps
    if not steps <= MAX_FRAMES:
        a.fail("rate", f"gives {steps:.3g} frames over [t_start, t_end]; at most {MAX_FRAMES} "
               "per run: lower the rate or shorten the time window")
    fault = analysis.fault()
    if fault:
        a.fail(*fault)


def _where(section: str, index: int, table: Any) -> str:
    name = table.get("name") if isinstance(table, dict) else None
    return f"{section}.{name}" if isinstance(name, str) and name else f"{section}[{index}]"


def _unique(source: str, section: str, names: list[str],
            reserved: frozenset[str] = frozenset()) -> set[str]:
    seen: set[str] = set()
    for name in names:
        _plain_name(source, f"{section}.{name}", name, file_name=section == "mtus")
        if name in reserved:
            raise ModelError(source, f"{section}.{name}", f"'{name}' is a reserved name")
        if name in seen:
            raise ModelError(source, f"{section}.{name}", f"duplicate name '{name}'")
        seen.add(name)
    return seen


def _described(ch: str) -> str:
    return {" ": "a blank", "\t": "a tab", "\n": "a line break"}.get(
        ch, f"'{ch}'" if ch.isprintable() and not ch.isspace() else f"'{ch!r}'"[1:-1])


def check_names(model: Model) -> None:
    """The names of ``model`` (one built in code, say) as the loader checks a file's: every
    one becomes an OpenSim name and a column label, MTU and case names file names too."""
    source = str(model.source or model.name)
    for section, names in (("bodies", model.bodies), ("joints", model.joints),
                           ("drivers", model.drivers), ("mtus", model.mtus)):
        for item in names:
            _plain_name(source, f"{section}.{item.name}", item.name, file_name=section == "mtus")
    _plain_name(source, "name", model.name, file_name=True)


def _plain_name(source: str, key: str, name: str, file_name: bool = False,
                note: str = "") -> None:
    """A name mskqp writes into OpenSim models, column labels and (``file_name``) file names
    of the report: no blanks or control characters, none of OpenSim's forbidden characters
    (and, for file names, none of the characters some file system forbids)."""
    forbidden = NAME_FORBIDDEN + (FILE_NAME_FORBIDDEN if file_name else "")
    bad = sorted({ch for ch in name if ch.isspace() or not ch.isprintable() or ch in forbidden})
    if bad:
        becomes = ("file names of the data report, OpenSim names and column labels"
                   if file_name else "OpenSim names and column labels of the report")
        raise ModelError(source, key, f"'{name}' holds {', '.join(map(_described, bad))}"
                         f"{note}: names become {becomes}, which take no blanks, control "
                         f"characters or any of {' '.join(forbidden)}; use '_' or '-' instead")
    if file_name and name.startswith("."):
        raise ModelError(source, key, f"'{name}' becomes a file name of the data report: it "
                         f"may not start with '.' (a hidden file){note}")


def _file_names(source: str, section: str, names: list[str], reserved: tuple[str, ...],
                note: str = "") -> None:
    """Names that become file or folder names of the data report: plain, not reserved, and
    distinct on case-insensitive file systems (their lengths are checked against the output
    folder's file system before solving: :func:`mskqp.report.folder.check_report_names`)."""
    seen: dict[str, str] = {}
    for name in names:
        key = section if section == "name" else f"{section}.{name}"
        _plain_name(source, key, name, file_name=True, note=note)
        if name.lower() in reserved:
            raise ModelError(source, key, f"'{name}' is reserved (the data report has a file "
                             f"of that name); reserved: {', '.join(reserved)}")
        if name.lower() in seen:
            raise ModelError(source, key, f"'{name}' and '{seen[name.lower()]}' differ only in "
                             "case: their report files would collide on some file systems")
        seen[name.lower()] = name


def _body_ref(r: _Reader, key: str, names: set[str], allow_ground: bool = True) -> str:
    name = r.get(key)
    if name == GROUND and allow_ground:
        return name
    if name not in names:
        choices = sorted(names | ({GROUND} if allow_ground else set()))
        r.fail(key, f"no body named '{name}'{_suggestion(name, choices)}; bodies: "
                    f"{', '.join(choices)}")
    return name


def _unit(r: _Reader, key: str, value: tuple[float, ...] | None) -> tuple[float, ...] | None:
    """``value`` normalised: a direction, whatever its length (its square may overflow or
    underflow float64: hypot's norm then, which does neither)."""
    if value is None:
        return None
    with np.errstate(over="ignore", under="ignore"):
        square = float(np.dot(value, value))
    norm = math.sqrt(square) if np.finfo(float).tiny <= square < math.inf else math.hypot(*value)
    if norm == 0.0:
        r.fail(key, "must not be the zero vector")
    return tuple(float(v) / norm for v in value)


def _body(source: str, index: int, table: Any) -> Body:
    r = _Reader(source, _where("bodies", index, table), table, _BODY)
    mass = r.get("mass")
    if mass <= 0:
        r.fail("mass", f"must be positive (kg), got {mass}")
    inertia = r.get("inertia")
    if min(inertia) <= 0:
        r.fail("inertia", f"principal moments must be positive (kg·m²), got {list(inertia)}")
    for i in range(3):
        others = inertia[(i + 1) % 3] + inertia[(i + 2) % 3]
        if inertia[i] > others * (1 + 1e-9):
            r.fail("inertia", f"no rigid body has these principal moments: {inertia[i]} "
                   f"exceeds the sum of the other two ({others}); the triangle inequality "
                   "I_a <= I_b + I_c must hold")
    orientation = _unit(r, "orientation", r.get("orientation"))
    for key in ("length", "radius"):
        value = r.get(key)
        if value is not None and value <= 0:
            r.fail(key, "must be positive (m)")
    return Body(r.get("name"), mass, inertia, r.get("position"), orientation,
                r.get("length"), r.get("radius"))


def parse_joint(source: str, index: int, table: Any, bodies: set[str]) -> Joint:
    """Joint ``index`` of a model file's ``joints``, checked against the body names."""
    r = _Reader(source, _where("joints", index, table), table, _JOINT)
    kind = r.get("type")
    if kind not in JOINT_TYPES:
        r.fail("type", f"unknown joint type '{kind}'; choose one of {', '.join(JOINT_TYPES)}")
    joint_type = JOINT_TYPES[kind]
    body1, body2 = _body_ref(r, "body1", bodies), _body_ref(r, "body2", bodies)
    if body1 == body2:
        r.fail("body2", f"a joint needs two different bodies, both are '{body1}'")
    axes = {k: _unit(r, k, r.get(k)) for k in ("axis1", "axis2", "ref1", "ref2")}
    joint_type.resolve_axes(axes, r.fail)
    rotation = _unit(r, "rotation", r.get("rotation"))
    if not joint_type.takes_rotation and "rotation" in r.table:
        r.fail("rotation", "only fixed joints take a rotation")
    return Joint(r.get("name"), kind, body1, body2, r.get("point1"), r.get("point2"),
                 axes["axis1"], axes["axis2"], axes["ref1"], axes["ref2"], rotation)


def _driver(source: str, index: int, table: Any,
            joints: dict[str, Joint]) -> tuple[Driver, Law]:
    r = _Reader(source, _where("drivers", index, table), table, _DRIVER)
    joint_name = r.get("joint")
    if joint_name not in joints:
        r.fail("joint", f"no joint named '{joint_name}'{_suggestion(joint_name, joints)}")
    joint = joints[joint_name]
    coordinate = r.get("coordinate")
    allowed = JOINT_TYPES[joint.type].coordinates
    if not allowed:
        r.fail("joint", f"joint '{joint_name}' is {joint.type}: it has no angle to drive")
    if coordinate not in allowed:
        r.fail("coordinate", f"a {joint.type} joint has coordinates {', '.join(allowed)}")
    law = r.get("law")
    if law not in LAWS:
        r.fail("law", f"unknown law '{law}'; choose one of {', '.join(LAWS)}")
    period = r.get("period")
    if period <= 0:
        r.fail("period", "must be positive (s)")
    offset = math.radians(r.get("offset_deg"))
    driver = Driver(name=r.get("name"), joint=joint_name, coordinate=coordinate,
                    muscle_driven=r.get("muscle_driven"))
    if LAWS[law] is Constant:
        return driver, Constant(offset)
    return driver, LAWS[law](amplitude=math.radians(r.get("amplitude_deg")), period=period,
                             offset=offset, phase=math.radians(r.get("phase_deg")))


def _force(source: str, index: int, table: Any, bodies: set[str],
           folder: Path) -> PointForce | TabulatedLoad:
    if isinstance(table, dict) and "file" in table:
        return _table_force(source, index, table, bodies, folder)
    r = _Reader(source, _where("forces", index, table), table, _FORCE)
    return PointForce(r.get("name"), _body_ref(r, "body", bodies, allow_ground=False),
                      r.get("point"), r.get("vector"))


def _table_force(source: str, index: int, table: dict[str, Any], bodies: set[str],
                 folder: Path) -> TabulatedLoad:
    r = _Reader(source, _where("forces", index, table), table, _TABLE_FORCE)
    body = _body_ref(r, "body", bodies, allow_ground=False)
    frames = [_body_ref(r, key, bodies) for key in ("force_expressed_in", "point_expressed_in")]
    ids = {part: r.get(f"{part}_identifier") for part in ("force", "point", "torque")}
    if ids["force"] is None and ids["torque"] is None:
        r.fail("force_identifier", "give force_identifier, torque_identifier or both: the "
               "prefixes of the three columns (x, y, z) of the force (N) and torque (N·m)")
    if ids["point"] is not None and ids["force"] is None:
        r.fail("point_identifier", "a point is given for no force")
    return table_load(_data_file(r, "file", folder), r.get("name"), body,
                      {part: prefix for part, prefix in ids.items() if prefix is not None},
                      *frames)


def _curve_set(r: _Reader, name: str) -> str:
    """``name`` if it is a curve set's, else the table's ``curves`` key fails."""
    if name not in CURVE_SETS:
        r.fail("curves", f"unknown curve set '{name}'; available: {', '.join(CURVE_SETS)}")
    return name


def _mtu(source: str, index: int, table: Any, bodies: set[str], default_curves: str,
         weights: str | None) -> MTU:
    r = _Reader(source, _where("mtus", index, table), table, _MTU)
    F0 = r.get("F0")
    if F0 <= 0:
        r.fail("F0", f"must be positive (N), got {F0}")
    l_ref, l0, l_s = r.get("l_ref"), r.get("l0"), r.get("l_s")
    if l_ref is not None:
        if l0 is not None or l_s is not None:
            r.fail("l_ref", "give either l_ref or both l0 and l_s, not both")
        if l_ref <= 0:
            r.fail("l_ref", "must be positive (m)")
        l0, l_s = l_ref / 4.0, 3.0 * l_ref / 4.0
    elif l0 is None or l_s is None:
        r.fail("l_ref" if l0 is None and l_s is None else ("l0" if l0 is None else "l_s"),
               "missing: give l_ref, or both l0 and l_s")
    if l0 <= 0:
        r.fail("l0", "must be positive (m)")
    if l_s < 0:
        r.fail("l_s", "must not be negative (m)")
    alpha0_deg = r.get("alpha0_deg")
    if not 0.0 <= alpha0_deg < 90.0:
        r.fail("alpha0_deg", f"must lie in [0, 90) degrees, got {alpha0_deg}")
    v0 = r.get("v0")
    if v0 is None:
        v0 = 10.0 * l0
    elif v0 <= 0:
        r.fail("v0", "must be positive (m/s)")
    curves = _curve_set(r, r.get("curves") or default_curves)
    weight = r.get("weight")
    if weight is not None and weights is not None:
        r.fail("weight", f"the model gives weights = \"{weights}\" for every MTU: "
               "give either that or a weight on each MTU")
    if weight is not None and weight <= 0:
        r.fail("weight", f"must be positive, got {weight}")
    raw_points = r.get("points")
    if len(raw_points) < 2:
        r.fail("points", "an MTU needs at least an origin and an insertion")
    points = []
    for k, pt in enumerate(raw_points):
        pr = _Reader(source, f"{r.where}.points[{k}]", pt, _POINT)
        points.append(PathPoint(_body_ref(pr, "body", bodies, allow_ground=True),
                                pr.get("local")))
    for k in range(1, len(points)):
        a, b = points[k - 1], points[k]
        if a.body == b.body and np.allclose(a.local, b.local, rtol=0, atol=1e-12):
            r.fail(f"points[{k}]", f"coincides with points[{k - 1}] on body '{a.body}': "
                   "consecutive path points must differ")
    mtu = MTU(r.get("name"), F0, float(l0), float(l_s), math.radians(alpha0_deg),
              float(v0), tuple(points), curves)
    if weights is not None:
        return replace(mtu, weight=float(WEIGHT_RULES[weights](mtu)))
    return mtu if weight is None else replace(mtu, weight=float(weight))
