"""``report.md`` and the README block, generated from the data files alone (:mod:`.store`).

Runtimes are summarised per table row by the shifted geometric mean (shift
``SHIFT_US``) of the per-case median solve time per frame, normalised by the best
row of the profile, as qpbenchmark does; residuals by percentiles, never means
(a mean of values spanning ten decades tells nothing). Success counts frames the
solver claimed *and* every check passed; "claimed ✗" counts frames a solver
reported solved that failed a check.
"""

from __future__ import annotations

import re
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from ..backends import known_backends
from ..io.files import atomic_write
from . import machine
from .files import PROFILE_ORDER, profiles_in, update_readme
from .store import Store

SHIFT_US = 10.0
PERCENTILES = (50, 99, 100)
README_START = "<!-- mskqp-bench:start -->"
README_END = "<!-- mskqp-bench:end -->"
README_PROFILE = "high"


def shifted_geometric_mean(values: list[float], shift: float = SHIFT_US) -> float:
    v = np.asarray(values, dtype=float)
    return float(np.exp(np.mean(np.log(v + shift))) - shift)


def _group(rows: list[dict[str, Any]]) -> dict[tuple[str, str, str], list[dict[str, Any]]]:
    out: dict[tuple[str, str, str], list[dict[str, Any]]] = defaultdict(list)
    for r in rows:
        out[(r["solver"], r["path"], r["form"])].append(r)
    return dict(sorted(out.items()))


def _e(v: float) -> str:
    return "–" if np.isnan(v) else "inf" if np.isinf(v) else f"{v:.1e}"


def _us(v: float) -> str:
    return f"{v:,.0f}" if v >= 100 else f"{v:.1f}"


def _success(rows: list[dict[str, Any]]) -> tuple[int, int]:
    total = int(sum(r["frames"] for r in rows))
    return total - int(sum(r["failed_frames"] for r in rows)), total


def _pct(ok: int, total: int) -> str:
    return f"{100 * ok / total:.1f} % ({ok}/{total})" if total else "–"


def _ranges(frames: list[int], limit: int = 12) -> str:
    spans: list[list[int]] = []
    for f in sorted(frames):
        if spans and f == spans[-1][1] + 1:
            spans[-1][1] = f
        else:
            spans.append([f, f])
    text = [f"{a}" if a == b else f"{a}-{b}" for a, b in spans[:limit]]
    more = f", … ({len(spans) - limit} more spans)" if len(spans) > limit else ""
    return ", ".join(text) + more


def _iterations(rows: list[dict[str, Any]]) -> str:
    known = [r["median_iterations"] for r in rows if r["median_iterations"] >= 0]
    return f"{np.median(known):.0f}" if known else "–"  # qpsolvers hides some counts


