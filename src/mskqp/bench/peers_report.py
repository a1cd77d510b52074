"""``report.md`` of ``mskqp bench peers`` and its README block, from the data files alone.

Totals: per repeat, the seconds of every case summed; the median (and range) over
repeats; frames per second = frames of all cases / that median. Per case: medians over
repeats. Ratios are mskqp's frames per second over the peer's, both from the same run.
"""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from ..io.files import atomic_write
from . import machine
from .files import read_peers, update_readme

README_START = "<!-- mskqp-peers:start -->"
README_END = "<!-- mskqp-peers:end -->"
TARGET = 200.0  # mskqp at least 200 times OpenSim's frames per second

# (label, peer, stages summed) of every row of the totals table
MEASURES = (
    ("mskqp.solve, case loaded, warm process", "mskqp", ("solve",)),
    ("mskqp.solve, loading the case included", "mskqp", ("load+solve",)),
    ("SLSQP, the benchmark's NLP per frame (optimization only)", "slsqp", ("optimize",)),
    ("OpenSim StaticOptimization, `tool.run()`", "opensim", ("run",)),
    ("OpenSim, model loading + setup + `tool.run()`", "opensim", ("load", "setup", "run")),
    ("mskqp.solve with the numba kernels (`mskqp.kernels`), case loaded, warm process", "mskqp",
     ("solve:numba",)),
)
# headline ratios: (label, mskqp measure, peer measure) as indices into MEASURES
RATIOS = (("mskqp / OpenSim (`tool.run()`)", 0, 3),
          ("mskqp / OpenSim, loading included on both sides", 1, 4),
          ("mskqp / SLSQP", 0, 2),
          ("mskqp with the numba kernels / OpenSim (`tool.run()`)", 5, 3))


def _per_repeat(times: list[dict[str, Any]], peer: str, stages: tuple[str, ...]
                ) -> dict[str, dict[int, float]]:
    """case -> repeat -> seconds of ``stages`` summed."""
    out: dict[str, dict[int, float]] = defaultdict(lambda: defaultdict(float))
    for r in times:
        if r["peer"] == peer and r["stage"] in stages:
            out[r["case"]][int(r["repeat"])] += r["seconds"]
    return out


def summary(times: list[dict[str, Any]]) -> dict[str, Any]:
    """Frames, per-case medians and repeat totals of every measure present in ``times``."""
    frames = {r["case"]: int(r["frames"]) for r in times}
    cases = list(dict.fromkeys(r["case"] for r in times))
    measures = []
    for label, peer, stages in MEASURES:
        per = _per_repeat(times, peer, stages)
        if not per:
            measures.append(None)
            continue
        repeats = sorted(set.intersection(*(set(v) for v in per.values())))
        totals = np.array([sum(per[c][k] for c in cases) for k in repeats])
        median = float(np.median(totals))
        measures.append({
            "label": label, "peer": peer, "seconds": median, "min": float(totals.min()),
            "max": float(totals.max()), "repeats": len(repeats),
            "fps": sum(frames.values()) / median,
            "cases": {c: float(np.median(list(per[c].values()))) for c in cases},
        })
    ratios = [(label, measures[a]["fps"] / measures[b]["fps"])
              for label, a, b in RATIOS if measures[a] and measures[b]]
    return {"cases": cases, "frames": frames, "measures": measures, "ratios": ratios}


def _s(v: float, ms: bool | None = None) -> str:
    """Seconds, or milliseconds below 0.1 s (``ms`` forces either, for a row's range)."""
    return f"{v * 1e3:.2f} ms" if (v < 0.1 if ms is None else ms) else f"{v:.3f}"


def _fps(v: float) -> str:
    return f"{v:,.0f}"


def _e(v: float) -> str:
    return "–" if not np.isfinite(v) else f"{v:.1e}"


def totals_table(s: dict[str, Any]) -> list[str]:
    base = s["measures"][0]
    lines = ["| measured | seconds, median (range) | frames/s | mskqp (warm) is × faster |",
             "|---|---:|---:|---:|"]
    for m in filter(None, s["measures"]):
        ratio = "–" if m is base else f"{base['fps'] / m['fps']:,.1f}"
        ms = m["seconds"] < 0.1
        spread = f"{_s(m['min'], ms)}–{_s(m['max'], ms)}"
        lines.append(f"| {m['label']} | {_s(m['seconds'], ms)} ({spread}) | {_fps(m['fps'])} | "
                     f"{ratio} |")
    return lines


def cases_table(s: dict[str, Any]) -> list[str]:
    by = {m["label"]: m for m in filter(None, s["measures"])}
    cols = [MEASURES[i][0] for i in (0, 2, 3)]
    heads = ["mskqp", "SLSQP", "OpenSim run"]
    present = [(c, h) for c, h in zip(cols, heads) if c in by]
    lines = ["| case | frames | " + " | ".join(f"{h} ms" for _, h in present)
             + " | mskqp frames/s | "
             + " | ".join(f"mskqp × faster than {h}" for _, h in present[1:]) + " |",
             "|---|---:|" + "---:|" * (2 * len(present))]
    for case in s["cases"]:
        sec = [by[c]["cases"][case] for c, _ in present]
        lines.append(f"| {case} | {s['frames'][case]} | "
                     + " | ".join(f"{x * 1e3:,.1f}" for x in sec)
                     + f" | {_fps(s['frames'][case] / sec[0])} | "
                     + " | ".join(f"{x / sec[0]:,.1f}" for x in sec[1:]) + " |")
    return lines


