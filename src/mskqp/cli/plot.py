"""``mskqp plot``: figures of written results (activation and forces; muscle kinematics)."""

from __future__ import annotations

import argparse
from pathlib import Path

from ..errors import MskqpError
from ..report.folder import DERIVED


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("plot", help="plot written results (Fig. 8-like figures)",
                       description="Plot the results 'mskqp run' wrote: per case a figure of "
                                   "activation, MTU, CE and PE force (the benchmark's Fig. 8) and "
                                   "one of muscle kinematics (l_MT, l_M/l0, α, f_l, f_v). Needs "
                                   "the [plot] extra.")
    p.add_argument("results", type=Path,
                   help="a case's results folder (results/case5) or a folder of them (results)")
    p.add_argument("--out", type=Path, metavar="FILE.png",
                   help="the forces figure (FILE-kinematics.png beside it; with several cases "
                        "FILE-<case>.png …); default: <case folder>/<case>-forces.png and "
                        "<case>-kinematics.png")
    p.add_argument("--show", action="store_true", help="also show the figures in a window")
    p.set_defaults(func=run)


def _targets(folder: Path, case: str, out: Path | None, several: bool) -> tuple[Path, Path]:
    if out is None:
        forces, kinematics = DERIVED  # beside the data, replaced with them by mskqp run
        return folder / forces.format(case=case), folder / kinematics.format(case=case)
    stem = f"{out.stem}-{case}" if several else out.stem
    suffix = out.suffix or ".png"
    return out.with_name(stem + suffix), out.with_name(f"{stem}-kinematics{suffix}")


def run(args: argparse.Namespace) -> int:
    from ..report.plots import forces_figure, kinematics_figure  # checks matplotlib
    from ..report.reader import case_folders, read_case

    folders = case_folders(args.results)
    pyplot = _pyplot() if args.show else None
    for folder in folders:
        series = read_case(folder)
        for target, make in zip(_targets(folder, series.case, args.out, len(folders) > 1),
                                (forces_figure, kinematics_figure)):
            fig = make(series, fig=pyplot.figure() if pyplot else None)
            try:
                target.parent.mkdir(parents=True, exist_ok=True)
                fig.savefig(target, dpi=150)
            except (OSError, ValueError) as exc:
                raise MskqpError(f"{target}: cannot write the figure ({exc})") from None
            print(f"wrote {target}")
    if pyplot:
        pyplot.show()
    return 0


def _pyplot():
    import matplotlib.pyplot as pyplot

    if pyplot.get_backend().lower() in ("agg", "pdf", "ps", "svg", "pgf", "cairo", "template"):
        raise MskqpError("--show needs a display and an interactive matplotlib backend "
                         f"(this one is '{pyplot.get_backend()}'); the figures are written "
                         "without --show")
    return pyplot
