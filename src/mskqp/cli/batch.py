"""``mskqp batch``: run every trial of a plan, on all cores or on a Dask cluster."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path
from typing import Any

from . import progress


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("batch", help="run a study: every model, motion and parameter sample "
                                     "of a plan",
                       description="Solve every trial of a plan (models × motions × parameter "
                                   "samples, docs/batch.md) on all cores or on a Dask cluster; "
                                   "each trial's data report goes to DIR/trials/<id>/, the "
                                   "study to DIR/trials.csv, DIR/results.parquet and "
                                   "DIR/figures/. A "
                                   "killed batch resumes with the same command. Exit code 1 if "
                                   "any trial failed, 2 for a bad plan or usage error.")
    p.add_argument("plan", type=Path, help="the plan file (TOML)")
    p.add_argument("--out", type=Path, required=True, metavar="DIR",
                   help="the batch folder (created; reused to resume)")
    p.add_argument("--jobs", type=int, metavar="N",
                   help="trials at once in local worker processes (default: every core)")
    p.add_argument("--dask", metavar="ADDRESS",
                   help="run the trials on the Dask scheduler at ADDRESS (tcp://HOST:PORT)")
    p.add_argument("--quiet", "-q", action="store_true", help="print nothing but errors")
    p.set_defaults(func=run)


# After a batch is interrupted or killed, loky's resource tracker (a process of its own)
# removes the semaphores the batch's worker pool left and says so on stderr: nothing for
# the user to do, so the command's child processes keep that to themselves.
QUIET_TRACKER = "ignore:resource_tracker:UserWarning:joblib.externals.loky.backend.resource_tracker"


def run(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from ..batch import run as run_batch

    warnings = os.environ.get("PYTHONWARNINGS", "")
    if QUIET_TRACKER not in warnings:
        os.environ["PYTHONWARNINGS"] = f"{warnings},{QUIET_TRACKER}" if warnings else QUIET_TRACKER

    def on_trial(record: dict[str, Any]) -> None:
        if record["status"] != "ok":  # tqdm.write keeps a bar on the terminal intact
            tqdm.write(f"  FAILED trial {record['id']} [{record['model']}]: "
                       f"{record['reason']}", file=sys.stderr)

    def bar(total: int):
        return progress.progress(total, "mskqp batch", progress.wanted(args.quiet), "trial")

    s = run_batch(args.plan, out=args.out, jobs=args.jobs, dask=args.dask, progress=bar,
                  on_trial=on_trial)
    if not args.quiet:
        if s.nothing_to_do:
            print(f"{s.name}: all {s.trials} trials are done in {s.out}; nothing to do")
        else:
            where = f"on {args.dask}" if args.dask else \
                f"{s.workers} worker{'s' if s.workers != 1 else ''}"
            print(f"{s.name}: {s.trials} trials, {s.ran} run now"
                  + (f" ({where})" if s.ran else "")
                  + f", {s.reused} already done, in {s.seconds:.2f} s")
            for path in s.outputs:
                print(f"  -> {path}")
    if s.failed:
        print(f"mskqp: {len(s.failed)} of {s.trials} trial(s) failed or could not be solved; "
              f"see the status and reason columns of {s.out / 'trials.csv'}", file=sys.stderr)
        return 1
    return 0
