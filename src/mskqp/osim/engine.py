"""An OpenSim model as the engine of static optimization: its description and, per frame,
the data of the frame's problem, all computed by OpenSim 4.6 from the model itself.

Names used below (SI units; angles in rad):

- coordinate: a generalized coordinate q of the model (rad or m) with its speed u (rad/s or
  m/s) and acceleration u̇. For the joints mskqp accepts, u = q̇ (see :class:`OsimModel`).
- free coordinate: neither locked nor constrained (prescribed, or the dependent coordinate of
  a coupler constraint). The moment balance of static optimization holds about each free
  coordinate; locked and constrained coordinates follow from the free ones.
- l_MT, v_MT: length (m) and lengthening speed (m/s) of a muscle's path.
- moment arm r of a muscle about a free coordinate: the generalized force on that coordinate
  of a unit tension along the path (OpenSim's ``computeMomentArm``; m for a rotational
  coordinate, dimensionless for a translational one). Positive when the tension drives the
  coordinate in its positive direction; it equals -∂l_MT/∂q where the path is smooth, but
  not where a wrap surface's force is applied (OpenSim applies the tension at the wrap's
  tangent points, and so does every force a muscle exerts in OpenSim).
- capacity f̂: the active force at full activation with a rigid tendon that OpenSim's
  StaticOptimization multiplies the activation by (N), from the muscle's own class
  (``calcInextensibleTendonActiveFiberForce``): F0·f_L·f_V·cos α, along the tendon, for the
  classes of :data:`TENDON_CLASSES`; F0·f_L·f_V, the fibre's force, for the others
  (Millard2012EquilibriumMuscle, DeGrooteFregly2016Muscle, MeyerFregly2016Muscle).
- f_L, f_PE: the class's active and passive force-length multipliers at the rigid tendon's
  normalized fibre length l_M/l0, l_M = √((l_MT − l_s)² + (l0 sin α0)²) (fixed-width
  pennation, cos α = (l_MT − l_s)/l_M).
- passive force p: the parallel elastic element's force along the tendon with a rigid tendon,
  F0·f_PE·cos α (N), from the muscle's own passive force-length curve.
- constraint errors: the largest position, velocity and acceleration errors of the model's
  constraints (couplers, locked coordinates) in the frame's state (rad or m, per s, per s²).
- other actuators (CoordinateActuator, PointActuator, TorqueActuator, ...): force = control ×
  optimal force (N or N·m); their arm g about a free coordinate is the generalized force of a
  unit actuation.
- τ: the generalized force (N·m or N) about each free coordinate that the actuators must
  supply: inverse dynamics with the model's gravity, its forces that are not actuators
  (ligaments, limit forces, ...) and the external loads.

The balance about free coordinate d in a frame, with activations a and actuator controls c::

    Σ_i r_id (a_i f̂_i + p_i) + Σ_k g_kd F_opt,k c_k = τ_d

(OpenSim's StaticOptimization leaves p out). :meth:`FrameData.balance` writes it as X x = y.
"""

from __future__ import annotations

import math
import re
import time
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import ModuleType

import numpy as np

from ..errors import ModelError, MskqpError

EXTRA = "pip install 'mskqp[opensim]'"
# The muscle classes of OpenSim 4.6 whose calcInextensibleTendonActiveFiberForce computes the
# fiber's length and speed from the path with a rigid tendon (the base class's version reads
# the fiber state instead, which static optimization does not set).
RIGID_TENDON_CLASSES = ("Thelen2003Muscle", "Millard2012EquilibriumMuscle",
                        "Millard2012AccelerationMuscle", "DeGrooteFregly2016Muscle",
                        "MeyerFregly2016Muscle", "RigidTendonMuscle")
# The classes whose rigid-tendon active force is along the tendon (with cos α); the others'
# is the fibre's force (measured on OpenSim 4.6: tests/test_osim_engine.py).
TENDON_CLASSES = ("Thelen2003Muscle", "Millard2012AccelerationMuscle", "RigidTendonMuscle")
# Muscle classes whose passive force-length multiplier is read with their fiber-length state
# set to its rigid-tendon value (they expose no curve of their own).
_FIBER_STATE_PASSIVE = ("Thelen2003Muscle", "Millard2012AccelerationMuscle")
LOCKED_TOLERANCE = 1e-9  # rad or m: a locked coordinate's motion may vary this much
STAGES = ("state", "lengths", "moment_arms", "capacity", "actuators", "inverse_dynamics")
CONSTRAINT_ERRORS = ("position", "velocity", "acceleration")


