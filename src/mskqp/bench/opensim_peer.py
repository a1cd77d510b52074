"""OpenSim's StaticOptimization on the models mskqp exports, timed (the ``[opensim]`` extra).

The model is written by :func:`~mskqp.export.osim.export_osim` and the prescribed
coordinates as a ``.mot``; an ``AnalyzeTool`` with a ``StaticOptimization`` analysis
runs over the case's window, as docs/opensim.md shows. Timed separately: loading
(``Model`` from the file and ``initSystem``), the tool's setup (states from the
motion) and ``tool.run()``, OpenSim's static optimization itself (it reads the motion,
fits splines to it, and solves every frame with its own muscle curves and objective, so
only its timing and its path lengths are compared with mskqp's). Every file OpenSim
writes goes to a folder the caller gives; its logger is kept at warnings, which are
captured and counted rather than printed by OpenSim's file sink.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType

import numpy as np

from ..export.osim import export_osim
from ..report.storage import motion_storage
from ..io.storage import read_storage, write_storage
from ..model.schema import Case


def opensim_module() -> ModuleType | None:
    """The opensim module, quiet and writing no ``opensim.log``; None when not installed."""
    try:
        import opensim
    except ImportError:
        return None
    opensim.Logger.removeFileSink()
    opensim.Logger.setLevelString("warn")
    return opensim


@dataclass(frozen=True)
class OpenSimFiles:
    model: Path
    motion: Path


def export(case: Case, folder: Path) -> OpenSimFiles:
    """The case's ``.osim`` model and ``.mot`` motion in ``folder``."""
    folder.mkdir(parents=True, exist_ok=True)
    model = export_osim(case, folder / f"{case.name}.osim")
    motion = write_storage(folder / f"{case.name}.mot", motion_storage(case, case.motion.times))
    return OpenSimFiles(model, motion)


@dataclass(frozen=True)
class OpenSimRun:
    """One timed static optimization: seconds per stage, frames written, log messages."""

    load_s: float
    setup_s: float
    run_s: float
    ok: bool  # tool.run() returned true
    frames: int  # rows of the activation file it wrote
    messages: tuple[str, ...]  # warnings and errors OpenSim logged


def static_optimization(osim: ModuleType, case: Case, files: OpenSimFiles,
                        results: Path, criterion: float | None = None) -> OpenSimRun:
    """Run OpenSim's StaticOptimization on the exported case, writing into ``results``;
    ``criterion``: its optimizer_convergence_criterion (None: OpenSim's default, 1e-4)."""
    t = case.motion.analysis.times
    results.mkdir(parents=True, exist_ok=True)  # OpenSim makes one missing level only
    sink, error = osim.StringLogSink(), ""
    osim.Logger.addSink(sink)
    try:
        start = time.perf_counter()
        model = osim.Model(str(files.model))
        state = model.initSystem()
        loaded = time.perf_counter()
        tool = osim.AnalyzeTool(model)
        tool.setName(case.name)
        tool.setStatesFromMotion(state, osim.Storage(str(files.motion)), True)
        tool.setCoordinatesFileName(str(files.motion))
        tool.setLowpassCutoffFrequency(-1)  # the exact motion: no filtering
        tool.setInitialTime(float(t[0]))
        tool.setFinalTime(float(t[-1]))
        so = osim.StaticOptimization()
        so.setStartTime(float(t[0]))
        so.setEndTime(float(t[-1]))
        if criterion is not None:
            so.setConvergenceCriterion(criterion)
            so.setMaxIterations(1000)
        model.addAnalysis(so)
        tool.setResultsDir(str(results))
        ready = time.perf_counter()
        try:
            ok = bool(tool.run())
        except RuntimeError as exc:  # OpenSim's exceptions, as SWIG passes them
            ok, error = False, str(exc).strip()
        done = time.perf_counter()
    finally:
        osim.Logger.removeSink(sink)
    activations = results / f"{case.name}_StaticOptimization_activation.sto"
    frames = read_storage(activations).data.shape[0] if activations.exists() else 0
    messages = tuple(line for line in sink.getString().splitlines() if line.strip())
    messages += (error,) if error else ()
    return OpenSimRun(loaded - start, ready - loaded, done - ready, ok, frames, messages)


def path_lengths(osim: ModuleType, case: Case, files: OpenSimFiles) -> np.ndarray:
    """OpenSim's l_MT (F, nm) in m of every MTU, the model posed frame by frame from the
    ``.mot`` coordinates."""
    model = osim.Model(str(files.model))
    state = model.initSystem()
    motion = read_storage(files.motion)
    coords = [model.getCoordinateSet().get(name) for name in motion.labels]
    muscles = [model.getMuscles().get(m.name) for m in case.model.mtus]
    out = np.zeros((motion.data.shape[0], len(muscles)))
    for k, row in enumerate(motion.data):
        for coord, value in zip(coords, row):
            coord.setValue(state, float(value), False)
        model.assemble(state)
        model.realizePosition(state)
        out[k] = [mu.getLength(state) for mu in muscles]
    return out
