"""OpenSim models end to end: ``mskqp.load_case("MODEL.osim", motion=...)`` and
``mskqp.solve`` (mskqp's own processing of the coordinates, OpenSim's geometry and inverse
dynamics, mskqp's QP and certification) against OpenSim 4.6's own StaticOptimization run in
the test (AnalyzeTool, model force set, activation exponent 2, muscle physiology, low-pass
6 Hz, convergence 1e-6), and against the exact optimum of OpenSim's own per-frame problem
rebuilt from OpenSim's moment arms, capacities and inverse dynamics at OpenSim's states;
the command line's report, and its refusals of bad input."""

from __future__ import annotations

import json
import re
import shutil
import sys
from pathlib import Path

import numpy as np
import pytest
from osim_reference import (exact_reference, opensim_geometry, opensim_kinematics,
                             run_static_optimization)
from support import opensim_or_skip

import mskqp
from mskqp.cli import main
from mskqp.io.storage import read_storage
from mskqp.osim import OsimModel

DATA = Path(__file__).parent / "data"
ARM26 = DATA / "opensim-models" / "arm26" / "arm26.osim"
ARM26_IK = DATA / "opensim-models" / "arm26" / "arm26_InverseKinematics.mot"
LEG = DATA / "leg"
LEG_FILES = {"actuators": LEG / "leg_actuators.xml", "loads": LEG / "leg_external_loads.xml"}
OPENSIM_TOL = 1e-3  # OpenSim's optimizer stops at its convergence criterion 1e-6 on Σ a²
EXACT_TOL = 1e-6  # against the exact optimum of OpenSim's own per-frame problem
TIME_TOL = 1e-12  # s: OpenSim's time stamps, reproduced


@pytest.fixture(scope="module")
def osim():
    return opensim_or_skip()


def reference(osim, folder: Path, model: Path, motion: Path, **files) -> dict:
    """OpenSim's StaticOptimization of ``model`` and the exact optimum of its own problem."""
    run = run_static_optimization(osim, folder, model, motion, lowpass=6.0, **files)
    engine = OsimModel(model, **files)
    names, q, u, udot = opensim_kinematics(engine, run)
    frames = engine.frames(run["time"], names, q, u, udot)
    return {"run": run, "exact": exact_reference(engine, frames, run["activation"])}


@pytest.fixture(scope="module")
def arm26_reference(osim, tmp_path_factory):
    return reference(osim, tmp_path_factory.mktemp("arm26"), ARM26, ARM26_IK)


@pytest.fixture(scope="module")
def leg_reference(osim, tmp_path_factory):
    folder = tmp_path_factory.mktemp("leg")
    shutil.copy(LEG / "leg_grf.mot", folder)
    return reference(osim, folder, LEG / "leg.osim", LEG / "leg_motion.mot", **LEG_FILES)


def solved(model: Path, motion: Path, **files) -> mskqp.Result:
    case = mskqp.load_case(model, motion=motion, lowpass=6, **files)
    return mskqp.solve(case, objective="activation")


def compare(result, ref: dict) -> tuple[np.ndarray, np.ndarray]:
    """max |Δ| per variable (muscles, then actuators) of mskqp's answers against OpenSim's
    activations and against the exact optimum of OpenSim's problem."""
    run, exact = ref["run"], ref["exact"]
    assert result.ok
    assert np.max(np.abs(result.t - run["time"])) <= TIME_TOL
    names = [*result.mtu_names, *result.reserve_names]
    assert names == run["actuators"]
    x = np.column_stack([result.a, result.actuator_controls])
    return (np.max(np.abs(x - run["activation"]), axis=0),
            np.max(np.abs(x - exact["x"]), axis=0))


def test_arm26_activations_are_opensims(osim, arm26_reference):
    result = solved(ARM26, ARM26_IK)
    to_opensim, to_exact = compare(result, arm26_reference)
    assert np.all(to_opensim <= OPENSIM_TOL), dict(zip(result.mtu_names, to_opensim))
    assert np.all(to_exact <= EXACT_TOL), dict(zip(result.mtu_names, to_exact))
    # every frame certified from the returned vectors, to the exact optimum of mskqp's problem
    assert result.max_metric("activation_error") <= 1e-9
    assert result.max_metric("eom_residual") <= 1e-8
    # the tidy table holds the same activations
    tidy = mskqp.to_frame(result)
    rows = tidy[(tidy["quantity"] == "a") & (tidy["mtu"] == "BIClong")]
    assert np.array_equal(rows["value"].to_numpy(), result.a[:, result.mtu_names.index("BIClong")])


