"""OpenSim model export: the file's content, its errors, and (with the ``[opensim]``
extra) OpenSim's own path lengths, moment arms and fibre kinematics against mskqp's."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import replace

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from mskqp import load_case
from mskqp.cli import main
from mskqp.errors import ModelError
from mskqp.export.osim import body_fixed_xyz, export_osim, osim_document
from mskqp.report.storage import motion_storage
from mskqp.io.storage import read_storage, write_storage
from mskqp.geometry.rotations import rotation_from_euler_parameters
from mskqp.muscles.moment_arms import moment_arms
from mskqp import prepare
from support import with_model, CASES, opensim_or_skip, solved

AGREEMENT = 1e-9  # m: path lengths and moment arms, OpenSim against mskqp


def _rot(axis: int, angle: float) -> np.ndarray:
    """The right-hand rotation by ``angle`` about base axis ``axis``."""
    return Rotation.from_rotvec(angle * np.eye(3)[axis]).as_matrix()


@pytest.mark.parametrize("angles", [(0.3, -1.1, 2.0), (-2.5, 0.2, -0.4), (0.7, np.pi / 2, 0.0)])
def test_body_fixed_xyz_angles_rebuild_the_rotation(angles):
    R = _rot(0, angles[0]) @ _rot(1, angles[1]) @ _rot(2, angles[2])
    a, b, c = body_fixed_xyz(R)
    assert np.allclose(_rot(0, a) @ _rot(1, b) @ _rot(2, c), R, atol=1e-14)


def test_case5_document_content():
    root = ET.fromstring(osim_document(load_case("case5")))
    model = root.find("Model")
    assert model.findtext("gravity") == "0.0 0.0 -9.81"
    joints = [(j.tag, j.get("name")) for j in model.find("JointSet/objects")]
    assert joints == [("WeldJoint", "J0"), ("PinJoint", "J1"), ("PinJoint", "J2")]
    coords = [c.get("name") for c in model.iter("Coordinate")]
    assert coords == ["theta_J1", "theta_J2"]
    muscles = model.findall("ForceSet/objects/Millard2012EquilibriumMuscle")
    assert [m.get("name") for m in muscles] == ["F1", "E1", "F2", "E2", "E12"]
    e12 = muscles[-1]
    assert e12.findtext("ignore_tendon_compliance") == "true"
    assert float(e12.findtext("optimal_fiber_length")) == pytest.approx(1.075 / 4, abs=1e-16)
    assert float(e12.findtext("tendon_slack_length")) == pytest.approx(3 * 1.075 / 4, abs=1e-16)
    assert float(e12.findtext("max_contraction_velocity")) == pytest.approx(10.0, abs=1e-14)
    assert len(e12.findall("GeometryPath/PathPointSet/objects/PathPoint")) == 4
    load = model.find("ForceSet/objects/PrescribedForce")
    assert load.findtext("socket_frame") == "/bodyset/body3"
    functions = load.find("FunctionSet[@name='forceFunctions']/objects")
    assert [float(c.findtext("value")) for c in functions] == [0, 0, 20]
    comments = osim_document(load_case("case5"))
    assert "Silva 2003" in comments and "objective" in comments.lower()


def test_joints_that_are_no_tree_are_refused():
    case = load_case("case5")
    j1 = case.model.joints[1]
    swapped = replace(j1, body1=j1.body2, body2=j1.body1)
    with pytest.raises(ModelError, match="body1 must be on the ground side"):
        joints = (case.model.joints[0], swapped, case.model.joints[2])
        osim_document(with_model(case, joints=joints))
    loop = replace(case.model.joints[2], name="J3", body1="body1")
    with pytest.raises(ModelError, match="closes a loop"):
        osim_document(with_model(case, joints=case.model.joints + (loop,)))


def test_cli_export(tmp_path, capsys):
    out = tmp_path / "m" / "case4.osim"
    mot = tmp_path / "case4.mot"
    assert main(["export-osim", "case4", "--out", str(out), "--motion", str(mot)]) == 0
    root = ET.parse(out).getroot()
    assert root.find("Model/JointSet/objects/UniversalJoint").get("name") == "J1"
    assert read_storage(mot).labels == ["phi_J1", "theta_J1"]
    assert str(out) in capsys.readouterr().out
    assert main(["export-osim", "nosuchcase", "--out", str(out)]) == 2


def _opensim_kinematics(osim, path, case, t):
    """OpenSim's l_MT, moment arms, fibre length and pennation over the .mot motion."""
    model = osim.Model(str(path))
    state = model.initSystem()
    motion = read_storage(write_storage(path.with_suffix(".mot"), motion_storage(case, t)))
    coords = model.getCoordinateSet()
    muscles = [osim.Millard2012EquilibriumMuscle.safeDownCast(model.getMuscles().get(m.name))
               for m in case.model.mtus]
    F, nm, nc = len(t), len(case.model.mtus), len(motion.labels)
    l_mt, l_m, alpha = np.zeros((F, nm)), np.zeros((F, nm)), np.zeros((F, nm))
    arms = np.zeros((F, nm, nc))
    for k in range(F):
        for j, name in enumerate(motion.labels):
            coords.get(name).setValue(state, motion.data[k, j], False)
        model.assemble(state)
        model.realizeVelocity(state)
        for i, mu in enumerate(muscles):
            l_mt[k, i] = mu.getLength(state)
            l_m[k, i], alpha[k, i] = mu.getFiberLength(state), mu.getPennationAngle(state)
            for j, name in enumerate(motion.labels):
                arms[k, i, j] = mu.computeMomentArm(state, coords.get(name))
    return motion.labels, l_mt, arms, l_m, alpha


