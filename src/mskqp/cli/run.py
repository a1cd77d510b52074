"""``mskqp run``: solve cases and write their data reports."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from ..model import load_case, shipped_cases
from ..qp.build import FORMS
from ..report.folder import check_target
from ..solve import DEFAULT_SOLVER, solve
from . import robustness


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("run", help="solve cases and write their data reports",
                       description="Solve every frame of one or more cases and write the data "
                                   "report into OUT/<case>/. Exit code 1 if any frame fails "
                                   "certification, 2 for a usage or model error.")
    p.add_argument("case", help="a case file (.toml), a shipped case name (case1 … case5) "
                                "or 'all' for every shipped case")
    p.add_argument("--out", default="results", type=Path, help="output folder (default: results)")
    p.add_argument("--solver", default=DEFAULT_SOLVER,
                   help=f"backend[/path][:profile] (default: {DEFAULT_SOLVER})")
    p.add_argument("--form", choices=FORMS, default="full",
                   help="full: activations and multipliers; reduced: activations only")
    robustness.add_arguments(p)
    p.set_defaults(func=run)


def case_list(name: str) -> list[str]:
    return shipped_cases() if name == "all" else [name]


def run(args: argparse.Namespace) -> int:
    failed = 0
    start = time.perf_counter()
    cases = [load_case(name) for name in case_list(args.case)]
    for case in cases:  # refuse before computing anything, so nothing is written
        check_target(args.out / case.name)
    for case in cases:
        result = solve(case, solver=args.solver, form=args.form, **robustness.options(args))
        folder = result.write(args.out)
        bad = result.failures
        failed += len(bad)
        total = sum(result.timings.values())
        peaks = ", ".join(f"{k} {v:.4f}" for k, v in result.peak_activation().items())
        print(f"{result.case.name}: {len(result.t)} frames, {len(bad)} failed, "
              f"{total:.2f} s -> {folder}  (peak a: {peaks})")
        for failure in bad[:10]:
            print(f"  FAILED {failure}", file=sys.stderr)
        if len(bad) > 10:
            print(f"  … and {len(bad) - 10} more failed frames (see optimization.txt)",
                  file=sys.stderr)
        robustness.report(result)
    print(f"done in {time.perf_counter() - start:.2f} s")
    if failed:
        print(f"mskqp: {failed} frame(s) failed certification; their activation-dependent "
              "values are written as nan", file=sys.stderr)
        return 1
    return 0
