"""The data report of one case, as files (formulation.md §6).

``<dir>/<case>/<MTU>.txt``: tab-separated, ``#`` header lines (provenance, solver
and settings, certification, then the column names with units), one row per frame.
``<dir>/<case>/optimization.txt``: per-frame solver and certification metrics.
``<dir>/<case>/summary.json``: the case in one document (peaks, maxima, failures).
``<dir>/<case>/<case>_StaticOptimization_{activation,force}.sto``, ``<case>_coordinates.mot``:
the same results as OpenSim storage files (:mod:`.storage`).
``<dir>/<case>/reserves.txt``: with reserves, their moments per frame (N·m).
``<dir>/<case>/reactions.txt``, ``joint_moments.txt``, ``moment_arms.txt``: joint
reactions, net joint moments and moment arms per frame (:mod:`.loads`), and the
reactions as ``<case>_JointReaction_ReactionLoads.sto``.

Determinism: ``optimization.txt`` is the run record, the one file that holds what
was measured while solving: wall times, and the residuals of each backend's own
answer, whose last digits vary from run to run (ProxQP's do, with identical
input). Every other file holds the reported answer (by default the verified exact
optimum of each frame, see :func:`mskqp.solve`) and is bit-identical for the same
inputs. The case folder is staged and renamed into place as a whole (:mod:`.folder`).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..io.version import __version__
from .storage import storage_names, write_result_storage
from ..io.files import atomic_write
from ..model.loader import check_names
from ..pipeline.certify import MEASURES
from .folder import SUMMARY, check_report_names, staged
from .loads import TABLES

if TYPE_CHECKING:
    from ..model.schema import Case
    from ..pipeline.result import Result

MTU_COLUMNS = (
    ("t", "s"), ("a", "-"), ("F_MT", "N"), ("F_CE", "N"), ("F_PE", "N"), ("f_hat_CE", "N"),
    ("l_MT", "m"), ("l_M/l0", "-"), ("alpha", "rad"), ("f_l", "-"), ("f_v", "-"),
)
BODY_COLUMNS = (("x", "m"), ("y", "m"), ("z", "m"), ("v_x", "m/s"), ("v_y", "m/s"), ("v_z", "m/s"))
OPTIMIZATION_COLUMNS = (
    ("frame", "-"), ("t", "s"), ("solver", "-"), ("status", "-"), ("iterations", "-"),
    ("solve_time", "s"), ("objective", "{objective}"), ("eom_residual", "N|N*m"),
    ("max_abs_lambda_star", "N*m"), ("bound_violation", "-"), ("primal_residual", "-"),
    ("dual_residual", "-"), ("duality_gap", "-"), ("activation_error", "-"),
    ("phi", "-"), ("phi_dot", "-"), ("phi_ddot", "-"), ("newton_iterations", "-"),
    ("rejected", "-"), ("certified", "-"), ("failures", "-"),
)
OPTIMIZATION = "optimization.txt"
RESERVES = "reserves.txt"
BACKEND_MAXIMA = ("eom_residual", "lambda_star_max", "bound_violation", "primal_residual",
                  "dual_residual", "duality_gap", "activation_error")


def optimization_columns(result: "Result") -> list[tuple[str, str]]:
    """The columns of ``optimization.txt``: the objective in its own unit."""
    unit = result.problem.objective.unit
    return [(n, unit if u == "{objective}" else u) for n, u in OPTIMIZATION_COLUMNS]


def _fmt(value: float) -> str:
    return "nan" if not math.isfinite(value) else f"{value + 0.0:.15g}"  # + 0.0: no "-0"


def header_line(text: str) -> str:
    """``text`` as one header line: line breaks, tabs and other control characters (a
    description over several lines, say) become blanks, so that every header line keeps
    its ``#`` and no text can pose as ``endheader`` in a storage file."""
    return text if text.isprintable() else "".join(c if c.isprintable() else " " for c in text)


def provenance(result: "Result") -> list[str]:
    """Header lines shared by every file of a case (without the leading '# ')."""
    case = result.case
    return [header_line(line) for line in [
        f"mskqp {__version__} data report, case {case.name}: {case.model.description}",
        f"model file: {case.model.source}" if case.model.source else f"model: {case.name}",
        *recorded_data(case),
        *solver_lines(result),
        f"form: {result.form}; formulation: {result.formulation}; "
        f"lambda_star: {result.problem.lambda_star}"
        + (" (held at 0: reserves)" if result.problem.nr and result.problem.lambda_star == "bound"
           else "") + "; reported: "
        + _answer(result) + "; reserves: "
        + (f"optimal force {result.problem.reserves.tau_opt:g} N*m on "
           f"{', '.join(result.reserve_names)}" if result.problem.nr else "none")
        + "".join(f"; {key}: {value}" for key, value in settings(result).items()),
        certified_line(result),
    ]]