@pytest.mark.parametrize("name", CASES)
def test_opensim_agrees_on_paths_and_moment_arms(name, tmp_path):
    osim = opensim_or_skip()
    so = solved(name).problem
    case, paths = so.case, so.paths
    drivers, ours = moment_arms(so.formulation, so.motion, paths.L)
    path = export_osim(case, tmp_path / f"{name}.osim")
    labels, l_mt, arms, l_m, alpha = _opensim_kinematics(osim, path, case, so.motion.t)
    assert labels == drivers
    assert np.max(np.abs(l_mt - paths.l_mt)) <= AGREEMENT
    assert np.max(np.abs(arms - ours)) <= AGREEMENT
    assert np.max(np.abs(arms - solved(name).moment_arms)) <= AGREEMENT  # moment_arms.txt
    # the muscle parameters map too: same rigid-tendon fibre length and pennation
    assert np.max(np.abs(l_m - so.muscles.l_m)) <= AGREEMENT
    assert np.max(np.abs(alpha - so.muscles.alpha)) <= AGREEMENT


def test_moment_arms_give_the_path_velocity_in_both_formulations():
    # v_MT = L q̇ = -Σ_d r_d θ̇_d: the moment arms against the path velocities of the core;
    # and the same moment arms from FCC-GRB and from Euler-parameter coordinates.

    for name in CASES:
        arms = []
        for formulation in ("fcc", "euler"):
            so = solved(name, formulation=formulation).problem
            paths = so.paths
            _, r = moment_arms(so.formulation, so.motion, paths.L)
            rate = np.stack([law.angles(so.motion.t)[1] for law in so.case.motion.laws], axis=1)
            assert np.allclose(-np.einsum("fid,fd->fi", r, rate), paths.v_mt, rtol=0, atol=1e-12)
            arms.append(r)
        assert np.max(np.abs(arms[0] - arms[1])) < 1e-12


