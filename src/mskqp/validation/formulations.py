"""Cross-validation of the two multibody formulations on one case.

Both formulations describe the same mechanics, so every column of the data report
must agree between them to near machine precision, and so must the Lagrange
multipliers of the joints and drivers: both formulations write those equations
alike (:mod:`.kinematics.joints`), so a joint's point-coincidence multipliers are
its reaction force in N in global components, and its orientation and driver
multipliers are moments in N·m, in either formulation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..model import Case
from ..report.writer import mtu_tables
from ..pipeline.result import Result
from ..pipeline.prepare import DEFAULT_FORM
from ..pipeline.solve import solve

ACTIVATION_TOLERANCE = 1e-8  # -, activations
VALUE_TOLERANCE = 1e-9  # every other column and multiplier, in its own unit
MULTIPLIER_GROUPS = (  # (kind, unit) of a constraint -> row label
    (("joint", "N"), "joint reaction forces (global)"),
    (("joint", "N·m"), "joint reaction moments"),
    (("driver", "N·m"), "driver moments"),
)
VIOLATIONS = ("max phi", "max phi_dot", "max phi_ddot")  # |Φ|, |Φ_q q̇ + Φ_t|, |Φ_q q̈ - γ|


@dataclass(frozen=True)
class Difference:
    """The largest |difference| (over frames, and MTUs for MTU columns) of one quantity."""

    name: str
    unit: str
    max_abs: float
    tolerance: float
    multiplier: bool = False  # a group of Lagrange multipliers, not a report column

    @property
    def ok(self) -> bool:
        return self.max_abs <= self.tolerance  # False for nan


@dataclass(frozen=True)
class Comparison:
    """Two formulations' results of one case, compared quantity by quantity."""

    case: str
    formulations: tuple[str, str]
    differences: tuple[Difference, ...]
    violations: dict[str, np.ndarray]  # formulation -> (3,) max over frames of VIOLATIONS
    failed_frames: dict[str, int]

    @property
    def ok(self) -> bool:
        return all(d.ok for d in self.differences) and not any(self.failed_frames.values())

    @property
    def failing(self) -> list[Difference]:
        return [d for d in self.differences if not d.ok]


def _max_abs(x: np.ndarray, y: np.ndarray) -> float:
    d = np.abs(np.asarray(x) - np.asarray(y))
    return float("nan") if np.isnan(d).any() else float(d.max(initial=0.0))


def _report_columns(r: Result) -> dict[str, tuple[str, np.ndarray]]:
    """Every column of the data report but t, stacked over MTUs: name -> (unit, (F, k))."""
    names, tables = mtu_tables(r)
    out = {}
    for j, (name, unit) in enumerate(names[1:], start=1):
        per_mtu = "." not in name  # body CoM columns repeat in every MTU file
        data = np.column_stack([t[:, j] for t in tables]) if per_mtu else tables[0][:, [j]]
        out[name] = (unit, data)
    return out


def _multipliers(r: Result) -> dict[str, dict[str, np.ndarray]]:
    """Joint and driver multipliers grouped as in MULTIPLIER_GROUPS: label -> name -> (F,)."""
    groups: dict[str, dict[str, np.ndarray]] = {label: {} for _, label in MULTIPLIER_GROUPS}
    labels = dict(MULTIPLIER_GROUPS)
    for i, c in enumerate(r.problem.formulation.constraints):
        label = labels.get((c.kind, c.unit))
        if label:
            groups[label][c.name] = r.multipliers[:, i]
    return groups


def compare_results(a: Result, b: Result) -> Comparison:
    """Compare two results of the same case (normally from the two formulations)."""
    if a.case.name != b.case.name or a.mtu_names != b.mtu_names or len(a.t) != len(b.t):
        raise ValueError(f"results of different cases or motions: {a.case.name}, {b.case.name}")
    diffs = []
    ca, cb = _report_columns(a), _report_columns(b)
    for name, (unit, x) in ca.items():
        tol = ACTIVATION_TOLERANCE if name == "a" else VALUE_TOLERANCE
        diffs.append(Difference(name, unit, _max_abs(x, cb[name][1]), tol))
    ma, mb = _multipliers(a), _multipliers(b)
    for (_, unit), label in MULTIPLIER_GROUPS:
        if set(ma[label]) != set(mb[label]):
            raise ValueError(f"{label}: the formulations have different constraints: "
                             f"{sorted(ma[label])} vs {sorted(mb[label])}")
        if ma[label]:
            names = sorted(ma[label])
            x = np.column_stack([ma[label][n] for n in names])
            y = np.column_stack([mb[label][n] for n in names])
            diffs.append(Difference(label, unit, _max_abs(x, y), VALUE_TOLERANCE, True))
    return Comparison(
        a.case.name, (a.formulation, b.formulation), tuple(diffs),
        {r.formulation: r.kinematic_violation.max(axis=0) for r in (a, b)},
        {r.formulation: len(r.failures) for r in (a, b)})


def compare_formulations(case: Case | str | Path, solver: str | None = None,
                         form: str = DEFAULT_FORM,
                         formulations: tuple[str, str] = ("fcc", "euler")) -> Comparison:
    """Solve ``case`` with both formulations and compare every reported quantity."""
    a, b = (solve(case, solver=solver, form=form, formulation=f) for f in formulations)
    return compare_results(a, b)


def format_table(comparisons: list[Comparison]) -> str:
    """One row per quantity, one column per case: the largest |difference|, then the
    kinematic constraint violations of each formulation (not compared, for reference)."""
    rows: dict[str, tuple[str, float]] = {}
    for multipliers in (False, True):  # report columns (of every case's bodies) first
        for c in comparisons:
            for d in c.differences:
                if d.multiplier == multipliers:
                    rows.setdefault(d.name, (d.unit, d.tolerance))
    head = ["quantity", "unit", "tolerance", *(c.case for c in comparisons)]
    body = []
    for name, (unit, tol) in rows.items():
        cells = []
        for c in comparisons:
            d = next((d for d in c.differences if d.name == name), None)
            cells.append("-" if d is None else _cell(d.max_abs) + ("" if d.ok else " !"))
        body.append([name, unit, f"{tol:.0e}", *cells])
    forms = comparisons[0].formulations
    for f in forms:
        for k, label in enumerate(VIOLATIONS):
            body.append([f"{f}: {label}", "-", "", *(_cell(c.violations[f][k])
                                                      for c in comparisons)])
    widths = [max(len(r[i]) for r in [head, *body]) for i in range(len(head))]
    lines = ["  ".join(v.ljust(w) if i < 3 else v.rjust(w) for i, (v, w) in
                       enumerate(zip(r, widths))) for r in [head, *body]]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)


def _cell(v: float) -> str:
    return "nan" if not math.isfinite(v) else f"{v:.1e}"
