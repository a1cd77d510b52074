"""``mskqp bench``: the QP-backend comparison, in modes.

``mskqp bench [solvers] …`` (the default mode) runs the comparison and writes its
data and report; ``mskqp bench report DIR`` regenerates the report from the data.
More modes register in :data:`MODES` (name -> function adding its parser).
"""

from __future__ import annotations

import argparse
import shlex
import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

from ..errors import MskqpError
from ..model.objective import NAMES as OBJECTIVE_NAMES
from ..problem.static_optimization import FORMS
from . import progress

DEFAULT_MODE = "solvers"


def _names(values: list[str] | None) -> list[str] | None:
    """Accept ``--cases a b`` and ``--cases a,b`` (a generated chain's spec stays whole)."""
    if not values:
        return None
    return [v for item in values
            for v in ([item] if item.startswith("chain:") else item.split(",")) if v]


def _needs(module: str) -> None:
    try:
        __import__(module)
    except ImportError:
        raise MskqpError(f"mskqp bench needs {module}: pip install 'mskqp[bench]'") from None


def _command() -> str:
    return "mskqp " + shlex.join(sys.argv[1:])


def _output_options(p: argparse.ArgumentParser, block: str) -> None:
    p.add_argument("--out", type=Path, required=True, help="output folder")
    p.add_argument("--readme", type=Path, help=f"also rewrite this README's {block} block")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def _cases_option(p: argparse.ArgumentParser) -> None:
    p.add_argument("--cases", nargs="+", metavar="CASE",
                   help="shipped case names, case files or chain specs (default: every "
                        "shipped case)")


def _threads_option(p: argparse.ArgumentParser) -> None:
    p.add_argument("--threads", type=int, default=1,
                   help="BLAS threads during the run (default 1, as OpenSim and SLSQP use; "
                        "0: no limit)")


@contextmanager
def _progress(total: int, unit: str, args: argparse.Namespace) -> Iterator[Callable[[str], None]]:
    """A progress bar on a terminal's stderr (unless --no-progress); yields step(label)."""
    enabled = progress.wanted(args.no_progress)
    with progress.progress(total, "mskqp bench", enabled, unit=unit) as bar:
        def step(label: str) -> None:
            bar.set_postfix_str(label, refresh=False)
            bar.update(1)

        yield step


def register_solvers(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "solvers", help="compare QP backends on the cases (default mode)",
        description="Solve every case × solver × path × profile × form × objective, judge "
                    "every frame, "
                    "write OUT/results.csv, OUT/frames/, OUT/report.md and the plots. "
                    "Resumable: runs already in OUT/results.csv are kept and skipped.")
    _cases_option(p)
    p.add_argument("--solvers", nargs="+", metavar="SOLVER",
                   help="backend or backend/path (default: every installed backend but the "
                        "cvxpy reference, every path it has)")
    p.add_argument("--profiles", nargs="+", metavar="PROFILE",
                   help="default, low, mid, high, tight (default: all)")
    p.add_argument("--forms", nargs="+", metavar="FORM", help=f"{', '.join(FORMS)} (default: both)")
    p.add_argument("--objectives", nargs="+", metavar="OBJECTIVE",
                   help=f"{OBJECTIVE_NAMES} (default: stress); each runs on the backends that "
                        "can take it")
    p.add_argument("--repeat", type=int, default=1,
                   help="passes through each sequence; times are per-frame medians (default 1)")
    p.add_argument("--quick", action="store_true",
                   help=f"only profile {QUICK[0][0]} and the {QUICK[1][0]} form (unless "
                        "--profiles or --forms say otherwise): about a minute instead of the "
                        "full comparison's quarter of an hour")
    _output_options(p, "results")
    p.set_defaults(func=run_solvers)


