"""OpenSim 4.6's own StaticOptimization run as a reference, and the exact optimum of its
per-frame problem rebuilt from OpenSim's moment arms, capacities and inverse dynamics."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np

from mskqp.osim import OsimModel
from mskqp.qp.bound import error_bound
from mskqp.qp.exact import exact_solve
from mskqp.qp.problem import QP, QPBatch, residuals


def storage_arrays(storage) -> tuple[np.ndarray, list[str], np.ndarray]:
    """time (rows,), labels and data (rows, labels) of an OpenSim Storage in memory."""
    labels = storage.getColumnLabels()
    labels = [labels.get(i) for i in range(1, labels.getSize())]
    time_s = np.zeros(storage.getSize())
    data = np.zeros((storage.getSize(), len(labels)))
    for i in range(storage.getSize()):
        row = storage.getStateVector(i)
        time_s[i] = row.getTime()
        values = row.getData()
        assert values.getSize() == len(labels)
        data[i] = [values.get(j) for j in range(values.getSize())]
    return time_s, labels, data


def static_optimization_setup(osim, folder: Path, model: Path, motion: Path, lowpass: float,
                              states: bool = True, window: tuple[float, float] | None = None,
                              **files) -> Path:
    """The setup file, in ``folder`` with copies of the files it names, of OpenSim's
    AnalyzeTool with a StaticOptimization as its tutorial sets it up (model force set,
    activation exponent 2, muscle physiology, the coordinates low-pass filtered at
    ``lowpass`` Hz, convergence 1e-6) over the motion's time range; ``files``:
    ``actuators`` (a force set file) and ``loads`` (ExternalLoads); ``states``: with a
    StatesReporter of the states it analyses; ``window``: (start, end) s in place of the
    motion's time range."""
    for path in (model, motion, *files.values()):
        shutil.copy(path, folder)
    tool = osim.AnalyzeTool()
    tool.setName(model.stem)
    tool.setModelFilename(model.name)
    tool.setCoordinatesFileName(motion.name)
    tool.setLowpassCutoffFrequency(lowpass)
    if "actuators" in files:
        names = osim.ArrayStr()
        names.append(files["actuators"].name)
        tool.setForceSetFiles(names)
    if "loads" in files:
        tool.setExternalLoadsFileName(files["loads"].name)
    storage = osim.Storage(str(motion))
    start, end = window or (storage.getFirstTime(), storage.getLastTime())
    tool.setInitialTime(start)
    tool.setFinalTime(end)
    tool.setResultsDir("results")
    tool.setOutputPrecision(16)
    so = osim.StaticOptimization()
    so.setUseModelForceSet(True)
    so.setActivationExponent(2)
    so.setUseMusclePhysiology(True)
    so.setConvergenceCriterion(1e-6)
    so.setStartTime(start)
    so.setEndTime(end)
    tool.updAnalysisSet().cloneAndAppend(so)
    if states:
        reporter = osim.StatesReporter()
        reporter.setInDegrees(False)
        reporter.setStartTime(start)
        reporter.setEndTime(end)
        tool.updAnalysisSet().cloneAndAppend(reporter)
    setup = folder / "setup.xml"
    tool.printToXML(str(setup))
    return setup


def run_static_optimization(osim, folder: Path, model: Path, motion: Path, lowpass: float,
                            window: tuple[float, float] | None = None, **files) -> dict:
    """OpenSim's StaticOptimization (:func:`static_optimization_setup`) from its setup file,
    as the GUI and ``opensim-cmd`` run it. Returns its activations and forces at its time
    stamps, the states it analysed (q, u) and the accelerations its constraints target: the
    time derivative of the quintic GCV splines through those states
    (StaticOptimization::begin makes GCVSplineSet(5, states) and constructStorage(1)), here
    made by the same OpenSim classes."""
    setup = static_optimization_setup(osim, folder, model, motion, lowpass, window=window,
                                      **files)
    run = osim.AnalyzeTool(str(setup), True)
    assert run.run()
    done = osim.StaticOptimization.safeDownCast(
        run.getModel().getAnalysisSet().get("StaticOptimization"))
    t, actuators, activation = storage_arrays(done.getActivationStorage())
    t_force, force_labels, force = storage_arrays(done.getForceStorage())
    assert np.array_equal(t_force, t)
    reported = osim.StatesReporter.safeDownCast(
        run.getModel().getAnalysisSet().get("StatesReporter"))
    t_reported, reported_labels, reported_values = storage_arrays(reported.getStatesStorage())
    states = run.getStatesStorage()
    t_states, labels, values = storage_arrays(states)
    t_rates, rate_labels, rates = storage_arrays(osim.GCVSplineSet(5, states).constructStorage(1))
    rows, rate_rows = np.searchsorted(t_states, t), np.searchsorted(t_rates, t)
    assert np.array_equal(t_states[rows], t) and np.array_equal(t_rates[rate_rows], t)
    return {"time": t, "actuators": actuators, "activation": activation,
            "force": force[:, [force_labels.index(a) for a in actuators]],
            "states": (labels, values[rows]), "rates": (rate_labels, rates[rate_rows]),
            "reported": (t_reported, reported_labels, reported_values)}


