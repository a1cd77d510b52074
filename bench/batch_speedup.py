"""Speed of mskqp batch: --jobs 1 against --jobs 2 and a Dask LocalCluster, same results.

Run on purpose, not in CI::

    python bench/batch_speedup.py                  # 64 trials of case 5, 3 rounds
    python bench/batch_speedup.py --trials 64 --rounds 5 --large 2048

Each run is a fresh process (``python -c 'mskqp.batch.run(...)'``, what ``mskqp batch``
does), timed from outside, so interpreter start, imports, worker start-up, the tables
and the figure are all in the figure. Rounds alternate --jobs 1 and --jobs 2, so a change
of the machine's load (the machine may be shared) affects both alike; the load average is
printed with each round. The Dask cluster (2 workers of 1 thread, loopback interface) is
started after them (its idle processes would slow the local runs by about 15 %) and once,
as a running cluster would be; its first batch imports mskqp in the workers, later ones
find it imported.

Reported per engine: the wall time of the whole command and of running the trials
(reaching the engine to the last trial written), the speed-up against --jobs 1, and the
per-trial overhead: for --jobs 1 the command's time minus the summed solve times, per
trial (split into the trial's data report and values, made by the worker, and the
writing of its folder by the batch process); for parallel runs the worker time not
spent solving, (workers × trial phase − Σ solve) / trials. Every engine's results must
be bit-identical to --jobs 1's.

On a shared machine, wall times include waiting for a core; the CPU times (of the batch
process, and of each trial's thread) do not. From them, an estimate of the wall time on
idle cores: the batch process's CPU time for --jobs 1; for --jobs 2 that of the batch
process (as if none of it overlapped the workers) plus half the trials' CPU time.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

PLAN = """
name = "f0-sweep"
models = ["case5"]
[sample]
method = "lhs"
n = {n}
seed = 7
[[sample.vary]]
mtus = "*"
parameter = "F0"
scale = [0.9, 1.1]
"""
PROGRAM = """
import gc, json, resource, sys
from pathlib import Path
import mskqp.batch
kwargs = json.loads(sys.argv[3])
s = mskqp.batch.run(sys.argv[1], out=sys.argv[2], **kwargs)
me = resource.getrusage(resource.RUSAGE_SELF)
records = [json.loads(p.read_text()) for p in Path(sys.argv[2]).glob("trials/*/trial.json")]
print(json.dumps({"trials_s": s.trials_s, "solve_s": s.solve_s, "ran": s.ran,
                  "workers": s.workers, "failed": len(s.failed),
                  "batch_cpu_s": me.ru_utime + me.ru_stime,
                  "trial_cpu_s": sum(r["cpu_s"] for r in records),
                  "trial_wall_s": sum(r["wall_s"] for r in records),
                  "solve_cpu_s": sum(r["solve_cpu_s"] for r in records)}))
