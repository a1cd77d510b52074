"""The common interface of QP backends, their registry and accuracy profiles.

A backend is a QP solver package reached through one or more *paths*: through
qpsolvers (a fresh solve every call) or natively (a solver object kept across
frames and warm-started). A *profile* names a set of the solver's own options
(``solvers/<backend>.toml``) with the tolerance it is judged at. What a backend can
do — its paths, profiles, the QP forms it solves, whether it takes general inequality
rows, its own time-limit option — is declared once, in its :class:`BackendInfo` record
(read from that file).

Every backend answers a batch of frames (:meth:`FrameSolver.solve_batch` → :class:`Answers`);
a solver that takes one frame at a time implements ``solve(qp, x0)`` and gets, from
:class:`FrameLoop`, the loop that runs it over the frames in order, each frame
warm-started from the previous one's answer.

Solver specifications read ``backend[/path][:profile]``, e.g. ``proxqp:high`` or
``osqp/qpsolvers:mid``.

Each backend module registers an option check in :data:`CHECKS` (a profile option
its solver would refuse, or silently ignore, is an error before any frame is
solved) and, when its package is installed, its native path in :data:`NATIVE`.
"""

from __future__ import annotations

import importlib
import importlib.util
import time
import tomllib
from collections.abc import Iterable
from dataclasses import dataclass, field
from functools import cache
from typing import Any, Callable, Protocol

import numpy as np

from ..errors import ProfileError, SolverUnavailable
from ..io.data import data_dir
from ..io.version import __version__
from ..qp.problem import QP, QPBatch, QPSolution


@dataclass
class Answers:
    """A backend's answers to the frames ``frames`` of a batch, as columns over all F frames
    of the batch (NaN, or the defaults, where a frame was not answered).

    ``x`` (F, n), ``y`` (F, me), ``z`` (F, mi) and ``z_box`` (F, n): primal and dual vectors
    (the conventions of :mod:`mskqp.qp.problem`); ``found`` (F,) the solver's claim of
    success; ``status`` its status text; ``iterations`` (F,) (-1: not said); ``seconds``
    (F,) wall time of each frame's call, a batched call's shared evenly between its frames;
    ``problems``: frames whose answer is unusable (the call raised, or vectors of the wrong
    size), with why. ``verified``: every found answer is the exact optimum of its active set,
    checked by the KKT conditions (the exact backend): certification then bounds its error
    a posteriori instead of re-solving the frame.
    """

    frames: np.ndarray
    x: np.ndarray
    y: np.ndarray
    z: np.ndarray
    z_box: np.ndarray
    found: np.ndarray
    status: list[str]
    iterations: np.ndarray
    seconds: np.ndarray
    problems: dict[int, list[str]] = field(default_factory=dict)
    verified: bool = False

    @classmethod
    def empty(cls, batch: QPBatch, frames: np.ndarray, verified: bool = False) -> "Answers":
        F, n, me = batch.frames, batch.n, batch.A.shape[1]
        mi = 0 if batch.G is None else batch.G.shape[1]
        nan = lambda *shape: np.full(shape, np.nan)  # noqa: E731
        return cls(np.asarray(frames, dtype=int), nan(F, n), nan(F, me), nan(F, mi), nan(F, n),
                   np.zeros(F, dtype=bool), [""] * F, np.full(F, -1), np.zeros(F),
                   verified=verified)

    def record(self, k: int, qp: QP, sol: QPSolution, seconds: float) -> None:
        """Frame k's answer ``sol`` to ``qp``, taken by the call that lasted ``seconds``."""
        self.found[k], self.status[k] = bool(sol.found), str(sol.status)
        self.iterations[k], self.seconds[k] = sol.iterations, seconds
        sizes = (("x", sol.x, qp.n, self.x), ("y", sol.y, qp.A.shape[0], self.y),
                 ("z", sol.z, qp.inequalities, self.z), ("z_box", sol.z_box, qp.n, self.z_box))
        wrong = [f"shape: {name} has shape {np.shape(vec)}, expected ({size},)"
                 for name, vec, size, _ in sizes if vec is not None and np.shape(vec) != (size,)]
        if wrong:
            self.problems[k] = wrong
            return
        for _, vec, _, column in sizes:
            if vec is not None:
                column[k] = vec

    def fail(self, k: int, reason: str, seconds: float) -> None:
        """Frame k has no answer: the call raised or returned nothing usable."""
        self.found[k], self.status[k], self.seconds[k] = False, reason.split(":")[0], seconds
        self.problems[k] = [reason]

    def usable(self, k: int) -> bool:
        """Whether frame k's answer is a finite primal vector of the right size."""
        return k not in self.problems and bool(np.isfinite(self.x[k]).all())


