"""OpenSim 4.6's StaticOptimization against mskqp on arm26, side by side in one process.

    python bench/osim_speed.py [--repeats N]

OpenSim: an AnalyzeTool with a StaticOptimization as its tutorial sets it up (model force
set, activation exponent 2, muscle physiology, low-pass 6 Hz, convergence 1e-6, output
precision 16), from a setup file, as the parity tests set it up (tests/osim_reference.py);
timed: ``tool.run()`` (the tool made from the setup file, which loads the model, outside
the clock; and with it). mskqp, warm process (one untimed run first): the library's
``load_case`` + ``solve`` (``--objective activation --lowpass 6``), with the breakdown of
where the time goes, and ``write_report`` apart. Each figure is the median of N repeats.
Not a pass/fail test: the machine's load changes the numbers; the ratio is what to read.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import mskqp
from mskqp.osim.engine import STAGES, opensim_module
from mskqp.pipeline.certify import Tolerances
from mskqp.pipeline.prepare import prepare
from mskqp.pipeline.solve import solver_chain

ROOT = Path(__file__).parents[1]
sys.path.insert(0, str(ROOT / "tests"))  # OpenSim's run, set up as the parity tests set it up
from osim_reference import static_optimization_setup  # noqa: E402
MODEL = ROOT / "tests" / "data" / "opensim-models" / "arm26" / "arm26.osim"
MOTION = MODEL.with_name("arm26_InverseKinematics.mot")
LOWPASS = 6.0


def time_opensim(osim, setup: Path) -> tuple[float, float]:
    """(tool.run() s, construction + run s) of one OpenSim run."""
    start = time.perf_counter()
    tool = osim.AnalyzeTool(str(setup), True)
    made = time.perf_counter()
    assert tool.run()
    end = time.perf_counter()
    return end - made, end - start


def time_mskqp(out: Path) -> dict[str, float]:
    """Wall times (s) of one mskqp run and its parts."""
    clock = time.perf_counter()
    case = mskqp.load_case(MODEL, motion=MOTION, lowpass=LOWPASS)
    loaded = time.perf_counter()
    result = mskqp.solve(case, objective="activation")
    solved = time.perf_counter()
    assert result.ok
    mskqp.write_report(result, out)
    written = time.perf_counter()
    seconds = result.problem.seconds
    qp = float(np.sum(result.run.seconds))
    return {"load_case (OpenSim loads the model, motion processed)": loaded - clock,
            "solve": solved - loaded,
            "  OpenSim geometry (lengths, moment arms, capacities)": sum(
                seconds[k] for k in STAGES if k != "inverse_dynamics"),
            "  OpenSim inverse dynamics": seconds["inverse_dynamics"],
            "  QP (backend calls)": qp,
            "  certification and the rest of the chain": result.timings["optimization_s"] - qp,
            "write_report": written - solved,
            "load_case + solve": solved - clock}


def phases(repeats: int) -> None:
    """The QP and certification alone, on the prepared problem (no OpenSim calls)."""
    case = mskqp.load_case(MODEL, motion=MOTION, lowpass=LOWPASS)
    problem = prepare(case, objective="activation")
    chain = solver_chain(case, "activation")
    times = []
    for _ in range(repeats):
        clock = time.perf_counter()
        chain.solve(problem, "reduced", Tolerances())
        times.append(time.perf_counter() - clock)
    print(f"  chain alone (QP + certification of {problem.frames} frames): "
          f"{statistics.median(times) * 1e3:.2f} ms")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    osim = opensim_module()
    osim.Logger.setLevelString("error")
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        setup = static_optimization_setup(osim, folder, MODEL, MOTION, LOWPASS, states=False)
        time_opensim(osim, setup)  # warm: OpenSim's libraries and the file cache
        runs = [time_opensim(osim, setup) for _ in range(args.repeats)]
        time_mskqp(folder / "mskqp")  # warm process
        ours = [time_mskqp(folder / "mskqp") for _ in range(args.repeats)]
    run = statistics.median(r[0] for r in runs)
    made = statistics.median(r[1] for r in runs)
    print(f"arm26, 121 frames, median of {args.repeats} runs each")
    print(f"OpenSim 4.6 AnalyzeTool StaticOptimization: tool.run() {run * 1e3:.1f} ms "
          f"(with the tool's construction from its setup file: {made * 1e3:.1f} ms)")
    print("mskqp (warm process):")
    for key in ours[0]:
        print(f"  {key}: {statistics.median(r[key] for r in ours) * 1e3:.2f} ms")
    phases(args.repeats)
    both = statistics.median(r["load_case + solve"] for r in ours)
    print(f"ratio OpenSim tool.run() / mskqp load_case + solve: {run / both:.1f}x")


if __name__ == "__main__":
    main()