def test_fixed_joint_rotation_is_kept():
    # A weld with a turned child: the child frame's angles rebuild Rᵀ of the joint rotation.
    case = load_case("case5")
    e = np.array([np.cos(0.4), 0.0, np.sin(0.4), 0.0])  # 0.8 rad about x
    weld = replace(case.model.joints[0], rotation=tuple(e))
    root = ET.fromstring(osim_document(with_model(case, joints=(weld,) + case.model.joints[1:])))
    frames = root.find("Model/JointSet/objects/WeldJoint/frames")
    angles = [float(v) for v in frames[1].findtext("orientation").split()]
    R = _rot(0, angles[0]) @ _rot(1, angles[1]) @ _rot(2, angles[2])
    assert np.allclose(R, rotation_from_euler_parameters(e).T, atol=1e-14)


@pytest.mark.parametrize("name", CASES)
def test_opensim_inverse_dynamics_needs_the_moments_of_mskqps_muscle_forces(name, tmp_path):
    # Masses, inertias, gravity, the external load and the joint frames all enter OpenSim's
    # inverse dynamics; with muscles switched off, the coordinate forces it needs must be the
    # moments Σ r F_MT of the muscle forces mskqp found (λ* = 0: muscles supply every moment).
    osim = opensim_or_skip()

    r = solved(name)
    so = r.problem
    drivers, arms = moment_arms(so.formulation, so.motion, so.paths.L)
    model = osim.Model(str(export_osim(r.case, tmp_path / f"{name}.osim")))
    state = model.initSystem()
    for i in range(model.getMuscles().getSize()):
        model.getMuscles().get(i).setAppliesForce(state, False)
    coords = model.getCoordinateSet()
    labels = [coords.get(j).getName() for j in range(coords.getSize())]
    assert labels == drivers  # pin and universal joints: mobilities in coordinate order
    motion = {d.name: r.case.law(k).angles(r.t) for k, d in enumerate(r.case.model.drivers)}
    solver = osim.InverseDynamicsSolver(model)
    worst = 0.0
    for k in range(r.t.size):
        udot = osim.Vector(len(labels), 0.0)
        for j, label in enumerate(labels):
            theta, rate, accel = (x[k] for x in motion[label])
            coords.get(label).setValue(state, theta, False)
            coords.get(label).setSpeedValue(state, rate)
            udot.set(j, accel)
        model.assemble(state)
        model.realizeVelocity(state)
        tau = solver.solve(state, udot)
        needed = np.array([tau.get(j) for j in range(tau.size())])  # N·m
        worst = max(worst, float(np.max(np.abs(needed - arms[k].T @ r.F_mt[k]))),
                    float(np.max(np.abs(needed - r.joint_moments[k]))))  # joint_moments.txt
    assert worst <= 1e-8  # N·m: mskqp certifies its equations of motion to 1e-8


def test_opensim_static_optimization_runs_on_the_exported_model(tmp_path):
    # OpenSim's own StaticOptimization on the exported case 5 and its .mot: its muscle forces
    # must balance the same joint moments as mskqp's (its curves and objective differ, so its
    # activations do; docs/opensim.md).
    osim = opensim_or_skip()

    r = solved("case5")
    model_path = export_osim(r.case, tmp_path / "case5.osim")
    mot = write_storage(tmp_path / "case5.mot", motion_storage(r.case, r.t))
    model = osim.Model(str(model_path))
    state = model.initSystem()
    tool = osim.AnalyzeTool(model)
    tool.setName("case5")
    tool.setStatesFromMotion(state, osim.Storage(str(mot)), True)
    tool.setCoordinatesFileName(str(mot))
    tool.setLowpassCutoffFrequency(-1)
    tool.setInitialTime(0.0)
    tool.setFinalTime(2.0)
    so = osim.StaticOptimization()
    so.setStartTime(0.0)
    so.setEndTime(2.0)
    model.addAnalysis(so)
    tool.setResultsDir(str(tmp_path / "so"))
    assert tool.run()
    forces = read_storage(tmp_path / "so" / "case5_StaticOptimization_force.sto")
    assert np.allclose(forces.time, r.t, atol=1e-8) and forces.labels[:5] == r.mtu_names
    F_osim = forces.data[:, :5]
    _, arms = moment_arms(r.problem.formulation, r.problem.motion, r.problem.paths.L)
    theirs = np.einsum("fid,fi->fd", arms, F_osim)
    ours = np.einsum("fid,fi->fd", arms, r.F_mt)
    # OpenSim takes the accelerations from splines fitted to the .mot angles, not the exact
    # law: measured 1.1e-3 of the largest moment at the first and last frames (the splines'
    # end effects), 4e-10 from frame 20 to frame 180.
    scale = np.max(np.abs(ours))
    assert np.max(np.abs(theirs - ours)) < 2e-3 * scale
    assert np.max(np.abs(theirs - ours)[20:-20]) < 1e-8 * scale
    assert np.all(F_osim >= -1e-8)


