"""mskqp bench scaling on a tiny grid: its data files, report, plots and profile; a series
stops past its budget; the slope fit. Pass/fail only: no timing is asserted."""

from __future__ import annotations

import re
import time

import numpy as np
import pytest

from mskqp.cli import main
from mskqp.bench import scaling
from mskqp.bench.files import read_scaling
from mskqp.bench.scaling_report import frames_slope, write_scaling_report


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    out = tmp_path_factory.mktemp("scaling")
    points = scaling.grid(bodies=(1, 2), per_joint=(2,), size_frames=5, frames=(5, 10),
                          frames_model="chain:bodies=1,mtus=2")
    start = time.perf_counter()
    scaling.run_scaling(out, points, repeat=2, budget=1e3, command="test")
    wall = time.perf_counter() - start
    return out, write_scaling_report(out), wall


def test_scaling_writes_its_data_report_plots_and_profile(tiny):
    out, report, wall = tiny
    rows, stages, meta, prof = read_scaling(out)
    assert [(r["series"], r["bodies"], r["frames"]) for r in rows] == [
        ("size", 1, 5), ("size", 2, 5), ("frames", 1, 5), ("frames", 1, 10)]
    for r in rows:
        assert r["status"] == "measured" and r["repeats"] == 2
        assert r["certified_frames"] == r["frames"]
        assert r["mtus"] == 2 * r["bodies"] and r["coordinates"] > 0
        # tracemalloc sees numpy's arrays: at least q, q̇ and q̈ of every frame were held
        assert r["peak_mib"] * 2**20 >= 3 * 8 * r["frames"] * r["coordinates"]
        assert 0 < r["min_s"] <= r["median_s"]
    # the median of 2 repeats is their mean, so Σ repeats · frames · µs per frame is all the
    # solving the run timed, one solve after another: it fits in the run's wall time as
    # measured here (a unit slip of 1000 would not)
    assert sum(r["repeats"] * r["frames"] * r["us_per_frame"] * 1e-6 for r in rows) <= wall
    assert {s["stage"] for s in stages} >= {"kinematics_s", "optimization_s"}
    assert "chain:bodies=2,mtus=2,frames=5,seed=1" in prof.splitlines()[0]  # the largest point
    assert "tottime" in prof
    text = report.read_text()
    assert "## Model size" in text and "## Number of frames" in text and "Cost in frames" in text
    assert (out / "scaling_size.png").stat().st_size > 0
    assert (out / "scaling_frames.png").stat().st_size > 0
    assert meta["budget_s"] == 1e3 and meta["blas_threads"] == 1


def test_a_series_stops_at_its_budget(tmp_path):
    points = scaling.grid(bodies=(1, 2, 3), per_joint=(2,), size_frames=3, frames=())
    scaling.run_scaling(tmp_path, points, repeat=1, budget=1e-9, profile_spec=None)
    rows = read_scaling(tmp_path)[0]
    assert [r["status"] for r in rows][0] == "measured"
    assert all(r["status"].startswith("skipped: chain:bodies=1,") for r in rows[1:])
    assert not (tmp_path / "profile.txt").exists()
    assert "No profile" in write_scaling_report(tmp_path).read_text()


@pytest.mark.parametrize("power", [1.0, 2.0])
def test_frames_slope_is_the_power_of_the_cost(power):
    f = np.array([100.0, 1e3, 1e4, 1e5])
    rows = [{"series": "frames", "status": "measured", "frames": x, "median_s": 3e-5 * x**power}
            for x in f]
    assert frames_slope(rows) == pytest.approx(power, abs=1e-12)


def test_cli_scaling_and_bad_specs(tmp_path, capsys):
    assert main(["bench", "scaling", "--bodies", "1", "--mtus-per-joint", "2", "--size-frames", "3",
                 "--frames", "3", "--frames-model", "chain:bodies=1,mtus=2", "--repeat", "1",
                 "--profile", "none", "--out", str(tmp_path), "--no-progress"]) == 0
    assert "Cost in frames" not in capsys.readouterr().out  # one point: no slope
    assert main(["bench", "scaling", "--frames-model", "chain:bodies=2,mtu=1",
                 "--out", str(tmp_path / "x")]) == 2
    assert "mtu: expected key=value" in capsys.readouterr().err


def test_readme_block_names_the_targets_and_the_hot_spots(tiny, tmp_path):
    from mskqp.bench.scaling_report import README_END, README_START

    out, _, _ = tiny
    readme = tmp_path / "README.md"
    readme.write_text(f"a\n{README_START}\nstale block\n{README_END}\nb\n")
    write_scaling_report(out, readme)
    text = readme.read_text()
    assert text.startswith("a\n") and text.endswith("b\n") and "stale block" not in text
    assert "Target point (20 bodies, 200 MTUs) not in the grid" in text
    assert re.search(r"most own time: [^;]+ \d+ ms", text)  # names may be built-ins
    assert "| 2 | 4 |" in text  # 2 bodies, 4 MTUs
