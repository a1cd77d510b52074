"""``mskqp run``: solve cases and write their data reports."""

from __future__ import annotations

import argparse
import sys
import time

from ..kinematics.formulations import FORMULATIONS
from ..pipeline.cases import load_case, shipped_cases
from ..pipeline.prepare import DEFAULT_FORM
from ..pipeline.solve import DEFAULT_SOLVER, solve
from ..problem.static_optimization import FORMS
from ..report.folder import check_target
from ..report.writer import write_case
from . import progress, robustness, summary
from .arguments import output_folder

OUTPUT_FORMATS = ("report", "tidy")


def add_solver_options(p: argparse.ArgumentParser) -> None:
    """--solver and --form, as every solving command takes them."""
    p.add_argument("--solver", default=DEFAULT_SOLVER,
                   help=f"backend[/path][:profile] (default: {DEFAULT_SOLVER})")
    p.add_argument("--form", choices=FORMS, default=DEFAULT_FORM,
                   help="reduced: activations only, multipliers from the equations of motion; "
                        f"full: activations and multipliers (default: {DEFAULT_FORM})")


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("run", help="solve cases and write their data reports",
                       description="Solve every frame of one or more cases and write the data "
                                   "report into OUT/<case>/. Exit code 1 if any frame fails "
                                   "certification, 2 for a usage or model error.")
    p.add_argument("case", help="a case file (.toml), a shipped case name (case1 … case5) "
                                "or 'all' for every shipped case")
    p.add_argument("--out", default="results", type=output_folder,
                   help="output folder (default: results)")
    add_solver_options(p)
    p.add_argument("--formulation", choices=FORMULATIONS, default="fcc",
                   help="multibody formulation: fcc (FCC-GRB, default) or euler (Cartesian "
                        "coordinates with Euler parameters)")
    robustness.add_arguments(p)  # --reserves, --fallback, --time-limit
    p.add_argument("--format", choices=OUTPUT_FORMATS, default="report",
                   help="report: the data report (always written); tidy: also OUT/tidy.csv, "
                        "one long table (case, time, mtu, quantity, value, unit)")
    quiet = p.add_mutually_exclusive_group()
    quiet.add_argument("--quiet", "-q", action="store_true",
                       help="print nothing but errors")
    quiet.add_argument("--json", action="store_true",
                       help="print the cases' summaries as one JSON document (for scripts)")
    p.set_defaults(func=run)


def case_list(name: str) -> list[str]:
    return shipped_cases() if name == "all" else [name]


def run(args: argparse.Namespace) -> int:
    start = time.perf_counter()
    options = robustness.options(args)
    cases = [load_case(name) for name in case_list(args.case)]
    for case in cases:  # refuse before computing anything, so nothing is written
        check_target(args.out / case.name)
    done = []
    with progress.progress(len(cases), "mskqp run",
                           progress.wanted(args.quiet or args.json)) as bar:
        for case in cases:
            bar.set_postfix_str(case.name)
            result = solve(case, solver=args.solver, form=args.form,
                           formulation=args.formulation, **options)
            done.append((result, write_case(result, args.out)))
            bar.update()
    failed = sum(len(r.failures) for r, _ in done)
    if args.format == "tidy":
        from ..report.series import series_of
        from ..report.tidy import write_tidy

        tidy = write_tidy(args.out / "tidy.csv", [series_of(r) for r, _ in done])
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