def opensim_module() -> ModuleType:
    """The opensim module (logging warnings and errors only, writing no ``opensim.log``), or
    a one-line error naming the extra."""
    try:
        import opensim
    except ImportError:
        raise MskqpError(f"OpenSim models need the opensim package (4.6): {EXTRA}") from None
    opensim.Logger.removeFileSink()
    opensim.Logger.setLevelString("warn")
    return opensim


def opensim_reason(exc: BaseException) -> str:
    """OpenSim's or Simbody's message of ``exc`` in one line, without the C++ call site."""
    text = re.sub(r"^std::exception in '[^']*':\s*", "", str(exc).strip())
    text = re.sub(r"SimTK Exception thrown at \S+:\s*", "", text)
    text = re.sub(r"Error detected by Simbody method \S+:\s*", "", text)
    lines = [ln.strip() for ln in text.splitlines()]
    lines = [ln for ln in lines if ln and not ln.startswith(("Thrown at", "(Required condition"))
             and not ln.startswith("In Component")]
    return " ".join(lines).strip() or type(exc).__name__


@dataclass(frozen=True)
class CoordinateInfo:
    """One coordinate. ``motion``: "rotational", "translational" or "coupled" (OpenSim's
    motion type); ``status``: "free", "locked" or "constrained"; ``default`` and ``range``
    in model units (rad or m)."""

    name: str
    joint: str
    motion: str
    status: str
    default: float
    range: tuple[float, float]


@dataclass(frozen=True)
class MuscleInfo:
    """One muscle: its class and parameters (F0 N, l0 m, l_s m, α0 rad, v_max in l0/s), its
    control bounds, and the free coordinates its path spans."""

    name: str
    kind: str
    max_isometric_force: float
    optimal_fiber_length: float
    tendon_slack_length: float
    pennation_angle: float
    max_contraction_velocity: float
    min_control: float
    max_control: float
    spans: tuple[str, ...]


@dataclass(frozen=True)
class ActuatorInfo:
    """One actuator that is not a muscle: force = control × ``optimal_force`` (N or N·m), the
    control within [``min_control``, ``max_control``]. ``acts_on``: what it drives (a
    coordinate, or a body with point and direction); ``residual``: it drives a coordinate of
    a joint that translates a body relative to ground (a floating base), or that body."""

    name: str
    kind: str
    optimal_force: float
    min_control: float
    max_control: float
    acts_on: str
    residual: bool