def opensim_kinematics(model: OsimModel, run: dict):
    """The q, u and u̇ OpenSim's StaticOptimization worked with, per coordinate of ``model``:
    the states as its analyses received them (after the AnalyzeTool's assembly, which moves
    the coordinates of a constrained model by about 1e-9), the accelerations its constraints
    target."""
    t, labels, values = run["reported"]
    assert np.array_equal(t, run["time"])
    rate_labels, rates = run["rates"]
    columns = [f"/jointset/{c.joint}/{c.name}/" for c in model.coordinates]
    q = values[:, [labels.index(c + "value") for c in columns]]
    u = values[:, [labels.index(c + "speed") for c in columns]]
    udot = rates[:, [rate_labels.index(c + "speed") for c in columns]]
    return [c.name for c in model.coordinates], q, u, udot


def exact_reference(model: OsimModel, frames, activation: np.ndarray) -> dict:
    """The exact optimum of OpenSim's per-frame problem: min Σ x² (activations and actuator
    controls alike, activation exponent 2) subject to the moment balance without passive
    force (StaticOptimization overrides each actuator's force with control × f̂), within the
    min/max controls."""
    X, y = frames.balance(passive=False)
    lb, ub = model.bounds()
    n = X.shape[2]
    x, kkt, duals = [], [], []
    for f in range(len(frames.time)):
        qp = QP(2.0 * np.eye(n), np.zeros(n), X[f], y[f], lb, ub)
        # OpenSim's interior point stops short of its bounds: its near-bound values (within
        # 1e-3) suggest the active set, which exact_solve then verifies (or enumerates)
        guess = np.where(activation[f] - lb < 1e-3, lb, np.where(ub - activation[f] < 1e-3, ub,
                                                                 activation[f]))
        sol = exact_solve(qp, guess=guess)
        assert sol.found, sol.status
        x.append(sol.x)
        kkt.append(residuals(qp, sol))
        duals.append((sol.y, sol.z_box))
    F = len(frames.time)
    batch = QPBatch(np.full((F, n), 2.0), np.zeros((F, n)), X, y, np.broadcast_to(lb, (F, n)),
                    np.broadcast_to(ub, (F, n)))
    bounds = error_bound(batch, np.array(x), np.array([d[0] for d in duals]),
                         np.array([d[1] for d in duals]))
    return {"x": np.array(x), "X": X, "y": y, "error_bound": bounds,
            **{k: np.array([r[k] for r in kkt]) for k in ("primal", "dual", "gap")}}


def opensim_geometry(osim, path: Path, names, q, u, time_s=None, **files):
    """l_MT, v_MT, computeMomentArm and calcInextensibleTendonActiveFiberForce from a model
    posed coordinate by coordinate (OpenSim's own calls, no mskqp code)."""
    model = osim.Model(str(path))
    for force in files.get("forces", ()):
        model.addForce(force)
    state = model.initSystem()
    coords = [model.getCoordinateSet().get(n) for n in names]
    muscles = [model.getMuscles().get(i) for i in range(model.getMuscles().getSize())]
    n = len(q)
    out = {k: np.zeros((n, len(muscles))) for k in ("l_mt", "v_mt", "capacity")}
    out["moment_arm"] = np.zeros((n, len(muscles), len(coords)))
    for f in range(n):
        state.setTime(0.0 if time_s is None else float(time_s[f]))
        for c, value, speed in zip(coords, q[f], u[f]):
            c.setValue(state, float(value), False)
            c.setSpeedValue(state, float(speed))
        model.realizeVelocity(state)
        for i, mu in enumerate(muscles):
            out["l_mt"][f, i] = mu.getLength(state)
            out["v_mt"][f, i] = mu.getLengtheningSpeed(state)
            out["capacity"][f, i] = mu.calcInextensibleTendonActiveFiberForce(state, 1.0)
            for d, c in enumerate(coords):
                out["moment_arm"][f, i, d] = mu.computeMomentArm(state, c)
    return out