class FrameSolver(Protocol):
    """Answers the frames of a batch; may keep state from one frame to the next."""

    backend: str
    path: str
    profile: str
    options: dict[str, Any]
    tolerance: float

    def solve_batch(self, batch: QPBatch, frames: np.ndarray,
                    warm: np.ndarray | None = None) -> Answers:
        """Answer the frames ``frames`` (indices, in order) of ``batch``; ``warm`` (F, n):
        accepted answers of other frames (NaN rows where none), for warm starts."""


def solve_one(solver: FrameSolver, qp: QP) -> QPSolution:
    """One frame's ``qp`` through a solver's batch interface (a batch of one), for code
    that looks at a single QP; the answer as a :class:`QPSolution`."""
    answers = solver.solve_batch(QPBatch.of(qp), np.array([0]))
    usable = 0 not in answers.problems
    vec = lambda a: a[0] if usable and np.isfinite(a[0]).all() else None  # noqa: E731
    return QPSolution(vec(answers.x), vec(answers.y), vec(answers.z_box),
                      bool(answers.found[0]), answers.status[0], int(answers.iterations[0]),
                      float(answers.seconds[0]), vec(answers.z) if qp.inequalities else None)


def one_line(exc: BaseException, limit: int = 200) -> str:
    """An exception as one line of at most ``limit`` characters."""
    text = " ".join(f"{type(exc).__name__}: {exc}".split())
    return text if len(text) <= limit else text[:limit - 1] + "…"


def distribution_version(name: str) -> str:
    """The installed version of a PyPI distribution, or ``"not installed"``."""
    if name == "mskqp":  # its own, without a metadata look-up
        return __version__
    import importlib.metadata  # the metadata machinery loads only for other packages

    try:
        return importlib.metadata.version(name)
    except importlib.metadata.PackageNotFoundError:
        return "not installed"


@dataclass(frozen=True)
class Profile:
    name: str
    tolerance: float
    options: dict[str, Any]
    description: str = ""


@dataclass(frozen=True)
class BackendInfo:
    """What the registry knows of a backend, before importing anything."""

    name: str
    package: str  # import name
    distribution: str  # PyPI name, for versions and install hints
    extra: str | None  # mskqp extra that installs it; None when installed by default
    profiles: dict[str, Profile]
    qpsolvers_name: str | None = None
    description: str = ""
    forms: tuple[str, ...] = ("full", "reduced")  # the QP forms it can solve
    batch: bool = False  # answers every frame of a batch in one call (else frame by frame)
    inequalities: tuple[str, ...] = ()  # the paths that take general inequality rows G x ≤ h
    time_limit_option: str | None = None  # its own wall-time option (s), given the time limit

    def version(self) -> str:
        return distribution_version(self.distribution)

    def install_hint(self) -> str:
        return (f"pip install 'mskqp[{self.extra}]'" if self.extra
                else f"pip install {self.distribution}")


class FrameLoop:
    """The batch answered frame by frame, for solvers that take one frame at a time:
    subclasses define ``solve(qp, x0)``. ``setups``: how many times a solver kept between
    frames was set up (native paths count them; None: set up on every call)."""

    setups: int | None = None

    def solve(self, qp: QP, x0: np.ndarray | None = None) -> QPSolution:
        """Solve one frame's ``qp``; ``x0``: the previous frame's answer, if any."""
        raise NotImplementedError

    def solve_batch(self, batch: QPBatch, frames: np.ndarray,
                    warm: np.ndarray | None = None) -> Answers:
        """The frames in order, each warm-started from the answer of the frame before it:
        the accepted one in ``warm`` when there is one, else this solver's own previous
        finite answer. A call that raises fails its frame only."""
        answers = Answers.empty(batch, frames)
        x0 = None
        for k in answers.frames:
            if warm is not None and k > 0 and np.isfinite(warm[k - 1]).all():
                x0 = warm[k - 1]
            qp = batch.frame(k)
            start = time.perf_counter()
            try:
                sol = self.solve(qp, x0)
            except Exception as exc:  # noqa: BLE001 - any backend fault fails this frame only
                answers.fail(k, f"raised {one_line(exc)}", time.perf_counter() - start)
                continue
            answers.record(k, qp, sol, time.perf_counter() - start)
            if answers.usable(k):
                x0 = answers.x[k]
        return answers


