"""The model a case file describes, as plain immutable data.

Every quantity is SI: lengths in m, masses in kg, inertias in kg·m², forces in N,
times in s, angles in rad (files give angles in degrees, the loader converts).
Local coordinates (ξ, η, ζ) are taken in a body's frame, which sits at its centre
of mass along its principal axes. ``GROUND`` names the fixed global frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np

from ..motion.laws import Law
from ..motion.loads import TabulatedLoad
from ..motion.table import Recording, TimeStamps
from .objective import DEFAULT_OBJECTIVE

GROUND = "ground"

Vec3 = tuple[float, float, float]

# MTU names become <name>.txt in the data report: these stems are the report's own files.
RESERVED_MTU_NAMES = ("optimization", "reserves", "reactions", "joint_moments", "moment_arms")


@dataclass(frozen=True)
class Body:
    """A rigid body.

    ``inertia``: principal moments (I_ξξ, I_ηη, I_ζζ) about the CoM, kg·m².
    ``position``, ``orientation``: initial guess of the CoM (m) and of the frame as
    Euler parameters (e0, e1, e2, e3); position analysis corrects both at t_start.
    """

    name: str
    mass: float
    inertia: Vec3
    position: Vec3 = (0.0, 0.0, 0.0)
    orientation: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)
    length: float | None = None
    radius: float | None = None


@dataclass(frozen=True)
class Joint:
    """A kinematic joint between ``body1`` (parent side) and ``body2``.

    ``point1``/``point2``: the joint centre in each body's local frame (m).
    ``axis1``/``axis2``: unit axes in local frames. Revolute: the hinge axis, seen
    in body 1 and in body 2. Universal: the cross arm fixed in body 1 and the one
    fixed in body 2. ``ref1``/``ref2``: unit vectors that coincide when the joint
    angle is zero (revolute: perpendicular to the axis; universal: ``ref1`` is the
    direction of arm 2 in body 1 at zero, ``ref2`` that of arm 1 in body 2).
    ``rotation``: fixed joints only, the orientation of body 2's frame relative
    to body 1's as Euler parameters.
    """

    name: str
    type: str
    body1: str
    body2: str
    point1: Vec3
    point2: Vec3
    axis1: Vec3 | None = None
    axis2: Vec3 | None = None
    ref1: Vec3 | None = None
    ref2: Vec3 | None = None
    rotation: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)


@dataclass(frozen=True)
class Driver:
    """A prescribed joint coordinate; its motion law θ(t) is the case's :class:`Motion`'s.

    ``coordinate``: ``"axis1"`` (rotation about the joint's axis 1, the only choice
    for a revolute joint) or ``"axis2"`` (universal joints: about the arm in body 2).
    ``muscle_driven``: the driver imposes motion but may supply no moment (its
    multiplier is a λ*); ``None`` means decided from whether an MTU spans the joint.
    """

    name: str
    joint: str
    coordinate: str = "axis1"
    muscle_driven: bool | None = None


@dataclass(frozen=True)
class PointForce:
    """A constant force ``vector`` (N, global frame) at a body-fixed ``point`` (m)."""

    name: str
    body: str
    point: Vec3
    vector: Vec3


@dataclass(frozen=True)
class PathPoint:
    body: str
    local: Vec3


@dataclass(frozen=True)
class MTU:
    """A Hill-type musculotendon unit with a rigid tendon.

    ``F0``: peak isometric force, N. ``l0``: optimal fibre length, m. ``l_s``:
    tendon slack length, m. ``alpha0``: pennation angle at optimal fibre length,
    rad. ``v0``: maximum contraction velocity, m/s. ``points``: origin, via points,
    insertion, in order. ``curves``: name of the curve set. ``weight`` (> 0): the factor
    of the MTU's term in the objective.
    """

    name: str
    F0: float
    l0: float
    l_s: float
    alpha0: float
    v0: float
    points: tuple[PathPoint, ...]
    curves: str = "silva2003"
    weight: float = 1.0


# A frame within this fraction of a step past t_end is the frame at t_end (rounding).
GRID_TOLERANCE = 1e-6
TIME_RESOLUTION = 1e-8  # the smallest frame step, relative to the magnitude of the times


@dataclass(frozen=True)
class Analysis:
    """The report grid: [``t_start``, ``t_end``] (s) sampled at ``rate`` (Hz)."""

    t_start: float = 0.0
    t_end: float = 2.0
    rate: float = 100.0

    @property
    def steps(self) -> float:
        """(t_end - t_start)·rate: the steps of the grid, whole when the rate divides the
        window."""
        return (self.t_end - self.t_start) * self.rate

    @property
    def times(self) -> np.ndarray:
        """t_start + k/rate for every k whose frame is not past t_end: t_end itself when
        the rate divides the window, else the last frame before it."""
        n = math.floor(self.steps + GRID_TOLERANCE) + 1
        return self.t_start + np.arange(n) / self.rate

    def fault(self, whole: bool = True) -> tuple[str, str] | None:
        """What is wrong with the grid, as (key, message), or None: its time stamps must be
        told apart and (``whole``) t_end must be a frame."""
        # Time stamps are float64 (written with 15 significant digits): far from t = 0 their
        # rounding (2.2e-16 of their magnitude) must stay far below the grid's tolerance of
        # a step, else the window holds no whole number of steps and the frames are not
        # evenly spaced, or print as one another.
        key, magnitude = max((("t_start", abs(self.t_start)), ("t_end", abs(self.t_end))),
                             key=lambda kv: kv[1])
        step = 1.0 / self.rate
        if step < TIME_RESOLUTION * magnitude:
            return key, (f"at {magnitude:g} s, frames {step:g} s apart are too close to be told "
                         f"apart in float64 times (a step must be at least {TIME_RESOLUTION:g} "
                         f"of the times' magnitude, here {TIME_RESOLUTION * magnitude:g} s); "
                         "shift the window towards t = 0 or lower the rate")
        steps = self.steps
        n = max(round(steps), 1)
        if whole and abs(steps - round(steps)) > GRID_TOLERANCE:
            window, end = self.t_end - self.t_start, self.t_start + n / self.rate
            return "rate", (f"{self.rate:g} Hz does not divide the {window:g} s window into "
                            f"whole steps ((t_end - t_start)·rate = {steps:.6g}): t_end would "
                            f"not be a frame; use rate = {n / window:.10g} Hz ({n} "
                            f"step{'s' * (n > 1)}) or t_end = {end:.10g} s")
        return None


class _HashedOnce:
    """A frozen dataclass whose hash is computed once: a model or motion keys the caches of
    what it fixes (formulation, tree, parameter arrays), and hashing every nested field on
    each lookup costs more than those lookups save. A frozen value cannot change, so
    neither can its hash."""

    def __hash__(self) -> int:
        cached = self.__dict__.get("_hash")
        if cached is None:
            cached = hash(tuple(getattr(self, f.name) for f in fields(self)))
            object.__setattr__(self, "_hash", cached)
        return cached


@dataclass(frozen=True, eq=True)
class Model(_HashedOnce):
    """The mechanical model of a case file: bodies, joints, the coordinates drivers
    prescribe, external forces and MTUs.

    ``specific_tension``: σ in Pa; PCSA = F0/σ (m²) in the stress objective.
    ``source``: the model file, None for a model built in code. ``objective``: the
    name of what static optimization minimises (:mod:`.objective`).
    """

    name: str
    description: str
    bodies: tuple[Body, ...]
    joints: tuple[Joint, ...]
    drivers: tuple[Driver, ...]
    forces: tuple[PointForce, ...]
    mtus: tuple[MTU, ...]
    gravity: Vec3 = (0.0, 0.0, -9.81)
    specific_tension: float = 0.6e6
    source: Path | None = None
    objective: str = DEFAULT_OBJECTIVE

    __hash__ = _HashedOnce.__hash__

    def body_index(self, name: str) -> int:
        """Index of a body in ``bodies``; -1 for the ground."""
        if name == GROUND:
            return -1
        return [b.name for b in self.bodies].index(name)


@dataclass(frozen=True, eq=True)
class Motion(_HashedOnce):
    """How the model moves: one law per driver (in the model's driver order) and the
    grid of the report, ``analysis`` (a recorded motion's own time stamps when the model
    gives no rate). ``recording``: where recorded driver laws come from, if any;
    ``loads``: forces and torques recorded over time (:mod:`mskqp.motion.loads`)."""

    laws: tuple[Law, ...]
    analysis: Analysis | TimeStamps = Analysis()
    recording: Recording | None = None
    loads: tuple[TabulatedLoad, ...] = ()

    __hash__ = _HashedOnce.__hash__

    @property
    def times(self) -> np.ndarray:
        """The report's time stamps, s."""
        return self.analysis.times


@dataclass(frozen=True, eq=True)
class Case(_HashedOnce):
    """What one analysis solves: a model and the motion it is driven through."""

    model: Model
    motion: Motion

    __hash__ = _HashedOnce.__hash__

    @property
    def name(self) -> str:
        """The case's name: its model's (the report folder's name)."""
        return self.model.name

    @property
    def muscle_names(self) -> list[str]:
        """The names of the MTUs, in model order (as an OpenSim case's muscles)."""
        return [m.name for m in self.model.mtus]

    @property
    def recording(self) -> Recording | None:
        """Where the recorded motion comes from, if any (as an OpenSim case's)."""
        return self.motion.recording

    def law(self, driver: int) -> Law:
        """The motion law of the model's driver number ``driver``."""
        return self.motion.laws[driver]

    def __repr__(self) -> str:
        m, grid = self.model, self.motion.analysis

        def named(items, what: str, detail=lambda item: "") -> str:
            return f"{len(items)} {what} ({', '.join(i.name + detail(i) for i in items)})"

        source = f" from {m.source}" if m.source else ""
        return (f"<mskqp.Case {self.name}{source}: "
                + "; ".join((named(m.bodies, "bodies"),
                             named(m.joints, "joints",
                                   lambda j: f" {j.type} {j.body1}-{j.body2}"),
                             named(m.drivers, "drivers", lambda d: f" on {d.joint}"),
                             named(m.mtus, "MTUs")))
                + f"; {len(self.motion.times)} frames, t = {grid.t_start:g} to {grid.t_end:g} s "
                  f"at {grid.rate:g} Hz>")
