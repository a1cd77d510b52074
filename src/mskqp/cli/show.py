"""``mskqp show``: print a model (a shipped case or a case file)."""

from __future__ import annotations

import argparse

from ..overview import describe
from ..model import load_case


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("show", help="print a model: bodies, joints, drivers, MTUs",
                       description="Print a model's bodies, joints, drivers, degrees of freedom "
                                   "and MTUs with their parameters and the joints they span.")
    p.add_argument("case", help="a shipped case name (case1 … case5) or a case file (.toml)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    print(describe(load_case(args.case)))
    return 0