def test_leg_with_actuators_and_loads_is_opensims(osim, leg_reference):
    result = solved(LEG / "leg.osim", LEG / "leg_motion.mot", **LEG_FILES)
    to_opensim, to_exact = compare(result, leg_reference)
    names = [*result.mtu_names, *result.reserve_names]
    assert np.all(to_opensim <= OPENSIM_TOL), dict(zip(names, to_opensim))
    assert np.all(to_exact <= EXACT_TOL), dict(zip(names, to_exact))
    assert result.max_metric("activation_error") <= 1e-9


def test_run_writes_opensims_files_of_the_same_answers(osim, tmp_path, leg_reference):
    out = tmp_path / "out"
    assert main(["run", str(LEG / "leg.osim"), "--motion", str(LEG / "leg_motion.mot"),
                 "--lowpass", "6", "--objective", "activation", "--out", str(out), "--quiet",
                 "--actuators", str(LEG_FILES["actuators"]), "--loads",
                 str(LEG_FILES["loads"])]) == 0
    folder = out / "leg"
    summary = json.loads((folder / "summary.json").read_text())
    assert summary["ok"] and summary["certified_frames"] == summary["frames"] == 101
    assert sorted(p.name for p in folder.iterdir()) == summary["files"]
    run = leg_reference["run"]
    activation = read_storage(folder / "leg_StaticOptimization_activation.sto")
    assert activation.labels == run["actuators"]
    assert np.max(np.abs(activation.time - run["time"])) <= 1e-12
    assert np.max(np.abs(activation.data - run["activation"])) <= OPENSIM_TOL
    force = read_storage(folder / "leg_StaticOptimization_force.sto")
    assert force.labels == run["actuators"]
    # OpenSim's forces are its activations times the same capacities and optimal forces
    scale = run["force"] / run["activation"]
    assert np.max(np.abs(force.data - activation.data * scale)) <= 1e-9 * np.max(run["force"])
    # the processed coordinates are those OpenSim analysed (its assembly moves them by ~1e-9)
    motion = read_storage(folder / "leg_coordinates.mot", to_radians=False)
    assert motion.in_degrees
    labels, states = run["states"]
    for j, name in enumerate(motion.labels):
        column = next(i for i, label in enumerate(labels) if label.endswith(f"/{name}/value"))
        value = motion.data[:, j] if name in ("pelvis_tx", "pelvis_ty") else np.radians(
            motion.data[:, j])
        assert np.max(np.abs(value - states[:, column])) <= 1e-8, name
    muscle = (folder / "vasti.txt").read_text().splitlines()
    assert muscle[-1].count("\t") == 10  # t and the ten muscle columns, no bodies


def edited(text: str, old: str, new: str) -> str:
    assert old in text
    return text.replace(old, new, 1)