class ProfiledSolver(FrameLoop):
    """What every registered backend's solver carries: its record, its backend and profile
    names, the profile's solver options and the tolerance its answers are judged at."""

    path: str

    def __init__(self, info: BackendInfo, profile: Profile):
        self.info = info
        self.backend, self.profile = info.name, profile.name
        self.options: dict[str, Any] = dict(profile.options)
        self.tolerance = profile.tolerance


# path name -> factory(info, profile) -> FrameSolver; filled by the path modules.
PATHS: dict[str, Callable[[BackendInfo, Profile], FrameSolver]] = {}
# backend name -> factory of its native path (the solver object kept across frames),
# filled by the backend modules when the backend's package is installed.
NATIVE: dict[str, Callable[[BackendInfo, Profile], FrameSolver]] = {}
# backend name -> check(path, options): raises ValueError naming an option the solver
# would refuse or ignore on that path; filled by the backend modules.
CHECKS: dict[str, Callable[[str, dict[str, Any]], None]] = {}
PROFILE_KEYS = {"tolerance", "options", "description"}


@dataclass(frozen=True)
class SolverSpec:
    backend: str
    path: str
    profile: str

    def __str__(self) -> str:
        return f"{self.backend}/{self.path}:{self.profile}"


# the keys of a backend record (solvers/<backend>.toml) and the types they take
RECORD_KEYS: dict[str, type | tuple[type, ...]] = {
    "name": str, "package": str, "distribution": str, "extra": str, "qpsolvers": str,
    "description": str, "forms": list, "batch": bool, "inequalities": list,
    "time_limit_option": str, "profiles": dict,
}
REQUIRED_KEYS = ("name", "package", "distribution", "profiles")


@cache
def known_backends() -> dict[str, BackendInfo]:
    """Every backend described in the shipped ``solvers/`` folder, installed or not; a
    malformed record is a :class:`ProfileError` naming the file and the key."""
    out = {}
    for file in sorted(data_dir("solvers").glob("*.toml")):
        info = _record(file)
        out[info.name] = info
    return out