def solver_lines(result: "Result") -> list[str]:
    """Header lines naming the solver, its options, the fallback chain and time limit."""
    return [
        f"solver: {result.spec} ({result.solver_version()}); options: "
        + (json.dumps(result.options, sort_keys=True) if result.options else "solver defaults"),
        f"fallback: {', '.join(result.fallback) or 'none'}; time limit per call: "
        + (f"{result.time_limit:g} s" if result.time_limit is not None else "none"),
    ]


def certified_line(result: "Result") -> str:
    """The header line counting the certified frames, with the tolerances."""
    return (f"certified frames: {int(result.certified.sum())} of {len(result.t)}; tolerances: "
            + ", ".join(f"{k} {v:g}" for k, v in vars(result.tolerances).items())
            + ("" if result.ok else "; FAILED frames have nan in activation-dependent columns"))


def recorded_data(case: "Case") -> list[str]:
    """Header lines naming the recorded motion and loads of ``case``, with their rows, time
    ranges and processing (none for a case of analytic laws only)."""
    motion = case.motion
    lines = [motion.recording.text()] if motion.recording else []
    if motion.recording or motion.loads:
        lines.append(f"analysis grid: {len(motion.times)} frames, t = {motion.times[0]:.9g} "
                     f"to {motion.times[-1]:.9g} s")
    return lines + [load.text() for load in motion.loads]


def recorded_summary(case: "Case") -> dict[str, Any]:
    """``motion`` and ``loads`` of the summary document, when the case has them."""
    rec, loads = case.motion.recording, case.motion.loads
    out: dict[str, Any] = {}
    if rec:
        out["motion"] = {"file": str(rec.source), "rows": rec.rows, "start_s": rec.start,
                         "end_s": rec.end, "processing": rec.processing,
                         "drivers": list(rec.drivers), "ignored_columns": list(rec.ignored)}
    if loads:
        out["loads"] = [{"name": x.name, "body": x.body, "file": str(x.source),
                         "loads_file": str(x.loads_file) if x.loads_file else None,
                         "rows": int(x.time.shape[0]), "start_s": x.start, "end_s": x.end}
                        for x in loads]
    return out


def settings(result: "Result") -> dict[str, str]:
    """The objective and muscle settings of the run that differ from the defaults (stress,
    unit weights, silva2003 curves, passive force on, cos α on), as text: the header and
    ``summary.json`` name them only then."""
    so, mtus = result.problem, result.case.model.mtus
    out = {}
    if so.objective.name != "stress":
        out["objective"] = so.objective.name
    if any(m.weight != 1.0 for m in mtus):
        out["weights"] = ", ".join(f"{m.name} {m.weight:g}" for m in mtus)
    if any(m.curves != "silva2003" for m in mtus):
        out["curves"] = ", ".join(f"{m.name} {m.curves}" for m in mtus)
    if not so.muscles.passive:
        out["passive force"] = "off"
    if not so.muscles.projected:
        out["cos alpha"] = "off (fibre force along the path)"
    return out


def _header(lines: list[str], columns: list[tuple[str, str]]) -> str:
    names = "\t".join(f"{header_line(n)} [{u}]" for n, u in columns)
    return "".join(f"# {header_line(line)}\n" for line in lines) + f"# {names}\n"


def mtu_quantities(result: "Result") -> list[np.ndarray]:
    """The (F, nm) arrays of the MTU columns after t, in :data:`MTU_COLUMNS` order."""
    s = result.muscles
    return [result.a, result.F_mt, result.F_ce, result.F_pe, s.f_hat_ce, s.l_mt, s.l_tilde,
            s.alpha, s.f_l, s.f_v]


def mtu_tables(result: "Result") -> tuple[list[tuple[str, str]], list[np.ndarray]]:
    """The columns of every MTU's data report and, per MTU, its rows (F, 11 + 6 nb)."""
    pos, vel = result.com
    names = list(MTU_COLUMNS)
    bodies = []
    for b, body in enumerate(result.body_names):
        bodies += [pos[:, b, k] for k in range(3)] + [vel[:, b, k] for k in range(3)]
        names += [(f"{body}.{n}", u) for n, u in BODY_COLUMNS]
    quantities = mtu_quantities(result)
    return names, [np.column_stack([result.t, *(x[:, i] for x in quantities), *bodies])
                   for i in range(len(result.mtu_names))]


