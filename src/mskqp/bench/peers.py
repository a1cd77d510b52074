"""``mskqp bench peers``: mskqp against the classical NLP and OpenSim, side by side.

On the same cases, in one process on one machine, interleaved repeat by repeat so that
a change of load hits every peer alike:

- ``mskqp``: :func:`mskqp.solve` with default settings on a loaded case (warm process:
  every case is solved once before timing), and again with loading the case included;
  where numba is installed, also with the compiled kernels (:mod:`mskqp.kernels`), whose
  activations must equal the numpy kernels' within 1e-12; every timed result must be
  certified on every frame;
- ``slsqp``: the per-frame nonlinear program of the benchmark's authors (:mod:`.nlp`),
  timed over its ``minimize`` calls from the frame data (mskqp's kinematics not counted);
  it must converge on every frame and reach mskqp's certified activations within the
  bound its tolerance gives;
- ``opensim``: OpenSim's StaticOptimization on the exported models (:mod:`.opensim_peer`),
  ``tool.run()`` timed apart from loading and setup; its path lengths are compared with
  mskqp's (its curves and objective differ, so its activations are not).

Data first, in OUT: ``times.csv`` (every timed repetition), ``accuracy.csv`` (per case),
``meta.json`` (machine, load, versions, command); ``report.md`` is generated from them
(:mod:`.peers_report`). Times are wall-clock medians over repeats.
"""

from __future__ import annotations

import tempfile
import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Callable

import numpy as np

from .. import kernels, load_case, shipped_cases, solve
from ..errors import MskqpError
from ..model.schema import Analysis, Case
from ..problem.static_optimization import StaticOptimization
from ..io.files import atomic_write
from . import machine, nlp, opensim_peer
from .defaults import PEERS
from .files import ACCURACY_COLUMNS, TIME_COLUMNS, csv_text

# (peer, stage) of every timed measurement
STAGES = {"mskqp": ("solve", "load+solve", "solve:numba"), "slsqp": ("optimize",),
          "opensim": ("load", "setup", "run")}
class PeerFailure(MskqpError):
    """A peer gave no usable answer: mskqp uncertified frames, OpenSim a failed run."""


def truncated(case: Case, frames: int | None) -> Case:
    """The case over its first ``frames`` frames only (None: unchanged)."""
    if frames is None or frames >= case.motion.analysis.times.size:
        return case
    a = case.motion.analysis
    grid = Analysis(a.t_start, a.t_start + (frames - 1) / a.rate, a.rate)
    return replace(case, motion=replace(case.motion, analysis=grid))


@dataclass
class _CaseState:
    name: str
    case: Case
    frames: int
    reference: np.ndarray  # mskqp's certified activations (F, nm)
    problem: StaticOptimization  # the case prepared, as mskqp.solve prepared it
    nlp_frames: list[nlp.NLPFrame] | None = None
    files: opensim_peer.OpenSimFiles | None = None
    # the last timed runs, whose answers the accuracy row judges
    nlp_run: nlp.NLPRun | None = None
    opensim_run: opensim_peer.OpenSimRun | None = None


def _certified(result, label: str) -> None:
    if not result.ok:
        first = result.failures[0]
        raise PeerFailure(f"mskqp's default path left {len(result.failures)} frame(s) of {label} "
                          f"uncertified, e.g. {first}")


def plan(cases: list[str] | None, peers: tuple[str, ...]) -> tuple[list[str], list[str]]:
    """The cases and the timed stages (per repeat, each over every case) of a run."""
    stages = (["mskqp", "mskqp+load"] + ["mskqp:numba"] * ("numba" in kernels.available())
              + [p for p in ("slsqp", "opensim") if p in peers])
    return list(cases or shipped_cases()), stages


def run_peers(out: str | Path, cases: list[str] | None = None, repeat: int = 5,
              peers: tuple[str, ...] = PEERS, frames: int | None = None,
              threads: int | None = 1, progress: Callable[[str], None] | None = None,
              command: str = "") -> Path:
    """Time every peer on every case and write the data files into ``out``; returns ``out``
    (:func:`~.peers_report.write_peers_report` makes the report from them).

    ``frames``: only the first frames of each case (quick runs); ``threads``: BLAS threads
    (1 by default: OpenSim and SLSQP's LAPACK calls are single-threaded, and two threads on
    a shared machine made SLSQP 20 times slower in our measurements). Raises :class:`PeerFailure` or
    :class:`~.nlp.BaselineFailure` when a peer gives no valid answer.
    """
    unknown = set(peers) - set(PEERS)
    if unknown or "mskqp" not in peers:
        raise MskqpError(f"peers must include mskqp and be among {', '.join(PEERS)}; "
                         f"got {', '.join(peers)}")
    if repeat < 1:
        raise MskqpError(f"--repeat must be at least 1, got {repeat}")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    osim = opensim_peer.opensim_module() if "opensim" in peers else None
    meta = machine.timed_run(command, repeat, threads, frames_limit=frames, peers=list(peers))
    meta["versions"]["opensim"] = _opensim_version(osim)
    if "opensim" in peers and osim is None:
        meta["opensim_skipped"] = "opensim is not installed: pip install 'mskqp[opensim]'"
    names, stages = plan(cases, peers)
    times: list[dict[str, Any]] = []
    with machine.blas_limits(threads), tempfile.TemporaryDirectory(prefix="mskqp-peers-") as tmp:
        states = [_prepare(name, frames, peers, osim, Path(tmp)) for name in names]
        # Within a repeat each peer takes every case in turn, so that each is timed in the
        # steady state of its own work rather than right after another peer's.
        for rep in range(repeat):
            for peer in stages:
                for st in states:
                    times += _time_once(st, rep, peer, osim, Path(tmp) / f"run{rep}")
                    if progress:
                        progress(f"{peer} {st.name} ({rep + 1}/{repeat})")
        accuracy = [_accuracy(st, osim) for st in states]
    atomic_write(out / "times.csv", csv_text(times, TIME_COLUMNS))
    atomic_write(out / "accuracy.csv", csv_text(accuracy, ACCURACY_COLUMNS))
    machine.write_meta(out, meta)
    return out