def _record(file) -> BackendInfo:
    """The backend record in ``file``, checked key by key."""
    def fail(key: str, message: str) -> None:
        raise ProfileError(f"{file.name}: {key + ': ' if key else ''}{message}")

    try:
        data = tomllib.loads(file.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        fail("", f"not a readable TOML file ({exc})")
    for key, value in data.items():
        if key not in RECORD_KEYS:
            fail(key, f"unknown key; allowed keys: {', '.join(RECORD_KEYS)}")
        if not isinstance(value, RECORD_KEYS[key]):
            fail(key, f"must be a {RECORD_KEYS[key].__name__}, got {type(value).__name__}")
    for key in REQUIRED_KEYS:
        if key not in data:
            fail(key, "missing required key")
    profiles = {}
    for name, p in data["profiles"].items():
        if not isinstance(p, dict) or set(p) - PROFILE_KEYS or "tolerance" not in p:
            fail(f"profiles.{name}", f"needs 'tolerance' and may have "
                 f"{', '.join(sorted(PROFILE_KEYS))}; found "
                 f"{', '.join(sorted(p)) if isinstance(p, dict) else type(p).__name__}")
        tolerance = p["tolerance"]
        if isinstance(tolerance, bool) or not isinstance(tolerance, (int, float)) \
                or not tolerance > 0:
            fail(f"profiles.{name}.tolerance", f"must be a positive number, got {tolerance!r}")
        if not isinstance(p.get("options", {}), dict):
            fail(f"profiles.{name}.options", "must be a table of the solver's options")
        profiles[name] = Profile(name, float(tolerance), dict(p.get("options", {})),
                                 p.get("description", ""))
    qpsolvers_name = data.get("qpsolvers")
    return BackendInfo(
        name=data["name"], package=data["package"], distribution=data["distribution"],
        extra=data.get("extra"), profiles=profiles, qpsolvers_name=qpsolvers_name,
        description=data.get("description", ""),
        forms=tuple(data.get("forms", ("full", "reduced"))),
        batch=data.get("batch", False),
        inequalities=tuple(data.get("inequalities", ("qpsolvers",) if qpsolvers_name else ())),
        time_limit_option=data.get("time_limit_option"),
    )


@cache
def _importable(package: str) -> bool:
    try:
        importlib.import_module(package)
    except Exception:  # noqa: BLE001 - a broken install is as unavailable as a missing one
        return False
    return True


def installed(package: str) -> bool:
    """Whether ``package`` is installed (found without importing it)."""
    return importlib.util.find_spec(package) is not None


def available_backends() -> list[str]:
    """Names of the backends whose package imports here."""
    return [name for name, info in known_backends().items() if _importable(info.package)]


def backend_paths(name: str) -> list[str]:
    """Paths a backend offers here; the first is used when a spec names none.

    ``qpsolvers`` comes first where the backend has it, so ``proxqp:tight`` (the
    default solver) means what it always meant; ``/native`` asks for the solver
    object kept across frames.
    """
    info = known_backends()[name]
    paths = ["qpsolvers"] if info.qpsolvers_name is not None else []
    if name in NATIVE:
        paths.append("native")
    return paths


def parse_spec(spec: str) -> SolverSpec:
    """Resolve ``backend[/path][:profile]``; raise :class:`SolverUnavailable` clearly."""
    from . import load_all  # registers the path modules

    load_all()
    text = spec.strip()
    name_path, _, profile = text.partition(":")
    name, _, path = name_path.partition("/")
    known = known_backends()
    if name not in known:
        available = available_backends()
        raise SolverUnavailable(
            f"unknown solver '{name}'; available here: {', '.join(available)}"
            + _missing_hint(known, available))
    info = known[name]
    if not _importable(info.package):
        raise SolverUnavailable(
            f"solver '{name}' is not installed: {info.install_hint()}; "
            f"available here: {', '.join(available_backends())}")
    paths = backend_paths(name)
    path = path or paths[0]
    if path not in paths:
        raise SolverUnavailable(f"solver '{name}' has no path '{path}'; paths: {', '.join(paths)}")
    profile = profile or "default"
    if profile not in info.profiles:
        raise SolverUnavailable(
            f"solver '{name}' has no profile '{profile}'; profiles: {', '.join(info.profiles)}")
    return SolverSpec(name, path, profile)


def _missing_hint(known: dict[str, BackendInfo], available: list[str]) -> str:
    missing = [f"{n} ({i.install_hint()})" for n, i in known.items() if n not in available]
    return f"; installable: {', '.join(missing)}" if missing else ""


def make_solver(spec: str | SolverSpec) -> FrameSolver:
    """A ready :class:`FrameSolver` for a specification string or :class:`SolverSpec`."""
    if isinstance(spec, str):
        spec = parse_spec(spec)
    info = known_backends()[spec.backend]
    profile = info.profiles[spec.profile]
    check_profile(info, profile, spec.path)
    factory = NATIVE[spec.backend] if spec.path == "native" else PATHS[spec.path]
    return factory(info, profile)


def check_profile(info: BackendInfo, profile: Profile, path: str) -> None:
    """Raise :class:`ProfileError` if the solver would refuse or ignore an option."""
    try:
        CHECKS[info.name](path, profile.options)
    except (AttributeError, TypeError, ValueError) as exc:
        raise ProfileError(f"solvers/{info.name}.toml: profiles.{profile.name} ({path} path): "
                           f"{exc}") from None


def set_attributes(settings: Any, options: dict[str, Any]) -> None:
    """Set each option on a solver's settings object, which refuses unknown names."""
    for key, value in options.items():
        try:
            setattr(settings, key, value)
        except AttributeError:
            raise ValueError(f"unknown option '{key}'; valid: "
                             f"{', '.join(_public(settings))}") from None
        except TypeError as exc:
            raise ValueError(f"option '{key}' = {value!r}: {exc}") from None


def check_names(options: dict[str, Any], valid: Iterable[str]) -> None:
    """For solvers that ignore unknown options: every name must be one of ``valid``."""
    valid = sorted(valid)
    for key, value in options.items():
        if key not in valid:
            raise ValueError(f"unknown option '{key}'; valid: {', '.join(valid)}")
        if not isinstance(value, (bool, int, float, str)):
            raise ValueError(f"option '{key}' = {value!r}: not a number, boolean or string")


def probe(options: dict[str, Any], call: Callable[[dict[str, Any]], Any]) -> None:
    """For solvers that refuse bad options only when run: try each option on a tiny solve."""
    for key, value in options.items():
        try:
            call({key: value})
        except (AttributeError, TypeError, ValueError) as exc:
            raise ValueError(f"option '{key}' = {value!r} refused: "
                             f"{str(exc).splitlines()[0]}") from None


def _public(obj: Any) -> list[str]:
    return [n for n in dir(obj) if not n.startswith("_") and not callable(getattr(obj, n))]


def failed(exc: Exception, elapsed: float) -> QPSolution:
    """The answer of a backend call that raised: a failed frame, with the reason."""
    return QPSolution(None, None, None, False, f"error: {type(exc).__name__}: {exc}",
                      solve_time=elapsed)

