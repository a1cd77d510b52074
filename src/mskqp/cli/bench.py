"""``mskqp bench``: the QP-backend comparison, in modes.

``mskqp bench [solvers] …`` (the default mode) runs the comparison and writes its
data and report; ``mskqp bench report DIR`` regenerates the report from the data.
More modes register in :data:`MODES` (name -> function adding its parser).
"""

from __future__ import annotations

import argparse
import shlex
import sys
from pathlib import Path
from typing import Callable

from ..errors import MskqpError
from ..qp.build import FORMS

DEFAULT_MODE = "solvers"


def _names(values: list[str] | None) -> list[str] | None:
    """Accept ``--cases a b`` and ``--cases a,b``."""
    if not values:
        return None
    return [v for item in values for v in item.split(",") if v]


def _needs(module: str) -> None:
    try:
        __import__(module)
    except ImportError:
        raise MskqpError(f"mskqp bench needs {module}: pip install 'mskqp[bench]'") from None


def register_solvers(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "solvers", help="compare QP backends on the cases (default mode)",
        description="Solve every case × solver × path × profile × form, judge every frame, "
                    "write OUT/results.csv, OUT/frames/, OUT/report.md and the plots. "
                    "Resumable: runs already in OUT/results.csv are kept and skipped.")
    p.add_argument("--cases", nargs="+", metavar="CASE",
                   help="shipped case names or case files (default: every shipped case)")
    p.add_argument("--solvers", nargs="+", metavar="SOLVER",
                   help="backend or backend/path (default: every installed backend but the "
                        "cvxpy reference, every path it has)")
    p.add_argument("--profiles", nargs="+", metavar="PROFILE",
                   help="default, low, mid, high, tight (default: all)")
    p.add_argument("--forms", nargs="+", metavar="FORM", help=f"{', '.join(FORMS)} (default: both)")
    p.add_argument("--repeat", type=int, default=1,
                   help="passes through each sequence; times are per-frame medians (default 1)")
    p.add_argument("--out", type=Path, required=True, help="output folder")
    p.add_argument("--readme", type=Path, help="also rewrite this README's results block")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=run_solvers)


def run_solvers(args: argparse.Namespace) -> int:
    from ..comparison import expand, run_bench
    from ..comparison.report import write_report

    _needs("matplotlib")
    _needs("tqdm")
    from tqdm import tqdm

    configs = expand(_names(args.cases), _names(args.solvers), _names(args.profiles),
                     _names(args.forms))
    with tqdm(total=len(configs), unit="run", disable=args.no_progress, file=sys.stderr) as bar:
        def progress(config) -> None:
            bar.set_postfix_str(config.key, refresh=False)
            bar.update(1)

        store = run_bench(args.out, configs, args.repeat, progress,
                          command="mskqp " + shlex.join(sys.argv[1:]))
    report = write_report(args.out, args.readme)
    rows = store.rows()
    failed = sum(r["failed_frames"] > 0 for r in rows)
    print(f"{len(rows)} runs in {store.results_path} ({failed} with failed frames) -> {report}")
    return 0


def register_report(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("report", help="regenerate report.md and the plots from a bench folder",
                       description="Regenerate DIR/report.md, DIR/time_per_frame.png and "
                                   "DIR/error_vs_time.png from DIR/results.csv and DIR/frames/.")
    p.add_argument("dir", type=Path, help="a folder written by mskqp bench")
    p.add_argument("--readme", type=Path, help="also rewrite this README's results block")
    p.set_defaults(func=run_report)


def run_report(args: argparse.Namespace) -> int:
    from ..comparison.report import write_report

    _needs("matplotlib")
    try:
        print(write_report(args.dir, args.readme))
    except ValueError as exc:
        raise MskqpError(str(exc)) from None
    return 0


MODES: dict[str, Callable[[argparse._SubParsersAction], None]] = {
    "solvers": register_solvers,
    "report": register_report,
}


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("bench", help="compare QP backends (modes: " + ", ".join(MODES) + ")",
                       description="Compare QP backends on the cases. Modes: "
                                   + ", ".join(MODES) + f"; without a mode, '{DEFAULT_MODE}'.")
    modes = p.add_subparsers(dest="mode", required=True, metavar="MODE")
    for add in MODES.values():
        add(modes)


def with_default_mode(argv: list[str]) -> list[str]:
    """``mskqp bench --out X`` means ``mskqp bench solvers --out X``."""
    if argv[:1] == ["bench"] and (len(argv) == 1 or argv[1] not in (*MODES, "-h", "--help")):
        return ["bench", DEFAULT_MODE, *argv[1:]]
    return argv