def bad_inputs(folder: Path) -> dict[str, tuple[list[str], str]]:
    """Per bad input: the arguments of ``mskqp run`` and the one line it must print."""
    arm = ARM26.read_text()
    broken = folder / "broken.osim"
    broken.write_text(edited(arm, "<mass>1.8", "<mass>-1.8"))
    locked = folder / "locked.osim"
    start = arm.index('<Coordinate name="r_shoulder_elev">')
    end = arm.index("<locked>false</locked>", start)
    locked.write_text(arm[:end] + "<locked>true</locked>" + arm[end + 22:])
    unknown = folder / "unknown.mot"
    unknown.write_text(edited(ARM26_IK.read_text(), "r_elbow_flex", "knee_angle"))
    lacking = folder / "lacking.mot"
    rows = [line.rsplit("\t", 1)[0] if "\t" in line else line
            for line in ARM26_IK.read_text().splitlines()]
    lacking.write_text("\n".join(edited("\n".join(rows), "nColumns=3", "nColumns=2")
                                  .splitlines()) + "\n")
    fibre = folder / "schutte.osim"
    start = arm.index('<Thelen2003Muscle name="BRA">')
    end = arm.index("</Thelen2003Muscle>", start)
    fibre.write_text(arm[:start] + arm[start:end].replace("Thelen2003Muscle",
                                                          "Schutte1993Muscle_Deprecated")
                     + "</Schutte1993Muscle_Deprecated>" + arm[end + len("</Thelen2003Muscle>"):])
    actuators = folder / "actuators.xml"
    actuators.write_text(LEG_FILES["actuators"].read_text()[:400])
    loads = folder / "loads.xml"
    loads.write_text(edited(LEG_FILES["loads"].read_text(), "<applied_to_body>foot",
                            "<applied_to_body>calcn_r"))
    shutil.copy(LEG / "leg_grf.mot", folder)
    leg = [str(LEG / "leg.osim"), "--motion", str(LEG / "leg_motion.mot")]
    arm26 = ["--motion", str(ARM26_IK)]
    return {
        "model": ([str(broken), *arm26], f"{broken}: OpenSim cannot load the model: "),
        "unknown": ([str(ARM26), "--motion", str(unknown)],
                    f"{unknown}: column 'knee_angle' names no coordinate of model 'arm26'"),
        "lacking": ([str(ARM26), "--motion", str(lacking)],
                    f"{lacking}: the motion lacks free coordinate 'r_elbow_flex' of model "
                    "'arm26'"),
        "locked": ([str(locked), *arm26], f"{ARM26_IK}: coordinate 'r_shoulder_elev' is locked "
                   "in the model but moves in the motion"),
        "muscle class": ([str(fibre), *arm26], f"{fibre}: BRA: OpenSim's "
                         "Schutte1993Muscle_Deprecated has no rigid-tendon capacity"),
        "actuators": ([*leg, "--actuators", str(actuators)],
                      f"{actuators}: not an OpenSim force set: "),
        "loads": ([*leg, "--loads", str(loads)], f"{loads}: ground_reaction: applied_to_body "
                  "'calcn_r' is not a body of the model"),
    }


@pytest.mark.parametrize("what", ["model", "unknown", "lacking", "locked", "muscle class",
                                  "actuators", "loads"])
