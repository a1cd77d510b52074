"""OpenSim 4.6 itself, on the models mskqp exports: its StaticOptimization against
``--objective activation --curves degroote2016 --passive off --cos-alpha off`` (the problem
OpenSim solves), and its JointReaction analysis, driven with mskqp's muscle forces, against
mskqp's reactions.

OpenSim's StaticOptimization takes accelerations from splines fitted to the motion file;
they are exact to 1e-10 of the moments inside the motion but not near its ends, and not
across a kink (case 5's half sine starts and stops with a jump in velocity). The motion
file given to OpenSim is therefore the smooth continuation of every law (a half sine as
the whole sine) over 0.3 s more on either side, and OpenSim solves the case's own frames.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

import mskqp
from mskqp.bench import opensim_peer
from mskqp.bench.opensim_peer import OpenSimFiles
from mskqp.export.osim import coordinates, export_osim
from mskqp.io.storage import Storage, read_storage, write_storage
from mskqp.motion.laws import HalfSine, Sine
from mskqp.report.loads import reaction_labels, reaction_values
from mskqp.report.storage import motion_storage
from mskqp.report.writer import write_case
from support import CASES, enumerated_optimum, opensim_or_skip

PAD = 0.3  # s of motion on either side of the case's window
CRITERION = 1e-12  # OpenSim's optimizer_convergence_criterion (its default 1e-4 is too loose)
PARITY = 1e-4  # activations, OpenSim against mskqp
EXACT = 1e-6  # mskqp's certified optimum against the exact optimum of the same problem


def smooth_motion(case: mskqp.Case) -> mskqp.Case:
    """The case with each half sine continued as its whole sine (the same inside the window)."""
    laws = tuple(Sine(law.amplitude, law.period, law.offset, law.phase)
                 if isinstance(law, HalfSine) else law for law in case.motion.laws)
    return replace(case, motion=replace(case.motion, laws=laws))


def static_optimization(osim, case: mskqp.Case, folder: Path) -> np.ndarray:
    """OpenSim's activations (F, nm) on the case's frames, from the exported model."""
    t = case.motion.times
    dt = t[1] - t[0]
    n = int(round(PAD / dt))
    padded = np.concatenate([t[0] - dt * np.arange(n, 0, -1), t, t[-1] + dt * np.arange(1, n + 1)])
    files = OpenSimFiles(export_osim(case, folder / f"{case.name}.osim"), write_storage(
        folder / f"{case.name}.mot", motion_storage(smooth_motion(case), padded)))
    assert opensim_peer.static_optimization(osim, case, files, folder / "so", CRITERION).ok
    table = read_storage(folder / "so" / f"{case.name}_StaticOptimization_activation.sto")
    assert np.abs(table.time - t).max() < 1e-12
    return table.data[:, :len(case.model.mtus)]


def exact_optimum(r: mskqp.Result) -> np.ndarray:
    """The optimum of every frame's reduced QP (Σ a² subject to X a = y, 0 ≤ a ≤ 1) by an
    enumeration of its active sets, independent of mskqp's solvers."""
    Q = r.problem.batch("reduced")
    return np.array([enumerated_optimum(Q.A[k], Q.b[k], Q.ub[k]) for k in range(Q.frames)])


@pytest.mark.parametrize("name", CASES)
def test_static_optimization_parity_with_opensim(name, tmp_path):
    osim = opensim_or_skip()
    r = mskqp.solve(name, objective="activation", curves="degroote2016", passive=False,
                    cos_alpha=False)
    assert r.ok, r.failures[:3]
    assert np.max(np.abs(r.a - exact_optimum(r))) <= EXACT
    theirs = static_optimization(osim, r.case, tmp_path)
    assert np.max(np.abs(theirs - r.a)) <= PARITY
    # with the default cos α the problems differ: by 1 − cos α of the pennated force
    projected = mskqp.solve(name, objective="activation", curves="degroote2016", passive=False)
    assert np.max(np.abs(theirs - projected.a)) > 10 * PARITY