def run_solvers(args: argparse.Namespace) -> int:
    from ..bench.runner import expand, run_bench
    from ..bench.report import write_report

    _needs("matplotlib")
    profiles, forms = _names(args.profiles), _names(args.forms)
    if args.quick:
        profiles, forms = profiles or list(QUICK[0]), forms or list(QUICK[1])
    configs = expand(_names(args.cases), _names(args.solvers), profiles, forms,
                     _names(args.objectives))
    with _progress(len(configs), "run", args) as step:
        store = run_bench(args.out, configs, args.repeat, lambda config: step(config.key),
                          command=_command())
    report = write_report(args.out, args.readme)
    print(outcome(store.rows(), store.results_path, report))
    return 0


QUICK = (("high",), ("reduced",))  # --quick: these profiles and forms


def outcome(rows: list[dict], results: Path, report: Path) -> str:
    """The closing lines of a comparison: what was run, and what failed frames mean here."""
    failed = sum(r["failed_frames"] > 0 for r in rows)
    frames = sum(int(r["frames"]) for r in rows)
    bad = sum(int(r["failed_frames"]) for r in rows)
    text = f"{len(rows)} runs ({frames} frames) in {results} -> {report}"
    if failed:
        text += (f"\n{failed} of the runs have frames the judging failed ({bad} frames in all): "
                 "a solver's answer outside its profile's tolerance; "
                 "that is what the comparison measures, not an error of the bench (see "
                 "'Failed frames' in the report)")
    return text


def register_peers(sub: argparse._SubParsersAction) -> None:
    from ..bench.defaults import PEERS

    p = sub.add_parser(
        "peers", help="frames per second of mskqp, the classical NLP (SLSQP) and OpenSim",
        description="Time, side by side in one process: mskqp.solve with default settings, the "
                    "benchmark's per-frame nonlinear program with scipy's SLSQP, and OpenSim's "
                    "StaticOptimization on the exported models (needs the [opensim] extra; "
                    "skipped otherwise). Writes OUT/times.csv, OUT/accuracy.csv, OUT/meta.json "
                    "and OUT/report.md. Exit 1 if a peer gives no valid answer.")
    _cases_option(p)
    p.add_argument("--peers", nargs="+", choices=PEERS, default=list(PEERS),
                   help="which peers (mskqp always; default: all)")
    p.add_argument("--repeat", type=int, default=5, help="timed passes; medians (default 5)")
    p.add_argument("--frames", type=int, metavar="N",
                   help="only the first N frames of each case (quick runs)")
    _threads_option(p)
    _output_options(p, "peers")
    p.set_defaults(func=run_peers)


def run_peers(args: argparse.Namespace) -> int:
    from ..bench import peers

    cases = _names(args.cases) or None
    names, stages = peers.plan(cases, tuple(args.peers))
    total = args.repeat * len(names) * len(stages)
    if "opensim" in args.peers and peers.opensim_peer.opensim_module() is None:
        print("OpenSim is not installed (pip install 'mskqp[opensim]'): its timings are skipped",
              file=sys.stderr)
    with _progress(total, "pass", args) as step:
        try:
            peers.run_peers(args.out, cases, args.repeat, tuple(args.peers), args.frames,
                            args.threads or None, step, _command())
        except (peers.PeerFailure, peers.nlp.BaselineFailure) as exc:
            print(f"mskqp: error: {exc}", file=sys.stderr)
            return 1
    from ..bench.files import read_peers
    from ..bench.peers_report import summary, write_peers_report

    report = write_peers_report(args.out, args.readme)
    for label, ratio in summary(read_peers(args.out)[0])["ratios"]:
        print(f"{label}: {ratio:,.1f}x")
    print(f"-> {report}")
    return 0


