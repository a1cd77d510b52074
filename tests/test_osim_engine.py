"""OpenSim models as mskqp's model engine (``mskqp.osim``), checked against OpenSim 4.6 itself,
against published muscle curves and forward dynamics, and against OpenSim's own
StaticOptimization on arm26, whose per-frame problem is rebuilt from the engine and solved
exactly."""

from __future__ import annotations

import math
import shutil
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
from osim_reference import (exact_reference, opensim_geometry, opensim_kinematics,
                             run_static_optimization)
from support import opensim_or_skip

from mskqp.errors import MskqpError
from mskqp.io.storage import read_storage
from mskqp.osim import RIGID_TENDON_CLASSES, OsimModel
from mskqp.qp.exact import exact_solve
from mskqp.qp.problem import QP

DATA = Path(__file__).parent / "data"
ARM26 = DATA / "opensim-models" / "arm26" / "arm26.osim"
ARM26_IK = DATA / "opensim-models" / "arm26" / "arm26_InverseKinematics.mot"
GEOMETRY_TOL = 1e-9  # m: moment arms and l_MT against OpenSim's own calls


@pytest.fixture(scope="module")
def osim():
    return opensim_or_skip()


@pytest.fixture(scope="module")
def arm26(osim) -> OsimModel:
    return OsimModel(ARM26)


