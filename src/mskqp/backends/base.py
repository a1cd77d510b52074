"""The common interface of QP backends, their registry and accuracy profiles.

A backend is a QP solver package reached through one or more *paths*: through
qpsolvers (a fresh solve every call) or natively (a solver object kept across
frames and warm-started). A *profile* names a set of the solver's own options
(``solvers/<backend>.toml``) with the tolerance it is judged at.

Solver specifications read ``backend[/path][:profile]``, e.g. ``proxqp:high`` or
``osqp/qpsolvers:mid``.

Each backend module registers an option check in :data:`CHECKS` (a profile option
its solver would refuse, or silently ignore, is an error before any frame is
solved) and, when its package is installed, its native path in :data:`NATIVE`.
"""

from __future__ import annotations

import importlib
import importlib.metadata
import importlib.util
import tomllib
from collections.abc import Iterable
from dataclasses import dataclass
from functools import cache
from typing import Any, Callable, Protocol

import numpy as np

from ..errors import ProfileError, SolverUnavailable
from ..io.data import data_dir
from ..qp.problem import QP, QPSolution


class FrameSolver(Protocol):
    """Solves one frame's QP after another; may keep state between calls."""

    backend: str
    path: str
    profile: str
    options: dict[str, Any]
    tolerance: float

    def solve(self, qp: QP, x0: np.ndarray | None = None) -> QPSolution:
        """Solve ``qp``; ``x0`` is the previous frame's primal solution, if any."""


def distribution_version(name: str) -> str:
    """The installed version of a PyPI distribution, or ``"not installed"``."""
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

    def version(self) -> str:
        return distribution_version(self.distribution)

    def install_hint(self) -> str:
        return (f"pip install 'mskqp[{self.extra}]'" if self.extra
                else f"pip install {self.distribution}")


class ProfiledSolver:
    """What every frame solver carries: its backend and profile names, the profile's
    solver options and the tolerance its answers are judged at."""

    path: str

    def __init__(self, info: BackendInfo, profile: Profile):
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


@cache
def known_backends() -> dict[str, BackendInfo]:
    """Every backend described in the shipped ``solvers/`` folder, installed or not."""
    out = {}
    for file in sorted(data_dir("solvers").glob("*.toml")):
        data = tomllib.loads(file.read_text(encoding="utf-8"))
        for name, p in data["profiles"].items():
            unknown = set(p) - PROFILE_KEYS
            if unknown or "tolerance" not in p:
                raise ProfileError(f"{file.name}: profiles.{name}: needs 'tolerance' and may have "
                                   f"{', '.join(sorted(PROFILE_KEYS))}; "
                                   f"found {', '.join(sorted(p))}")
        profiles = {
            name: Profile(name, float(p["tolerance"]), dict(p.get("options", {})),
                          p.get("description", ""))
            for name, p in data["profiles"].items()
        }
        out[data["name"]] = BackendInfo(
            name=data["name"], package=data["package"], distribution=data["distribution"],
            extra=data.get("extra"), profiles=profiles, qpsolvers_name=data.get("qpsolvers"),
            description=data.get("description", ""),
            forms=tuple(data.get("forms", ("full", "reduced"))),
        )
    return out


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