def _turned(case, body: str, R: np.ndarray):
    """The same physical model with ``body``'s local frame turned by R (new axes = old·R).

    R must map the principal axes onto each other with equal moments (here: about ζ of
    the benchmark's cylinders, whose I_ξξ = I_ηη)."""
    from mskqp.geometry.rotations import euler_parameters_from_rotation

    def local(v):
        return None if v is None else tuple(R.T @ np.asarray(v))

    def quat(A):
        return tuple(euler_parameters_from_rotation(A))

    bodies = tuple(replace(b, orientation=quat(rotation_from_euler_parameters(b.orientation) @ R))
                   if b.name == body else b for b in case.model.bodies)
    joints = []
    for j in case.model.joints:
        old = {k: getattr(j, k) for k in ("axis1", "axis2", "ref1", "ref2")}
        new = {}
        if j.body1 == body:
            new.update(point1=local(j.point1), axis1=local(old["axis1"]), ref1=local(old["ref1"]))
        if j.body2 == body:
            new.update(point2=local(j.point2), axis2=local(old["axis2"]), ref2=local(old["ref2"]))
        if j.type == "fixed":
            rot = rotation_from_euler_parameters(j.rotation)
            rot = (R.T @ rot if j.body1 == body else rot) @ (R if j.body2 == body else np.eye(3))
            new["rotation"] = quat(rot)
        joints.append(replace(j, **new))
    mtus = tuple(replace(m, points=tuple(replace(p, local=local(p.local)) if p.body == body else p
                                         for p in m.points)) for m in case.model.mtus)
    forces = tuple(replace(f, point=local(f.point)) if f.body == body else f
                   for f in case.model.forces)
    return with_model(case, bodies=bodies, joints=tuple(joints), mtus=mtus, forces=forces)


def test_turned_body_frames_export_the_same_model(tmp_path):
    # Body frames turned 90° about ζ: the weld gets a rotation, the hinges different axes and
    # references in each body. mskqp must find the same lengths, and OpenSim must agree.
    case = load_case("case5")
    turned = _turned(_turned(case, "body1", _rot(2, np.pi / 2)), "body2", _rot(2, -np.pi / 2))
    assert turned.model.joints[0].rotation != case.model.joints[0].rotation
    assert turned.model.joints[1].axis1 != turned.model.joints[1].axis2
    so, so_t = prepare(case), prepare(turned)
    assert np.allclose(so_t.muscles.l_mt, so.muscles.l_mt, rtol=0, atol=1e-12)
    osim = opensim_or_skip()
    paths = so_t.paths
    _, ours = moment_arms(so_t.formulation, so_t.motion, paths.L)
    path = export_osim(turned, tmp_path / "turned.osim")
    _, l_mt, arms, _, _ = _opensim_kinematics(osim, path, turned, so_t.motion.t)
    assert np.max(np.abs(l_mt - paths.l_mt)) <= AGREEMENT
    assert np.max(np.abs(arms - ours)) <= AGREEMENT
