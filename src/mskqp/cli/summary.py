"""What ``mskqp run`` prints at the end: a short table per case, or one JSON document."""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..report.opensim import report_summary as summary

if TYPE_CHECKING:
    from ..pipeline.result import Result

# (label, FrameCheck field, unit) of the backends' own answers, after the EOM check (whose
# label depends on the form)
_BACKEND = (("|λ*|", "lambda_star_max", " N·m"), ("dual", "dual_residual", ""),
            ("gap", "duality_gap", ""), ("|a - a_opt|", "activation_error", ""))
# (label, summary.json "max" key, unit) of the reported answer
# (an OpenSim model's report has its moment balance and no multipliers)
_REPORTED = (("EOM residual", "eom_residual_N", " N"),
             ("moment balance", "moment_balance_Nm", " N·m"),
             ("|λ*|", "abs_lambda_star_Nm", " N·m"), ("bound violation", "bound_violation", ""))


def _g(v: float | None) -> str:
    return "n/a" if v is None or np.isnan(v) else f"{v:.1e}"


def _eom_label(form: str) -> tuple[str, str]:
    """What the EOM check measures in a form: the reduced form checks the moment balance of
    each muscle-driven angle (N·m), the full form every equation of motion (N; N·m rows)."""
    return ("moment balance", " N·m") if form == "reduced" else ("EOM residual", " N")


def case_table(result: "Result", folder: Path) -> str:
    """Frames, failed frames, time, peak activation per MTU and the largest residuals."""
    s = summary(result)
    total = sum(result.timings.values())
    lines = [f"{result.case.name}: {s['frames']} frames, {len(s['failed_frames'])} failed, "
             f"{total:.2f} s -> {folder}"]
    width = max([4, *map(len, result.mtu_names)])
    lines.append(f"  {'MTU':<{width}}  peak a  at t [s]")
    for i, name in enumerate(result.mtu_names):
        a = result.a[:, i]
        if np.all(np.isnan(a)):
            lines.append(f"  {name:<{width}}     nan")
            continue
        k = int(np.nanargmax(a))
        lines.append(f"  {name:<{width}}  {a[k]:6.4f}  {result.t[k]:8.2f}")
    eom, eom_unit = _eom_label(result.form)
    lines.append("  largest, backend answers (optimization.txt): " + ", ".join(
        f"{label} {_g(result.max_metric(key))}{unit}"
        for label, key, unit in (((eom, "eom_residual", eom_unit),) + _BACKEND)))
    lines.append("  largest, reported answer (summary.json max): " + ", ".join(
        f"{label} {_g(s['max'][key])}{unit}" for label, key, unit in _REPORTED
        if key in s["max"]))
    return "\n".join(lines)


def json_document(done: list[tuple["Result", Path]]) -> str:
    """Every case's summary (as in summary.json) with its output folder, as one JSON list."""
    docs: list[dict[str, Any]] = [{**summary(r), "timing_s": r.timings, "folder": str(folder)}
                                  for r, folder in done]
    return json.dumps(docs, indent=2)
