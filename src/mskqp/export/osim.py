"""A case as an OpenSim model file (``.osim``, OpenSim 4.x XML), written without OpenSim.

Mapping (docs/opensim.md):
  body         Body at the body's CoM frame: mass, mass_center (0, 0, 0), principal inertia
  fixed        WeldJoint; child frame turned so that body 2 keeps ``rotation`` relative to body 1
  revolute     PinJoint; joint frames x = ref, z = hinge axis in each body, so they coincide
               at zero angle and the coordinate is mskqp's driver angle θ
  universal    UniversalJoint (rotation about parent x, then child y); parent frame
               x = axis1, y = ref1, child frame x = ref2, y = axis2: the coordinates are the
               axis1 and axis2 driver angles
  spherical    BallJoint, frames parallel to the body frames
  driver       the joint coordinate it drives, named after the driver
  MTU          the OpenSim muscle of its curve set (:attr:`~mskqp.curves.CurveSet.opensim`:
               DeGrooteFregly2016Muscle for degroote2016, Thelen2003Muscle for thelen2003)
               with the properties that reproduce its curves; silva2003, which no OpenSim
               muscle has, as a Millard2012EquilibriumMuscle with its default curves; rigid
               tendon (ignore_tendon_compliance) and no activation dynamics where the class
               allows them; its path points as PathPoints
  point force  PrescribedForce: constant force in ground at a body-fixed point
  recorded load  an ExternalForce of an ExternalLoads file beside the model
               (:func:`export_loads`): OpenSim applies loads from such a file, not the model
What OpenSim cannot express (curve set, objective, λ*) is written as comments in the
file (:func:`differences`). Joints must form a tree from the ground with ``body1`` on
the ground side, as OpenSim's parent-child joints require.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..curves import CURVE_SETS
from ..curves.base import mtu_properties
from ..errors import ModelError
from ..io.external_loads import ExternalForce, write_external_loads
from ..io.files import atomic_write
from ..io.storage import number_text
from ..io.version import __version__
from ..model.joint_types import JOINT_TYPES
from ..model.schema import GROUND, Case, Joint
from ..model.tree import tree_order
from ..motion.laws import Law

OSIM_DOCUMENT_VERSION = "40600"  # OpenSim 4.6

HEADING = "Differences from the mskqp model that OpenSim cannot express:"
CURVE_NOTES = {
    "silva2003": "- Curves: mskqp uses the 'Silva 2003' active force-length, force-velocity and "
    "passive curves; OpenSim's Millard2012EquilibriumMuscle uses its own curve shapes (defaults "
    "here). Forces and activations computed by OpenSim will therefore differ.",
    "degroote2016": "- Curves: DeGrooteFregly2016Muscle has mskqp's 'De Groote 2016' curves. "
    "OpenSim's StaticOptimization takes its rigid-tendon active fibre force a*F0*f_l*f_v as the "
    "force along the path, without the cos(alpha) of the pennation that mskqp's MTU force "
    "(F_CE + F_PE)*cos(alpha) and the muscle's own tendon force have (mskqp's option cos-alpha "
    "off solves that problem).",
    "thelen2003": "- Curves: Thelen2003Muscle has mskqp's 'Thelen 2003' curves at full "
    "activation; OpenSim refuses a rigid tendon for this class, so its tendon stays compliant "
    "(its StaticOptimization uses the rigid-tendon force, with cos(alpha), as mskqp), and its "
    "activations are at least 0.01.",
}
COMMON_NOTES = (
    "- Fibre damping is set to 0 (mskqp's Hill model has none).",
    "- v0: max_contraction_velocity is v0/l0 in optimal fibre lengths per second "
    "(mskqp: v0 in m/s).",
    "- Objective: mskqp minimises the objective the run names (by default the total squared "
    "muscle stress sum (F_M/PCSA)^2 with PCSA = F0/specific_tension, F_M = F_CE + F_PE); "
    "OpenSim's StaticOptimization minimises sum a^activation_exponent, passive forces "
    "ignored (mskqp's options objective activation, passive off).",
    "- Muscle-driven joints: mskqp bounds the driver multipliers (lambda*) of muscle-spanned "
    "joints to +-1e-15; in OpenSim give those coordinates no reserve (or coordinate) actuator.",
    "- Geometry, masses, joints, path points, gravity and the external forces are the same; "
    "path lengths and moment arms agree with mskqp's to rounding error.",
)


def differences(case: Case) -> tuple[str, ...]:
    """The comment lines of the exported file: what OpenSim cannot express of ``case``
    (XML comments: no '--' in them)."""
    used = dict.fromkeys(m.curves for m in case.model.mtus)
    return (HEADING, *(CURVE_NOTES[name] for name in used), *COMMON_NOTES)


@dataclass(frozen=True)
class Coordinate:
    """An OpenSim coordinate of the exported model: ``joint``'s ``axis`` angle (rad)."""

    name: str
    joint: str
    axis: str
    law: Law | None  # the motion law of its driver; None when no driver prescribes it


