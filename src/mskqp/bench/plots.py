"""The comparison's two figures, drawn from the data files (matplotlib, no display).

Each backend has one colour in every figure (:func:`solver_colours`, fixed by the
shipped backend records, whatever a folder holds). Timings are drawn only for what the
judging certified: frames that failed are left out of the time-per-frame lines, a run
with failed frames is drawn hollow in the accuracy figure, and a run without a single
certified frame is no timing at all: it is listed, in its panel, as failed.
"""

from __future__ import annotations

import textwrap
from pathlib import Path
from typing import Any

import numpy as np

from ..backends import known_backends
from .files import profiles_in
from .store import Store

ERROR_FLOOR = 1e-17  # activation errors of exactly 0 drawn here on the log axis
ERROR_CEILING = 1e3  # inf and larger errors drawn here
PATH_STYLES = {"native": "-", "qpsolvers": "--"}
MARKERS = {("native", "full"): "o", ("native", "reduced"): "s",
           ("qpsolvers", "full"): "^", ("qpsolvers", "reduced"): "D"}
FORM_ORDER = ("full", "reduced")


def _figure(**kwargs: Any):
    from matplotlib.figure import Figure

    return Figure(layout="constrained", **kwargs)


def solver_colours() -> dict[str, tuple]:
    """One colour per shipped backend, the same in every figure and every folder."""
    from matplotlib import colormaps

    cmap = colormaps["tab10"]
    return {name: cmap(i % cmap.N) for i, name in enumerate(sorted(known_backends()))}


def _decades(ax, axis: str, values: list[float]) -> None:
    """Log axis limits on whole decades around ``values``, labels on decades only: a
    range inside one decade would otherwise label its minor ticks, which overlap."""
    from matplotlib.ticker import LogLocator, NullFormatter

    v = np.asarray([x for x in values if np.isfinite(x) and x > 0], dtype=float)
    if not v.size:
        return
    # a margin, so that markers on a decade (errors of 0 drawn at the floor) are not cut
    lo = np.floor(np.log10(v.min()) - 0.15)
    hi = max(np.ceil(np.log10(v.max()) + 0.15), lo + 1)
    getattr(ax, f"set_{axis}lim")(10.0 ** lo, 10.0 ** hi)
    target = ax.xaxis if axis == "x" else ax.yaxis
    target.set_major_locator(LogLocator(base=10.0, numticks=6))
    target.set_minor_formatter(NullFormatter())


def _title(ax, title: str, failed: list[str]) -> None:
    """A panel's title; with the runs that certified no frame (they have no timing to
    show) listed under it, grouped, wrapped to the panel's width."""
    if failed:
        groups: dict[str, list[str]] = {}
        for run, case in failed:
            groups.setdefault(run, []).append(case)
        text = "; ".join(f"{run} ({', '.join(c for c in cases if c)})" if any(cases) else run
                         for run, cases in groups.items())
        width = max(int(ax.get_position().width * ax.figure.get_figwidth() * 12), 20)
        title += "\n" + "\n".join(textwrap.wrap(f"no frame certified, not drawn: {text}",
                                                 width))
    ax.set_title(title, fontsize=9)


def _legend(fig, handles: list) -> None:
    """The figure's legend below the panels, in as many columns as its width holds."""
    columns = max(1, min(len(handles), int(fig.get_figwidth() / 1.75)))
    fig.legend(handles=handles, loc="outside lower center", ncol=columns, fontsize=8,
               frameon=False)


def _order(rows: list[dict]) -> list[dict]:
    return sorted(rows, key=lambda r: (r["solver"], r["path"]))