def main_table(rows: list[dict[str, Any]]) -> list[str]:
    """One profile's table: success, claimed-but-failed, runtime (SGM ×best), accuracy."""
    groups = _group(rows)
    sgm = {k: shifted_geometric_mean([r["median_solve_us"] for r in g]) for k, g in groups.items()}
    best = min(sgm.values())
    out = ["| solver | path | form | success | claimed ✗ | cases at 100 % | runtime (SGM, ×best) "
           "| median µs/frame | p95 µs/frame | max activation error | median iterations |",
           "|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for (solver, path, form), g in groups.items():
        ok, total = _success(g)
        full = sum(r["failed_frames"] == 0 for r in g)
        out.append(
            f"| {solver} | {path} | {form} | {_pct(ok, total)} | "
            f"{int(sum(r['claimed_but_failed'] for r in g))} | {full}/{len(g)} | "
            f"{sgm[(solver, path, form)] / best:.2f} | "
            f"{_us(float(np.median([r['median_solve_us'] for r in g])))} | "
            f"{_us(float(np.max([r['p95_solve_us'] for r in g])))} | "
            f"{_e(max(r['max_activation_error'] for r in g))} | "
            f"{_iterations(g)} |")
    return out


def accuracy_table(store: Store, rows: list[dict[str, Any]]) -> list[str]:
    metrics = ("primal_residual", "dual_residual", "duality_gap", "activation_error")
    head = " | ".join(m.replace("_", " ") for m in metrics)
    out = [f"| solver | path | form | {head} |", "|---|---|---|" + "---:|" * len(metrics)]
    for (solver, path, form), g in _group(rows).items():
        frames = [f for r in g for f in store.frames(r)]
        cells = []
        for m in metrics:
            v = np.array([f[m] for f in frames], dtype=float)
            # "higher": no interpolation, which would turn inf - inf into nan
            cells.append(" · ".join(_e(float(np.percentile(v[~np.isnan(v)], p, method="higher")))
                                    for p in PERCENTILES)
                         if v.size and not np.all(np.isnan(v)) else "–")
        out.append(f"| {solver} | {path} | {form} | " + " | ".join(cells) + " |")
    return out


def native_vs_qpsolvers(rows: list[dict[str, Any]]) -> list[str]:
    """Median µs per frame of both paths of each backend, measured in the same run."""
    by: dict[tuple[str, str, str], dict[str, list[float]]] = defaultdict(lambda: defaultdict(list))
    for r in rows:
        by[(r["solver"], r["profile"], r["form"])][r["path"]].append(r["median_solve_us"])
    out = ["| solver | profile | form | native µs/frame | qpsolvers µs/frame | speed-up |",
           "|---|---|---|---:|---:|---:|"]
    order = {p: i for i, p in enumerate(PROFILE_ORDER)}
    for (solver, profile, form), paths in sorted(by.items(),
                                                 key=lambda i: (i[0][0], order.get(i[0][1], 9),
                                                                i[0][2])):
        if "native" in paths and "qpsolvers" in paths:
            n, q = float(np.median(paths["native"])), float(np.median(paths["qpsolvers"]))
            out.append(f"| {solver} | {profile} | {form} | {_us(n)} | {_us(q)} | {q / n:.1f}× |")
    return out


def failures(store: Store, rows: list[dict[str, Any]]) -> list[str]:
    out = []
    for r in rows:
        if not r["failed_frames"]:
            continue
        checks: dict[str, list[int]] = defaultdict(list)
        for f in store.frames(r):
            if not f["success"]:
                for reason in f["failures"].split("; "):
                    check = re.sub(r"\s+[\d.e+-]+(\s\S+)?\s>.*$", "", reason)
                    checks[check].append(int(f["frame"]))
        detail = "; ".join(f"{name} ({len(fr)} frames: {_ranges(fr)})"
                           for name, fr in sorted(checks.items(), key=lambda i: -len(i[1])))
        out.append(f"- {r['case']} {r['solver']}/{r['path']}:{r['profile']} {r['form']}: "
                   f"{int(r['failed_frames'])} of {int(r['frames'])} frames failed "
                   f"({int(r['claimed_but_failed'])} claimed success). {detail}")
    return out or ["No frame failed."]


def profile_table(rows: list[dict[str, Any]]) -> list[str]:
    used = sorted({r["solver"] for r in rows})
    out = ["| solver | profile | judged at | options |", "|---|---|---:|---|"]
    for name in used:
        for p in known_backends()[name].profiles.values():
            opts = ", ".join(f"{k} = {v}" for k, v in p.options.items()) or "(solver defaults)"
            out.append(f"| {name} | {p.name} | {p.tolerance:g} | {opts} |")
    return out


def build_report(store: Store) -> str:
    rows = store.rows()
    sessions = store.sessions()
    meta = sessions[-1] if sessions else machine.describe()
    cases = sorted({r["case"] for r in rows})
    lines = ["# mskqp solver comparison", "",
             f"Measured on {machine.summary_line(meta)}; {len(rows)} runs over "
             f"{len(cases)} cases ({', '.join(cases)}). Times are per frame, the backend call "
             "only (kinematics and QP assembly excluded); medians over repeats.", ""]
    machines = {machine.summary_line(s).rsplit(" (", 1)[0] for s in sessions}
    if len(machines) > 1:
        lines += [f"Rows come from {len(sessions)} sessions on different machines: "
                  + "; ".join(sorted(machines)), ""]
    lines += ["## Packages", "", "| package | version |", "|---|---|"]
    lines += [f"| {k} | {v} |" for k, v in meta["versions"].items()] + [""]
    lines += [
        "## How frames are judged", "",
        "A frame succeeds only if the solver reports success **and** every check passes at the "
        "profile's tolerance: EOM residual, the QP's primal residual, bound violation, max |λ*|, "
        "dual residual and duality gap (recomputed from the returned primal and dual vectors), "
        "and the activation error against the exact optimum of the reduced QP (active-set KKT "
        "solve). The reference's own error is bounded a posteriori per frame (see "
        "docs/solver-comparison.md):", "",
        "| case | frames | max error bound | median error bound |", "|---|---:|---:|---:|"]
    for case, ref in sorted(store.references().items()):
        lines.append(f"| {case} | {int(ref['frames'])} | {_e(ref['max_error_bound'])} | "
                     f"{_e(ref['median_error_bound'])} |")
    lines += ["", "## Profiles", ""] + profile_table(rows) + [""]
    objectives = objectives_in(rows)
    for objective in objectives:
        named = f", objective `{objective}`" if objectives != ["stress"] else ""
        for profile in profiles_in([r for r in rows if r["objective"] == objective]):
            sub = [r for r in rows if r["profile"] == profile and r["objective"] == objective]
            tol = sorted({r["tolerance"] for r in sub})
            lines += [f"## Profile `{profile}`{named} (judged at "
                      f"{', '.join(f'{t:g}' for t in tol)})", ""]
            lines += main_table(sub) + ["", "Residual percentiles over every frame "
                                            "(p50 · p99 · max):", ""]
            lines += accuracy_table(store, sub) + [""]
    lines += ["## Native path vs qpsolvers path", "",
              "Median over cases of the median µs per frame, both paths in the same run.", ""]
    lines += native_vs_qpsolvers(rows) + ["", "## Failed frames", ""] + failures(store, rows)
    lines += ["", "Plots: `time_per_frame.png`, `error_vs_time.png`.", ""]
    return "\n".join(lines)


def objectives_in(rows: list[dict[str, Any]]) -> list[str]:
    """The objectives of ``rows``, ``stress`` (mskqp's default) first."""
    names = {r["objective"] for r in rows}
    return (["stress"] if "stress" in names else []) + sorted(names - {"stress"})


def readme_block(store: Store, profile: str = README_PROFILE) -> str:
    """The README's results table: success and median µs per frame at one profile, of
    the default objective."""
    rows = [r for r in store.rows() if r["profile"] == profile and r["objective"] == "stress"]
    sessions = store.sessions()
    forms = sorted({r["form"] for r in rows})
    cases = sorted({r["case"] for r in rows})
    head = " | ".join(f"{f}: success | {f}: median µs/frame" for f in forms)
    out = [README_START,
           f"Profile `{profile}`, cases {', '.join(cases)}; measured on "
           f"{machine.summary_line(sessions[-1]) if sessions else 'unknown machine'}. "
           "Generated by `mskqp bench report DIR --readme README.md` from `DIR/results.csv`.", "",
           f"| solver | path | {head} |", "|---|---|" + "---:|---:|" * len(forms)]
    by: dict[tuple[str, str], dict[str, list[dict[str, Any]]]] = defaultdict(
        lambda: defaultdict(list))
    for r in rows:
        by[(r["solver"], r["path"])][r["form"]].append(r)
    for (solver, path), per in sorted(by.items()):
        cells = []
        for f in forms:
            g = per.get(f, [])
            ok, total = _success(g)
            cells += [f"{100 * ok / total:.1f} %" if total else "–",
                      _us(float(np.median([r["median_solve_us"] for r in g]))) if g else "–"]
        out.append(f"| {solver} | {path} | " + " | ".join(cells) + " |")
    return "\n".join(out + [README_END])


def write_report(out: str | Path, readme: Path | None = None) -> Path:
    """Write ``report.md`` and the plots of a comparison folder; optionally the README block."""
    from .plots import error_vs_time, time_per_frame

    store = Store(out)
    if not store.rows():
        raise ValueError(f"{store.results_path}: no finished runs to report")
    atomic_write(store.out / "report.md", build_report(store))
    time_per_frame(store, store.out / "time_per_frame.png")
    error_vs_time(store, store.out / "error_vs_time.png")
    if readme is not None:
        update_readme(readme, readme_block(store), README_START, README_END)
    return store.out / "report.md"
