"""The data report of an OpenSim model's result, and the writer and summary of any result.

``<dir>/<model>/`` holds, as for mskqp's own models (:mod:`.writer`): per muscle
``<muscle>.txt`` (the columns that apply: no centre-of-mass columns), ``optimization.txt``,
``summary.json``, ``joint_moments.txt`` and ``moment_arms.txt`` (about the free
coordinates), and, as OpenSim's StaticOptimization names and lays them out:

``<model>_StaticOptimization_activation.sto``  the muscles' activations and the other
                                               actuators' controls (-)
``<model>_StaticOptimization_force.sto``       the muscles' forces along the tendon (N) and
                                               the other actuators' forces (N or N·m)
``<model>_coordinates.mot``                    the processed coordinates at the frames
                                               (degrees for rotational ones, m otherwise)
``actuators.txt``                              with actuators that are not muscles, their
                                               controls and forces per frame

Rows of frames that failed certification hold ``nan``.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from ..io.files import atomic_write
from ..io.storage import Storage, write_storage
from ..io.version import __version__
from ..osim.case import ACTUATORS_FILE
from ..pipeline.osim_result import OsimResult
from ..pipeline.result import Result
from .folder import SUMMARY, staged
from .loads import JOINT_MOMENTS, MOMENT_ARMS, TABLES
from .storage import storage_names
from .writer import (OPTIMIZATION, _answer, _header, _nanmax, _num, _table_text,
                     certified_line, kinematic_maxima, run_summary, solver_lines, summary,
                     write_case, write_mtu_files)

ACTUATORS = f"{ACTUATORS_FILE}.txt"
STORAGE_KINDS = ("activation", "force", "coordinates")


def write_report(result: Result, directory: str | Path) -> Path:
    """Write the data report of ``result`` into ``directory/<case>/`` (an OpenSim model's
    as this module says, every other as :func:`.writer.write_case`); returns that folder."""
    from ..pipeline.arguments import instance, path

    instance("result", result, Result, "a mskqp.Result (what mskqp.solve returns)")
    path("directory", directory, "the folder to write the case's folder into")
    if isinstance(result, OsimResult):
        return write_osim_case(result, directory)
    return write_case(result, directory)


def report_summary(result: Result) -> dict[str, Any]:
    """The summary document (``summary.json``) of any result."""
    return osim_summary(result) if isinstance(result, OsimResult) else summary(result)


def provenance(result: OsimResult) -> list[str]:
    """Header lines shared by every file of the report (without the leading '# ')."""
    case, so = result.case, result.problem
    t = result.t
    actuators = ", ".join(result.reserve_names) or "none"
    return [
        f"mskqp {__version__} data report, case {case.name}: {case.description}",
        f"model file: {case.source}" + (f"; actuators file: {case.actuators}"
                                        if case.actuators else ""),
        case.recording.text(),
        *([f"loads file: {case.loads}"] if case.loads else []),
        *(load.text() for load in case.external),
        f"analysis grid: {len(t)} frames, t = {t[0]:.9g} to {t[-1]:.9g} s",
        *solver_lines(result),
        f"form: {result.form} (one moment balance per free coordinate); formulation: "
        f"{result.formulation} (OpenSim computes the mechanics); reported: {_answer(result)}; "
        f"actuators besides the muscles: {actuators}"
        + (f" (reserves of optimal force {so.reserve_optimal_force:g} among them)"
           if so.added_reserves else "")
        + "".join(f"; {key}: {value}" for key, value in so.settings.items()),
        certified_line(result),
    ]


def actuator_table(result: OsimResult) -> tuple[list[tuple[str, str]], np.ndarray]:
    """Columns and rows (F, 1 + 2 nr) of the actuators' controls (-) and forces (N|N*m)."""
    names = [("t", "s")] + [(f"{n}.control", "-") for n in result.reserve_names] \
        + [(f"{n}.force", "N|N*m") for n in result.reserve_names]
    return names, np.column_stack([result.t, result.actuator_controls, result.reserves])


