"""Motion laws θ(t) of the drivers, with their first and second time derivatives."""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from ..model.schema import Driver


def driver_angle(driver: Driver, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """θ (rad), θ' (rad/s) and θ'' (rad/s²) of ``driver`` at times ``t`` (s), read-only.

    A law is a pure function of the driver and the times, and every layer of a solve
    (checks, tree kinematics, constraint terms) asks for the same ones: they are kept,
    for time grids of up to ``KEPT_FRAMES`` frames (longer ones would hold memory).
    """
    t = np.ascontiguousarray(t, dtype=float)
    if t.size > KEPT_FRAMES:
        return _evaluate(driver, t)
    return _law(driver, t.tobytes())


KEPT_FRAMES = 10_000


@lru_cache(maxsize=64)
def _law(driver: Driver, times: bytes) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    levels = _evaluate(driver, np.frombuffer(times))
    for level in levels:
        level.flags.writeable = False
    return levels


def _evaluate(driver: Driver, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    theta = np.full_like(t, driver.offset)
    dtheta = np.zeros_like(t)
    ddtheta = np.zeros_like(t)
    if driver.law == "constant":
        return theta, dtheta, ddtheta
    w = 2.0 * np.pi / driver.period
    arg = w * t + driver.phase
    active = np.ones_like(t, dtype=bool)
    if driver.law == "half_sine":
        active = (t >= 0.0) & (t <= driver.period / 2.0)
    theta = theta + np.where(active, driver.amplitude * np.sin(arg), 0.0)
    dtheta = np.where(active, driver.amplitude * w * np.cos(arg), 0.0)
    ddtheta = np.where(active, -driver.amplitude * w * w * np.sin(arg), 0.0)
    return theta, dtheta, ddtheta