def register_scaling(sub: argparse._SubParsersAction) -> None:
    from ..bench import defaults as sc

    p = sub.add_parser(
        "scaling", help="µs per frame and peak memory against model size and frames",
        description="Solve generated chains (N bodies × K MTUs per joint; one model over "
                    "more and more frames) with mskqp.solve's default settings; write "
                    "OUT/scaling.csv, OUT/stages.csv, OUT/profile.txt, OUT/meta.json, "
                    "OUT/report.md and the plots. A series stops at the first point slower "
                    "than --budget (or expected to be); later points are listed as skipped.")
    p.add_argument("--bodies", nargs="+", type=int, default=list(sc.DEFAULT_BODIES),
                   metavar="N", help="chain lengths (default: %(default)s)")
    p.add_argument("--mtus-per-joint", nargs="+", type=int, default=list(sc.DEFAULT_PER_JOINT),
                   metavar="K", help="MTUs per joint (default: %(default)s)")
    p.add_argument("--size-frames", type=int, default=sc.DEFAULT_SIZE_FRAMES, metavar="F",
                   help="frames of the size series (default: %(default)s)")
    p.add_argument("--frames", nargs="+", type=int, default=list(sc.DEFAULT_FRAMES), metavar="F",
                   help="frames of the frames series (default: %(default)s)")
    p.add_argument("--frames-model", default=sc.DEFAULT_FRAMES_MODEL, metavar="SPEC",
                   help="the chain of the frames series (default: %(default)s)")
    p.add_argument("--seed", type=int, default=1, help="seed of the size series (default 1)")
    p.add_argument("--repeat", type=int, default=3, help="solves per point; median (default 3)")
    p.add_argument("--budget", type=float, default=30.0, metavar="S",
                   help="seconds a point may take (measured, or expected from the previous "
                        "point) before its series stops (default 30)")
    p.add_argument("--profile", default="auto", metavar="SPEC",
                   help="a chain spec to run under cProfile; 'auto' (default): the 20-body, "
                        "200-MTU point or the largest measured; 'none': no profile")
    _threads_option(p)
    _output_options(p, "scaling")
    p.set_defaults(func=run_scaling)


def run_scaling(args: argparse.Namespace) -> int:
    from ..bench import scaling as sc

    _needs("matplotlib")
    points = sc.grid(args.bodies, args.mtus_per_joint, args.size_frames, args.frames,
                     args.frames_model, args.seed)
    with _progress(len(points), "point", args) as step:
        sc.run_scaling(args.out, points, args.repeat, args.budget,
                       None if args.profile == "none" else args.profile,
                       args.threads or None, lambda point: step(point.spec), _command())
    from ..bench.files import read_scaling
    from ..bench.scaling_report import verdicts, write_scaling_report

    report = write_scaling_report(args.out, args.readme)
    rows = read_scaling(args.out)[0]
    for line in verdicts(rows):
        print(line.replace("**", ""))
    print(f"-> {report}")
    return 0


def register_report(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("report", help="regenerate report.md (and plots) from a bench folder",
                       description="Regenerate DIR/report.md and its plots from the data files "
                                   "of a folder written by mskqp bench solvers, peers or scaling.")
    p.add_argument("dir", type=Path, help="a folder written by mskqp bench")
    p.add_argument("--readme", type=Path, help="also rewrite this README's block of that mode")
    p.set_defaults(func=run_report)


def run_report(args: argparse.Namespace) -> int:
    from ..bench.peers_report import write_peers_report
    from ..bench.report import write_report
    from ..bench.scaling_report import write_scaling_report

    _needs("matplotlib")
    writers = {"times.csv": (write_peers_report, "peers"),
               "scaling.csv": (write_scaling_report, "scaling"),
               "results.csv": (write_report, "solvers")}
    writer = next((w for name, (w, _) in writers.items() if (args.dir / name).exists()), None)
    if writer is None:
        raise MskqpError(f"{args.dir}: no mskqp bench data here: none of "
                         + ", ".join(f"{name} (mskqp bench {mode})"
                                     for name, (_, mode) in writers.items())
                         + "; give the --out folder of a bench run")
    try:
        print(writer(args.dir, args.readme))
    except ValueError as exc:
        raise MskqpError(str(exc)) from None
    return 0


MODES: dict[str, Callable[[argparse._SubParsersAction], None]] = {
    "solvers": register_solvers,
    "peers": register_peers,
    "scaling": register_scaling,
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