@dataclass
class FrameData:
    """The data of every frame's static optimization (F frames, d free coordinates, m
    muscles, k other actuators), in the orders of ``coordinates``, ``muscles``, ``actuators``.

    time (F,) s; l_mt (F, m) m; v_mt (F, m) m/s; moment_arm (F, m, d) m or 1;
    capacity (F, m) N; passive (F, m) N; f_l, f_pe (F, m) the force-length multipliers (-);
    actuator_arm (F, k, d) generalized force per unit actuator force (m or 1 for point
    forces, 1 for torques and coordinate actuators); optimal_force (k,) N or N·m; tau (F, d)
    N·m or N; constraint_errors (F, 3) in :data:`CONSTRAINT_ERRORS` order; seconds: wall
    time of each stage (:data:`STAGES`) over all frames.
    """

    coordinates: tuple[str, ...]
    muscles: tuple[str, ...]
    actuators: tuple[str, ...]
    time: np.ndarray
    l_mt: np.ndarray
    v_mt: np.ndarray
    moment_arm: np.ndarray
    capacity: np.ndarray
    passive: np.ndarray
    actuator_arm: np.ndarray
    optimal_force: np.ndarray
    tau: np.ndarray
    f_l: np.ndarray
    f_pe: np.ndarray
    constraint_errors: np.ndarray
    seconds: dict[str, float] = field(default_factory=dict)

    def balance(self, passive: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """The moment balance of every frame as X x = y with x = [a; c] (activations, then
        actuator controls): X (F, d, m + k), y (F, d).

        X[d, i] = -r_id f̂_i for muscle i, X[d, m + k] = -g_kd F_opt,k, y_d = -τ_d, plus
        Σ_i r_id p_i when ``passive`` (OpenSim's StaticOptimization: ``passive=False``).
        The sign is mskqp's: a column is the path-length rate ∂l/∂q times the force.
        """
        muscles = -np.einsum("fid,fi->fdi", self.moment_arm, self.capacity)
        others = -np.einsum("fkd,k->fdk", self.actuator_arm, self.optimal_force)
        y = -self.tau.copy()
        if passive:
            y += np.einsum("fid,fi->fd", self.moment_arm, self.passive)
        return np.concatenate([muscles, others], axis=2), y


class OsimModel:
    """An OpenSim model loaded for static optimization.

    ``actuators``: an OpenSim force-set file whose forces are appended to the model's (as the
    AnalyzeTool's ``force_set_files``); ``loads``: an ExternalLoads file whose forces are
    added to the model (as its ``external_loads_file``). Every coordinate must have one q
    and one u with u = q̇ (true of every joint but ball and free joints with quaternions).
    """

    def __init__(self, path: str | Path, actuators: str | Path | None = None,
                 loads: str | Path | None = None) -> None:
        self.path = Path(path)
        osim = opensim_module()
        self._osim = osim
        osim.Logger.setLevelString("error")  # missing display meshes are no concern here
        extra = "".join(f" with {what} {file}" for what, file in (("actuators", actuators),
                                                                 ("loads", loads)) if file)
        try:
            self._model = self._load(osim, actuators, loads)
            self._state = self._model.initSystem()
        except MskqpError:
            raise
        except RuntimeError as exc:
            raise ModelError(self.path, "", f"OpenSim cannot load the model{extra}: "
                             f"{opensim_reason(exc)}") from None
        finally:
            osim.Logger.setLevelString("warn")
        self.name: str = self._model.getName()
        self._describe()

    @property
    def description(self) -> str:
        """One line naming the model, as a case's description."""
        return f"OpenSim model '{self.name}'"

    @property
    def source(self) -> Path:
        """The model file."""
        return self.path

    # ----- loading and description --------------------------------------------------------

    def _load(self, osim: ModuleType, actuators: str | Path | None, loads: str | Path | None):
        if not self.path.is_file():
            raise MskqpError(f"{self.path}: no such model file")
        try:
            model = osim.Model(str(self.path))
        except RuntimeError as exc:
            raise ModelError(self.path, "", f"OpenSim cannot load the model: "
                             f"{opensim_reason(exc)}") from None
        if actuators is not None:
            self._add_actuators(osim, model, Path(actuators))
        if loads is not None:
            self._add_loads(osim, model, Path(loads))
        return model

    @staticmethod
    def _add_actuators(osim: ModuleType, model, file: Path) -> None:
        if not file.is_file():
            raise MskqpError(f"{file}: no such actuators file")
        try:
            forces = osim.ForceSet(str(file))
        except RuntimeError as exc:
            raise ModelError(file, "", f"not an OpenSim force set: {opensim_reason(exc)}") \
                from None
        if forces.getSize() == 0:
            raise ModelError(file, "", "holds no forces (expected an OpenSim <ForceSet> with "
                             "<objects>)")
        for i in range(forces.getSize()):
            model.addForce(forces.get(i).clone())

    @staticmethod
    def _add_loads(osim: ModuleType, model, file: Path) -> None:
        if not file.is_file():
            raise MskqpError(f"{file}: no such external loads file")
        try:  # a missing data file OpenSim reports as "std::exception" only
            data = ET.parse(file).getroot().find(".//ExternalLoads/datafile")
        except ET.ParseError as exc:
            raise ModelError(file, "", f"not OpenSim external loads: {exc}") from None
        if data is not None and data.text and not (file.parent / data.text.strip()).is_file():
            raise ModelError(file, "datafile", f"'{data.text.strip()}' not found (looked in "
                             f"{file.parent})")
        try:
            loads = osim.ExternalLoads(str(file), True)
        except RuntimeError as exc:
            raise ModelError(file, "", f"not OpenSim external loads: {opensim_reason(exc)}") \
                from None
        bodies = {model.getBodySet().get(i).getName() for i in range(model.getBodySet().getSize())}
        for i in range(loads.getSize()):
            force = loads.get(i)
            for prop in ("applied_to_body", "force_expressed_in_body", "point_expressed_in_body"):
                body = force.getPropertyByName(prop).toString()
                if body != "ground" and body not in bodies:
                    raise ModelError(file, force.getName(), f"{prop} '{body}' is not a body of "
                                     f"the model (bodies: ground, {', '.join(sorted(bodies))})")
        model.addModelComponent(loads)

    def _describe(self) -> None:
        osim, model, s = self._osim, self._model, self._state
        coords = model.getCoordinateSet()
        self._coords = [coords.get(i) for i in range(coords.getSize())]
        nq, nu = s.getNQ(), s.getNU()
        if not nq == nu == len(self._coords):
            raise ModelError(self.path, "", f"{len(self._coords)} coordinates but {nq} q and "
                             f"{nu} u: joints with quaternions are not supported")
        self._q_index = np.array([self._probe(c, "q") for c in self._coords])
        self._u_index = np.array([self._probe(c, "u") for c in self._coords])
        self._check_rates()
        self.coordinates = tuple(self._coordinate_info(c) for c in self._coords)
        free = [i for i, c in enumerate(self.coordinates) if c.status == "free"]
        self._free = np.array(free, dtype=int)
        self.free: tuple[str, ...] = tuple(self.coordinates[i].name for i in free)

        self._muscles, self._others = [], []
        acts = model.getActuators()
        for i in range(acts.getSize()):
            act = acts.get(i)
            if not act.get_appliesForce():
                continue  # StaticOptimization drops disabled actuators too
            muscle = osim.Muscle.safeDownCast(act)
            if muscle is not None:
                kind = muscle.getConcreteClassName()
                if kind not in RIGID_TENDON_CLASSES:
                    raise ModelError(self.path, act.getName(), f"OpenSim's {kind} has no "
                                     "rigid-tendon capacity; use one of "
                                     f"{', '.join(RIGID_TENDON_CLASSES)}")
                self._muscles.append(self._downcast(muscle))
            else:
                scalar = osim.ScalarActuator.safeDownCast(act)
                if scalar is None:
                    raise ModelError(self.path, act.getName(), f"{act.getConcreteClassName()} "
                                     "is not a scalar actuator (one control)")
                self._others.append(self._downcast(scalar))
        self._paths = [mu.getPath() for mu in self._muscles]
        self._prepare_states()
        self.muscles = tuple(self._muscle_info(mu) for mu in self._muscles)
        self.actuators = tuple(self._actuator_info(act) for act in self._others)

    def _downcast(self, obj):
        cls = getattr(self._osim, obj.getConcreteClassName(), None)
        cast = cls.safeDownCast(obj) if cls is not None and hasattr(cls, "safeDownCast") else None
        return cast if cast is not None else obj

    def _probe(self, coord, which: str) -> int:
        """The index of ``coord``'s q (or u) in the state, found by setting it alone."""
        s = self._osim.State(self._state)
        coord.setLocked(s, False)  # a locked coordinate refuses new values
        s.setQ(self._osim.Vector(s.getNQ(), 0.0))
        s.setU(self._osim.Vector(s.getNU(), 0.0))
        if which == "q":
            coord.setValue(s, 0.5, False)
            values = s.getQ().to_numpy()
        else:
            coord.setSpeedValue(s, 0.5)
            values = s.getU().to_numpy()
        hits = np.flatnonzero(values == 0.5)
        if len(hits) != 1:
            raise ModelError(self.path, coord.getName(), f"its {which} is not one state entry")
        return int(hits[0])

    def _check_rates(self) -> None:
        """u = q̇ at a random pose, or an error naming the joints whose speeds are not rates."""
        osim = self._osim
        s = osim.State(self._state)
        rng = np.random.default_rng(0)
        s.setQ(osim.Vector(rng.uniform(-1.0, 1.0, s.getNQ()).tolist()))
        self._model.realizePosition(s)
        u = rng.normal(size=s.getNU())
        qdot = osim.Vector(s.getNQ(), 0.0)
        self._model.getMatterSubsystem().multiplyByN(s, False, osim.Vector(u.tolist()), qdot)
        gap = np.abs(qdot.to_numpy()[self._q_index] - u[self._u_index])
        if np.any(gap > 1e-12):
            joints = sorted({c.getJoint().getName() for c, g in zip(self._coords, gap)
                             if g > 1e-12})
            raise ModelError(self.path, ", ".join(joints), "its speeds are not the rates of its "
                             "coordinates (ball or free joint): not supported")

    def _coordinate_info(self, c) -> CoordinateInfo:
        motion = {1: "rotational", 2: "translational", 3: "coupled"}.get(int(c.getMotionType()),
                                                                        "undefined")
        locked = bool(c.getLocked(self._state))
        status = "locked" if locked else "constrained" if c.isConstrained(self._state) else "free"
        return CoordinateInfo(c.getName(), c.getJoint().getName(), motion, status,
                              float(c.getDefaultValue()),
                              (float(c.getRangeMin()), float(c.getRangeMax())))

    def _muscle_info(self, mu) -> MuscleInfo:
        return MuscleInfo(mu.getName(), mu.getConcreteClassName(),
                          float(mu.getMaxIsometricForce()), float(mu.getOptimalFiberLength()),
                          float(mu.getTendonSlackLength()),
                          float(mu.getPennationAngleAtOptimalFiberLength()),
                          float(mu.getMaxContractionVelocity()), float(mu.getMinControl()),
                          float(mu.getMaxControl()), self._spans(mu))

    def _actuator_info(self, act) -> ActuatorInfo:
        osim, kind = self._osim, act.getConcreteClassName()
        coordinate = osim.CoordinateActuator.safeDownCast(act)
        point = osim.PointActuator.safeDownCast(act)
        torque = osim.TorqueActuator.safeDownCast(act)
        roots = self._root_bodies()
        if coordinate is not None:
            name = coordinate.getCoordinate().getName()
            acts_on = f"coordinate {name}"
            residual = coordinate.getCoordinate().getJoint().getName() in roots.values()
        elif point is not None:
            body = point.get_body()
            acts_on = (f"body {body}, point {point.get_point()} "
                       f"({'ground' if point.get_point_is_global() else body} frame), "
                       f"direction {point.get_direction()} "
                       f"({'ground' if point.get_force_is_global() else body} frame)")
            residual = body in roots
        elif torque is not None:
            body_a, body_b = torque.getBodyA().getName(), torque.getBodyB().getName()
            acts_on = f"torque on {body_a} (and reaction on {body_b}), axis {torque.get_axis()}"
            residual = body_a in roots or body_b in roots
        else:
            acts_on, residual = kind, False
        return ActuatorInfo(act.getName(), kind, float(act.getOptimalForce()),
                            float(act.getMinControl()), float(act.getMaxControl()), acts_on,
                            residual)

    def _root_bodies(self) -> dict[str, str]:
        """Bodies joined to ground by a joint that translates them (a floating base, whose
        actuators are residuals): body -> joint."""
        joints = self._model.getJointSet()
        out = {}
        for i in range(joints.getSize()):
            j = joints.get(i)
            translates = any(int(j.get_coordinates(k).getMotionType()) == 2
                             for k in range(j.numCoordinates()))
            if j.getParentFrame().findBaseFrame().getName() == "ground" and translates:
                out[j.getChildFrame().findBaseFrame().getName()] = j.getName()
        return out

    def _spans(self, mu) -> tuple[str, ...]:
        """The free coordinates of the joints between the bodies the muscle's path touches,
        those its moving or conditional points follow, and the free coordinates the
        constrained ones among them depend on."""
        osim = self._osim
        path = osim.GeometryPath.safeDownCast(mu.getPath())
        if path is None:  # a path without points (e.g. function based): ask its moment arms
            arms = self._unit_forces(mu.getPath()) @ self._free_basis()[0]
            return tuple(n for n, r in zip(self.free, arms) if r)
        bodies, coords = set(), set()
        points = path.getPathPointSet()
        for i in range(points.getSize()):
            point = points.get(i)
            bodies.add(point.getParentFrame().findBaseFrame().getName())
            moving = osim.MovingPathPoint.safeDownCast(point)
            if moving is not None:
                for axis in "XYZ":
                    if getattr(moving, f"has{axis}Coordinate")():
                        coords.add(getattr(moving, f"get{axis}Coordinate")().getName())
            conditional = osim.ConditionalPathPoint.safeDownCast(point)
            if conditional is not None:
                coords.add(conditional.getCoordinate().getName())
        wraps = path.getWrapSet()
        for i in range(wraps.getSize()):
            bodies.add(wraps.get(i).getWrapObject().getFrame().findBaseFrame().getName())
        coords |= self._coordinates_between(bodies)
        return self._free_of(coords)

    def _coordinates_between(self, bodies: set[str]) -> set[str]:
        """Coordinates of the joints on the tree paths joining ``bodies``."""
        joints = self._model.getJointSet()
        parent: dict[str, tuple[str, object]] = {}  # body -> (parent body, joint)
        for i in range(joints.getSize()):
            j = joints.get(i)
            parent[j.getChildFrame().findBaseFrame().getName()] = (
                j.getParentFrame().findBaseFrame().getName(), j)

        def lineage(body: str) -> list[str]:
            out = [body]
            while out[-1] in parent:
                out.append(parent[out[-1]][0])
            return out

        lines = [lineage(b) for b in bodies]
        common = set.intersection(*(set(line) for line in lines)) if lines else set()
        out: set[str] = set()
        for line in lines:
            for body in line:
                if body in common:
                    break
                joint = parent[body][1]
                out |= {joint.get_coordinates(k).getName() for k in range(joint.numCoordinates())}
        return out

    def _free_of(self, names: set[str]) -> tuple[str, ...]:
        """``names`` as free coordinates: constrained ones replaced by the independent
        coordinates of their coupler, locked ones dropped (model order)."""
        constraints = self._model.getConstraintSet()
        for i in range(constraints.getSize()):
            coupler = self._osim.CoordinateCouplerConstraint.safeDownCast(constraints.get(i))
            if coupler is not None and coupler.getDependentCoordinateName() in names:
                independent = coupler.getIndependentCoordinateNames()
                names |= {independent.get(k) for k in range(independent.getSize())}
        return tuple(n for n in self.free if n in names)

    # ----- per-frame evaluation -----------------------------------------------------------

    def _prepare_states(self) -> None:
        """The states of a frame: ``_geometry`` (paths, muscles), ``_dynamics`` (every actuator
        off: inverse dynamics of what the actuators must supply) and, per actuator that is not
        a CoordinateActuator, ``_dynamics`` with that actuator alone at unit actuation."""
        osim, model = self._osim, self._model
        self._geometry = osim.State(self._state)
        self._dynamics = osim.State(self._state)
        for act in self._muscles + self._others:
            act.setAppliesForce(self._dynamics, False)
        self._unit_states = {}
        self._coordinate_arms = {}
        for k, act in enumerate(self._others):
            coordinate = osim.CoordinateActuator.safeDownCast(act)
            if coordinate is not None:
                self._coordinate_arms[k] = self._u_index[
                    [c.getName() for c in self._coords].index(coordinate.getCoordinate().getName())]
                continue
            s = osim.State(self._dynamics)
            act.setAppliesForce(s, True)
            act.overrideActuation(s, True)
            act.setOverrideActuation(s, 1.0)
            self._unit_states[k] = s
        self._states = [self._geometry, self._dynamics, *self._unit_states.values()]
        for s in self._states:
            model.realizePosition(s)
        jacobian = osim.Matrix()
        model.getMatterSubsystem().calcSystemJacobian(self._geometry, jacobian)
        self._n_bodies = jacobian.nrow() // 6
        self._matter = model.getMatterSubsystem()
        self._zero_spatial = osim.SpatialVec(osim.Vec3(0.0), osim.Vec3(0.0))
        self._mobility = osim.Vector(len(self._coords), 0.0)
        self._generalized = osim.Vector(len(self._coords), 0.0)
        g = osim.Matrix()
        model.getMatterSubsystem().calcG(self._geometry, g)
        self._constrained = g.nrow() > 0
        dependent = np.setdiff1d(np.arange(len(self._coords)), self._free)
        if g.nrow() != len(dependent):
            raise ModelError(self.path, "", f"its constraints ({g.nrow()} equations) do not "
                             f"determine its {len(dependent)} locked and constrained coordinates "
                             "one by one (a kinematic loop?): not supported")
        self._dependent = dependent
        self._solver = osim.InverseDynamicsSolver(model)

    def _free_basis(self) -> tuple[np.ndarray, np.ndarray | None]:
        """N (nu, d): the speeds of all coordinates per unit speed of each free coordinate
        (the others' held at 0), from the constraint Jacobian G of the geometry state; and G
        (None without constraints)."""
        nu = len(self._coords)
        basis = np.zeros((nu, len(self._free)))
        u_free, u_dep = self._u_index[self._free], self._u_index[self._dependent]
        basis[u_free, np.arange(len(self._free))] = 1.0
        if not self._constrained:
            return basis, None
        g = self._osim.Matrix()
        self._matter.calcG(self._geometry, g)
        g = g.to_numpy()
        basis[u_dep] = -np.linalg.solve(g[:, u_dep], g[:, u_free])
        return basis, g

    def _constraint_errors(self, g: np.ndarray, udot: np.ndarray) -> tuple[float, float, float]:
        """|q error|∞, |u error|∞ of the geometry state and |G u̇ + bias|∞ of ``udot``."""
        bias = self._osim.Vector()
        self._matter.calcBiasForAccelerationConstraints(self._geometry, bias)
        geometry = self._geometry
        return (float(np.max(np.abs(geometry.getQErr().to_numpy()), initial=0.0)),
                float(np.max(np.abs(geometry.getUErr().to_numpy()), initial=0.0)),
                float(np.max(np.abs(g @ udot + bias.to_numpy()), initial=0.0)))

    def _unit_forces(self, path) -> np.ndarray:
        """The generalized forces (nu,) of a unit tension along ``path`` in the geometry state
        (as OpenSim's MomentArmSolver: the path's equivalent body and mobility forces, the
        body forces mapped by the transposed system Jacobian)."""
        bodies = self._osim.VectorOfSpatialVec(self._n_bodies, self._zero_spatial)
        mobility, generalized = self._mobility, self._generalized
        mobility.setToZero()
        path.addInEquivalentForces(self._geometry, 1.0, bodies, mobility)
        self._matter.multiplyBySystemJacobianTranspose(self._geometry, bodies, generalized)
        return generalized.to_numpy() + mobility.to_numpy()

    def _active_curves(self) -> list:
        """Per muscle, f_L as a function of the normalized fibre length: the class's own
        curve (Thelen2003Muscle exposes none: its published Gaussian with KshapeActive)."""
        osim, out = self._osim, []
        for mu, info in zip(self._muscles, self.muscles):
            if info.kind == "Thelen2003Muscle":
                width = float(mu.get_KshapeActive())
                out.append(lambda x, w=width: math.exp(-(x - 1.0) ** 2 / w))
            elif info.kind.startswith("Millard2012"):
                out.append(mu.getActiveForceLengthCurve().calcValue)
            elif info.kind == "RigidTendonMuscle":
                curve = mu.get_active_force_length_curve()
                out.append(lambda x, c=curve: c.calcValue(osim.Vector(1, x)))
            else:  # DeGrooteFregly2016Muscle, MeyerFregly2016Muscle
                out.append(mu.calcActiveForceLengthMultiplier)
        return out

    def _passive_multiplier(self, i: int, norm_length: float, length: float) -> float:
        """f_PE of muscle i at the normalized fiber length of a rigid tendon."""
        mu, kind = self._muscles[i], self.muscles[i].kind
        if kind in _FIBER_STATE_PASSIVE:
            mu.setFiberLength(self._geometry, length)
        if kind in (*_FIBER_STATE_PASSIVE, "RigidTendonMuscle"):
            return float(mu.getPassiveForceMultiplier(self._geometry))
        if kind == "Millard2012EquilibriumMuscle":
            return float(mu.getFiberForceLengthCurve().calcValue(norm_length))
        # DeGrooteFregly2016Muscle, MeyerFregly2016Muscle
        return 0.0 if mu.get_ignore_passive_fiber_force() else \
            float(mu.calcPassiveForceMultiplier(norm_length))

    def model_units(self, names: Sequence[str], values: np.ndarray,
                    in_degrees: bool) -> np.ndarray:
        """``values`` (F, len(names)) in model units: rotational columns converted from degrees
        when ``in_degrees`` (a .mot file's ``inDegrees=yes``); other columns unchanged."""
        values = np.array(values, dtype=float)
        if in_degrees:
            for j, name in enumerate(names):
                info = self._coordinate_named(name)
                if info is not None and info.motion == "rotational":
                    values[:, j] = np.radians(values[:, j])
        return values

    def _coordinate_named(self, label: str) -> CoordinateInfo | None:
        """The coordinate a motion column names: its name or its state path
        ``/jointset/JOINT/NAME/value`` (``/speed`` for speeds)."""
        match = re.fullmatch(r"/jointset/([^/]+)/([^/]+)/(value|speed)", label)
        name = match.group(2) if match else label
        return next((c for c in self.coordinates if c.name == name), None)

    def _full(self, source: str, names: Sequence[str], values: np.ndarray,
              what: str) -> np.ndarray:
        """``values`` of the motion's columns as (F, n_coordinates) in model coordinate order;
        locked coordinates missing from the motion at their default value."""
        values = np.asarray(values, dtype=float)
        if values.ndim != 2 or values.shape[1] != len(names):
            raise MskqpError(f"{source}: {what}: {values.shape} values for {len(names)} columns")
        index = {c.name: i for i, c in enumerate(self.coordinates)}
        out = np.full((values.shape[0], len(index)), np.nan)
        for j, label in enumerate(names):
            info = self._coordinate_named(label)
            if info is None:
                raise MskqpError(f"{source}: column '{label}' names no coordinate of model "
                                 f"'{self.name}' (coordinates: {', '.join(index)})")
            out[:, index[info.name]] = values[:, j]
        for i, c in enumerate(self.coordinates):
            column = out[:, i]
            if c.status == "locked":
                if np.all(np.isnan(column)):
                    out[:, i] = c.default if what == "q" else 0.0
                elif what == "q" and np.ptp(column) > LOCKED_TOLERANCE:
                    raise MskqpError(f"{source}: coordinate '{c.name}' is locked in the model "
                                     f"but moves in the motion (by {np.ptp(column):.3g}); "
                                     "unlock it or hold it still")
                elif what != "q":
                    out[:, i] = 0.0
            elif np.any(np.isnan(column)):
                raise MskqpError(f"{source}: the motion lacks {c.status} coordinate '{c.name}' "
                                 f"of model '{self.name}' (or has NaN in it)")
        return out

    def check_motion(self, source: str, names: Sequence[str], q: np.ndarray) -> None:
        """Raise a one-line :class:`MskqpError` naming ``source`` unless the motion's columns
        ``names`` with coordinates ``q`` (F, len(names), model units) can drive the model:
        every column names a coordinate, every free and constrained coordinate is given,
        every locked one holds still."""
        self._full(source, names, q, "q")

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """The variables' bounds [muscle activations; actuator controls]: min/max control."""
        infos = [*self.muscles, *self.actuators]
        return (np.array([x.min_control for x in infos]), np.array([x.max_control for x in infos]))

    def frames(self, time_s: np.ndarray, names: Sequence[str], q: np.ndarray, u: np.ndarray,
               udot: np.ndarray, source: str = "<motion>") -> FrameData:
        """The data of each frame's static optimization (see :class:`FrameData`).

        ``time_s`` (F,) s (external loads are read at these times); ``names`` the motion's
        columns (coordinate names or state paths); ``q``, ``u``, ``udot`` (F, len(names)) the
        coordinates, speeds and accelerations in model units (rad, m; see :meth:`model_units`).
        Every free and constrained coordinate must be given; a locked one may be left out
        (held at its default value) or given constant. The speeds and accelerations of
        constrained coordinates are used as given (inverse dynamics ignores constraints and
        is projected onto the free coordinates).
        """
        t = np.asarray(time_s, dtype=float)
        Q, U, UD = (self._full(source, names, x, w) for x, w in ((q, "q"), (u, "u"),
                                                                  (udot, "udot")))
        if not Q.shape[0] == t.shape[0]:
            raise MskqpError(f"{source}: {t.shape[0]} times for {Q.shape[0]} frames")
        osim, model = self._osim, self._model
        n_frames, m, k, d = len(t), len(self._muscles), len(self._others), len(self._free)
        qs, us, uds = (np.zeros_like(Q) for _ in range(3))
        qs[:, self._q_index], us[:, self._u_index], uds[:, self._u_index] = Q, U, UD
        out = FrameData(self.free, tuple(x.name for x in self.muscles),
                        tuple(x.name for x in self.actuators), t,
                        np.zeros((n_frames, m)), np.zeros((n_frames, m)),
                        np.zeros((n_frames, m, d)), np.zeros((n_frames, m)),
                        np.zeros((n_frames, m)), np.zeros((n_frames, k, d)),
                        np.array([x.optimal_force for x in self.actuators]),
                        np.zeros((n_frames, d)), np.zeros((n_frames, m)), np.zeros((n_frames, m)),
                        np.zeros((n_frames, len(CONSTRAINT_ERRORS))))
        seconds = dict.fromkeys(STAGES, 0.0)
        active = self._active_curves()
        height = [mu.getOptimalFiberLength() * math.sin(mu.getPennationAngleAtOptimalFiberLength())
                  for mu in self._muscles]
        params = [(x.max_isometric_force, x.optimal_fiber_length, x.tendon_slack_length)
                  for x in self.muscles]
        geometry, dynamics = self._geometry, self._dynamics
        for f in range(n_frames):
            clock = time.perf_counter()
            qv, uv = osim.Vector(qs[f].tolist()), osim.Vector(us[f].tolist())
            for s in self._states:
                s.setTime(float(t[f]))
                s.setQ(qv)
                s.setU(uv)
            model.realizeVelocity(geometry)
            basis, g = self._free_basis()
            if g is not None:
                out.constraint_errors[f] = self._constraint_errors(g, uds[f])
            now = time.perf_counter()
            seconds["state"] += now - clock
            clock = now

            for i, mu in enumerate(self._muscles):
                out.l_mt[f, i] = mu.getLength(geometry)
                out.v_mt[f, i] = mu.getLengtheningSpeed(geometry)
            now = time.perf_counter()
            seconds["lengths"] += now - clock
            clock = now

            for i, path in enumerate(self._paths):
                out.moment_arm[f, i] = self._unit_forces(path) @ basis
            now = time.perf_counter()
            seconds["moment_arms"] += now - clock
            clock = now

            for i, mu in enumerate(self._muscles):
                out.capacity[f, i] = mu.calcInextensibleTendonActiveFiberForce(geometry, 1.0)
                F0, l0, ls = params[i]
                along = out.l_mt[f, i] - ls
                length = math.hypot(along, height[i])
                out.f_l[f, i] = active[i](length / l0)
                if along > 0.0:  # a fiber shorter than its width has no force along the tendon
                    out.f_pe[f, i] = self._passive_multiplier(i, length / l0, length)
                    out.passive[f, i] = F0 * out.f_pe[f, i] * along / length
            now = time.perf_counter()
            seconds["capacity"] += now - clock
            clock = now

            udot_v = osim.Vector(uds[f].tolist())
            tau = self._solver.solve(dynamics, udot_v).to_numpy()
            out.tau[f] = tau @ basis
            now = time.perf_counter()
            seconds["inverse_dynamics"] += now - clock
            clock = now

            for j, u_index in self._coordinate_arms.items():
                out.actuator_arm[f, j] = basis[u_index]
            for j, s in self._unit_states.items():
                out.actuator_arm[f, j] = (tau - self._solver.solve(s, udot_v).to_numpy()) @ basis
            seconds["actuators"] += time.perf_counter() - clock
        out.seconds = seconds
        return out
