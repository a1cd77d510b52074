"""``mskqp bench scaling``: cost of :func:`mskqp.solve` against model size and frames.

Two series of generated chains (:mod:`mskqp.generate.chains`), each point solved with
default settings in a warm process:

- ``size``: N bodies × k MTUs per joint (N·k MTUs) at a fixed number of frames;
- ``frames``: one model over longer windows at the same rate (10² … 10⁵ frames), so the
  per-frame problems stay alike and only their number grows.

Per point: the median wall time of ``repeat`` solves (fewer once a point has used its
``budget``), µs per frame, the frames certified, the peak of traced memory during one more
solve (tracemalloc, which numpy reports its arrays to; not timed), and the median of
every stage ``Result.timings`` reports. A series stops when a point's median exceeds
``budget``, or when the next point is expected to (its cost taken as proportional to
frames × MTUs from the last point); the points beyond are written as skipped. Optionally
one point is run under cProfile, whose summary shows where the time goes. Data first, in OUT:
``scaling.csv``, ``stages.csv``, ``profile.txt``, ``meta.json``; ``report.md`` and the
plots are generated from them (:mod:`.scaling_report`).
"""

from __future__ import annotations

import cProfile
import io
import pstats
import time
import tracemalloc
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any, Callable

import numpy as np

from .. import load_case, solve
from ..errors import MskqpError
from ..io.files import atomic_write
from . import machine
from .defaults import (DEFAULT_BODIES, DEFAULT_FRAMES, DEFAULT_FRAMES_MODEL, DEFAULT_PER_JOINT,
                       DEFAULT_SIZE_FRAMES)
from .files import SCALING_COLUMNS, STAGE_COLUMNS, TARGET, csv_text

@dataclass(frozen=True)
class Point:
    series: str  # "size" or "frames"
    spec: str  # the chain spec string, frames included

    @cached_property
    def options(self):
        from ..generate.chains import parse_spec

        return parse_spec(self.spec)


def _with(spec: str, **keys: Any) -> str:
    """``spec`` with ``keys`` set (replacing any given)."""
    from ..generate.chains import SPEC_PREFIX

    items = dict(i.split("=", 1) for i in spec[len(SPEC_PREFIX):].split(",") if i)
    items.update({k: str(v) for k, v in keys.items()})
    return SPEC_PREFIX + ",".join(f"{k}={v}" for k, v in items.items())


def grid(bodies=DEFAULT_BODIES, per_joint=DEFAULT_PER_JOINT, size_frames=DEFAULT_SIZE_FRAMES,
         frames=DEFAULT_FRAMES, frames_model=DEFAULT_FRAMES_MODEL, seed: int = 1) -> list[Point]:
    """The points of both series, each series from cheap to dear; a bad spec is a
    :class:`~mskqp.errors.ModelError` here, before anything runs."""
    size = [Point("size", f"chain:bodies={n},mtus={k},frames={size_frames},seed={seed}")
            for k in sorted(per_joint) for n in sorted(bodies)]
    long = [Point("frames", _with(frames_model, frames=f)) for f in sorted(frames)]
    points = size + long
    for point in points:
        _ = point.options
    return points


def _peak_mib(case) -> float:
    """Peak traced memory (MiB) during one solve of ``case``."""
    tracemalloc.start()
    try:
        tracemalloc.reset_peak()
        solve(case)
        return tracemalloc.get_traced_memory()[1] / 2**20
    finally:
        tracemalloc.stop()


def measure(point: Point, repeat: int,
            budget: float) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    """One point: its scaling row and its stage rows."""
    opts = point.options
    start = time.perf_counter()
    case = load_case(point.spec)
    generated = time.perf_counter() - start
    seconds, stages = [], []
    for _ in range(repeat):
        start = time.perf_counter()
        result = solve(case)
        seconds.append(time.perf_counter() - start)
        stages.append(result.timings)
        if sum(seconds) > budget:
            break
    median = float(np.median(seconds))
    frames = result.t.size
    row = {"series": point.series, "spec": point.spec, "bodies": opts.bodies,
           "per_joint": opts.mtus, "mtus": len(case.model.mtus), "frames": frames,
           "coordinates": result.problem.formulation.n, "status": "measured",
           "repeats": len(seconds), "median_s": median, "min_s": float(min(seconds)),
           "us_per_frame": median / frames * 1e6,
           "certified_frames": int(result.certified.sum()),
           "peak_mib": _peak_mib(case), "generate_s": generated}
    keys = list(dict.fromkeys(k for s in stages for k in s))
    stage_rows = [{"spec": point.spec, "stage": k,
                   "seconds": float(np.median([s.get(k, np.nan) for s in stages]))} for k in keys]
    return row, stage_rows


