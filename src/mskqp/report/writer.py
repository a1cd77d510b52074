"""The data report of one case, as files (formulation.md §6).

``<dir>/<case>/<MTU>.txt``: tab-separated, ``#`` header lines (provenance, solver
and settings, certification, then the column names with units), one row per frame.
``<dir>/<case>/optimization.txt``: per-frame solver and certification metrics.
``<dir>/<case>/summary.json``: the case in one document (peaks, maxima, failures).
``<dir>/<case>/<case>_StaticOptimization_{activation,force}.sto``, ``<case>_coordinates.mot``:
the same results as OpenSim storage files (:mod:`mskqp.interop.results`).
Each file is written to a temporary name and renamed, so none is ever half written.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .. import __version__
from ..interop.results import write_result_storage
from .files import atomic_write

if TYPE_CHECKING:
    from ..result import Result

MTU_COLUMNS = (
    ("t", "s"), ("a", "-"), ("F_MT", "N"), ("F_CE", "N"), ("F_PE", "N"), ("f_hat_CE", "N"),
    ("l_MT", "m"), ("l_M/l0", "-"), ("alpha", "rad"), ("f_l", "-"), ("f_v", "-"),
)
BODY_COLUMNS = (("x", "m"), ("y", "m"), ("z", "m"), ("v_x", "m/s"), ("v_y", "m/s"), ("v_z", "m/s"))
OPTIMIZATION_COLUMNS = (
    ("frame", "-"), ("t", "s"), ("solver", "-"), ("status", "-"), ("iterations", "-"),
    ("solve_time", "s"), ("objective", "Pa^2"), ("eom_residual", "N"),
    ("max_abs_lambda_star", "N*m"), ("bound_violation", "-"), ("primal_residual", "-"),
    ("dual_residual", "-"), ("duality_gap", "-"), ("activation_error", "-"),
    ("phi", "-"), ("phi_dot", "-"), ("phi_ddot", "-"), ("newton_iterations", "-"),
    ("certified", "-"), ("failures", "-"),
)


def _fmt(value: float) -> str:
    return "nan" if not math.isfinite(value) else f"{value + 0.0:.15g}"  # + 0.0: no "-0"


def provenance(result: "Result") -> list[str]:
    """Header lines shared by every file of a case (without the leading '# ')."""
    case = result.case
    ok = int(result.certified.sum())
    return [
        f"mskqp {__version__} data report, case {case.name}: {case.description}",
        f"model file: {case.source}" if case.source else f"model: {case.name}",
        f"solver: {result.spec} ({result.solver_version()}); options: "
        + (json.dumps(result.options, sort_keys=True) if result.options else "solver defaults"),
        f"form: {result.form}; formulation: {result.formulation}; "
        f"lambda_star: {result.problem.lambda_star}",
        f"certified frames: {ok} of {len(result.t)}; tolerances: "
        + ", ".join(f"{k} {v:g}" for k, v in vars(result.tolerances).items())
        + ("" if result.ok else "; FAILED frames have nan in activation-dependent columns"),
    ]


def _header(lines: list[str], columns: list[tuple[str, str]]) -> str:
    names = "\t".join(f"{n} [{u}]" for n, u in columns)
    return "".join(f"# {line}\n" for line in lines) + f"# {names}\n"


def mtu_quantities(result: "Result") -> list[np.ndarray]:
    """The (F, nm) arrays of the MTU columns after t, in :data:`MTU_COLUMNS` order."""
    s = result.muscles
    return [result.a, result.F_mt, result.F_ce, result.F_pe, s.f_hat_ce, s.l_mt, s.l_tilde,
            s.alpha, s.f_l, s.f_v]


def mtu_table(result: "Result", i: int) -> tuple[list[tuple[str, str]], np.ndarray]:
    """Columns and rows (F, 11 + 6 nb) of MTU ``i``'s data report."""
    pos, vel = result.com
    cols = [result.t, *(x[:, i] for x in mtu_quantities(result))]
    names = list(MTU_COLUMNS)
    for b, body in enumerate(result.body_names):
        cols += [pos[:, b, 0], pos[:, b, 1], pos[:, b, 2], vel[:, b, 0], vel[:, b, 1], vel[:, b, 2]]
        names += [(f"{body}.{n}", u) for n, u in BODY_COLUMNS]
    return names, np.column_stack(cols)


