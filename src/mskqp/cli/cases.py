"""``mskqp cases``: the shipped cases, one line each; generated chains written as case files."""

from __future__ import annotations

import argparse
from pathlib import Path

from ..pipeline.cases import load_case, shipped_cases

GENERATED = "chain:bodies=N,mtus=K[,seed=S,…]"


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("cases", help="list the shipped cases; write a generated chain",
                       description="List the cases shipped with mskqp, with a one-line "
                                   f"description. Generated chains ({GENERATED}: N bodies, K "
                                   "MTUs per joint) are accepted wherever a case is; --write "
                                   "saves one as a case file.")
    p.add_argument("--write", nargs=2, metavar=("SPEC", "FILE"),
                   help="write the generated case SPEC (e.g. chain:bodies=20,mtus=10,seed=1) "
                        "to FILE (.toml)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if args.write:
        from ..generate.chains import write_spec

        spec, path = args.write
        print(f"wrote {write_spec(spec, Path(path))} ({len(load_case(spec).model.mtus)} MTUs)")
        return 0
    names = shipped_cases()
    width = max(map(len, names))
    for name in names:
        print(f"{name:<{width}}  {load_case(name).model.description}")
    print(f"\ngenerated chains: {GENERATED} (N bodies, K MTUs per joint; docs/model-format.md)")
    return 0