def coordinates(case: Case) -> list[Coordinate]:
    """The exported model's coordinates in joint order, named after their drivers."""
    drivers = {(d.joint, d.coordinate): k for k, d in enumerate(case.model.drivers)}
    out = []
    for joint in case.model.joints:
        for axis in JOINT_TYPES[joint.type].opensim_coordinates:
            k = drivers.get((joint.name, axis))
            name = case.model.drivers[k].name if k is not None else f"{joint.name}_{axis}"
            out.append(Coordinate(name, joint.name, axis, None if k is None else case.law(k)))
    return out


def coordinate_values(case: Case, t: np.ndarray) -> tuple[list[str], np.ndarray]:
    """Coordinate names and their values (F, nc) in rad at times ``t`` (s): the motion
    that drives the exported model. Undriven coordinates (ball joints) are 0."""
    coords = coordinates(case)
    values = np.zeros((np.size(t), len(coords)))
    for k, c in enumerate(coords):
        if c.law is not None:
            values[:, k] = c.law.angles(np.asarray(t, dtype=float))[0]
    return [c.name for c in coords], values


def _tree_order(case: Case) -> tuple[Joint, ...]:
    """Joints in parent-before-child order; ModelError when they are no such tree."""
    order = tree_order(case.model)
    if order.problem is not None:
        key, why = order.problem
        raise ModelError(case.model.source or case.name, key,
                         f"{why}: OpenSim models are trees of parent-child joints from the ground")
    return order.joints


def body_fixed_xyz(R: np.ndarray) -> tuple[float, float, float]:
    """Angles (a, b, c) in rad with R = Rx(a)·Ry(b)·Rz(c): OpenSim's frame orientation."""
    b = math.atan2(R[0, 2], math.hypot(R[0, 0], R[0, 1]))
    if math.hypot(R[0, 0], R[0, 1]) < 1e-12:  # gimbal lock: put the whole turn in a
        return math.atan2(R[2, 1], R[1, 1]), b, 0.0
    return math.atan2(-R[1, 2], R[2, 2]), b, math.atan2(-R[0, 1], R[0, 0])


def _vec(values) -> str:
    return " ".join(number_text(v) for v in values)


def _sub(parent: ET.Element, tag: str, text: str | None = None, **attrib: str) -> ET.Element:
    e = ET.SubElement(parent, tag, attrib)
    if text is not None:
        e.text = text
    return e


def _path(body: str) -> str:
    return "/ground" if body == GROUND else f"/bodyset/{body}"


def _offset_frame(frames: ET.Element, name: str, body: str, point, R: np.ndarray) -> None:
    f = _sub(frames, "PhysicalOffsetFrame", name=name)
    _sub(f, "socket_parent", _path(body))
    _sub(f, "translation", _vec(point))
    _sub(f, "orientation", _vec(body_fixed_xyz(R)))


def _joint(parent: ET.Element, joint: Joint, coords: list[Coordinate],
           ranges: dict[str, tuple[float, float]], defaults: dict[str, float]) -> None:
    e = _sub(parent, JOINT_TYPES[joint.type].opensim_class, name=joint.name)
    p_name, c_name = f"{joint.name}_{joint.body1}_frame", f"{joint.name}_{joint.body2}_frame"
    _sub(e, "socket_parent_frame", p_name)
    _sub(e, "socket_child_frame", c_name)
    mine = [c for c in coords if c.joint == joint.name]
    if mine:
        cs = _sub(e, "coordinates")
        for c in mine:
            ce = _sub(cs, "Coordinate", name=c.name)
            _sub(ce, "default_value", number_text(defaults[c.name]))
            _sub(ce, "default_speed_value", "0")
            _sub(ce, "range", _vec(ranges[c.name]))
            _sub(ce, "clamped", "false")
            _sub(ce, "locked", "false")
    frames = _sub(e, "frames")
    R1, R2 = JOINT_TYPES[joint.type].opensim_frames(joint)
    _offset_frame(frames, p_name, joint.body1, joint.point1, R1)
    _offset_frame(frames, c_name, joint.body2, joint.point2, R2)


def _body(parent: ET.Element, body) -> None:
    e = _sub(parent, "Body", name=body.name)
    if body.length is not None and body.radius is not None:
        # display only: a cylinder along ζ (OpenSim's Cylinder lies along its frame's y)
        frame = _sub(_sub(e, "components"), "PhysicalOffsetFrame", name=f"{body.name}_shape")
        cylinder = _sub(_sub(frame, "attached_geometry"), "Cylinder", name=f"{body.name}_cylinder")
        _sub(cylinder, "socket_frame", "..")
        _sub(cylinder, "radius", number_text(body.radius))
        _sub(cylinder, "half_height", number_text(body.length / 2))
        _sub(frame, "socket_parent", "..")
        _sub(frame, "orientation", _vec((math.pi / 2, 0.0, 0.0)))
    _sub(e, "mass", number_text(body.mass))
    _sub(e, "mass_center", "0 0 0")
    _sub(e, "inertia", _vec([*body.inertia, 0.0, 0.0, 0.0]))


