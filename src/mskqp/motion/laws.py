"""Motion laws: the prescribed angle θ(t) of one driven coordinate, with θ̇ and θ̈.

A law is any object with ``angles(t)`` (the :class:`Law` protocol); the kinematics,
the checks and the exports ask a law for nothing else, so a new kind of motion is one
new class (a column of recorded angles: :class:`~.table.TableLaw`). The analytic laws
of model files:
with A = ``amplitude``, T = ``period``, θ0 = ``offset``, φ = ``phase`` (rad, s),
:class:`Sine` θ0 + A·sin(2πt/T + φ); :class:`HalfSine` the same for 0 ≤ t ≤ T/2 and
θ0 outside it; :class:`Constant` θ0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from typing import Protocol

import numpy as np

# time grids of up to this many frames keep their evaluated laws (longer ones would hold memory)
KEPT_FRAMES = 10_000


class Law(Protocol):
    """θ(t) of one driven coordinate."""

    def angles(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """θ (rad), θ̇ (rad/s) and θ̈ (rad/s²) at times ``t`` (s), read-only arrays."""

    def text(self) -> str:
        """The law in one line, angles in degrees (what ``mskqp show`` prints)."""


class AnalyticLaw:
    """A law that is a pure function of its parameters (or immutable data) and the times:
    every layer of a solve (checks, tree kinematics, constraint terms) asks for the same
    times, so the values are kept per law and time grid."""

    def angles(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        t = np.ascontiguousarray(t, dtype=float)
        if t.size > KEPT_FRAMES:
            return self.evaluate(t)
        return _kept(self, t.tobytes())

    def evaluate(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        raise NotImplementedError


@lru_cache(maxsize=64)
def _kept(law: AnalyticLaw, times: bytes) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    levels = law.evaluate(np.frombuffer(times))
    for level in levels:
        level.flags.writeable = False
    return levels


@dataclass(frozen=True)
class Constant(AnalyticLaw):
    """θ(t) = ``offset`` (rad)."""

    offset: float = 0.0

    def evaluate(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return np.full_like(t, self.offset), np.zeros_like(t), np.zeros_like(t)

    def text(self) -> str:
        return f"constant {math.degrees(self.offset):.4g}°"


@dataclass(frozen=True)
class Sine(AnalyticLaw):
    """θ(t) = ``offset`` + ``amplitude``·sin(2πt/``period`` + ``phase``) (rad, s)."""

    amplitude: float = 0.0
    period: float = 1.0
    offset: float = 0.0
    phase: float = 0.0

    def active(self, t: np.ndarray) -> np.ndarray | bool:
        """Where the sine term applies (everywhere)."""
        return True

    def evaluate(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        w = 2.0 * np.pi / self.period
        arg = w * t + self.phase
        active = np.broadcast_to(self.active(t), t.shape)
        theta = np.full_like(t, self.offset) + np.where(active, self.amplitude * np.sin(arg), 0.0)
        dtheta = np.where(active, self.amplitude * w * np.cos(arg), 0.0)
        ddtheta = np.where(active, -self.amplitude * w * w * np.sin(arg), 0.0)
        return theta, dtheta, ddtheta

    def text(self) -> str:
        deg = math.degrees
        sign = "-" if self.amplitude < 0 else "+"
        return (f"{self.kind}: {deg(self.offset):.4g}° {sign} {abs(deg(self.amplitude)):.4g}°"
                f"·sin(2πt/{self.period:g} s" + (f" + {deg(self.phase):.4g}°" if self.phase else "")
                + ")" + self.span)

    kind = "sine"
    span = ""


@dataclass(frozen=True)
class HalfSine(Sine):
    """The sine for 0 ≤ t ≤ ``period``/2, the offset outside it."""

    kind = "half_sine"
    span = " for 0 ≤ t ≤ T/2, else the offset"

    def active(self, t: np.ndarray) -> np.ndarray:
        return (t >= 0.0) & (t <= self.period / 2.0)