def _skipped(point: Point, reason: str) -> dict[str, Any]:
    opts = point.options
    row = {k: float("nan") for k in SCALING_COLUMNS}
    row.update(series=point.series, spec=point.spec, bodies=opts.bodies, per_joint=opts.mtus,
               mtus=opts.bodies * opts.mtus, frames=opts.frames, status=reason)
    return row


def profile(spec: str, top: int = 30) -> str:
    """cProfile's summary of one solve of ``spec``: functions by own time, then cumulative."""
    case = load_case(spec)
    prof = cProfile.Profile()
    start = time.perf_counter()
    prof.enable()
    result = solve(case)
    prof.disable()
    wall = time.perf_counter() - start
    out = io.StringIO()
    out.write(f"cProfile of mskqp.solve('{spec}'): {result.t.size} frames, {wall:.2f} s under "
              f"the profiler; Result.timings: "
              + ", ".join(f"{k} {v:.3f} s" for k, v in result.timings.items()) + "\n\n")
    stats = pstats.Stats(prof, stream=out).strip_dirs()
    stats.sort_stats("tottime").print_stats(top)
    stats.sort_stats("cumulative").print_stats(top)
    return out.getvalue()


def _profiled(rows: list[dict[str, Any]]) -> str | None:
    """The size point to profile: the target's (20 bodies, 10 MTUs per joint) if measured,
    else the largest measured one."""
    measured = [r for r in rows if r["series"] == "size" and r["status"] == "measured"]
    target = [r for r in measured if (r["bodies"], r["per_joint"]) == TARGET]
    pick = target or sorted(measured, key=lambda r: (r["mtus"], r["bodies"]))[-1:]
    return pick[0]["spec"] if pick else None


def run_scaling(out: str | Path, points: list[Point], repeat: int = 3, budget: float = 30.0,
                profile_spec: str | None = "auto", threads: int | None = 1,
                progress: Callable[[Point], None] | None = None, command: str = "") -> Path:
    """Measure every point (a series stops past ``budget``) and write the data files into
    ``out``; returns ``out`` (:func:`~.scaling_report.write_scaling_report` makes the report
    from them). ``profile_spec``: a spec to run under cProfile, ``"auto"`` (the target
    point, or the largest size point measured) or None (no profile)."""
    if repeat < 1 or budget <= 0:
        raise MskqpError("--repeat must be at least 1 and --budget positive")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    meta = machine.timed_run(command, repeat, threads, budget_s=budget)
    rows, stages = [], []
    with machine.blas_limits(threads):
        solve(load_case("chain:bodies=2,mtus=2,frames=11"))  # warm the process: imports, caches
        last: dict[str, dict[str, Any]] = {}  # per series: its last measured row
        stopped: dict[str, str] = {}
        for point in points:
            opts = point.options
            key = point.series if point.series == "frames" else f"size k={opts.mtus}"
            if key not in stopped and key in last:
                prev = last[key]
                # cost taken as proportional to frames × MTUs: optimistic when it grows faster
                guess = prev["median_s"] * opts.frames * opts.mtus * opts.bodies / (
                    prev["frames"] * prev["mtus"])
                if guess > budget:
                    stopped[key] = (f"skipped: {guess:.0f} s expected from {prev['spec']} "
                                    f"({prev['median_s']:.1f} s) > budget {budget:g} s")
            if key in stopped:
                rows.append(_skipped(point, stopped[key]))
            else:
                row, st = measure(point, repeat, budget)
                rows.append(row)
                stages += st
                last[key] = row
                if row["median_s"] > budget:
                    stopped[key] = (f"skipped: {point.spec} took {row['median_s']:.0f} s "
                                    f"> budget {budget:g} s")
            if progress:
                progress(point)
        spec = _profiled(rows) if profile_spec == "auto" else profile_spec
        if spec is not None:
            atomic_write(out / "profile.txt", profile(spec))
    atomic_write(out / "scaling.csv", csv_text(rows, SCALING_COLUMNS))
    atomic_write(out / "stages.csv", csv_text(stages, STAGE_COLUMNS))
    machine.write_meta(out, meta)
    return out