def states_storage(r: mskqp.Result) -> Storage:
    """The exact coordinate values and speeds of every frame, named as OpenSim's states."""
    labels, columns = [], []
    for c in coordinates(r.case):
        angle, rate, _ = c.law.angles(r.t)
        labels += [f"/jointset/{c.joint}/{c.name}/value", f"/jointset/{c.joint}/{c.name}/speed"]
        columns += [angle, rate]
    return Storage("states", labels, r.t, np.column_stack(columns))


def opensim_reactions(osim, r: mskqp.Result, folder: Path, forces: Path) -> Storage:
    """OpenSim's JointReaction analysis on the exported model of ``r`` (with a
    CoordinateActuator of optimal force 1 N·m per reserve), the actuators' forces from the
    storage file ``forces`` and the exact states."""
    model = osim.Model(str(export_osim(r.case, folder / f"{r.case.name}.osim")))
    for name in r.reserve_names:
        reserve = osim.CoordinateActuator(name)
        reserve.setName(f"reserve_{name}")
        reserve.setOptimalForce(1.0)
        model.addForce(reserve)
    model.finalizeConnections()
    model.initSystem()
    states = osim.Storage(str(write_storage(folder / "states.sto", states_storage(r))))
    tool = osim.AnalyzeTool(model)
    tool.setName(r.case.name)
    tool.setStatesStorage(states)
    tool.setInitialTime(float(r.t[0]))
    tool.setFinalTime(float(r.t[-1]))
    analysis = osim.JointReaction()
    analysis.setName("JointReaction")
    analysis.setForcesFileName(str(forces))
    analysis.setStartTime(float(r.t[0]))
    analysis.setEndTime(float(r.t[-1]))
    model.addAnalysis(analysis)
    tool.setResultsDir(str(folder / "jr"))
    assert tool.run()
    theirs = read_storage(folder / "jr" / f"{r.case.name}_JointReaction_ReactionLoads.sto")
    assert np.abs(theirs.time - r.t).max() < 1e-12
    return theirs


@pytest.mark.parametrize("name", CASES)
def test_joint_reactions_match_opensim(name, tmp_path):
    # OpenSim's JointReaction analysis with mskqp's MTU forces as the actuator forces and
    # the exact states: forward dynamics with those forces gives the prescribed motion, and
    # OpenSim's reaction on each child, in ground, at the joint, must be mskqp's
    osim = opensim_or_skip()
    r = mskqp.solve(name)
    folder = write_case(r, tmp_path)
    theirs = opensim_reactions(osim, r, tmp_path, folder / f"{name}_StaticOptimization_force.sto")
    ours = read_storage(folder / f"{name}_JointReaction_ReactionLoads.sto")
    assert theirs.labels == ours.labels == reaction_labels(r)
    assert np.array_equal(ours.data, reaction_values(r))
    # OpenSim writes 8 decimals: its file is good to 5e-9 (N, N·m, m)
    assert np.max(np.abs(theirs.data - ours.data)) <= 1e-6
    assert np.max(np.abs(r.reactions.force)) > 1.0  # loads, not zeros


def test_joint_reactions_carry_the_reserve_moments_as_opensim_does(tmp_path):
    # a reserve acts across the joint of its angle: OpenSim counts a CoordinateActuator's
    # moment in the joint's reaction, and so does mskqp
    osim = opensim_or_skip()
    r = mskqp.solve("case5", reserves=10.0)
    assert r.ok and np.abs(r.reserves).max() > 1.0  # N·m: reserves that matter
    forces = write_storage(tmp_path / "forces.sto", Storage(
        "forces", r.mtu_names + [f"reserve_{n}" for n in r.reserve_names], r.t,
        np.column_stack([r.F_mt, r.reserves])))
    theirs = opensim_reactions(osim, r, tmp_path, forces)
    assert np.max(np.abs(theirs.data - reaction_values(r))) <= 1e-6
