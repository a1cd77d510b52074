"""``mskqp compare-formulations``: solve cases with both formulations and compare them."""

from __future__ import annotations

import argparse
import sys

from ..validation.formulations import compare_formulations, format_table
from .run import add_solver_options, case_list


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "compare-formulations", help="cross-validate FCC-GRB against Euler parameters",
        description="Solve each case with FCC-GRB and with Cartesian coordinates and Euler "
                    "parameters, and print the largest difference of every data-report "
                    "column and of the joint and driver multipliers, with both formulations' "
                    "kinematic constraint violations. Exit code 1 if a difference exceeds "
                    "its tolerance (activations 1e-8, everything else 1e-9 in its unit) or "
                    "a frame fails certification, 2 for a usage or model error.")
    p.add_argument("case", help="a case file (.toml), a shipped case name or 'all'")
    add_solver_options(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    comparisons = [compare_formulations(name, solver=args.solver, form=args.form)
                   for name in case_list([args.case])]
    a, b = comparisons[0].formulations
    print(f"largest |{a} - {b}| over all frames (and MTUs), solver {args.solver}, "
          f"form {args.form}")
    print(format_table(comparisons))
    bad = [c for c in comparisons if not c.ok]
    for c in bad:
        for d in c.failing:
            print(f"mskqp: {c.case}: {d.name} differs by {d.max_abs:.3g} {d.unit} "
                  f"> {d.tolerance:g}", file=sys.stderr)
        for form, n in c.failed_frames.items():
            if n:
                print(f"mskqp: {c.case}: {n} frame(s) failed certification with {form}",
                      file=sys.stderr)
    if bad:
        return 1
    print(f"all {len(comparisons)} case(s) agree within tolerance")
    return 0
