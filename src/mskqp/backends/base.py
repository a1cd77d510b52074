"""The common interface of QP backends, their registry and accuracy profiles.

A backend is a QP solver package reached through one or more *paths*: through
qpsolvers (a fresh solve every call) or natively (a solver object kept across
frames and warm-started). A *profile* names a set of the solver's own options
(``solvers/<backend>.toml``) with the tolerance it is judged at.

Solver specifications read ``backend[/path][:profile]``, e.g. ``proxqp:high`` or
``osqp/qpsolvers:mid``.
"""

from __future__ import annotations

import importlib
import importlib.metadata
import tomllib
from dataclasses import dataclass
from functools import cache
from typing import Any, Callable, Protocol

import numpy as np

from ..errors import SolverUnavailable
from ..model.locate import data_dir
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

    def version(self) -> str:
        try:
            return importlib.metadata.version(self.distribution)
        except importlib.metadata.PackageNotFoundError:
            return "not installed"

    def install_hint(self) -> str:
        return (f"pip install 'mskqp[{self.extra}]'" if self.extra
                else f"pip install {self.distribution}")


# path name -> factory(info, profile) -> FrameSolver; filled by the path modules.
PATHS: dict[str, Callable[[BackendInfo, Profile], FrameSolver]] = {}
# backend name -> paths it has natively (besides qpsolvers), filled by backend modules.
NATIVE: dict[str, Callable[[BackendInfo, Profile], FrameSolver]] = {}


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
        profiles = {
            name: Profile(name, float(p["tolerance"]), dict(p.get("options", {})),
                          p.get("description", ""))
            for name, p in data["profiles"].items()
        }
        out[data["name"]] = BackendInfo(
            name=data["name"], package=data["package"], distribution=data["distribution"],
            extra=data.get("extra"), profiles=profiles, qpsolvers_name=data.get("qpsolvers"),
            description=data.get("description", ""),
        )
    return out


@cache
def _importable(package: str) -> bool:
    try:
        importlib.import_module(package)
    except Exception:  # noqa: BLE001 - a broken install is as unavailable as a missing one
        return False
    return True


def available_backends() -> list[str]:
    """Names of the backends whose package imports here."""
    return [name for name, info in known_backends().items() if _importable(info.package)]


def backend_paths(name: str) -> list[str]:
    """Paths a backend offers here: ``native`` first when it has one."""
    info = known_backends()[name]
    paths = ["native"] if name in NATIVE else []
    if info.qpsolvers_name is not None:
        paths.append("qpsolvers")
    return paths


def parse_spec(spec: str) -> SolverSpec:
    """Resolve ``backend[/path][:profile]``; raise :class:`SolverUnavailable` clearly."""
    from . import load_all  # registers the path modules

    load_all()
    text = spec.strip()
    name_path, _, profile = text.partition(":")
    name, _, path = name_path.partition("/")
    known = known_backends()
    available = available_backends()
    if name not in known:
        raise SolverUnavailable(
            f"unknown solver '{name}'; available here: {', '.join(available)}"
            + _missing_hint(known, available))
    info = known[name]
    if name not in available:
        raise SolverUnavailable(
            f"solver '{name}' is not installed: {info.install_hint()}; "
            f"available here: {', '.join(available)}")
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
    factory = NATIVE[spec.backend] if spec.path == "native" else PATHS[spec.path]
    return factory(info, profile)

