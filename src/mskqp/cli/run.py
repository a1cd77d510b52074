"""``mskqp run``: solve cases and write their data reports."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from ..curves import CURVE_SETS
from ..errors import MskqpError
from ..kinematics.formulations import FORMULATIONS
from ..model.loader import ANGLE_UNITS
from ..model.objective import NAMES as OBJECTIVE_NAMES
from ..motion.processing import METHODS
from ..pipeline.cases import load_case, shipped_cases
from ..pipeline.prepare import DEFAULT_FORM, objective_name, with_curves
from ..pipeline.solve import DEFAULT_INEQUALITY_SOLVER, DEFAULT_SOLVER, solve, solver_chain
from ..problem.static_optimization import FORMS
from ..report.folder import check_output_root, check_target
from ..report.opensim import write_report
from . import progress, robustness, summary

OUTPUT_FORMATS = ("report", "tidy")


def add_solver_options(p: argparse.ArgumentParser, default: str | None = DEFAULT_SOLVER,
                       hint: str = "") -> None:
    """--solver and --form, as every solving command takes them."""
    p.add_argument("--solver", default=default,
                   help=f"backend[/path][:profile] (default: {hint or default})")
    p.add_argument("--form", choices=FORMS, default=DEFAULT_FORM,
                   help="reduced: activations only, multipliers from the equations of motion; "
                        f"full: activations and multipliers (default: {DEFAULT_FORM})")


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("run", help="solve cases and write their data reports",
                       description="Solve every frame of one or more cases and write the data "
                                   "report into OUT/<case>/. Exit code 1 if any frame fails "
                                   "certification, 2 for a usage or model error.")
    p.add_argument("cases", nargs="+", metavar="case",
                   help="one or more cases: a case file (.toml), a shipped case name "
                         "(case1 … case5), 'all' for every shipped case, or an OpenSim model "
                         "(.osim) with --motion")
    # a str, checked in run(): Path("") is ".", and an empty --out is refused, not "."
    p.add_argument("--out", default="results", help="output folder (default: results)")
    add_solver_options(p, None, f"{DEFAULT_SOLVER}; {DEFAULT_INEQUALITY_SOLVER} for minmax")
    add_model_options(p)
    p.add_argument("--formulation", choices=FORMULATIONS, default="fcc",
                   help="multibody formulation: fcc (FCC-GRB, default) or euler (Cartesian "
                        "coordinates with Euler parameters)")
    robustness.add_arguments(p)  # --reserves, --fallback, --time-limit
    add_recorded_options(p)
    p.add_argument("--jobs", type=int, default=1, metavar="N",
                   help="cases solved at once in local worker processes, as mskqp batch runs "
                        "trials (default: 1, one after the other in this process)")
    p.add_argument("--format", choices=OUTPUT_FORMATS, default="report",
                   help="report: the data report (always written); tidy: also OUT/tidy.csv, "
                        "one long table (case, time, mtu, quantity, value, unit)")
    quiet = p.add_mutually_exclusive_group()
    quiet.add_argument("--quiet", "-q", action="store_true",
                       help="print nothing but errors")
    quiet.add_argument("--json", action="store_true",
                       help="print the cases' summaries as one JSON document (for scripts)")
    p.set_defaults(func=run)


def add_recorded_options(p: argparse.ArgumentParser) -> None:
    """--motion, --lowpass, --processing, --angles, --loads, --start, --end: recorded data
    that drive a case (each overrides its model file's)."""
    g = p.add_argument_group("recorded data (README: Recorded motions)")
    g.add_argument("--motion", type=Path, metavar="FILE",
                   help="joint angles over time (.mot, .sto or .csv) whose columns, named "
                        "after the drivers, drive them; other drivers keep their law")
    g.add_argument("--lowpass", type=float, metavar="HZ",
                   help="low-pass filter the motion as OpenSim's AnalyzeTool does (zero-phase "
                        "third-order Butterworth, cut-off HZ)")
    g.add_argument("--processing", choices=METHODS,
                   help="how the motion becomes θ, θ̇, θ̈: spline (quintic interpolating, the "
                        "default), opensim (as OpenSim's AnalyzeTool; implied by --lowpass) or "
                        "smoothing (cross-validated smoothing splines)")
    g.add_argument("--angles", choices=ANGLE_UNITS,
                   help="the unit of CSV columns whose header states none")
    g.add_argument("--loads", type=Path, metavar="FILE.xml",
                   help="OpenSim ExternalLoads file (with its data file): forces and torques "
                        "on bodies over time")
    g.add_argument("--actuators", type=Path, metavar="FILE.xml",
                   help="OpenSim model only: a force set of actuators (CoordinateActuator, "
                        "PointActuator, ...) added to the model's, as OpenSim's "
                        "force_set_files")
    g.add_argument("--start", type=float, metavar="T", help="analysis window start, s")
    g.add_argument("--end", type=float, metavar="T", help="analysis window end, s")


def recorded_inputs(args: argparse.Namespace) -> dict:
    """The recorded-data options given, as :func:`load_case` keywords."""
    keys = ("motion", "lowpass", "processing", "angles", "loads", "actuators", "start", "end")
    return {k: getattr(args, k) for k in keys if getattr(args, k) is not None}


def add_model_options(p: argparse.ArgumentParser) -> None:
    """--objective, --curves, --passive and --cos-alpha: what is minimised, and the muscles."""
    p.add_argument("--objective", metavar="NAME",
                   help=f"what to minimise: {OBJECTIVE_NAMES} (default: the model file's "
                        "objective, else stress)")
    p.add_argument("--curves", metavar="NAME",
                   help=f"muscle curve set of every MTU: {', '.join(CURVE_SETS)} (default: "
                        "the model file's)")
    p.add_argument("--passive", choices=("on", "off"),
                   help="passive muscle force in the equations and the objective (default: on; "
                        "off as OpenSim's StaticOptimization, and for OpenSim models)")
    p.add_argument("--cos-alpha", choices=("on", "off"),
                   help="on: the MTU force is the fibre force times the pennation's cos α "
                        "(default); off: the fibre force along the path, as OpenSim 4.6's "
                        "StaticOptimization takes a DeGrooteFregly2016Muscle's (default for "
                        "OpenSim models: each muscle class's own)")


def model_options(args: argparse.Namespace) -> dict[str, object]:
    """Keyword arguments of :func:`mskqp.solve` from --objective, --curves, --passive and
    --cos-alpha."""
    def switch(value: str | None) -> bool | None:
        return None if value is None else value == "on"

    return {"objective": args.objective, "curves": args.curves,
            "passive": switch(args.passive), "cos_alpha": switch(args.cos_alpha)}


def case_list(names: list[str]) -> list[str]:
    """The cases named on the command line, 'all' standing for every shipped case."""
    return [c for name in names for c in (shipped_cases() if name == "all" else [name])]


def load_cases(names: list[str], out: Path, recorded: dict) -> list:
    """Every case loaded and its report folder checked, before anything is solved or written:
    a mistake in the last case stops the run before the first is written."""
    if recorded and len(case_list(names)) > 1:
        raise MskqpError(f"--{next(iter(recorded))}: recorded data drive one case: name one "
                         "case instead of several or 'all'")
    cases: list = []
    for name in case_list(names):
        case = load_case(name, **recorded)
        if any(c.name == case.name for c in cases):
            raise MskqpError(f"{name}: case {case.name} is named twice; its report "
                             f"{out / case.name} is written once: give it once")
        cases.append(case)
    for case in cases:
        check_target(out / case.name, case.muscle_names, case.model.source)
    return cases


def run(args: argparse.Namespace) -> int:
    start = time.perf_counter()
    options = robustness.options(args) | model_options(args)
    args.out = check_output_root(args.out)
    cases = load_cases(args.cases, args.out, recorded_inputs(args))
    # refuse before computing anything, so nothing is written
    if args.format == "tidy":
        from ..report.tidy import check_tidy_target, update_tidy

        check_tidy_target(args.out, [case.name for case in cases])
    for case in cases:
        solver_chain(case, objective_name(with_curves(case, args.curves), args.objective),
                     args.solver, options["fallback"], options["time_limit"], args.form)
        note = case.recording.note() if case.recording else None
        if note and not args.quiet:
            print(f"mskqp: {note}", file=sys.stderr)
    from ..batch import solve_cases

    written = {}
    with progress.progress(len(cases), "mskqp run",
                           progress.wanted(args.quiet or args.json)) as bar:
        for i, result in solve_cases(cases, args.jobs, solve, solver=args.solver,
                                     form=args.form, formulation=args.formulation, **options):
            written[i] = (result, write_report(result, args.out))
            bar.set_postfix_str(result.case.name)
            bar.update()
    done = [written[i] for i in range(len(cases))]
    failed = sum(len(r.failures) for r, _ in done)
    if args.format == "tidy":
        tidy = update_tidy(args.out)
    if args.json:
        print(summary.json_document(done))
    elif not args.quiet:
        print("\n\n".join(summary.case_table(r, folder) for r, folder in done))
        if args.format == "tidy":
            print(f"tidy table -> {tidy}")
        print(f"done in {time.perf_counter() - start:.2f} s")
    for result, _ in done:
        bad = result.failures
        for failure in bad[:10]:
            print(f"  FAILED {failure} [{result.case.name}]", file=sys.stderr)
        if len(bad) > 10:
            print(f"  … and {len(bad) - 10} more failed frames of {result.case.name} "
                  "(see optimization.txt)", file=sys.stderr)
        robustness.report(result)
    if failed:
        print(f"mskqp: {failed} frame(s) failed certification; their activation-dependent "
              "values are written as nan", file=sys.stderr)
        return 1
    return 0
