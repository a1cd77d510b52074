"""QP backends behind one interface (:mod:`.base`), one module per path or backend."""

from __future__ import annotations

import importlib
from functools import cache

from .base import (
    Answers, BackendInfo, FrameLoop, FrameSolver, Profile, SolverSpec, available_backends,
    backend_paths, known_backends, make_solver, parse_spec,
)

_MODULES = ("qpsolvers_path", "exact", "osqp", "proxqp", "clarabel", "daqp", "piqp", "quadprog",
            "highs", "cvxpy_ref")


@cache
def load_all() -> None:
    """Import the path and backend modules so they register themselves."""
    for name in _MODULES:
        importlib.import_module(f"{__name__}.{name}")


__all__ = ["Answers", "BackendInfo", "FrameLoop", "FrameSolver", "Profile", "SolverSpec",
           "available_backends", "backend_paths", "known_backends", "load_all", "make_solver",
           "parse_spec"]