gc.freeze()  # how the mskqp command ends (mskqp.cli.console)
"""


def run_batch(plan: Path, out: Path, **kwargs) -> dict:
    shutil.rmtree(out, ignore_errors=True)
    start = time.perf_counter()
    done = subprocess.run([sys.executable, "-c", PROGRAM, str(plan), str(out),
                           json.dumps(kwargs)], check=True, capture_output=True, text=True)
    wall = time.perf_counter() - start
    info = json.loads(done.stdout.strip().splitlines()[-1])
    info["wall_s"] = wall
    return info


def fingerprint(out: Path) -> tuple[bytes, str]:
    """results.parquet and trials.csv without wall_s: what must be bit-identical."""
    with open(out / "trials.csv", newline="") as fh:
        table = list(csv.reader(fh))
    k = table[0].index("wall_s")
    return (out / "results.parquet").read_bytes(), "\n".join(",".join(r[:k] + r[k + 1:])
                                                             for r in table)


def overhead_ms(info: dict, trials: int) -> float:
    if info["workers"] == 1:
        return 1e3 * (info["wall_s"] - info["solve_s"]) / trials
    return 1e3 * (info["workers"] * info["trials_s"] - info["solve_s"]) / trials


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--trials", type=int, default=64)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--large", type=int, default=0,
                    help="also run one plan of this many trials with --jobs 2")
    ap.add_argument("--no-dask", action="store_true")
    args = ap.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="mskqp-batch-bench-"))
    plan = tmp / "plan.toml"
    plan.write_text(PLAN.format(n=args.trials))
    engines = {"jobs 1": {"jobs": 1}, "jobs 2": {"jobs": 2}}
    times: dict[str, list[dict]] = {name: [] for name in engines}
    reference = None

    def rounds(which: dict[str, dict]) -> None:
        nonlocal reference
        for r in range(args.rounds):
            for name, kwargs in which.items():
                out = tmp / name.replace(" ", "")
                info = run_batch(plan, out, **kwargs)
                assert info["ran"] == args.trials and info["failed"] == 0, info
                fp = fingerprint(out)
                reference = reference or fp
                assert fp == reference, f"{name}: results differ from the first run"
                times.setdefault(name, []).append(info)
                print(f"round {r + 1} {name:9s} wall {info['wall_s']:6.2f} s  trials "
                      f"{info['trials_s']:6.2f} s  solve {info['solve_s']:5.2f} s  load "
                      f"{os.getloadavg()[0]:.2f}", flush=True)

    # the local engines first: a running cluster's idle processes (heartbeats, the
    # scheduler's loop) take a share of the cores, measured at about 15 % here
    rounds(engines)
    if not args.no_dask:
        from distributed import LocalCluster

        cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                               host="127.0.0.1", dashboard_address="127.0.0.1:0")
        try:
            rounds({"dask 2x1": {"dask": cluster.scheduler_address}})
        finally:
            cluster.close()
    print(f"\n{args.trials} trials of case 5, LHS over F0 (scale [0.9, 1.1], every MTU); "
          f"{os.cpu_count()} cores; median of {args.rounds} rounds (min in brackets); "
          "results bit-identical across engines: yes")
    base = statistics.median(i["wall_s"] for i in times["jobs 1"])
    base_trials = statistics.median(i["trials_s"] for i in times["jobs 1"])
    print(f"{'engine':9s} {'command s':>14s} {'speed-up':>8s} {'trials s':>14s} "
          f"{'speed-up':>8s} {'overhead ms/trial':>18s}")
    for name, runs in times.items():
        wall = statistics.median(i["wall_s"] for i in runs)
        phase = statistics.median(i["trials_s"] for i in runs)
        over = statistics.median(overhead_ms(i, args.trials) for i in runs)
        print(f"{name:9s} {wall:7.2f} ({min(i['wall_s'] for i in runs):5.2f}) "
              f"{base / wall:7.2f}x {phase:7.2f} ({min(i['trials_s'] for i in runs):5.2f}) "
              f"{base_trials / phase:7.2f}x {over:18.1f}")
    one = times["jobs 1"]
    solve = statistics.median(i["solve_s"] for i in one) / args.trials
    trial = statistics.median(i["trial_wall_s"] for i in one) / args.trials
    gather = statistics.median(i["trials_s"] - i["trial_wall_s"] for i in one) / args.trials
    print(f"per trial (jobs 1, wall): solve {1e3 * solve:.1f} ms, data report and values "
          f"{1e3 * (trial - solve):.1f} ms, writing its folder {1e3 * gather:.1f} ms")
    # CPU accounting, unaffected by other processes on the machine: the batch process's
    # own CPU time (everything for --jobs 1; for --jobs 2 the plan, the writing and the
    # tables, counted as if none of it overlapped the workers) and each trial's CPU time
    print("\nCPU time (what the machine's load does not change), median over rounds:")
    print(f"{'engine':9s} {'batch process s':>15s} {'trials s':>9s} {'solve s':>8s} "
          f"{'per trial ms':>12s} {'idle 2-core estimate s':>23s}")
    estimate = {}
    for name, runs in times.items():
        batch = statistics.median(i["batch_cpu_s"] for i in runs)
        trial = statistics.median(i["trial_cpu_s"] for i in runs)
        solve_cpu = statistics.median(i["solve_cpu_s"] for i in runs)
        local = name.startswith("jobs")
        estimate[name] = batch if runs[0]["workers"] == 1 else batch + trial / 2
        print(f"{name:9s} {batch:15.2f} {trial:9.2f} {solve_cpu:8.2f} "
              f"{1e3 * trial / args.trials:12.1f} "
              f"{estimate[name] if local else float('nan'):23.2f}")
    trials_1, trials_2 = (statistics.median(i["trial_cpu_s"] for i in times[name])
                          for name in ("jobs 1", "jobs 2"))
    print(f"estimated speed-up of --jobs 2 on two idle cores (worker start-up left out): "
          f"{estimate['jobs 1'] / estimate['jobs 2']:.2f}x for the command, "
          f"{trials_1 / (trials_2 / 2):.2f}x for the trials")
    if args.large:
        plan.write_text(PLAN.format(n=args.large))
        info = run_batch(plan, tmp / "large", jobs=2)
        size = sum(p.stat().st_size for p in (tmp / "large").rglob("*") if p.is_file())
        print(f"largest plan: {args.large} trials, --jobs 2: {info['wall_s']:.1f} s "
              f"(trials {info['trials_s']:.1f} s, solve {info['solve_s']:.1f} s), "
              f"{size / 1e9:.2f} GB written, {info['failed']} failed")
    shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
