"""``mskqp plot``: figures of written results (activation and forces; muscle kinematics)."""

from __future__ import annotations

import argparse
import sys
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
    p.add_argument("--show", action="store_true",
                   help="also show the figures in a window (they are written either way)")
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
    window = _Window() if args.show else None
    for folder in folders:
        series = read_case(folder)
        for target, make in zip(_targets(folder, series.case, args.out, len(folders) > 1),
                                (forces_figure, kinematics_figure)):
            fig = make(series, fig=window.figure() if window else None)
            try:
                target.parent.mkdir(parents=True, exist_ok=True)
                fig.savefig(target, dpi=150)
            except (OSError, ValueError) as exc:
                raise MskqpError(f"{target}: cannot write the figure ({exc})") from None
            print(f"wrote {target}")
    if window:
        window.show()
    return 0


_FILE_BACKENDS = ("agg", "pdf", "ps", "svg", "pgf", "cairo", "template")


class _Window:
    """Figures for --show: pyplot's where an interactive backend can open a window, else
    plain figures (written all the same) and, at the end, a line saying why none opened."""

    def __init__(self) -> None:
        import matplotlib.pyplot as pyplot

        self.pyplot, self.failed = pyplot, None
        backend = pyplot.get_backend()
        if backend.lower() in _FILE_BACKENDS:
            self.failed = (f"matplotlib's backend '{backend}' draws no window: no display "
                           "here, or MPLBACKEND names a file backend")

    def figure(self):
        if self.failed is None:
            try:
                return self.pyplot.figure()
            except Exception as exc:  # a GUI toolkit without a display raises its own error
                self.failed = f"matplotlib could not open a window ({exc})"
        return None  # a figure without pyplot: written, never shown

    def show(self) -> None:
        if self.failed is None:
            self.pyplot.show()
        else:
            print(f"mskqp: --show: {self.failed}; the figures are written (above)",
                  file=sys.stderr)
