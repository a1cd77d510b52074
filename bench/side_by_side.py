"""Side-by-side timing of two installations of mskqp (two virtual environments).

    python bench/side_by_side.py BEFORE_VENV AFTER_VENV [--rounds N] [--only five,chain,...]

Every measurement runs in a fresh process of each installation in turn, round after round
(interleaved, so that a loaded machine slows both alike), and reports the median per
installation and the ratio before/after of the medians and of the fastest rounds (the least
disturbed by other work on a shared machine):

- ``five``: ms per solve of the five shipped cases together (warm process, one BLAS thread);
- ``chain``: µs per frame of ``chain:bodies=20,mtus=10`` (20 bodies, 200 MTUs; warm process);
- ``stages``: the same two workloads under cProfile, cumulative µs per frame of each stage;
- ``memory``: peak traced memory (MiB, tracemalloc) of one solve of ``chain:bodies=50,mtus=10``
  and the µs per frame of the process's second solve;
- ``large``: µs per frame of ``chain:bodies=50,mtus=10`` in a warm process (the median of
  three solves after one), as ``chain`` measures;
- ``process``: wall and CPU seconds of ``mskqp --version`` and ``mskqp run all``;
- ``same``: the largest activation difference between the two on the five cases and on
  generated chains (every frame certified in both).

Timings belong here, never in pass/fail tests.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

CHAIN = "chain:bodies=20,mtus=10"  # 20 bodies, 200 MTUs (mtus: per joint)
LARGE = "chain:bodies=50,mtus=10"  # 50 bodies, 500 MTUs
SAME = ("case1", "case2", "case3", "case4", "case5", "chain:bodies=5,mtus=4", CHAIN,
        "chain:bodies=10,mtus=5,seed=3", "chain:bodies=6,mtus=4,seed=2,universal=2")
# the stages, as the functions that compute them (the first name found in a version's
# profile: the layout of the package changed between versions)
STAGES = (("kinematics", ("analyse",)), ("paths", ("path_kinematics",)),
          ("curves", ("muscle_state",)),
          ("QP terms", ("__init__ (static_optimization.py)", "__init__ (build.py)")),
          ("QP solve", ("solve_frames",)),
          ("certification", ("certify_frames", "certify (certify.py)")),
          ("total", ("solve (solve.py)",)))

WORKER = r'''
import json, sys, time, statistics
import numpy as np
import mskqp
from threadpoolctl import threadpool_limits
task, arg, reps = sys.argv[1], sys.argv[2], int(sys.argv[3])
out = {}
with threadpool_limits(1):
    if task in ("five", "chain"):
        cases = [mskqp.load_case(n) for n in arg.split(";")]
        for c in cases:
            mskqp.solve(c)
        times = []
        for _ in range(reps):
            s = time.perf_counter()
            for c in cases:
                r = mskqp.solve(c)
                assert r.certified.all()
            times.append(time.perf_counter() - s)
        out["s"] = statistics.median(times)
        out["frames"] = int(sum(mskqp.solve(c).t.size for c in cases))
    elif task == "stages":
        import cProfile, pstats
        cases = [mskqp.load_case(n) for n in arg.split(";")]
        for c in cases:
            mskqp.solve(c)
        prof = cProfile.Profile()
        prof.enable()
        for _ in range(reps):
            for c in cases:
                mskqp.solve(c)
        prof.disable()
        st = pstats.Stats(prof)
        frames = reps * sum(mskqp.solve(c).t.size for c in cases)
        cum = {}
        for (file, line, name), (cc, nc, tt, ct, callers) in st.stats.items():
            key = f"{name} ({file.rsplit('/', 1)[-1]})"
            for k in (name, key):
                cum[k] = cum.get(k, 0.0) + ct
        out["us"] = {k: v / frames * 1e6 for k, v in cum.items()}
    elif task == "memory":
        import tracemalloc
        case = mskqp.load_case(arg)
        tracemalloc.start()
        tracemalloc.reset_peak()
        s = time.perf_counter()
        r = mskqp.solve(case)
        out["s"] = time.perf_counter() - s
        out["peak_mib"] = tracemalloc.get_traced_memory()[1] / 2**20
        tracemalloc.stop()
        s = time.perf_counter()
        r = mskqp.solve(case)
        out["untraced_s"] = time.perf_counter() - s
        out["frames"] = int(r.t.size)
        out["certified"] = bool(r.certified.all())
    elif task == "same":
        r = mskqp.solve(mskqp.load_case(arg))
        np.save(sys.argv[4], r.a)
        out["certified"] = int(r.certified.sum())
print(json.dumps(out))
'''


def _python(venv: str) -> str:
    return str(Path(venv) / "bin" / "python")


def _worker(venv: str, task: str, arg: str, reps: int, *extra: str) -> dict:
    env = dict(os.environ, OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1")
    done = subprocess.run([_python(venv), "-c", WORKER, task, arg, str(reps), *extra],
                          capture_output=True, text=True, env=env, check=True, cwd="/tmp")
    return json.loads(done.stdout.strip().splitlines()[-1])


def _process(venv: str, args: list[str]) -> tuple[float, float]:
    """Wall and CPU (user + system) seconds of one ``mskqp`` process."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    subprocess.run([str(Path(venv) / "bin" / "mskqp"), *args], check=True,
                   capture_output=True, cwd="/tmp")
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def _row(name: str, a: list[float], b: list[float], unit: str) -> str:
    ma, mb = statistics.median(a), statistics.median(b)
    return (f"| {name} | {ma:.4g} {unit} | {mb:.4g} {unit} | {ma / mb:.2f}× | "
            f"{min(a) / min(b):.2f}× |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("before")
    ap.add_argument("after")
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--only", default="five,chain,large,stages,memory,process,same")
    args = ap.parse_args()
    only = set(args.only.split(","))
    venvs = (args.before, args.after)
    lines = ["| measurement | before | after | before/after | of the fastest rounds |",
             "|---|---:|---:|---:|---:|"]
    five = ";".join(f"case{i}" for i in range(1, 6))
    if "five" in only:
        got = ([], [])
        for _ in range(args.rounds):
            for k, v in enumerate(venvs):
                got[k].append(_worker(v, "five", five, 15)["s"] * 1e3)
        lines.append(_row("five cases, ms per solve of all five", *got, "ms"))
    for task, spec, label in (("chain", CHAIN, "µs per frame"),
                              ("large", LARGE, "µs per frame (warm)")):
        if task in only:  # a warm process: the median of three solves after one
            got = ([], [])
            for _ in range(args.rounds):
                for k, v in enumerate(venvs):
                    r = _worker(v, "chain", spec, 3)
                    got[k].append(r["s"] / r["frames"] * 1e6)
            lines.append(_row(f"{spec}, {label}", *got, "µs"))
    if "memory" in only:
        peak, per_frame = ([], []), ([], [])
        for _ in range(max(1, args.rounds // 2)):
            for k, v in enumerate(venvs):
                r = _worker(v, "memory", LARGE, 1)
                peak[k].append(r["peak_mib"])
                per_frame[k].append(r["untraced_s"] / r["frames"] * 1e6)
        lines.append(_row(f"{LARGE}, peak traced MiB", *peak, "MiB"))
        lines.append(_row(f"{LARGE}, µs per frame (second solve)", *per_frame, "µs"))
    if "process" in only:
        for v in venvs:  # both start from compiled bytecode (an editable install may not)
            subprocess.run([_python(v), "-c", "import compileall, pathlib, mskqp; "
                            "compileall.compile_dir(pathlib.Path(mskqp.__file__).parent, "
                            "quiet=1)"], check=True, cwd="/tmp",
                           env=dict(os.environ, PYTHONDONTWRITEBYTECODE=""))
        with tempfile.TemporaryDirectory() as tmp:
            for label, cmd in (("mskqp --version", ["--version"]),
                               ("mskqp run all", ["run", "all", "--quiet", "--out",
                                                  f"{tmp}/out"])):
                wall, cpu = ([], []), ([], [])
                for _ in range(args.rounds):
                    for k, v in enumerate(venvs):
                        w, c = _process(v, cmd)
                        wall[k].append(w)
                        cpu[k].append(c)
                lines.append(_row(f"{label}, wall", *wall, "s"))
                lines.append(_row(f"{label}, CPU", *cpu, "s"))
    print("\n".join(lines))
    if "stages" in only:
        print("\nstages under cProfile, µs per frame (median of rounds)")
        for label, arg, reps in (("five cases", five, 10), (CHAIN, CHAIN, 2)):
            got = ([], [])
            for _ in range(max(1, args.rounds // 2)):
                for k, v in enumerate(venvs):
                    got[k].append(_worker(v, "stages", arg, reps)["us"])
            print(f"\n{label}\n| stage | before | after | before/after | of the fastest |\n"
                  "|---|---:|---:|---:|---:|")
            for stage, names in STAGES:
                a, b = ([next((g[n] for n in names if n in g), float("nan")) for g in side]
                        for side in got)
                print(_row(stage, a, b, "µs"))
    if "same" in only:
        import numpy as np
        print("\nlargest activation difference before/after")
        with tempfile.TemporaryDirectory() as tmp:
            for spec in SAME:
                r = [_worker(v, "same", spec, 1, f"{tmp}/{k}.npy") for k, v in enumerate(venvs)]
                a, b = np.load(f"{tmp}/0.npy"), np.load(f"{tmp}/1.npy")
                diff = float(np.nanmax(np.abs(a - b))) if a.size else 0.0
                print(f"{spec}: max |Δa| = {diff:.3g}; certified frames {r[0]['certified']} / "
                      f"{r[1]['certified']}; nan patterns equal: "
                      f"{bool((np.isnan(a) == np.isnan(b)).all())}")


if __name__ == "__main__":
    sys.exit(main())