def _muscle(parent: ET.Element, mtu) -> None:
    spec = CURVE_SETS[mtu.curves].opensim
    if spec is None:
        _millard(parent, mtu)
        return
    muscle = spec(mtu)
    e = _sub(parent, muscle.class_name, name=mtu.name)
    _path_points(e, mtu)
    for tag, value in muscle.properties.items():
        _sub(e, tag, ("true" if value else "false") if isinstance(value, bool)
             else number_text(value))


def _path_points(muscle: ET.Element, mtu) -> None:
    path = _sub(muscle, "GeometryPath", name="path")
    points = _sub(_sub(path, "PathPointSet"), "objects")
    for k, p in enumerate(mtu.points):
        pe = _sub(points, "PathPoint", name=f"{mtu.name}-P{k + 1}")
        _sub(pe, "socket_parent_frame", _path(p.body))
        _sub(pe, "location", _vec(p.local))


def _millard(parent: ET.Element, mtu) -> None:
    """A Millard2012EquilibriumMuscle with its default curves, rigid tendon."""
    e = _sub(parent, "Millard2012EquilibriumMuscle", name=mtu.name)
    _sub(e, "min_control", "0")
    _sub(e, "max_control", "1")
    _path_points(e, mtu)
    for tag, value in mtu_properties(mtu).items():
        _sub(e, tag, number_text(value))
    _sub(e, "ignore_tendon_compliance", "true")
    _sub(e, "ignore_activation_dynamics", "true")
    _sub(e, "fiber_damping", "0")
    _sub(e, "minimum_activation", "0")


def _force(parent: ET.Element, force) -> None:
    e = _sub(parent, "PrescribedForce", name=force.name)
    _sub(e, "socket_frame", _path(force.body))
    _sub(e, "pointIsGlobal", "false")
    _sub(e, "forceIsGlobal", "true")
    for set_name, values in (("forceFunctions", force.vector), ("pointFunctions", force.point)):
        objects = _sub(_sub(e, "FunctionSet", name=set_name), "objects")
        for v in values:
            _sub(_sub(objects, "Constant"), "value", number_text(v))


def osim_document(case: Case) -> str:
    """The OpenSim model of ``case`` as XML text (see the module docstring)."""
    joints = _tree_order(case)
    coords = coordinates(case)
    names, values = coordinate_values(case, case.motion.analysis.times)
    ranges = {n: (min(-math.pi, float(values[:, k].min())), max(math.pi, float(values[:, k].max())))
              for k, n in enumerate(names)}
    defaults = {n: float(values[0, k]) for k, n in enumerate(names)}

    root = ET.Element("OpenSimDocument", Version=OSIM_DOCUMENT_VERSION)
    root.append(ET.Comment(f" Written by mskqp {__version__} from case '{case.name}'"
                           + (f" ({case.model.source})" if case.model.source else "") + ". "))
    for line in differences(case):
        root.append(ET.Comment(f" {line} "))
    model = _sub(root, "Model", name=case.name)
    _sub(model, "credits", f"mskqp {__version__}")
    _sub(model, "publications", case.model.description or "-")
    _sub(model, "length_units", "meters")
    _sub(model, "force_units", "N")
    _sub(model, "gravity", _vec(case.model.gravity))
    bodies = _sub(_sub(model, "BodySet", name="bodyset"), "objects")
    for body in case.model.bodies:
        _body(bodies, body)
    joint_set = _sub(_sub(model, "JointSet", name="jointset"), "objects")
    for joint in joints:
        _joint(joint_set, joint, coords, ranges, defaults)
    forces = _sub(_sub(model, "ForceSet", name="forceset"), "objects")
    for mtu in case.model.mtus:
        _muscle(forces, mtu)
    for force in case.model.forces:
        _force(forces, force)
    ET.indent(root, space="\t")
    header = '<?xml version="1.0" encoding="UTF-8" ?>\n'
    return header + ET.tostring(root, encoding="unicode") + "\n"


def export_osim(case: Case, path: str | Path) -> Path:
    """Write the OpenSim model of ``case`` to ``path``; returns the path."""
    path = Path(path)
    atomic_write(path, osim_document(case))
    return path


def export_loads(case: Case, path: str | Path) -> tuple[Path, Path] | None:
    """Write the recorded loads of ``case`` as an OpenSim ExternalLoads file at ``path`` and
    its data file beside it (``<stem>.mot``); returns both paths, or None without loads.

    Loads recorded at the same times keep their own samples (OpenSim's ExternalForce then
    interpolates them as mskqp does: natural cubic splines); loads at different times are
    written sampled at the analysis grid."""
    loads = case.motion.loads
    if not loads:
        return None
    same = all(np.array_equal(x.time, loads[0].time) for x in loads)
    time = loads[0].time if same else case.motion.times
    forces = []
    for load in loads:
        parts = {"force": load.force, "point": load.point, "torque": load.torque} if same \
            else load.at(time)
        forces.append(ExternalForce.tabulated(load.name, load.body, parts.get("force"),
                                              parts.get("point"), parts.get("torque"),
                                              load.force_frame, load.point_frame))
    return write_external_loads(path, time, forces)
