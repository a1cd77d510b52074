"""The comparison's two figures, drawn from the data files (matplotlib, no display)."""

from __future__ import annotations

from pathlib import Path


from .files import profiles_in
from .store import Store

ERROR_FLOOR = 1e-17  # activation errors of exactly 0 drawn here on the log axis


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _pick(values: set[str], preferred: str) -> str:
    return preferred if preferred in values else sorted(values)[0]


def _colors(plt, rows: list[dict]) -> dict[str, tuple]:
    """One colour per backend, the same in both figures."""
    return {s: plt.get_cmap("tab10")(i % 10)
            for i, s in enumerate(sorted({r["solver"] for r in rows}))}


def time_per_frame(store: Store, path: Path, profile: str = "high", form: str = "full") -> None:
    """Solve time of every frame, one panel per case, one line per solver and path."""
    plt = _pyplot()
    rows = store.rows()
    profile = _pick({r["profile"] for r in rows}, profile)
    form = _pick({r["form"] for r in rows if r["profile"] == profile}, form)
    rows = [r for r in rows if r["profile"] == profile and r["form"] == form]
    cases = sorted({r["case"] for r in rows})
    colors = _colors(plt, rows)
    cols = min(3, len(cases))
    nrows = -(-len(cases) // cols)
    fig, axes = plt.subplots(nrows, cols, figsize=(5 * cols, 3.6 * nrows), squeeze=False,
                             sharey=True)
    for ax, case in zip(axes.flat, cases):
        for r in sorted((r for r in rows if r["case"] == case),
                        key=lambda r: (r["solver"], r["path"])):
            frames = store.frames(r)
            ax.semilogy([f["frame"] for f in frames], [f["solve_us"] for f in frames],
                        lw=0.9, ls="-" if r["path"] == "native" else "--",
                        color=colors[r["solver"]], label=f"{r['solver']}/{r['path']}")
        ax.set_title(case)
        ax.set_xlabel("frame")
        ax.grid(True, which="both", alpha=0.3)
    for ax in axes[:, 0]:
        ax.set_ylabel("solve time per frame (µs)")
    for ax in list(axes.flat)[len(cases):]:
        ax.axis("off")
    handles, labels = axes.flat[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=min(6, len(labels)), fontsize=8)
    fig.suptitle(f"Solve time per frame, profile {profile}, {form} form "
                 "(solid: native, dashed: qpsolvers)")
    fig.tight_layout(rect=(0, 0.08, 1, 0.96))
    fig.savefig(path, dpi=110)
    plt.close(fig)


def error_vs_time(store: Store, path: Path) -> None:
    """Max activation error against median time per frame, one point per run."""
    plt = _pyplot()
    rows = store.rows()
    profiles = profiles_in(rows)
    solvers = sorted({r["solver"] for r in rows})
    colors = _colors(plt, rows)
    markers = {("native", "full"): "o", ("native", "reduced"): "s",
               ("qpsolvers", "full"): "x", ("qpsolvers", "reduced"): "+"}
    cols = min(3, len(profiles))
    nrows = -(-len(profiles) // cols)
    fig, axes = plt.subplots(nrows, cols, figsize=(5 * cols, 4 * nrows), squeeze=False,
                             sharey=True)
    for ax in list(axes.flat)[len(profiles):]:
        ax.axis("off")
    for ax, profile in zip(axes.flat, profiles):
        for r in (r for r in rows if r["profile"] == profile):
            err = r["max_activation_error"]
            err = ERROR_FLOOR if err == 0 else min(err, 1e3)
            ax.loglog(r["median_solve_us"], err, markers[(r["path"], r["form"])],
                      color=colors[r["solver"]], ms=5, alpha=0.8)
        tol = sorted({r["tolerance"] for r in rows if r["profile"] == profile})
        for t in tol:
            ax.axhline(t, color="grey", lw=0.8, ls=":")
        ax.set_title(f"{profile} (tolerance {', '.join(f'{t:g}' for t in tol)})")
        ax.set_xlabel("median solve time per frame (µs)")
        ax.grid(True, which="both", alpha=0.3)
    for ax in axes[:, 0]:
        ax.set_ylabel("max activation error (inf drawn at 1e3)")
    handles = [plt.Line2D([], [], color=colors[s], marker="o", ls="", label=s) for s in solvers]
    handles += [plt.Line2D([], [], color="k", marker=m, ls="", label=f"{p}, {f}")
                for (p, f), m in markers.items()]
    fig.legend(handles=handles, loc="lower center", ncol=min(6, len(handles)), fontsize=8)
    fig.suptitle("Accuracy against speed: one point per case and run")
    fig.tight_layout(rect=(0, 0.1, 1, 0.96))
    fig.savefig(path, dpi=110)
    plt.close(fig)