def _printed(numbers: np.ndarray) -> np.ndarray:
    """``numbers`` as ``%.15g`` is to print them, as :func:`_fmt` writes one: every
    non-finite number nan, -0 as 0."""
    with np.errstate(invalid="ignore"):
        return np.where(np.isfinite(numbers), numbers + 0.0, np.nan)  # + 0.0: no "-0"


def _table_text(rows: np.ndarray) -> str:
    """Rows of numbers as tab-separated lines, each number as :func:`_fmt` writes it, the
    whole table formatted by one ``%`` operation."""
    rows = np.asarray(rows, dtype=float)
    line = "\t".join(["%.15g"] * rows.shape[1]) + "\n"
    return (line * rows.shape[0]) % tuple(_printed(rows).ravel().tolist())


# the columns of MEASURES in the order optimization.txt gives them
_MEASURE_COLUMNS = [MEASURES.index(n) for n in BACKEND_MAXIMA]


def optimization_text(result: "Result") -> str:
    """The rows of ``optimization.txt``, one per frame, formatted whole: the numbers (as
    :func:`_fmt` writes them) by one ``%`` operation with the text cells between them."""
    run, checks = result.run, result.run.checks
    with np.errstate(invalid="ignore"):
        numbers = _printed(np.column_stack([result.t, run.seconds, result.objective,
                                            checks.values[:, _MEASURE_COLUMNS],
                                            result.kinematic_violation]))
    newton = result.problem.motion.newton_iterations
    cells: list[Any] = []
    for k, (row, solver, status, iterations) in enumerate(zip(numbers.tolist(), run.solver,
                                                              run.status, run.iterations)):
        failures = checks.failures.get(k, [])
        cells += [k, row[0], solver, _cell(status), int(iterations), *row[1:], int(newton[k]),
                  _cell("; ".join(map(str, run.rejected.get(k, ())))),
                  "FAILED" if failures else "yes", _cell("; ".join(failures))]
    line = "\t".join(["%d", "%.15g", "%s", "%s", "%d"] + ["%.15g"] * (numbers.shape[1] - 1)
                     + ["%d", "%s", "%s", "%s"]) + "\n"
    return (line * len(result.t)) % tuple(cells)


def _cell(text: str) -> str:
    """Free text as one tab-separated cell: no tabs or line breaks, '-' when empty."""
    return " ".join(str(text).split()) or "-"


def run_record(result: "Result") -> list[str]:
    """Header lines of ``optimization.txt``: what makes it differ from run to run."""
    answer = ("the verified exact optimum of each certified frame" if result.polished
              else "the backends' own answers")
    return [
        "run record: measured while solving (wall times; the residuals of each backend's "
        "own answer, whose last digits can vary from run to run); the other files hold "
        f"{answer} and are bit-identical for the same inputs",
        "wall time: " + "; ".join(f"{k} {v:.6g}" for k, v in result.timings.items()),
        "largest over frames, backend answers: " + ", ".join(
            f"{n} {_fmt(result.max_metric(n))}" for n in BACKEND_MAXIMA),
    ]


def reserve_table(result: "Result") -> tuple[list[tuple[str, str]], np.ndarray]:
    """Columns and rows (F, 1 + nr) of the reserve moments, N·m along each driven angle."""
    names = [("t", "s")] + [(f"tau_{n}", "N*m") for n in result.reserve_names]
    return names, np.column_stack([result.t, result.reserves])


def summary(result: "Result") -> dict[str, Any]:
    """The case's summary document (also written as ``summary.json``)."""
    flags = result.reserve_flags()
    return {
        "mskqp_version": __version__,
        "case": result.case.name,
        "description": result.case.model.description,
        "model_file": str(result.case.model.source) if result.case.model.source else None,
        **recorded_summary(result.case),
        **run_summary(result),
        "reserves": None if not result.problem.nr else {
            "optimal_force_Nm": result.problem.reserves.tau_opt,
            "coordinates": flags,
            "non_negligible": any(f["non_negligible"] for f in flags.values()),
        },
        **({"settings": settings(result)} if settings(result) else {}),
        "form": result.form,
        "formulation": result.formulation,
        "lambda_star": result.problem.lambda_star,
        "tolerances": vars(result.tolerances),
        "peak_activation": {k: _num(v) for k, v in result.peak_activation.items()},
        "max": {  # of the reported answer; the backends' own residuals: optimization.txt
            "eom_residual_N": _num(_nanmax(result.eom_residual)),
            "abs_lambda_star_Nm": _num(_nanmax(np.abs(result.lambda_star))),
            "bound_violation": _num(_nanmax(np.maximum(-result.a, result.a - 1.0).clip(0.0))),
            **kinematic_maxima(result),
        },
        "answer": _answer(result),
        "run_record": OPTIMIZATION,
        "files": report_files(result),
    }


