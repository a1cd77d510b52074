"""Motion laws θ(t) of the drivers, with their first and second time derivatives."""

from __future__ import annotations

import numpy as np

from ..model.schema import Driver


def driver_angle(driver: Driver, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """θ (rad), θ' (rad/s) and θ'' (rad/s²) of ``driver`` at times ``t`` (s)."""
    t = np.asarray(t, dtype=float)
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
