"""``mskqp cases``: the shipped cases, one line each."""

from __future__ import annotations

import argparse

from ..model import load_case, shipped_cases


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("cases", help="list the shipped cases",
                       description="List the cases shipped with mskqp, with a one-line description.")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    names = shipped_cases()
    width = max(map(len, names))
    for name in names:
        print(f"{name:<{width}}  {load_case(name).description}")
    return 0
