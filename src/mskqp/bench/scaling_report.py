"""``report.md``, plots and README block of ``mskqp bench scaling``, from its data files.

Linearity in frames is judged by the slope of log(total time) against log(frames), fitted
by least squares over the measured points of the ``frames`` series: 1 is linear.
"""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from ..io.files import atomic_write
from . import machine
from .files import TARGET, TARGET_US, read_scaling, update_readme

README_START = "<!-- mskqp-scaling:start -->"
README_END = "<!-- mskqp-scaling:end -->"
LINEAR = (0.9, 1.1)  # slopes counted as linear cost in frames
PROFILE_LINES = 22  # lines of the profile summary shown in the report


def _measured(rows: list[dict[str, Any]], series: str) -> list[dict[str, Any]]:
    return [r for r in rows if r["series"] == series and r["status"] == "measured"]


def frames_slope(rows: list[dict[str, Any]]) -> float:
    """Least-squares slope of log(median s) against log(frames); NaN below two points."""
    pts = _measured(rows, "frames")
    if len(pts) < 2:
        return float("nan")
    x = np.log([r["frames"] for r in pts])
    y = np.log([r["median_s"] for r in pts])
    return float(np.polyfit(x, y, 1)[0])


def _target_row(rows: list[dict[str, Any]]) -> dict[str, Any] | None:
    hit = [r for r in rows if r["series"] == "size" and (r["bodies"], r["per_joint"]) == TARGET]
    return hit[0] if hit else None


def verdicts(rows: list[dict[str, Any]]) -> list[str]:
    out = []
    t = _target_row(rows)
    if t is None:
        out.append(f"Target point ({TARGET[0]} bodies, {TARGET[0] * TARGET[1]} MTUs) "
                   "not in the grid.")
    else:
        what = (f"Target ({TARGET[0]} bodies, {t['mtus']:.0f} MTUs ≤ {TARGET_US:.0f} µs "
                "per frame)")
        if t["status"] != "measured":
            out.append(f"{what}: **not measured** ({t['status']}).")
        else:
            ok = t["us_per_frame"] <= TARGET_US and t["certified_frames"] == t["frames"]
            out.append(f"{what}: **{t['us_per_frame']:,.0f} µs per frame, "
                       f"{'met' if ok else 'not met'}** ({_certified(t)} frames certified).")
    slope = frames_slope(rows)
    if np.isfinite(slope):
        linear = LINEAR[0] <= slope <= LINEAR[1]
        out.append(f"Cost in frames: total time ∝ frames^**{slope:.2f}** "
                   f"({'linear' if linear else 'not linear'}; "
                   f"{LINEAR[0]}–{LINEAR[1]} counted as linear).")
    return out


def _cell(r: dict[str, Any], key: str, fmt: str) -> str:
    return "–" if r["status"] != "measured" else format(r[key], fmt)


def _certified(r: dict[str, Any]) -> str:
    return "–" if r["status"] != "measured" else f"{r['certified_frames']:.0f}/{r['frames']:.0f}"


def _note(r: dict[str, Any]) -> str:
    return "" if r["status"] == "measured" else r["status"]


def size_table(rows: list[dict[str, Any]], stages: list[dict[str, Any]]) -> list[str]:
    by = defaultdict(dict)
    for s in stages:
        by[s["spec"]][s["stage"]] = s["seconds"]
    names = list(dict.fromkeys(s["stage"] for s in stages))
    lines = ["| bodies | MTUs/joint | MTUs | coordinates | frames | µs/frame | certified | "
             "peak MiB | " + " | ".join(f"{n} %" for n in names) + " | note |",
             "|---:|---:|---:|---:|---:|---:|---:|---:|" + "---:|" * len(names) + "---|"]
    for r in [r for r in rows if r["series"] == "size"]:
        share = [("–" if r["status"] != "measured" or n not in by[r["spec"]]
                  else f"{100 * by[r['spec']][n] / r['median_s']:.0f}") for n in names]
        lines.append(f"| {r['bodies']:.0f} | {r['per_joint']:.0f} | {r['mtus']:.0f} | "
                     f"{_cell(r, 'coordinates', '.0f')} | {r['frames']:.0f} | "
                     f"{_cell(r, 'us_per_frame', ',.0f')} | {_certified(r)} | "
                     f"{_cell(r, 'peak_mib', ',.1f')} | " + " | ".join(share) + f" | {_note(r)} |")
    return lines