def _num(v: float) -> float | None:
    return v if math.isfinite(v) else None


def kinematic_maxima(result: "Result") -> dict[str, float]:
    """The largest kinematic errors over frames (summary's ``max``)."""
    kin = result.kinematic_violation
    return {"kinematic_position": float(kin[:, 0].max()),
            "kinematic_velocity": float(kin[:, 1].max()),
            "kinematic_acceleration": float(kin[:, 2].max())}


def run_summary(result: "Result") -> dict[str, Any]:
    """The summary's frames, failures, diagnosis and solver: what every run has."""
    return {
        "frames": len(result.t),
        "certified_frames": int(result.certified.sum()),
        "ok": result.ok,
        "failed_frames": [  # the checks by name; their values are in optimization.txt
            {"frame": m.frame, "t": m.t, "solver": m.solver,
             "checks": [f.split(":", 1)[0] for f in m.check.failures],
             "earlier_solvers": [a.solver for a in m.rejected]}
            for m in result.metrics if not m.check.ok],
        "infeasible_frames": [
            {"frame": d.frame, "t": d.t,
             "missing_Nm": {s.coordinate: s.missing for s in d.shortfalls},
             "required_Nm": {s.coordinate: s.required for s in d.shortfalls},
             "muscle_range_Nm": {s.coordinate: [s.low, s.high] for s in d.shortfalls}}
            for d in result.infeasible],
        "solver": {"spec": str(result.spec), "package": result.solver_version(),
                   "options": result.options, "fallback": list(result.fallback),
                   "time_limit_s": result.time_limit,
                   "frames_by_solver": result.frames_by_solver(),
                   "frames_after_rejection": sum(1 for m in result.metrics
                                                 if m.rejected and m.check.ok)},
    }


def _answer(result: "Result") -> str:
    """What the report holds: the polished optimum, or the backends' own answers."""
    return "exact optimum on the verified active set" if result.polished else "backend answers"


def _nanmax(values: np.ndarray) -> float:
    return float(np.nanmax(values)) if np.any(np.isfinite(values)) else float("nan")


def report_files(result: "Result") -> list[str]:
    """Every file of the case's folder, summary included."""
    return sorted([f"{n}.txt" for n in result.mtu_names] + [OPTIMIZATION, SUMMARY]
                  + list(TABLES) + list(storage_names(result.case.name).values())
                  + ([RESERVES] if result.problem.nr else []))


def write_mtu_files(result: "Result", folder: Path, head: list[str], kind: str = "MTU") -> None:
    """Write every MTU's file (its header naming it ``kind name``) and ``optimization.txt``
    of ``result`` into ``folder``, under the header lines ``head``."""
    columns, tables = mtu_tables(result)
    for name, rows in zip(result.mtu_names, tables):
        atomic_write(folder / f"{name}.txt",
                     _header(head + [f"{kind} {name}"], columns) + _table_text(rows))
    atomic_write(folder / OPTIMIZATION, _header(head + run_record(result),
                                                optimization_columns(result))
                 + optimization_text(result))


def write_case(result: "Result", directory: str | Path) -> Path:
    """Write the whole data report of ``result`` into ``directory/<case>/``, replacing an
    earlier report of mskqp's there as a whole (:mod:`.folder`); returns that folder."""
    check_names(result.case.model)  # a model built in code skips the loader's checks
    check_report_names(result.case.name, result.mtu_names, directory, result.case.model.source)
    out = Path(directory) / result.case.name
    head = provenance(result)
    # frames whose numbers overflow float64 (extreme but valid inputs) are failed frames with
    # their reasons: what the report derives from them is inf or nan, without a warning
    with staged(out) as stage, np.errstate(all="ignore"):
        write_mtu_files(result, stage, head)
        if result.problem.nr:
            columns, rows = reserve_table(result)
            atomic_write(stage / RESERVES, _header(
                head + ["reserve moments, positive along each driven angle; nan on failed frames"],
                columns) + _table_text(rows))
        for name, (table, what) in TABLES.items():
            columns, rows = table(result)
            atomic_write(stage / name, _header(head + [what], columns) + _table_text(rows))
        write_result_storage(result, stage, head)
        # summary.json last: a folder with it is a complete report
        atomic_write(stage / SUMMARY, json.dumps(summary(result), indent=2) + "\n")
    return out