def time_per_frame_figure(store: Store, profile: str = "high"):
    """Solve time of every certified frame at one profile: a row of panels per form, a
    column per case, one line per solver and path."""
    from matplotlib.lines import Line2D

    rows = store.rows()
    profile = profile if profile in {r["profile"] for r in rows} else profiles_in(rows)[0]
    rows = [r for r in rows if r["profile"] == profile]
    forms = [f for f in FORM_ORDER if f in {r["form"] for r in rows}]
    cases = sorted({r["case"] for r in rows})
    colours = solver_colours()
    fig = _figure(figsize=(3.6 * len(cases) + 0.8, 3.2 * len(forms) + 1.4))
    axes = fig.subplots(len(forms), len(cases), squeeze=False, sharex=True, sharey=True)
    times: list[float] = []
    drawn: dict[tuple[str, str], None] = {}
    for i, form in enumerate(forms):
        for j, case in enumerate(cases):
            ax, failed = axes[i, j], []
            for r in _order([r for r in rows if r["case"] == case and r["form"] == form]):
                label = f"{r['solver']}/{r['path']}"
                frames = store.frames(r)
                ok = np.array([bool(f["success"]) for f in frames])
                if not ok.any():
                    failed.append((label, ""))
                    continue
                us = np.array([f["solve_us"] for f in frames], dtype=float)
                times += list(us[ok])
                ax.semilogy([f["frame"] for f in frames], np.where(ok, us, np.nan), lw=0.9,
                            ls=PATH_STYLES.get(r["path"], ":"), color=colours[r["solver"]],
                            label=label)
                drawn[(r["solver"], r["path"])] = None
            _title(ax, f"{case}, {form} form", failed)
            ax.grid(True, which="both", alpha=0.3)
            if i == len(forms) - 1:
                ax.set_xlabel("frame")
            if j == 0:
                ax.set_ylabel("solve time per frame (µs)")
    _decades(axes[0, 0], "y", times)
    handles = [Line2D([], [], color=colours[s], ls=PATH_STYLES.get(p, ":"), label=f"{s}/{p}")
               for s, p in sorted(drawn)]
    if handles:
        _legend(fig, handles)
    fig.suptitle(f"Solve time per frame, profile {profile}: certified frames only (frames "
                 "that failed the judging are gaps)", fontsize=11)
    return fig


def error_vs_time_figure(store: Store):
    """Max activation error against median time per frame, one point per run and a panel
    per profile; hollow: the run has failed frames."""
    from matplotlib.lines import Line2D

    rows = store.rows()
    profiles = profiles_in(rows)
    colours = solver_colours()
    cols = min(3, len(profiles))
    nrows = -(-len(profiles) // cols)
    fig = _figure(figsize=(4.6 * cols + 0.6, 3.8 * nrows + 1.6))
    axes = fig.subplots(nrows, cols, squeeze=False, sharey=True)
    for ax in list(axes.flat)[len(profiles):]:
        ax.set_axis_off()
    errors: list[float] = []
    solvers: dict[str, None] = {}
    for ax, profile in zip(axes.flat, profiles):
        sub = [r for r in rows if r["profile"] == profile]
        failed, times = [], []
        for r in _order(sub):
            if r["failed_frames"] >= r["frames"]:
                failed.append((f"{r['solver']}/{r['path']} {r['form']}", r["case"]))
                continue
            err = r["max_activation_error"]
            err = ERROR_FLOOR if err == 0 else min(err, ERROR_CEILING)
            colour = colours[r["solver"]]
            ax.loglog(r["median_solve_us"], err, MARKERS.get((r["path"], r["form"]), "*"),
                      color=colour, mfc=colour if r["failed_frames"] == 0 else "none",
                      ms=6, alpha=0.85, label=f"{r['case']} {r['solver']}/{r['path']} {r['form']}")
            times.append(r["median_solve_us"])
            errors.append(err)
            solvers[r["solver"]] = None
        tol = sorted({r["tolerance"] for r in sub})
        for t in tol:
            ax.axhline(t, color="grey", lw=0.8, ls=":")
        _decades(ax, "x", times)
        _title(ax, f"{profile} (tolerance {', '.join(f'{t:g}' for t in tol)})", failed)
        ax.set_xlabel("median solve time per frame (µs)")
        ax.grid(True, which="both", alpha=0.3)
    for ax in axes[:, 0]:
        ax.set_ylabel(f"max activation error (inf at {ERROR_CEILING:g})")
    _decades(axes[0, 0], "y", errors)
    handles = [Line2D([], [], color=colours[s], marker="o", ls="", label=s)
               for s in sorted(solvers)]
    handles += [Line2D([], [], color="k", marker=m, ls="", label=f"{p}, {f}")
                for (p, f), m in MARKERS.items()]
    handles += [Line2D([], [], color="k", marker="o", mfc="none", ls="",
                       label="hollow: some frames failed")]
    _legend(fig, handles)
    fig.suptitle("Accuracy against speed: one point per case and run (dotted: the profile's "
                 "tolerance)", fontsize=11)
    return fig


def time_per_frame(store: Store, path: Path, profile: str = "high") -> None:
    """Write :func:`time_per_frame_figure` to ``path``."""
    time_per_frame_figure(store, profile).savefig(path, dpi=110)


def error_vs_time(store: Store, path: Path) -> None:
    """Write :func:`error_vs_time_figure` to ``path``."""
    error_vs_time_figure(store).savefig(path, dpi=110)