def frames_table(rows: list[dict[str, Any]]) -> list[str]:
    lines = ["| frames | total s | µs/frame | certified | peak MiB | note |",
             "|---:|---:|---:|---:|---:|---|"]
    for r in [r for r in rows if r["series"] == "frames"]:
        lines.append(f"| {r['frames']:,.0f} | {_cell(r, 'median_s', '.3f')} | "
                     f"{_cell(r, 'us_per_frame', ',.0f')} | {_certified(r)} | "
                     f"{_cell(r, 'peak_mib', ',.1f')} | {_note(r)} |")
    return lines


def _profile_head(text: str) -> list[str]:
    if not text:
        return ["No profile in this run (`--profile`)."]
    head = text.splitlines()
    start = next((i for i, line in enumerate(head) if "ncalls" in line), 0)
    return [head[0], "", "```", *head[start:start + PROFILE_LINES], "```",
            "", "Full summary (own time, then cumulative): `profile.txt`."]


def build_report(rows, stages, meta, prof) -> str:
    frames_spec = next((r["spec"] for r in rows if r["series"] == "frames"), "")
    lines = ["# How mskqp's cost scales", "",
             f"Measured on {machine.run_line(meta)} (fewer once a point used its "
             f"{meta['budget_s']:g} s budget). Command: `{meta['command']}`.", ""]
    lines += [f"- {v}" for v in verdicts(rows)] + [""]
    lines += ["## Model size", "",
              "Generated chains (`chain:bodies=N,mtus=K`, K MTUs per joint), `mskqp.solve` with "
              "default settings; µs per frame = median wall time of the whole solve / frames. "
              "Stage columns: share of the solve's wall time each `Result.timings` stage took.", ""]
    lines += size_table(rows, stages) + ["", "![size](scaling_size.png)", ""]
    lines += ["## Number of frames", "",
              f"`{frames_spec.rsplit(',frames=', 1)[0]}` over longer windows at the same rate.", ""]
    lines += frames_table(rows) + ["", "![frames](scaling_frames.png)", ""]
    lines += ["## Where the time goes", ""] + _profile_head(prof) + [""]
    return "\n".join(lines)