def storage_tables(result: OsimResult) -> dict[str, Storage]:
    """The OpenSim storage files of the report, by kind (:data:`STORAGE_KINDS`)."""
    case, t = result.case, result.t
    names = result.mtu_names + list(result.reserve_names)
    activation = np.column_stack([result.a, result.actuator_controls])
    force = np.column_stack([result.F_mt, result.reserves])
    q, _, _ = case.kinematics()
    motion = {c.name: c.motion for c in case.model.coordinates}
    degrees = np.array([motion[c] == "rotational" for c in case.coordinates])
    q = np.where(degrees, np.degrees(q), q)
    return {"activation": Storage("Static Optimization", names, t, activation),
            "force": Storage("Static Optimization", names, t, force),
            "coordinates": Storage(f"{case.name}_coordinates", list(case.coordinates), t, q,
                                   in_degrees=True)}


def osim_report_files(result: OsimResult) -> list[str]:
    """Every file of the report, summary included."""
    files = storage_names(result.case.name)
    return sorted([f"{n}.txt" for n in result.mtu_names] + [OPTIMIZATION, SUMMARY,
                                                            JOINT_MOMENTS, MOMENT_ARMS]
                  + [files[k] for k in STORAGE_KINDS] + ([ACTUATORS] if result.problem.nr
                                                         else []))


def osim_summary(result: OsimResult) -> dict[str, Any]:
    """The report's summary document (also written as ``summary.json``)."""
    case, so = result.case, result.problem
    rec = case.recording
    forces = np.abs(result.reserves)
    lo, hi = so.activation_bounds
    flags = result.reserve_flags()
    return {
        "mskqp_version": __version__,
        "case": case.name,
        "description": case.description,
        "model_file": str(case.source),
        "actuators_file": str(case.actuators) if case.actuators else None,
        "loads_file": str(case.loads) if case.loads else None,
        "motion": {"file": str(rec.source), "rows": rec.rows, "start_s": rec.start,
                   "end_s": rec.end, "processing": rec.processing,
                   "coordinates": list(rec.drivers), "ignored_columns": list(rec.ignored)},
        **run_summary(result),
        "actuators": {n: {"optimal_force": float(so.scale[k]),
                          "max_abs_force": _num(_nanmax(forces[:, k]))}
                      for k, n in enumerate(result.reserve_names)},
        "reserves": None if not flags else {
            "optimal_force": so.reserve_optimal_force, "coordinates": flags,
            "non_negligible": any(f["non_negligible"] for f in flags.values())},
        "settings": so.settings,
        "form": result.form,
        "formulation": result.formulation,
        "tolerances": vars(result.tolerances),
        "peak_activation": {k: _num(v) for k, v in result.peak_activation.items()},
        "max": {  # of the reported answer; the backends' own residuals: optimization.txt
            "moment_balance_Nm": _num(_nanmax(result.eom_residual)),  # N for translations
            "bound_violation": _num(_nanmax(np.maximum(lo - result.a, result.a - hi).clip(0.0))),
            **kinematic_maxima(result),
        },
        "answer": _answer(result),
        "run_record": OPTIMIZATION,
        "files": osim_report_files(result),
    }


def write_osim_case(result: OsimResult, directory: str | Path) -> Path:
    """Write the report of ``result`` (module docstring) into ``directory/<model>/``,
    replacing an earlier report of mskqp's there as a whole (:mod:`.folder`)."""
    out = Path(directory) / result.case.name
    head = provenance(result)
    files = storage_names(result.case.name)
    with staged(out) as stage:
        write_mtu_files(result, stage, head, "muscle")
        if result.problem.nr:
            columns, rows = actuator_table(result)
            atomic_write(stage / ACTUATORS, _header(
                head + ["actuators besides the muscles: control and force (control × optimal "
                        "force); nan on failed frames"], columns) + _table_text(rows))
        for name in (JOINT_MOMENTS, MOMENT_ARMS):
            table, what = TABLES[name]
            columns, rows = table(result)
            atomic_write(stage / name, _header(head + [what.replace("driven", "free")],
                                               columns) + _table_text(rows))
        notes = {"activation": "This file contains static optimization results.",
                 "force": "This file contains static optimization results.",
                 "coordinates": "The processed coordinates at the frames."}
        for kind, table in storage_tables(result).items():
            write_storage(stage / files[kind], table, [notes[kind], *head])
        # summary.json last: a folder with it is a complete report
        atomic_write(stage / SUMMARY, json.dumps(osim_summary(result), indent=2) + "\n")
    return out
