"""Helpers shared by the tests: each shipped case is solved once per session."""

from __future__ import annotations

import itertools
import math
import signal
import sys
import tempfile
from contextlib import contextmanager
from functools import cache
from pathlib import Path

import numpy as np

import mskqp

CASES = ("case1", "case2", "case3", "case4", "case5")
FORMULATIONS = ("fcc", "euler")


FULL_FORM_SOLVER = "proxqp:tight"  # the default exact backend solves the reduced form only


def solver_for(form: str) -> str | None:
    """The solver the tests use for a QP form: the default one, or a full-form backend."""
    return FULL_FORM_SOLVER if form == "full" else None


@cache
def solved(case: str, form: str = mskqp.DEFAULT_FORM, formulation: str = "fcc") -> mskqp.Result:
    return mskqp.solve(case, solver=solver_for(form), form=form, formulation=formulation)


@cache
def case_text(name: str) -> str:
    """The text of a shipped case file."""
    return Path(mskqp.load_case(name).model.source).read_text()


def edited(*pairs: tuple[str, str], name: str = "case1") -> str:
    """A shipped case file's text with each ``old`` replaced once by ``new`` (``old``
    must occur: an edit that silently does nothing would test nothing)."""
    text = case_text(name)
    for old, new in pairs:
        assert old in text, old
        text = text.replace(old, new, 1)
    return text


# case 1 with muscles 100 times weaker (F0 = 1 N): it cannot hold its motion
WEAK_EDIT = ("F0 = 100.0", "F0 = 1.0")


@cache
def weak_path() -> Path:
    """The weak case 1 as a file (name ``weak``), written once per session."""
    path = Path(tempfile.mkdtemp()) / "weak.toml"
    path.write_text(case_text("case1").replace(*WEAK_EDIT))
    return path


@cache
def weak(reserves: float | None = None, form: str = "full") -> mskqp.Result:
    return mskqp.solve(weak_path(), reserves=reserves, form=form, solver=solver_for(form))


def opensim_or_skip():
    """The opensim module (the [opensim] extra), quiet and writing no opensim.log; else skip."""
    import pytest

    osim = pytest.importorskip("opensim", reason="OpenSim checks need the [opensim] extra")
    osim.Logger.removeFileSink()
    osim.Logger.setLevelString("warn")
    return osim


def with_model(case: mskqp.Case, **changes) -> mskqp.Case:
    """``case`` with its model's fields replaced (its motion kept)."""
    from dataclasses import replace

    return replace(case, model=replace(case.model, **changes))


# Case 1 by hand (benchmark description, Table 5; formulation.md §1), in the (x, z) plane:
# body 1 hangs from the origin, J1 is at (0, -1), body 2 turns about +y by
# θ(t) = -(π/6) sin(π t). Per MTU: origin (global), insertion relative to J1 at θ = 0, l_ref.
CASE1_MTUS = {"F": ((0.075, 0.0), (0.075, -0.1), 1.100),
              "E": ((-0.100, 0.0), (-0.100, -0.05), 1.050)}


def turned(p: tuple[float, float], theta: float) -> tuple[float, float]:
    """(x, z) turned by theta about +y."""
    x, z = p
    return x * math.cos(theta) + z * math.sin(theta), -x * math.sin(theta) + z * math.cos(theta)


def case1_mtu_by_hand(name: str, t: float) -> dict[str, float]:
    """One MTU of case 1 at time t (s) from its geometry and formulation.md §4: l_mt (m),
    v_mt (m/s), dl_dtheta (m/rad), l_m (m), alpha (rad), l_tilde and v_tilde (-)."""
    origin, insertion, l_ref = CASE1_MTUS[name]
    theta = -math.pi / 6 * math.sin(math.pi * t)
    theta_dot = -math.pi**2 / 6 * math.cos(math.pi * t)
    rx, rz = turned(insertion, theta)
    dx, dz = rx - origin[0], rz - 1.0 - origin[1]
    l_mt = math.hypot(dx, dz)
    # the insertion moves by (rz, -rx) per radian: d l_MT/dθ is its component along the path
    arm = (dx * rz - dz * rx) / l_mt
    v_mt = arm * theta_dot
    l0, l_s, v0 = l_ref / 4, 3 * l_ref / 4, 10 * l_ref / 4
    h = l0 * math.sin(math.radians(10.0))
    l_m, alpha = math.hypot(l_mt - l_s, h), math.atan2(h, l_mt - l_s)
    return {"l_mt": l_mt, "v_mt": v_mt, "dl_dtheta": arm, "l_m": l_m, "alpha": alpha,
            "l_tilde": l_m / l0, "v_tilde": v_mt * math.cos(alpha) / v0}


@contextmanager
def time_bound(seconds: float):
    """Fail an example that runs longer than ``seconds`` (a hang), without killing anything."""
    def expire(signum, frame):
        raise TimeoutError(f"example ran longer than {seconds} s")

    if sys.platform == "win32":
        yield
        return
    previous = signal.signal(signal.SIGALRM, expire)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


def enumerated_optimum(X: np.ndarray, y: np.ndarray, ub: np.ndarray,
                       w: np.ndarray | None = None) -> np.ndarray:
    """argmin Σ w a² subject to X a = y, 0 ≤ a ≤ ub, by enumerating active sets: on each,
    the free activations are the w-weighted least-norm solution of the equations; the
    optimum is the feasible candidate of least cost (it is one of them)."""
    nm = X.shape[1]
    w = np.ones(nm) if w is None else w
    best, cost = None, np.inf
    for state in itertools.product((0, -1, 1), repeat=nm):
        state = np.array(state)
        if np.any((state == 1) & (ub == 0)):
            continue
        a = np.where(state == 1, ub, 0.0)
        free = state == 0
        if free.any():
            s = 1.0 / np.sqrt(w[free])  # a_f = s·b, b the least-norm solution
            b = np.linalg.lstsq(X[:, free] * s, y - X @ a, rcond=None)[0]
            a[free] = s * b
        if np.abs(X @ a - y).max() > 1e-9 or a.min() < -1e-12 or np.any(a > ub + 1e-12):
            continue
        c = float(np.sum(w * a * a))
        if c < cost - 1e-15:
            best, cost = a, c
    return best