def _table_text(rows: np.ndarray) -> str:
    return "".join("\t".join(_fmt(v) for v in row) + "\n" for row in rows)


def optimization_rows(result: "Result") -> list[list[str]]:
    kin = result.kinematic_violation
    newton = result.problem.motion.newton_iterations
    out = []
    for m in result.metrics:
        c = m.check
        out.append([
            str(m.frame), _fmt(m.t), m.solver, m.status.replace("\t", " "), str(m.iterations),
            _fmt(m.solve_time), _fmt(m.objective), _fmt(c.eom_residual), _fmt(c.lambda_star_max),
            _fmt(c.bound_violation), _fmt(c.primal_residual), _fmt(c.dual_residual),
            _fmt(c.duality_gap), _fmt(c.activation_error), *(_fmt(v) for v in kin[m.frame]),
            str(int(newton[m.frame])), "yes" if c.ok else "FAILED",
            "; ".join(c.failures) or "-",
        ])
    return out


def summary(result: "Result") -> dict[str, Any]:
    """The case's summary document (also written as ``summary.json``)."""
    kin = result.kinematic_violation

    def num(v: float) -> float | None:
        return v if math.isfinite(v) else None

    return {
        "mskqp_version": __version__,
        "case": result.case.name,
        "description": result.case.description,
        "model_file": str(result.case.source) if result.case.source else None,
        "frames": len(result.t),
        "certified_frames": int(result.certified.sum()),
        "ok": result.ok,
        "failed_frames": [{"frame": f.frame, "t": f.t, "checks": list(f.checks)}
                          for f in result.failures],
        "solver": {"spec": str(result.spec), "package": result.solver_version(),
                   "options": result.options},
        "form": result.form,
        "formulation": result.formulation,
        "lambda_star": result.problem.lambda_star,
        "tolerances": vars(result.tolerances),
        "peak_activation": {k: num(v) for k, v in result.peak_activation().items()},
        "max": {
            "eom_residual_N": num(result.max_metric("eom_residual")),
            "abs_lambda_star_Nm": num(result.max_metric("lambda_star_max")),
            "bound_violation": num(result.max_metric("bound_violation")),
            "primal_residual": num(result.max_metric("primal_residual")),
            "dual_residual": num(result.max_metric("dual_residual")),
            "duality_gap": num(result.max_metric("duality_gap")),
            "activation_error": num(result.max_metric("activation_error")),
            "kinematic_position": float(kin[:, 0].max()),
            "kinematic_velocity": float(kin[:, 1].max()),
            "kinematic_acceleration": float(kin[:, 2].max()),
        },
        "timing_s": result.timings,
    }


def write_case(result: "Result", directory: Path) -> Path:
    """Write the whole data report of ``result`` into ``directory/<case>/``."""
    out = directory / result.case.name
    out.mkdir(parents=True, exist_ok=True)
    head = provenance(result)
    for i, name in enumerate(result.mtu_names):
        columns, rows = mtu_table(result, i)
        atomic_write(out / f"{name}.txt",
                      _header(head + [f"MTU {name}"], columns) + _table_text(rows))
    opt = optimization_rows(result)
    atomic_write(out / "optimization.txt",
                  _header(head, list(OPTIMIZATION_COLUMNS))
                  + "".join("\t".join(r) + "\n" for r in opt))
    atomic_write(out / "summary.json", json.dumps(summary(result), indent=2) + "\n")
    write_result_storage(result, out, head)
    return out