def sampled_poses(model: OsimModel, n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """``n`` random coordinates within the model's ranges and random speeds (free coordinates)."""
    rng = np.random.default_rng(seed)
    free = [c for c in model.coordinates if c.status == "free"]
    lo, hi = np.array([c.range for c in free]).T
    return rng.uniform(lo, hi, (n, len(free))), rng.normal(0.0, 2.0, (n, len(free)))


# ----- the model's description -----------------------------------------------------------


def test_arm26_is_described_as_its_file_says(arm26):
    root = ET.parse(ARM26).getroot()
    assert arm26.name == "arm26"
    assert [(c.name, c.motion, c.status) for c in arm26.coordinates] == [
        ("r_shoulder_elev", "rotational", "free"), ("r_elbow_flex", "rotational", "free")]
    assert arm26.free == ("r_shoulder_elev", "r_elbow_flex")
    elements = root.findall(".//Thelen2003Muscle")
    assert [m.name for m in arm26.muscles] == [e.get("name") for e in elements]
    for muscle, e in zip(arm26.muscles, elements):
        assert muscle.kind == "Thelen2003Muscle"
        for attr, tag in (("max_isometric_force", "max_isometric_force"),
                          ("optimal_fiber_length", "optimal_fiber_length"),
                          ("tendon_slack_length", "tendon_slack_length"),
                          ("pennation_angle", "pennation_angle_at_optimal"),
                          ("max_contraction_velocity", "max_contraction_velocity")):
            assert getattr(muscle, attr) == float(e.find(tag).text)
        # Thelen2003Muscle's control bounds when the file sets none: [0.01, 1]
        assert (muscle.min_control, muscle.max_control) == (0.01, 1.0)
    # the triceps' long head and the biceps cross shoulder and elbow; the others the elbow only
    spans = {m.name: m.spans for m in arm26.muscles}
    both = ("r_shoulder_elev", "r_elbow_flex")
    assert spans == {"TRIlong": both, "TRIlat": ("r_elbow_flex",), "TRImed": ("r_elbow_flex",),
                     "BIClong": both, "BICshort": both, "BRA": ("r_elbow_flex",)}
    assert arm26.actuators == ()


# ----- per-frame data against OpenSim's own calls ----------------------------------------


def test_geometry_and_capacity_match_opensims_own_calls(osim, arm26):
    ik = read_storage(ARM26_IK)
    q_ik = ik.data[::10]
    q_rand, u_rand = sampled_poses(arm26, 40, seed=3)
    q = np.vstack([q_ik, q_rand])
    u = np.vstack([np.gradient(ik.data, ik.time, axis=0)[::10], u_rand])
    frames = arm26.frames(np.zeros(len(q)), arm26.free, q, u, np.zeros_like(q))
    ref = opensim_geometry(osim, ARM26, arm26.free, q, u)
    assert np.max(np.abs(frames.l_mt - ref["l_mt"])) <= GEOMETRY_TOL
    assert np.max(np.abs(frames.moment_arm - ref["moment_arm"])) <= GEOMETRY_TOL
    assert np.max(np.abs(frames.v_mt - ref["v_mt"])) <= GEOMETRY_TOL
    F0 = np.array([m.max_isometric_force for m in arm26.muscles])
    assert np.max(np.abs(frames.capacity - ref["capacity"]) / F0) <= 1e-12


def test_path_length_differences_are_not_opensims_moment_arms_where_paths_wrap(osim, arm26):
    """Why the engine does not difference path lengths: where a wrap surface carries the
    biceps' long head, OpenSim's moment arm (the force of a unit tension) is not -∂l/∂q,
    by far more than the differencing error; elsewhere the two agree."""
    elbow = 0.72316635
    shoulder = np.array([0.30, 0.40, 0.50, 0.60, 0.70, 0.80])
    h = 1e-6
    q = np.column_stack([shoulder, np.full(6, elbow)])
    z = np.zeros_like(q)
    up, down, at = (arm26.frames(np.zeros(6), arm26.free, q + dq, z, z)
                    for dq in ([h, 0.0], [-h, 0.0], [0.0, 0.0]))
    biclong = [m.name for m in arm26.muscles].index("BIClong")
    difference = -(up.l_mt[:, biclong] - down.l_mt[:, biclong]) / (2 * h)
    gap = np.abs(difference - at.moment_arm[:, biclong, 0])
    assert np.all(gap[:3] > 1e-4)  # wrapped over the humeral head
    assert np.all(gap[3:] < 1e-7)  # free of it


def test_capacity_and_passive_force_follow_thelens_published_curves(arm26):
    """At rest (v = 0, so f_V = 1), with the rigid tendon's fixed-width pennation geometry:
    f̂ = F0 exp(-(l̃-1)²/γ) cos α and p = F0 (exp(k_PE (l̃-1)/ε0) - 1)/(exp(k_PE) - 1) cos α
    for l̃ > 1 (0 below), Thelen (2003), with the model's γ = KshapeActive, k_PE = KshapePassive
    and ε0 = FmaxMuscleStrain."""
    root = ET.parse(ARM26).getroot()
    elements = root.findall(".//Thelen2003Muscle")
    gamma, k_pe, e0 = (np.array([float(e.find(tag).text) for e in elements])
                       for tag in ("KshapeActive", "KshapePassive", "FmaxMuscleStrain"))
    q, _ = sampled_poses(arm26, 300, seed=1)
    z = np.zeros_like(q)
    frames = arm26.frames(np.zeros(len(q)), arm26.free, q, z, z)
    F0, l0, ls, a0 = (np.array([getattr(m, a) for m in arm26.muscles]) for a in (
        "max_isometric_force", "optimal_fiber_length", "tendon_slack_length", "pennation_angle"))
    along = frames.l_mt - ls
    fiber = np.hypot(along, l0 * np.sin(a0))
    cos_alpha, stretch = along / fiber, fiber / l0
    assert stretch.max() > 1.5  # the passive curve is exercised
    capacity = F0 * np.exp(-((stretch - 1) ** 2) / gamma) * cos_alpha
    passive = np.where(stretch > 1, np.expm1(k_pe * (stretch - 1) / e0) / np.expm1(k_pe), 0.0)
    assert np.max(np.abs(frames.capacity - capacity) / F0) <= 1e-12
    assert np.max(np.abs(frames.passive - F0 * passive * cos_alpha) / F0) <= 1e-12


def pendulum(osim, folder: Path, kind: str, rigid: bool) -> Path:
    """A pin-jointed link pulled by one muscle of class ``kind`` (rigid: its tendon ignored
    by the class itself, where the class can)."""
    model = osim.Model()
    model.setName("pendulum")
    link = osim.Body("link", 1.0, osim.Vec3(0, -0.25, 0), osim.Inertia(0.01))
    model.addBody(link)
    model.addJoint(osim.PinJoint("pin", model.getGround(), osim.Vec3(0), osim.Vec3(0), link,
                                 osim.Vec3(0), osim.Vec3(0)))
    muscle = getattr(osim, kind)()
    muscle.setName("muscle")
    muscle.setMaxIsometricForce(500.0)
    muscle.setOptimalFiberLength(0.1)
    muscle.setTendonSlackLength(0.15)
    muscle.setPennationAngleAtOptimalFiberLength(0.2)
    if rigid:
        muscle.set_ignore_tendon_compliance(True)
    muscle.addNewPathPoint("origin", model.getGround(), osim.Vec3(0.05, 0.05, 0))
    muscle.addNewPathPoint("insertion", link, osim.Vec3(0.05, -0.25, 0))
    model.addForce(muscle)
    model.finalizeConnections()
    path = folder / f"{kind}.osim"
    model.printToXML(str(path))
    return path


# the classes that can ignore their tendon's compliance themselves
SELF_RIGID = ("Millard2012EquilibriumMuscle", "DeGrooteFregly2016Muscle", "MeyerFregly2016Muscle")


@pytest.mark.parametrize("kind", RIGID_TENDON_CLASSES)
def test_every_rigid_tendon_class_gives_opensims_capacity_and_passive_force(osim, kind,
                                                                             tmp_path):
    """Capacity against OpenSim's call on a freshly posed model, whatever the fiber state;
    passive force against OpenSim's own rigid-tendon passive force: the class's with its tendon
    ignored, RigidTendonMuscle's, and for the others the curves they share (Thelen's is
    checked against its published form above; Millard's acceleration muscle has the
    equilibrium muscle's default fiber force-length curve)."""
    path = pendulum(osim, tmp_path, kind, rigid=kind in SELF_RIGID)
    model = OsimModel(path)
    q = np.linspace(-1.0, 2.5, 15)[:, None]
    u = np.full_like(q, 0.3)
    frames = model.frames(np.zeros(15), ["pin_coord_0"], q, u, np.zeros_like(q))
    assert frames.passive.max() > 100.0 and frames.capacity.min() >= 0.0
    fresh = osim.Model(str(path))
    state = fresh.initSystem()
    muscle = getattr(osim, kind).safeDownCast(fresh.getMuscles().get(0))
    coordinate = fresh.getCoordinateSet().get(0)
    capacity, passive = np.zeros(15), np.full(15, np.nan)
    for f in range(15):
        coordinate.setValue(state, float(q[f, 0]))
        coordinate.setSpeedValue(state, float(u[f, 0]))
        fresh.realizeDynamics(state)
        capacity[f] = muscle.calcInextensibleTendonActiveFiberForce(state, 1.0)
        if kind in SELF_RIGID:
            passive[f] = muscle.getPassiveFiberElasticForceAlongTendon(state)
        elif kind == "RigidTendonMuscle":
            passive[f] = muscle.getPassiveFiberForceAlongTendon(state)
    assert np.max(np.abs(frames.capacity[:, 0] - capacity)) <= 1e-9
    if kind == "Millard2012AccelerationMuscle":
        twin = OsimModel(pendulum(osim, tmp_path, "Millard2012EquilibriumMuscle", rigid=True))
        passive = twin.frames(np.zeros(15), ["pin_coord_0"], q, u, np.zeros_like(q)).passive[:, 0]
    if kind != "Thelen2003Muscle":
        assert np.max(np.abs(frames.passive[:, 0] - passive)) <= 1e-9


def test_a_function_based_path_spans_what_its_function_reads(osim, tmp_path):
    """A path given as a length function of coordinates (no points): it spans the coordinates
    the function reads, and its moment arm is -∂l/∂q, here -(-0.02 m/rad)."""
    model = osim.Model()
    model.setName("function_path")
    upper = osim.Body("upper", 1.0, osim.Vec3(0, -0.25, 0), osim.Inertia(0.01))
    lower = osim.Body("lower", 1.0, osim.Vec3(0, -0.25, 0), osim.Inertia(0.01))
    for b in (upper, lower):
        model.addBody(b)
    for name, parent, child, at in (("shoulder", model.getGround(), upper, 0.0),
                                    ("elbow", upper, lower, -0.5)):
        joint = osim.PinJoint(name, parent, osim.Vec3(0, at, 0), osim.Vec3(0), child,
                              osim.Vec3(0), osim.Vec3(0))
        joint.upd_coordinates(0).setName(f"{name}_angle")
        model.addJoint(joint)
    muscle = osim.Thelen2003Muscle("flexor", 500.0, 0.1, 0.2, 0.0)
    path = osim.FunctionBasedPath()
    path.appendCoordinatePath("/jointset/elbow/elbow_angle")
    path.setLengthFunction(osim.LinearFunction(-0.02, 0.3))
    muscle.set_path(path)
    model.addForce(muscle)
    model.finalizeConnections()
    file = tmp_path / "function_path.osim"
    model.printToXML(str(file))
    loaded = OsimModel(file)
    assert loaded.muscles[0].spans == ("elbow_angle",)
    q = np.array([[0.1, 0.2], [0.3, 0.5], [0.0, 1.0]])
    frames = loaded.frames(np.zeros(3), loaded.free, q, np.zeros_like(q), np.zeros_like(q))
    assert np.allclose(frames.l_mt[:, 0], 0.3 - 0.02 * q[:, 1], rtol=0, atol=1e-15)
    assert np.array_equal(frames.moment_arm[:, 0], np.broadcast_to([0.0, 0.02], (3, 2)))


ACTUATORS_XML = """<?xml version="1.0" encoding="UTF-8" ?>
<OpenSimDocument Version="40600">
  <ForceSet name="reserves">
    <objects>
{}
    </objects>
  </ForceSet>
</OpenSimDocument>
"""
RESERVE = """      <CoordinateActuator name="{0}_reserve">
        <coordinate>{0}</coordinate>
        <optimal_force>{1}</optimal_force>
        <min_control>-inf</min_control>
        <max_control>inf</max_control>
      </CoordinateActuator>"""


def reserves_file(folder: Path, coordinates, optimal_force: float = 1.0) -> Path:
    path = folder / "reserves.xml"
    path.write_text(ACTUATORS_XML.format("\n".join(RESERVE.format(c, optimal_force)
                                                   for c in coordinates)))
    return path


def test_inverse_dynamics_is_undone_by_opensims_forward_dynamics(osim, tmp_path):
    """τ applied by coordinate actuators to the model without its muscles gives back u̇: the
    forward dynamics of OpenSim (Simbody's articulated-body solve, not its inverse)."""
    model = OsimModel(ARM26, actuators=reserves_file(tmp_path, ("r_shoulder_elev",
                                                                "r_elbow_flex")))
    assert [a.acts_on for a in model.actuators] == ["coordinate r_shoulder_elev",
                                                    "coordinate r_elbow_flex"]
    assert not any(a.residual for a in model.actuators)
    q, u = sampled_poses(model, 20, seed=5)
    udot = np.random.default_rng(6).normal(0.0, 10.0, q.shape)
    frames = model.frames(np.zeros(len(q)), model.free, q, u, udot)
    assert np.array_equal(frames.actuator_arm, np.broadcast_to(np.eye(2), (20, 2, 2)))
    fresh = osim.Model(str(ARM26))
    for i in range(2):
        reserve = osim.CoordinateActuator(model.free[i])
        reserve.setName(f"drive{i}")
        reserve.setOptimalForce(1.0)
        fresh.addForce(reserve)
    state = fresh.initSystem()
    muscles = fresh.getMuscles()
    for i in range(muscles.getSize()):
        muscles.get(i).setAppliesForce(state, False)
    drives = [osim.ScalarActuator.safeDownCast(fresh.getForceSet().get(f"drive{i}"))
              for i in range(2)]
    coords = [fresh.getCoordinateSet().get(n) for n in model.free]
    for f in range(len(q)):
        for c, value, speed in zip(coords, q[f], u[f]):
            c.setValue(state, float(value), False)
            c.setSpeedValue(state, float(speed))
        for drive, tau in zip(drives, frames.tau[f]):
            drive.overrideActuation(state, True)
            drive.setOverrideActuation(state, float(tau))
        fresh.realizeAcceleration(state)
        accel = [c.getAccelerationValue(state) for c in coords]
        assert np.allclose(accel, udot[f], rtol=1e-9, atol=1e-9)


# ----- bad input: one line each ----------------------------------------------------------


def one_line(exc: pytest.ExceptionInfo) -> str:
    text = str(exc.value)
    assert "\n" not in text and text
    return text


def test_a_model_opensim_cannot_load_is_one_line_with_opensims_reason(osim, tmp_path):
    broken = tmp_path / "broken.osim"
    broken.write_text(ARM26.read_text().replace("<mass>1.8", "<mass>-1.8", 1))
    with pytest.raises(MskqpError) as exc:
        OsimModel(broken)
    text = one_line(exc)
    assert text.startswith(f"{broken}: OpenSim cannot load the model: ")
    assert "negative mass" in text and "Thrown at" not in text
    truncated = tmp_path / "truncated.osim"
    truncated.write_text(ARM26.read_text()[:3000])
    with pytest.raises(MskqpError) as exc:
        OsimModel(truncated)
    assert "Failed to load the Xml file" in one_line(exc)
    with pytest.raises(MskqpError) as exc:
        OsimModel(tmp_path / "missing.osim")
    assert one_line(exc) == f"{tmp_path / 'missing.osim'}: no such model file"


def test_without_opensim_the_error_names_the_extra(monkeypatch, tmp_path):
    monkeypatch.setitem(sys.modules, "opensim", None)  # simulates the package not installed
    with pytest.raises(MskqpError) as exc:
        OsimModel(ARM26)
    assert "pip install 'mskqp[opensim]'" in one_line(exc)


def test_motion_columns_must_name_the_models_coordinates(arm26):
    q = np.zeros((3, 2))
    with pytest.raises(MskqpError) as exc:
        arm26.frames(np.zeros(3), ["r_shoulder_elev"], q[:, :1], q[:, :1], q[:, :1],
                     source="walk.mot")
    assert one_line(exc) == ("walk.mot: the motion lacks free coordinate 'r_elbow_flex' of "
                             "model 'arm26' (or has NaN in it)")
    with pytest.raises(MskqpError) as exc:
        arm26.frames(np.zeros(3), ["r_shoulder_elev", "knee_angle"], q, q, q, source="walk.mot")
    assert one_line(exc).startswith("walk.mot: column 'knee_angle' names no coordinate of model "
                                    "'arm26' (coordinates: r_shoulder_elev, r_elbow_flex)")
    # state paths name coordinates too
    paths = ["/jointset/r_shoulder/r_shoulder_elev/value", "/jointset/r_elbow/r_elbow_flex/value"]
    assert arm26.frames(np.zeros(3), paths, q, q, q).l_mt.shape == (3, 6)


def test_a_locked_coordinate_must_hold_still(osim, tmp_path):
    text = ARM26.read_text()
    locked = tmp_path / "locked.osim"
    marker = '<Coordinate name="r_shoulder_elev">'
    start = text.index(marker)
    end = text.index("<locked>false</locked>", start)
    locked.write_text(text[:end] + "<locked>true</locked>" + text[end + 22:])
    model = OsimModel(locked)
    assert [c.status for c in model.coordinates] == ["locked", "free"]
    assert model.free == ("r_elbow_flex",)
    assert [m.spans for m in model.muscles][0] == ("r_elbow_flex",)
    q = np.column_stack([np.linspace(0.0, 0.1, 4), np.linspace(0.2, 1.0, 4)])
    with pytest.raises(MskqpError) as exc:
        model.frames(np.zeros(4), ["r_shoulder_elev", "r_elbow_flex"], q, q, q, source="m.mot")
    assert one_line(exc) == ("m.mot: coordinate 'r_shoulder_elev' is locked in the model but "
                             "moves in the motion (by 0.1); unlock it or hold it still")
    # held still (or left out) it is fine, and the moment arms about the elbow are arm26's
    frames = model.frames(np.zeros(4), ["r_elbow_flex"], q[:, 1:], q[:, 1:] * 0, q[:, 1:] * 0)
    free = OsimModel(ARM26).frames(np.zeros(4), ["r_shoulder_elev", "r_elbow_flex"],
                                   np.column_stack([np.zeros(4), q[:, 1]]), q * 0, q * 0)
    assert np.max(np.abs(frames.moment_arm[:, :, 0] - free.moment_arm[:, :, 1])) <= 1e-12


def test_a_muscle_class_without_a_rigid_tendon_capacity_is_refused(osim, tmp_path):
    text = ARM26.read_text()
    start = text.index('<Thelen2003Muscle name="BRA">')
    end = text.index("</Thelen2003Muscle>", start)
    old = tmp_path / "schutte.osim"
    old.write_text(text[:start] + text[start:end].replace("Thelen2003Muscle",
                                                          "Schutte1993Muscle_Deprecated")
                   + "</Schutte1993Muscle_Deprecated>" + text[end + len("</Thelen2003Muscle>"):])
    with pytest.raises(MskqpError) as exc:
        OsimModel(old)
    assert one_line(exc).startswith(f"{old}: BRA: OpenSim's Schutte1993Muscle_Deprecated has no "
                                    "rigid-tendon capacity; use one of Thelen2003Muscle")


# ----- OpenSim's StaticOptimization on arm26, rebuilt and solved exactly ------------------


@pytest.fixture(scope="module")
def arm26_opensim(osim, tmp_path_factory):
    run = run_static_optimization(osim, tmp_path_factory.mktemp("arm26_so"), ARM26, ARM26_IK,
                                  lowpass=6.0)
    model = OsimModel(ARM26)
    names, q, u, udot = opensim_kinematics(model, run)
    frames = model.frames(run["time"], names, q, u, udot)
    return model, run, frames, exact_reference(model, frames, run["activation"])


def test_opensims_static_optimization_of_arm26_is_the_rebuilt_problem(arm26_opensim):
    model, run, frames, exact = arm26_opensim
    assert run["actuators"] == [m.name for m in model.muscles]
    assert len(run["time"]) == 121
    # the capacity OpenSim used is its force over its activation: the engine's, to rounding
    used = run["force"] / run["activation"]
    assert np.max(np.abs(used - frames.capacity) / frames.capacity) <= 1e-12
    # OpenSim's activations satisfy the rebuilt moment balance (its constraints are on the
    # accelerations: the same equations times the mass matrix)
    balance = np.einsum("fdi,fi->fd", exact["X"], run["activation"]) - exact["y"]
    assert np.max(np.abs(balance)) <= 1e-9  # N·m, against moments of about 1 N·m
    # ... and reach no lower objective than the exact optimum, which they approach
    objective = (run["activation"] ** 2).sum(axis=1) - (exact["x"] ** 2).sum(axis=1)
    assert objective.min() >= -1e-12 and objective.max() <= 1e-5


def test_the_exact_optimum_is_within_1e_3_of_opensims_activations(arm26_opensim):
    model, run, frames, exact = arm26_opensim
    gap = np.max(np.abs(exact["x"] - run["activation"]), axis=0)
    assert np.all(gap <= 1e-3), dict(zip(frames.muscles, gap))
    assert max(exact["primal"].max(), exact["dual"].max(), exact["gap"].max()) <= 1e-12
    assert exact["error_bound"].max() <= 1e-12


def opensim_accelerations(osim, path: Path, names, time_s, q, u, forces: dict[str, np.ndarray],
                          actuators: Path | None = None, loads: Path | None = None) -> np.ndarray:
    """u̇ (F, len(names)) by OpenSim's forward dynamics with every actuator's force set to
    ``forces[name]`` (F,): the quantity OpenSim's StaticOptimization constrains."""
    model = osim.Model(str(path))
    if actuators is not None:
        extra = osim.ForceSet(str(actuators))
        for i in range(extra.getSize()):
            model.addForce(extra.get(i).clone())
    if loads is not None:
        model.addModelComponent(osim.ExternalLoads(str(loads), True))
    state = model.initSystem()
    acts = model.getActuators()
    acts = [osim.ScalarActuator.safeDownCast(acts.get(i)) for i in range(acts.getSize())]
    assert sorted(a.getName() for a in acts) == sorted(forces)
    coords = [model.getCoordinateSet().get(n) for n in names]
    out = np.zeros((len(time_s), len(names)))
    for f in range(len(time_s)):
        state.setTime(float(time_s[f]))
        for c, value, speed in zip(coords, q[f], u[f]):
            c.setValue(state, float(value), False)
            c.setSpeedValue(state, float(speed))
        for a in acts:
            a.overrideActuation(state, True)
            a.setOverrideActuation(state, float(forces[a.getName()][f]))
        model.realizeAcceleration(state)
        out[f] = [c.getAccelerationValue(state) for c in coords]
    return out


def test_the_exact_optimum_gives_opensims_target_accelerations(osim, arm26_opensim):
    """The rebuilt problem is OpenSim's: its exact solution, applied as forces a·f̂ by OpenSim's
    forward dynamics, gives the accelerations OpenSim's constraints target."""
    model, run, frames, exact = arm26_opensim
    names, q, u, udot = opensim_kinematics(model, run)
    forces = dict(zip(frames.muscles, (exact["x"] * frames.capacity).T))
    accel = opensim_accelerations(osim, ARM26, names, run["time"], q, u, forces)
    assert np.max(np.abs(accel - udot)) <= 1e-8 * np.max(np.abs(udot))


# ----- the leg: moving and conditional path points, a coupler, a locked joint, external
# loads and an actuators file (tests/data/leg/build_leg.py) -------------------------------

LEG = DATA / "leg"
LEG_FILES = {"actuators": LEG / "leg_actuators.xml", "loads": LEG / "leg_external_loads.xml"}


@pytest.fixture(scope="module")
def leg(osim) -> OsimModel:
    return OsimModel(LEG / "leg.osim", **LEG_FILES)


def test_the_leg_is_described_as_built(leg):
    assert [(c.name, c.motion, c.status) for c in leg.coordinates] == [
        ("pelvis_tilt", "rotational", "free"), ("pelvis_tx", "translational", "free"),
        ("pelvis_ty", "translational", "free"), ("hip_flexion", "rotational", "free"),
        ("knee_angle", "rotational", "free"), ("patella_angle", "rotational", "constrained"),
        ("ankle_angle", "rotational", "free"), ("mtp_angle", "rotational", "locked")]
    assert {m.name: (m.kind, m.spans) for m in leg.muscles} == {
        "glut": ("Thelen2003Muscle", ("hip_flexion",)),
        "iliopsoas": ("Millard2012EquilibriumMuscle", ("hip_flexion",)),
        "hamstrings": ("Thelen2003Muscle", ("hip_flexion", "knee_angle")),
        "vasti": ("DeGrooteFregly2016Muscle", ("knee_angle",)),
        # inserts on the patella, whose angle follows the knee's
        "rectus_femoris": ("Thelen2003Muscle", ("hip_flexion", "knee_angle")),
        "gastrocnemius": ("Millard2012EquilibriumMuscle", ("knee_angle", "ankle_angle")),
        "tibialis_anterior": ("RigidTendonMuscle", ("ankle_angle",)),
        "soleus": ("DeGrooteFregly2016Muscle", ("ankle_angle",))}
    assert [(a.name, a.kind, a.optimal_force, a.min_control, a.max_control, a.residual)
            for a in leg.actuators] == [
        ("residual_tilt", "CoordinateActuator", 100.0, -math.inf, math.inf, True),
        ("residual_ty", "CoordinateActuator", 100.0, -math.inf, math.inf, True),
        ("residual_fx", "PointActuator", 100.0, -math.inf, math.inf, True),
        ("reserve_hip_flexion", "CoordinateActuator", 10.0, -math.inf, math.inf, False),
        ("reserve_knee_angle", "CoordinateActuator", 10.0, -math.inf, math.inf, False),
        ("reserve_ankle_angle", "CoordinateActuator", 10.0, -math.inf, math.inf, False)]
    assert leg.actuators[2].acts_on.startswith("body pelvis, point")


def leg_poses(model: OsimModel, n: int, seed: int):
    """Random poses of the leg with the patella where the coupler puts it and the toes locked."""
    q_free, u_free = sampled_poses(model, n, seed)
    names = [c.name for c in model.coordinates]
    q, u = np.zeros((n, len(names))), np.zeros((n, len(names)))
    for j, name in enumerate(model.free):
        q[:, names.index(name)], u[:, names.index(name)] = q_free[:, j], u_free[:, j]
    knee, patella = names.index("knee_angle"), names.index("patella_angle")
    q[:, patella], u[:, patella] = -0.5 * q[:, knee], -0.5 * u[:, knee]
    return names, q, u


def test_leg_geometry_matches_opensims_own_calls(osim, leg):
    """Moving and conditional points, a wrap cylinder and a muscle on the coupled patella:
    OpenSim's computeMomentArm (which follows the coupler) and getLength, to 1e-9."""
    names, q, u = leg_poses(leg, 60, seed=2)
    frames = leg.frames(np.zeros(len(q)), names, q, u, np.zeros_like(q))
    ref = opensim_geometry(osim, LEG / "leg.osim", names, q, u)
    free = [names.index(n) for n in leg.free]
    assert np.max(np.abs(frames.l_mt - ref["l_mt"])) <= GEOMETRY_TOL
    assert np.max(np.abs(frames.moment_arm - ref["moment_arm"][:, :, free])) <= GEOMETRY_TOL
    assert np.max(np.abs(frames.v_mt - ref["v_mt"])) <= GEOMETRY_TOL
    assert np.max(np.abs(frames.capacity - ref["capacity"])) <= 1e-9
    hamstrings = [m.name for m in leg.muscles].index("hamstrings")
    knee = leg.free.index("knee_angle")
    flexed = q[:, names.index("knee_angle")] < -0.5  # the conditional via point is on
    assert flexed.any() and (~flexed).any()
    assert np.all(frames.moment_arm[:, hamstrings, knee] != 0.0)


def test_leg_actuator_arms_are_unit_forces(leg):
    """Coordinate actuators: 1 on their coordinate. The point actuator pushing the pelvis along
    ground x: 1 on pelvis_tx and none on the joints below, whatever the pose."""
    names, q, u = leg_poses(leg, 20, seed=4)
    frames = leg.frames(np.zeros(len(q)), names, q, u, np.zeros_like(q))
    expected = np.zeros((6, 6))
    for k, coordinate in enumerate(("pelvis_tilt", "pelvis_ty", "pelvis_tx", "hip_flexion",
                                    "knee_angle", "ankle_angle")):
        expected[k, leg.free.index(coordinate)] = 1.0
    push = frames.actuator_arm[:, 2]
    assert np.allclose(push[:, leg.free.index("pelvis_tx")], 1.0, rtol=0, atol=1e-12)
    assert np.max(np.abs(push[:, 3:])) <= 1e-12  # the hip, knee and ankle do not feel it
    others = np.delete(frames.actuator_arm, 2, axis=1)
    assert np.array_equal(others, np.broadcast_to(np.delete(expected, 2, axis=0), others.shape))


@pytest.fixture(scope="module")
def leg_opensim(osim, leg, tmp_path_factory):
    folder = tmp_path_factory.mktemp("leg_so")
    shutil.copy(LEG / "leg_grf.mot", folder)
    run = run_static_optimization(osim, folder, LEG / "leg.osim", LEG / "leg_motion.mot",
                                  lowpass=6.0, **LEG_FILES)
    names, q, u, udot = opensim_kinematics(leg, run)
    frames = leg.frames(run["time"], names, q, u, udot)
    return run, frames, exact_reference(leg, frames, run["activation"])


def test_opensims_static_optimization_of_the_leg_is_the_rebuilt_problem(osim, leg, leg_opensim):
    run, frames, exact = leg_opensim
    assert run["actuators"] == [*frames.muscles, *frames.actuators]
    m = len(frames.muscles)
    used = run["force"] / run["activation"]
    assert np.max(np.abs(used[:, :m] - frames.capacity) / frames.capacity) <= 1e-12
    assert np.max(np.abs(used[:, m:] - frames.optimal_force)) <= 1e-12
    # the exact optimum, applied by OpenSim's forward dynamics (muscles, residuals, reserves,
    # the ground reaction and gravity), gives the accelerations OpenSim targets
    names, q, u, udot = opensim_kinematics(leg, run)
    scale = np.concatenate([frames.capacity, np.broadcast_to(frames.optimal_force,
                                                             (len(run["time"]), 6))], axis=1)
    forces = dict(zip(run["actuators"], (exact["x"] * scale).T))
    accel = opensim_accelerations(osim, LEG / "leg.osim", names, run["time"], q, u, forces,
                                  **LEG_FILES)
    free = [names.index(n) for n in leg.free]
    assert np.max(np.abs(accel - udot)[:, free]) <= 1e-8 * np.max(np.abs(udot))
    gap = np.max(np.abs(exact["x"] - run["activation"]), axis=0)
    assert np.all(gap <= 1e-3), dict(zip(run["actuators"], gap))
    assert max(exact["primal"].max(), exact["dual"].max(), exact["gap"].max()) <= 1e-12


def test_bad_actuator_and_load_files_are_one_line(osim, tmp_path):
    broken = tmp_path / "actuators.xml"
    broken.write_text(LEG_FILES["actuators"].read_text()[:400])
    with pytest.raises(MskqpError) as exc:
        OsimModel(LEG / "leg.osim", actuators=broken)
    assert one_line(exc).startswith(f"{broken}: not an OpenSim force set: ")
    loads = tmp_path / "loads.xml"
    loads.write_text(LEG_FILES["loads"].read_text().replace(
        "<applied_to_body>foot", "<applied_to_body>calcn_r"))
    shutil.copy(LEG / "leg_grf.mot", tmp_path)
    with pytest.raises(MskqpError) as exc:
        OsimModel(LEG / "leg.osim", loads=loads)
    assert one_line(exc) == (f"{loads}: ground_reaction: applied_to_body 'calcn_r' is not a "
                             "body of the model (bodies: ground, femur, foot, patella, pelvis, "
                             "tibia, toes)")
    (tmp_path / "leg_grf.mot").unlink()
    with pytest.raises(MskqpError) as exc:
        OsimModel(LEG / "leg.osim", loads=loads)
    assert one_line(exc) == f"{loads}: datafile: 'leg_grf.mot' not found (looked in {tmp_path})"
    loads.write_text("<ExternalLoads>")
    with pytest.raises(MskqpError) as exc:
        OsimModel(LEG / "leg.osim", loads=loads)
    assert one_line(exc).startswith(f"{loads}: not OpenSim external loads: ")
    wrong = tmp_path / "wrong.xml"
    wrong.write_text(LEG_FILES["actuators"].read_text().replace("<coordinate>pelvis_ty",
                                                                 "<coordinate>pelvis_tz"))
    with pytest.raises(MskqpError) as exc:
        OsimModel(LEG / "leg.osim", actuators=wrong)
    assert one_line(exc) == (f"{LEG / 'leg.osim'}: OpenSim cannot load the model with actuators "
                             f"{wrong}: CoordinateActuator: Invalid coordinate (pelvis_tz) "
                             "specified in Actuator residual_ty")


def test_the_balance_with_passive_forces_is_what_opensims_dynamics_needs(osim, arm26_opensim):
    """With passive forces in the balance (X x = y, passive=True), the muscles' total force
    a f̂ + p applied by OpenSim's forward dynamics gives the target accelerations."""
    model, run, frames, _ = arm26_opensim
    X, y = frames.balance(passive=True)
    assert frames.passive.max() > 10.0  # N: the triceps' long head is stretched
    lb, ub = model.bounds()
    n = X.shape[2]
    a = np.array([exact_solve(QP(2.0 * np.eye(n), np.zeros(n), X[f], y[f], lb, ub)).x
                  for f in range(0, len(frames.time), 10)])
    names, q, u, udot = (x[::10] if isinstance(x, np.ndarray) else x
                         for x in opensim_kinematics(model, run))
    total = a * frames.capacity[::10] + frames.passive[::10]
    accel = opensim_accelerations(osim, ARM26, names, frames.time[::10], q, u,
                                  dict(zip(frames.muscles, total.T)))
    assert np.max(np.abs(accel - udot)) <= 1e-8 * np.max(np.abs(udot))