def _opensim_version(osim) -> str:
    return "not installed" if osim is None else osim.GetVersion()


def _prepare(name: str, frames: int | None, peers: tuple[str, ...], osim, tmp: Path) -> _CaseState:
    """Load a case, solve it once (warming the process, and the reference activations),
    build SLSQP's frame data and OpenSim's files: nothing here is timed."""
    case = truncated(load_case(name), frames)
    result = solve(case)
    _certified(result, name)
    st = _CaseState(name, case, case.motion.analysis.times.size, result.a, result.problem)
    if "numba" in kernels.available():  # compiled (or loaded from numba's cache) here
        with kernels.use("numba"):
            compiled = solve(case)
        _certified(compiled, f"{name} (numba kernels)")
        gap = float(np.max(np.abs(compiled.a - result.a)))
        if not gap <= 1e-12:
            raise PeerFailure(f"{name}: the numba kernels' activations differ from the numpy "
                              f"kernels' by {gap:.2e} > 1e-12")
    if "slsqp" in peers:
        st.nlp_frames = nlp.nlp_frames(st.problem)
    if osim is not None:
        st.files = opensim_peer.export(case, tmp / "models")
    return st


def _time_once(st: _CaseState, rep: int, peer: str, osim, tmp: Path) -> list[dict[str, Any]]:
    """Time one peer on one case: ``mskqp`` (the case loaded), ``mskqp+load`` (loading
    included), ``slsqp`` or ``opensim``."""
    rows = []

    def row(peer: str, stage: str, seconds: float) -> None:
        rows.append({"case": st.name, "peer": peer, "stage": stage, "repeat": rep,
                     "frames": st.frames, "seconds": seconds})

    if peer == "mskqp":
        start = time.perf_counter()
        result = solve(st.case)
        row("mskqp", "solve", time.perf_counter() - start)
        _certified(result, st.name)
    if peer == "mskqp:numba":
        with kernels.use("numba"):
            start = time.perf_counter()
            result = solve(st.case)
            row("mskqp", "solve:numba", time.perf_counter() - start)
        _certified(result, f"{st.name} (numba kernels)")
    if peer == "mskqp+load":
        start = time.perf_counter()
        result = solve(truncated(load_case(st.name), st.frames))
        row("mskqp", "load+solve", time.perf_counter() - start)
        _certified(result, st.name)
    if peer == "slsqp" and st.nlp_frames is not None:
        start = time.perf_counter()
        st.nlp_run = nlp.solve_sequence(st.nlp_frames, st.problem.nm, st.problem.star, st.name)
        row("slsqp", "optimize", time.perf_counter() - start)
    if peer == "opensim" and osim is not None:
        run = st.opensim_run = opensim_peer.static_optimization(osim, st.case, st.files,
                                                                tmp / st.name)
        _opensim_ok(run, st)
        row("opensim", "load", run.load_s)
        row("opensim", "setup", run.setup_s)
        row("opensim", "run", run.run_s)
    return rows


def _opensim_ok(run: opensim_peer.OpenSimRun, st: _CaseState) -> None:
    if not run.ok or run.frames != st.frames:
        detail = "; ".join(run.messages[:3]) or "no message"
        raise PeerFailure(f"OpenSim's StaticOptimization failed on {st.name}: run() returned "
                          f"{run.ok}, {run.frames} of {st.frames} frames written ({detail})")


def _accuracy(st: _CaseState, osim) -> dict[str, Any]:
    """How close each peer's answer is, judged on its last timed run."""
    certified = int(np.all(np.isfinite(st.reference), axis=1).sum())
    row: dict[str, Any] = {"case": st.name, "frames": st.frames,
                           "mskqp_certified_frames": certified}
    row.update({k: float("nan") for k in ACCURACY_COLUMNS if k not in row})
    if st.nlp_run is not None:
        run = st.nlp_run
        acc = nlp.accuracy(st.nlp_frames, run, st.reference)
        beyond = acc.beyond_bound
        if beyond.size:
            k = int(beyond[np.argmax(acc.activation_error[beyond])])
            raise nlp.BaselineFailure(
                f"SLSQP stopped away from mskqp's optimum on {beyond.size} frame(s) of {st.name}: "
                f"frame {k} |a - a*| = {acc.activation_error[k]:.2e} > {acc.bound[k]:.2e}, the "
                "bound its tolerance allows")
        row.update(slsqp_max_activation_error=float(acc.activation_error.max()),
                   slsqp_min_bound=float(acc.bound.min()), slsqp_frames_beyond_bound=0,
                   slsqp_max_objective_excess=float(acc.objective_excess.max()),
                   slsqp_max_eom_residual=float(acc.eom_residual.max()),
                   slsqp_median_iterations=float(np.median(run.iterations)),
                   slsqp_max_iterations=int(run.iterations.max()))
    if st.opensim_run is not None:
        run = st.opensim_run
        ours = st.problem.muscles.l_mt
        theirs = opensim_peer.path_lengths(osim, st.case, st.files)
        row.update(opensim_frames=run.frames, opensim_messages=len(run.messages),
                   opensim_max_path_length_difference_m=float(np.max(np.abs(theirs - ours))))
    return row