def accuracy_table(rows: list[dict[str, Any]]) -> list[str]:
    lines = ["| case | mskqp certified | SLSQP max \\|a − a*\\| | its bound √(2·ftol/μ) | "
             "SLSQP max f − f* ((N/cm²)²) | SLSQP max EOM residual | "
             "SLSQP iterations median / max | "
             "OpenSim frames | OpenSim max \\|Δl_MT\\| (m) |",
             "|---|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for r in rows:
        its = ("–" if not np.isfinite(r["slsqp_median_iterations"])
               else f"{r['slsqp_median_iterations']:.0f} / {r['slsqp_max_iterations']:.0f}")
        osim = r["opensim_frames"]
        osim_frames = "–" if not np.isfinite(osim) else f"{osim:.0f}"
        lines.append(
            f"| {r['case']} | {r['mskqp_certified_frames']:.0f}/{r['frames']:.0f} | "
            f"{_e(r['slsqp_max_activation_error'])} | {_e(r['slsqp_min_bound'])} | "
            f"{_e(r['slsqp_max_objective_excess'])} | {_e(r['slsqp_max_eom_residual'])} | {its} | "
            f"{osim_frames} | {_e(r['opensim_max_path_length_difference_m'])} |")
    return lines


def _target(s: dict[str, Any]) -> str:
    ratios = dict(s["ratios"])
    found = [(kernels, ratios[RATIOS[i][0]]) for kernels, i in (("numpy", 0), ("numba", 3))
             if RATIOS[i][0] in ratios]
    if not found:
        return "OpenSim was not measured: no ratio to the target."
    verdicts = "; ".join(f"{kernels} kernels **{r:,.1f}×, {'met' if r >= TARGET else 'not met'}**"
                         for kernels, r in found)
    return f"Target: mskqp ≥ {TARGET:.0f}× OpenSim's frames per second: {verdicts}."


def build_report(times, accuracy, meta) -> str:
    s = summary(times)
    total = sum(s["frames"].values())
    lines = ["# mskqp against its peers", "",
             f"Measured on {machine.run_line(meta)}. Command: `{meta['command']}`.", "",
             f"## Frames per second, all cases ({', '.join(s['cases'])}: {total} frames)", ""]
    lines += totals_table(s) + [""]
    lines += [f"- {label}: **{r:,.1f}×**" for label, r in s["ratios"]] + ["", _target(s), ""]
    if meta.get("opensim_skipped"):
        lines += [f"OpenSim skipped: {meta['opensim_skipped']}.", ""]
    lines += ["## Per case (medians)", ""] + cases_table(s) + [""]
    lines += ["## Accuracy", "",
              "mskqp: frames certified (activations to 1e-9 of the KKT-verified optimum). "
              "SLSQP: its activations against mskqp's; the bound is what its tolerance allows "
              "(`bench/nlp.py`); f − f* is its objective above mskqp's optimum (negative: "
              "it lies within its 1e-6 constraint tolerance). OpenSim: frames its "
              "StaticOptimization wrote, and its MTU path lengths against mskqp's (its curves "
              "and objective differ, so its activations are not compared).", ""]
    lines += accuracy_table(accuracy) + [""]
    lines += ["## How it was measured", "",
              "One process; every case solved once before timing (imports, caches); then, in "
              "each repeat, each peer takes every case in turn: `mskqp.solve(case)` (default "
              "settings, every frame certified), then `mskqp.solve` with `load_case` included; "
              "SLSQP over every frame from mskqp's frame data (its `minimize` calls only); "
              "OpenSim's model loading, `AnalyzeTool` setup and `tool.run()` (separately). "
              "Medians over repeats; the machine's two cores are shared with other work, so "
              "compare rows of one run.", ""]
    return "\n".join(lines)


def readme_block(times, meta) -> str:
    s = summary(times)
    head = (f"{sum(s['frames'].values())} frames ({', '.join(s['cases'])}); measured on "
            f"{machine.run_line(meta)}. Generated by `mskqp bench peers … --readme README.md` "
            "(or `mskqp bench report DIR --readme README.md`) from `DIR/times.csv`.")
    ratios = [f"- {label}: **{r:,.1f}×**" for label, r in s["ratios"]]
    return "\n".join([README_START, head, ""] + totals_table(s) + [""] + ratios
                     + ["", _target(s), README_END])


def write_peers_report(out: str | Path, readme: Path | None = None) -> Path:
    times, accuracy, meta = read_peers(out)
    path = Path(out) / "report.md"
    atomic_write(path, build_report(times, accuracy, meta))
    if readme is not None:
        update_readme(readme, readme_block(times, meta), README_START, README_END)
    return path
