"""Checks of a prepared case that turn numerical trouble into a located user error.

The pipeline's stages compute with floating point; a model whose numbers overflow
(a mass of 1e308 kg), or whose muscle path folds onto itself (two consecutive path
points on different bodies meeting during the motion), would otherwise carry NaN
or inf into the QP. These checks run before any QP is solved and raise a
:class:`ModelError` naming the model file, the item, the frame and the fix.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

import numpy as np

from ..errors import KinematicsError, ModelError
from ..kinematics.analysis import MAX_LENGTH, POSITION_TOL, Kinematics
from ..kinematics.base import Formulation
from ..kinematics.topology import spans
from ..model.schema import Case, Model
from ..muscles.path import PathKinematics

# A path segment shorter than this (m) has no direction: its MTU force has no line of action.
MIN_SEGMENT = 1e-9


def source(case: Case) -> str:
    return str(case.model.source) if case.model.source else case.name


@contextmanager
def located(case: Case) -> Iterator[None]:
    """Prefix kinematic errors with the model file they come from."""
    try:
        yield
    except KinematicsError as exc:
        raise KinematicsError(f"{source(case)}: {exc}") from None


def _lengths(model: Model) -> Iterator[tuple[str, tuple[float, ...]]]:
    """Every length of the model's geometry (m), with the key that gives it."""
    for b in model.bodies:
        yield f"bodies.{b.name}.position", b.position
        yield from ((f"bodies.{b.name}.{k}", (v,)) for k, v in
                    (("length", b.length), ("radius", b.radius)) if v is not None)
    for j in model.joints:
        yield f"joints.{j.name}.point1", j.point1
        yield f"joints.{j.name}.point2", j.point2
    for f in model.forces:
        yield f"forces.{f.name}.point", f.point
    for m in model.mtus:
        yield from ((f"mtus.{m.name}.points[{k}].local", p.local)
                    for k, p in enumerate(m.points))


def check_lengths(case: Case) -> None:
    """Every length of the geometry within :data:`MAX_LENGTH`: larger ones overflow, or
    leave the position analysis short of its tolerance, far from where they are given."""
    for key, values in _lengths(case.model):
        big = max(abs(v) for v in values)
        if big > MAX_LENGTH:
            raise ModelError(source(case), key, f"{big:g} m is out of range: mskqp solves "
                             f"positions to {POSITION_TOL:g} m, which float64 coordinates "
                             f"resolve up to about {MAX_LENGTH:g} m (larger ones overflow "
                             "or round off); give lengths in m")


def check_spans(case: Case) -> None:
    """Every MTU spans a joint that moves: one on a single body, or on bodies only welded
    together, has no moment arm about anything, so its activation would mean nothing."""
    fixed = {j.name for j in case.model.joints if j.type == "fixed"}
    spanned = spans(case.model)
    for mtu in case.model.mtus:
        if not set(spanned[mtu.name]) - fixed:
            bodies = sorted({p.body for p in mtu.points})
            where = (f"on body '{bodies[0]}'" if len(bodies) == 1 else
                     f"on bodies {', '.join(bodies)}, which fixed joints weld together")
            raise ModelError(source(case), f"mtus.{mtu.name}",
                             f"its path points all lie {where}: it spans no joint that moves, "
                             "so it can move nothing; put its insertion on a body across a "
                             "joint")


def check_drivers(case: Case) -> None:
    """Every driver's angle, rate and acceleration are finite over the time window."""
    t = case.motion.analysis.times
    for k, d in enumerate(case.model.drivers):
        levels = case.law(k).angles(t)
        if np.isfinite(levels).all():  # the usual case, in one test
            continue
        for label, values in zip(("angle", "rate", "acceleration"), levels):
            bad = np.flatnonzero(~np.isfinite(values))
            if bad.size:
                raise ModelError(source(case), f"drivers.{d.name}",
                                 f"the prescribed {label} overflows at frame {bad[0]} "
                                 f"(t = {t[bad[0]]:.6g} s); check amplitude_deg and period")


def check_motion(case: Case, motion: Kinematics) -> None:
    """Positions, velocities and accelerations of every frame are finite."""
    for label, values in (("positions", motion.q), ("velocities", motion.qd),
                          ("accelerations", motion.qdd)):
        if np.isfinite(values).all():
            continue
        bad = np.flatnonzero(~np.all(np.isfinite(values), axis=1))
        raise ModelError(source(case), "drivers",
                         f"the {label} of the motion overflow at frame {bad[0]} (t = "
                         f"{motion.t[bad[0]]:.6g} s); check the drivers' amplitude_deg "
                         "and period and the model's lengths")


def check_paths(case: Case, motion: Kinematics, paths: PathKinematics) -> None:
    """Every MTU path has segments of positive length and a finite length and velocity."""
    if ((paths.segments >= MIN_SEGMENT).all() and np.isfinite(paths.l_mt).all()
            and np.isfinite(paths.v_mt).all()):
        return  # the usual case; otherwise find the first MTU at fault
    first = 0
    for i, mtu in enumerate(case.model.mtus):
        seg = paths.segments[:, first:first + len(mtu.points) - 1]
        first += len(mtu.points) - 1
        short = np.argwhere(~(seg >= MIN_SEGMENT))
        if short.size:
            k, s = short[0]
            raise ModelError(
                source(case), f"mtus.{mtu.name}.points[{s + 1}]",
                f"meets points[{s}] at frame {k} (t = {motion.t[k]:.6g} s; segment length "
                f"{seg[k, s]:.3g} m): the path has no direction there; move one of the points")
        bad = np.flatnonzero(~(np.isfinite(paths.l_mt[:, i]) & np.isfinite(paths.v_mt[:, i])))
        if bad.size:
            k = bad[0]
            raise ModelError(
                source(case), f"mtus.{mtu.name}",
                f"path length or lengthening velocity is not finite at frame {k} (t = "
                f"{motion.t[k]:.6g} s); check the magnitudes of its points and of the body "
                "poses (SI units, m)")


def check_equations(case: Case, f: Formulation, motion: Kinematics, Q_known: np.ndarray,
                    R: np.ndarray) -> None:
    """The equations of motion of every frame have finite terms: the known forces
    Q_known (F, n) by coordinate, the MTU length rates R (F, nm, nd) by MTU."""
    if np.isfinite(Q_known).all() and np.isfinite(R).all():
        return
    bad = np.argwhere(~np.isfinite(Q_known))
    if bad.size:
        k, j = bad[0]
        coordinate = f.coordinate_names[j]
        raise ModelError(
            source(case), f"bodies.{coordinate.split('.')[0]}",
            f"the known forces (gravity, loads, inertia) overflow at frame {k} "
            f"(t = {motion.t[k]:.6g} s) in coordinate {coordinate}; check the magnitudes of "
            "this body's mass, inertia, forces and points (SI units)")
    bad = np.argwhere(~np.all(np.isfinite(R), axis=2))
    if bad.size:
        k, i = bad[0]
        raise ModelError(
            source(case), f"mtus.{case.model.mtus[i].name}",
            f"its moment arms are not finite at frame {k} (t = {motion.t[k]:.6g} s); check "
            "the magnitudes of its points and of the body poses (SI units, m)")