def test_bad_input_is_one_line_and_writes_nothing(osim, tmp_path, capsys, what):
    args, start = bad_inputs(tmp_path)[what]
    out = tmp_path / "out"
    assert main(["run", *args, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith(f"mskqp: error: {start}"), err
    assert "Traceback" not in err and not out.exists()


def test_without_opensim_run_names_the_extra(monkeypatch, tmp_path, capsys):
    monkeypatch.setitem(sys.modules, "opensim", None)  # simulates the package not installed
    assert main(["run", str(ARM26), "--motion", str(ARM26_IK), "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "pip install 'mskqp[opensim]'" in err


def test_show_lists_coordinates_muscles_and_what_spans_what(osim, capsys):
    assert main(["show", str(LEG / "leg.osim")]) == 0
    text = capsys.readouterr().out
    assert "coordinates (8; 6 free):" in text
    assert "  patella_angle: joint patellofemoral, rotational, constrained" in text
    assert "  mtp_angle: joint mtp, rotational, locked" in text
    # the hamstrings' conditional point and the gastrocnemius' wrap span what OpenSim says
    assert "; spans hip_flexion, knee_angle\n" in text.split("hamstrings:")[1]
    assert "; spans knee_angle, ankle_angle\n" in text.split("gastrocnemius:")[1]
    assert "muscles (8):" in text and "other actuators: none" in text


def test_the_readme_recipe_runs_as_written(osim, tmp_path, capsys, monkeypatch):
    """README "OpenSim models": two commands, arm26 from the repository's test data."""
    monkeypatch.chdir(Path(__file__).parents[1])
    out = tmp_path / "results"
    assert main(["show", "tests/data/opensim-models/arm26/arm26.osim"]) == 0
    assert main(["run", "tests/data/opensim-models/arm26/arm26.osim", "--motion",
                 "tests/data/opensim-models/arm26/arm26_InverseKinematics.mot",
                 "--lowpass", "6", "--out", str(out)]) == 0
    summary = json.loads((out / "arm26" / "summary.json").read_text())
    assert summary["ok"] and summary["frames"] == 121
    assert summary["settings"]["objective"] == "activation"  # OpenSim's, by default


def test_a_weak_model_is_diagnosed_by_coordinate(osim, tmp_path):
    """arm26 with 5 % of its muscles' strength cannot raise the shoulder: the diagnosis names
    r_shoulder_elev, and the moment it needs is OpenSim's inverse dynamics."""
    text = ARM26.read_text()
    weak = tmp_path / "weak.osim"
    weak.write_text(re.sub(r"<max_isometric_force>([^<]+)</max_isometric_force>",
                           lambda m: f"<max_isometric_force>{float(m[1]) * 0.05!r}"
                           "</max_isometric_force>", text))
    result = mskqp.solve(mskqp.load_case(weak, motion=ARM26_IK, lowpass=6))
    assert result.infeasible and len(result.failures) == len(result.infeasible)
    tau, free = result.problem.data.tau, list(result.problem.data.coordinates)
    for d in result.infeasible:
        assert d.shortfalls[0].coordinate == "r_shoulder_elev"
        for s in d.shortfalls:  # the moment needed is OpenSim's (no passive force)
            assert s.required == pytest.approx(tau[d.frame, free.index(s.coordinate)],
                                               abs=1e-12)
            assert s.missing != 0.0
    assert np.all(np.isnan(result.a[[d.frame for d in result.infeasible]]))
    # with reserves every frame is certified, and the shoulder's reserve covers the shortfall
    helped = mskqp.solve(mskqp.load_case(weak, motion=ARM26_IK, lowpass=6), reserves=0.01)
    assert helped.ok and helped.reserve_names[-2:] == ("reserve_r_shoulder_elev",
                                                       "reserve_r_elbow_flex")
    worst = max(result.infeasible, key=lambda d: d.shortfalls[0].missing)
    assert helped.reserves[worst.frame, 0] >= worst.shortfalls[0].missing - 1e-3


@pytest.mark.parametrize("model, motion, files", [
    (ARM26, ARM26_IK, {}), (LEG / "leg.osim", LEG / "leg_motion.mot", LEG_FILES)])
def test_lengths_and_moment_arms_of_sampled_frames_are_opensims(osim, tmp_path, model, motion,
                                                                files):
    """The report's l_MT and moment arms at frames of the processed motion: OpenSim's
    getLength and computeMomentArm at the same coordinates, to 1e-9."""
    result = solved(model, motion, **files)
    case = result.case
    frames = np.linspace(0, len(result.t) - 1, 7).astype(int)
    q, u, _ = case.kinematics()
    ref = opensim_geometry(osim, model, list(case.coordinates), q[frames], u[frames],
                           result.t[frames])
    free = [list(case.coordinates).index(n) for n in result.driver_names]
    assert np.max(np.abs(result.muscles.l_mt[frames] - ref["l_mt"])) <= 1e-9
    assert np.max(np.abs(result.moment_arms[frames] - ref["moment_arm"][:, :, free])) <= 1e-9
    # the reported table holds the same numbers, to its 15 significant digits
    table = np.loadtxt(mskqp.write_report(result, tmp_path) / "moment_arms.txt")
    assert np.allclose(table[:, 1:], result.moment_arms.reshape(len(result.t), -1),
                       rtol=1e-14, atol=1e-17)


def test_an_analysis_window_gives_opensims_frames_and_activations(osim, tmp_path):
    """--start/--end as OpenSim's initial and final time: the same time stamps, the same
    activations (the filter runs over the whole motion in both)."""
    window = (0.2, 0.7)
    run = run_static_optimization(osim, tmp_path, ARM26, ARM26_IK, lowpass=6.0, window=window)
    case = mskqp.load_case(ARM26, motion=ARM26_IK, lowpass=6, start=window[0], end=window[1])
    result = mskqp.solve(case, objective="activation")
    assert result.ok and len(result.t) == len(run["time"])
    assert np.max(np.abs(result.t - run["time"])) <= TIME_TOL
    assert np.max(np.abs(result.a - run["activation"])) <= OPENSIM_TOL


def test_reserves_that_clash_with_the_actuators_are_refused(osim, tmp_path, capsys):
    L = ["run", str(LEG / "leg.osim"), "--motion", str(LEG / "leg_motion.mot"),
         "--actuators", str(LEG_FILES["actuators"]), "--loads", str(LEG_FILES["loads"])]
    assert main([*L, "--reserves", "100", "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err == (f"mskqp: error: {LEG / 'leg.osim'}: reserves: an actuator or muscle is "
                   "already named reserve_ankle_angle; drop --reserves (the model's actuators "
                   "serve as its reserves) or rename it\n")
    assert not (tmp_path / "out").exists()