def plot(rows: list[dict[str, Any]], out: Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import FuncFormatter, NullFormatter

    def loglog(ax) -> None:
        ax.set_xscale("log")
        ax.set_yscale("log")
        for axis in (ax.xaxis, ax.yaxis):  # plain numbers, no crowded minor labels
            axis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
            axis.set_minor_formatter(NullFormatter())
        ax.grid(True, which="both", alpha=0.3)

    def save(fig, title: str, path: Path) -> Path:
        fig.suptitle(title)
        fig.tight_layout()
        fig.savefig(path, dpi=110)
        plt.close(fig)
        return path

    paths = []
    size = _measured(rows, "size")
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.2))
    for k in sorted({r["per_joint"] for r in size}):
        pts = sorted((r for r in size if r["per_joint"] == k), key=lambda r: r["bodies"])
        label = f"{k:.0f} MTUs per joint"
        us, mtus = [r["us_per_frame"] for r in pts], [r["mtus"] for r in pts]
        axes[0].plot([r["bodies"] for r in pts], us, "o-", label=label)
        axes[1].plot(mtus, us, "o-", label=label)
        axes[2].plot(mtus, [r["peak_mib"] for r in pts], "o-", label=label)
    for ax, x in zip(axes, ("bodies N", "MTUs", "MTUs")):
        loglog(ax)
        ax.set_xlabel(x)
    for ax in axes[:2]:
        ax.axhline(TARGET_US, color="k", ls=":", lw=1)
        ax.set_ylabel("µs per frame")
    axes[0].plot([TARGET[0]], [TARGET_US], "k*", ms=12, label="target: 20 bodies, 200 MTUs, 1 ms")
    if size:
        axes[0].set_xticks(sorted({r["bodies"] for r in size} | {TARGET[0]}))
    axes[1].plot([TARGET[0] * TARGET[1]], [TARGET_US], "k*", ms=12)
    axes[2].set_ylabel("peak traced memory, MiB")
    axes[0].legend(fontsize=8)
    paths.append(save(fig, "mskqp.solve against model size", out / "scaling_size.png"))

    long = sorted(_measured(rows, "frames"), key=lambda r: r["frames"])
    fig, axes = plt.subplots(1, 2, figsize=(10, 4.2))
    if long:
        f = np.array([r["frames"] for r in long])
        axes[0].plot(f, [r["median_s"] for r in long], "o", label="measured")
        slope = frames_slope(rows)
        if np.isfinite(slope):
            c = np.polyfit(np.log(f), np.log([r["median_s"] for r in long]), 1)
            axes[0].plot(f, np.exp(np.polyval(c, np.log(f))), "-", label=f"fit: slope {slope:.2f}")
        axes[1].plot(f, [r["peak_mib"] for r in long], "o-")
        axes[0].legend(fontsize=8)
    for ax, y in zip(axes, ("total seconds", "peak traced memory, MiB")):
        loglog(ax)
        ax.set_xlabel("frames")
        ax.set_ylabel(y)
    paths.append(save(fig, "mskqp.solve against the number of frames", out / "scaling_frames.png"))
    return paths


def hot_spots(prof: str, count: int = 3) -> str:
    """The ``count`` functions with most own time in a profile summary, as one line."""
    lines = prof.splitlines()
    start = next((i for i, line in enumerate(lines) if "ncalls" in line), None)
    if start is None:
        return ""
    spots = [line.split(None, 5) for line in lines[start + 1:start + 1 + count]]
    return ", ".join(f"{parts[5]} {1e3 * float(parts[1]):.0f} ms"
                     for parts in spots if len(parts) == 6)


def readme_block(rows, meta, prof) -> str:
    size = [r for r in rows if r["series"] == "size"]
    where = []
    if prof:
        head = prof.splitlines()[0].split(": ", 1)
        where = [f"- Where the time goes ({head[0].removeprefix('cProfile of ')}): "
                 f"{head[1] if len(head) > 1 else ''}; most own time: {hot_spots(prof)}."]
    head = ["| bodies | MTUs | µs/frame | peak MiB |", "|---:|---:|---:|---:|"]
    body = [f"| {r['bodies']:.0f} | {r['mtus']:.0f} | {_cell(r, 'us_per_frame', ',.0f')} | "
            f"{_cell(r, 'peak_mib', ',.1f')} |" for r in size]
    return "\n".join([README_START, f"Measured on {machine.run_line(meta)}. Generated by "
                      "`mskqp bench scaling … --readme README.md` (or `mskqp bench report DIR "
                      "--readme README.md`) from `DIR/scaling.csv`.", ""]
                     + [f"- {v}" for v in verdicts(rows)] + where + [""] + head + body
                     + [README_END])


def write_scaling_report(out: str | Path, readme: Path | None = None) -> Path:
    out = Path(out)
    rows, stages, meta, prof = read_scaling(out)
    plot(rows, out)
    atomic_write(out / "report.md", build_report(rows, stages, meta, prof))
    if readme is not None:
        update_readme(readme, readme_block(rows, meta, prof), README_START, README_END)
    return out / "report.md"
