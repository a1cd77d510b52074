"""`mskqp bench`: the data it writes, judged frames, resumability, reports from the data."""

from __future__ import annotations

import csv
import dataclasses
import importlib.metadata
import os
import platform
import sys

import numpy as np
import pytest

from mskqp.bench import runner
from mskqp.cli import main
from mskqp.bench.files import update_readme
from mskqp.bench.report import README_END, README_START, readme_block, shifted_geometric_mean
from mskqp.backends import FrameLoop
from mskqp.qp.exact import exact_solve
from mskqp.bench.store import RESULT_COLUMNS, Store, row_key
from support import weak_path

pytest.importorskip("matplotlib")
pytest.importorskip("tqdm")

ISSUE_COLUMNS = ("case, solver, path, profile, form, frames, success_rate, max_activation_error, "
                 "max_primal_residual, max_dual_residual, max_duality_gap, median_solve_us, "
                 "p95_solve_us, total_s, median_iterations").split(", ")


@pytest.fixture(scope="module")
def bench(tmp_path_factory):
    out = tmp_path_factory.mktemp("bench")
    common = ["--cases", "case1", "--out", str(out), "--no-progress"]
    assert main(["bench", "--solvers", "daqp", "--profiles", "default,high", *common]) == 0
    # a second session adds to the same folder
    assert main(["bench", "--solvers", "osqp/native", "--profiles", "default", "--forms", "full",
                 *common]) == 0
    return out


def test_results_have_the_issue_columns_and_one_row_per_run(bench):
    with (bench / "results.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert set(ISSUE_COLUMNS) <= set(rows[0])
    # daqp (native, qpsolvers) × 2 profiles × 2 forms, then osqp/native:default full
    assert len(rows) == 2 * 2 * 2 + 1
    assert {r["solver"] + "/" + r["path"] for r in rows} == {
        "daqp/native", "daqp/qpsolvers", "osqp/native"}
    # case 1 runs 0 to 2 s at 100 Hz: 201 frames in every row and its frames file
    store = Store(bench)
    for row in store.rows():
        frames = store.frames(row)
        assert row["frames"] == len(frames) == 201
        assert [f["t"] for f in frames] == pytest.approx(np.arange(201) / 100, abs=1e-15)


DELTA = 1e-6  # the fault: an activation moved by this much


class _ExactButWrongOnEveryThirdFrame(FrameLoop):
    """A solver with a fault: each frame's exact optimum, claimed solved, but activation 0
    moved by DELTA on frames 0, 3, 6, …: 67 of case 1's 201 frames."""

    backend, path, profile, tolerance, options = "wrong", "simulated", "high", 1e-9, {}

    def __init__(self):
        self.frame = 0

    def solve(self, qp, x0=None):
        sol = exact_solve(qp)
        if self.frame % 3 == 0:
            sol = dataclasses.replace(sol, x=sol.x + DELTA * np.eye(qp.n)[0])
        self.frame += 1
        return sol


def test_the_bench_counts_frames_claimed_solved_but_wrong(tmp_path, monkeypatch):
    monkeypatch.setattr(runner, "make_solver", lambda spec: _ExactButWrongOnEveryThirdFrame())
    config = runner.Config("case1", "exact", "native", "high", "reduced")  # judged at 1e-9
    store = runner.run_bench(str(tmp_path), [config])
    row, = Store(store.out).rows()
    frames = Store(store.out).frames(row)
    wrong = np.arange(201) % 3 == 0
    assert (row["frames"], row["failed_frames"], row["claimed_but_failed"]) == (201, 67, 67)
    assert row["success_rate"] == pytest.approx(134 / 201, rel=1e-12)
    assert row["max_activation_error"] == pytest.approx(DELTA, rel=1e-6)
    assert [f["success"] for f in frames] == list(~wrong)
    for f, bad in zip(frames, wrong):
        assert f["found"]
        if bad:  # the moved activation unbalances the joint moment too
            assert f["activation_error"] == pytest.approx(DELTA, rel=1e-6)
            assert {"activation", "eom"} <= {c.split(":")[0] for c in f["failures"].split("; ")}
        else:
            assert f["activation_error"] <= 1e-12 and f["failures"] == "-"


def test_report_and_plots_come_from_the_data(bench):
    report = (bench / "report.md").read_text()
    for heading in ("## Packages", "## Profile `high` (judged at 1e-09)",
                    "## Native path vs qpsolvers path", "## Failed frames",
                    "| case1 | 201 |"):
        assert heading in report
    # the machine and packages it ran on, as the system describes them
    assert f"{os.cpu_count()} cores" in report
    assert f"Python {platform.python_version()}" in report
    assert f"| daqp | {importlib.metadata.version('daqp')} |" in report
    # osqp:default (eps 1e-3) at its own tolerance: claimed success wrongly on some frames
    store = Store(bench)
    osqp = [r for r in store.rows() if r["solver"] == "osqp" and r["profile"] == "default"]
    assert any(r["claimed_but_failed"] > 0 for r in osqp)
    assert "case1 osqp/native:default" in report
    for png in ("time_per_frame.png", "error_vs_time.png"):
        assert (bench / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_an_interrupted_bench_keeps_its_rows_and_resumes(bench, tmp_path):
    out = tmp_path / "b"
    out.mkdir()
    text = (bench / "results.csv").read_text().splitlines()
    # an interruption: two finished rows and a third cut short
    (out / "results.csv").write_text("\n".join(text[:3] + [text[3][:20]]) + "\n")
    (out / "frames").mkdir()
    store = Store(bench)
    for row in store.rows()[:2]:
        name = row_key(row) + ".csv"
        (out / "frames" / name).write_text((bench / "frames" / name).read_text())
    kept = (out / "results.csv").read_text().splitlines()[1:3]
    assert main(["bench", "solvers", "--cases", "case1", "--solvers", "daqp/native",
                 "--profiles", "default", "high", "--forms", "full", "--out", str(out),
                 "--no-progress"]) == 0
    lines = (out / "results.csv").read_text().splitlines()
    assert lines[0] == ",".join(RESULT_COLUMNS)
    assert lines[1:3] == kept  # finished rows untouched, not recomputed
    # kept: daqp/native:default and daqp/qpsolvers:default; new: daqp/native:high
    assert [ln.split(",")[1:4] for ln in lines[3:]] == [["daqp", "native", "high"]]


def test_readme_block_is_rewritten_between_markers(bench, tmp_path):
    readme = tmp_path / "README.md"
    readme.write_text("intro\n<!-- mskqp-bench:start -->\nold\n<!-- mskqp-bench:end -->\nend\n")
    update_readme(readme, readme_block(Store(bench)), README_START, README_END)
    text = readme.read_text()
    assert text.startswith("intro\n") and text.endswith("\nend\n") and "old" not in text
    assert "| daqp | native |" in text and "measured on" in text
    assert main(["bench", "report", str(bench), "--readme", str(readme)]) == 0


def test_an_infeasible_case_fails_its_frames_in_the_bench(tmp_path, capsys):
    # muscles 100 times weaker cannot hold case1's motion
    out = tmp_path / "out"
    assert main(["bench", "--cases", str(weak_path()), "--solvers", "daqp/native",
                 "--profiles", "high", "--forms", "reduced", "--out", str(out),
                 "--no-progress"]) == 0
    rows = Store(out).rows()
    assert {r["case"] for r in rows} == {"weak"}
    assert all(r["failed_frames"] > 100 for r in rows)
    assert "weak daqp/native:high reduced" in (out / "report.md").read_text()


def test_shifted_geometric_mean():
    # (Π (t_i + 10))^(1/n) - 10, by hand: t = 10, 30: √(20 · 40) - 10 = 18.2842712474619;
    # t = 0, 90: √(10 · 100) - 10 = 21.6227766016838; t = 0, 10, 30: ∛(10 · 20 · 40) - 10
    # = ∛8000 - 10 = 10; equal times are their own mean
    assert shifted_geometric_mean([10.0, 30.0]) == pytest.approx(18.2842712474619, abs=1e-12)
    assert shifted_geometric_mean([0.0, 90.0]) == pytest.approx(21.6227766016838, abs=1e-12)
    assert shifted_geometric_mean([0.0, 10.0, 30.0]) == pytest.approx(10.0, abs=1e-12)
    assert shifted_geometric_mean([5.0, 5.0, 5.0]) == pytest.approx(5.0, abs=1e-12)


def test_bench_user_errors_are_one_line(tmp_path, capsys):
    assert main(["bench", "--solvers", "nosuch", "--out", str(tmp_path / "x")]) == 2
    assert "unknown solver 'nosuch'" in capsys.readouterr().err
    assert main(["bench", "--forms", "half", "--out", str(tmp_path / "x")]) == 2
    assert main(["bench", "report", str(tmp_path / "nothing")]) == 2


def test_bench_progress_bar_only_on_a_terminal(tmp_path, capsys, monkeypatch):
    args = ["bench", "--cases", "case1", "--solvers", "exact", "--forms", "reduced",
            "--profiles", "default"]
    assert main([*args, "--out", str(tmp_path / "a")]) == 0
    assert "mskqp bench" not in capsys.readouterr().err  # captured stderr is no terminal
    monkeypatch.setattr(sys.stderr, "isatty", lambda: True)
    assert main([*args, "--out", str(tmp_path / "b")]) == 0
    assert "mskqp bench" in capsys.readouterr().err
    assert main([*args, "--out", str(tmp_path / "c"), "--no-progress"]) == 0
    assert "mskqp bench" not in capsys.readouterr().err


def test_objectives_are_a_dimension_for_the_backends_that_take_them(tmp_path):
    out = tmp_path / "o"
    assert main(["bench", "--cases", "case1", "--solvers", "exact", "clarabel/native",
                 "--profiles", "high", "--forms", "reduced", "--objectives", "activation:3",
                 "minmax", "--out", str(out), "--no-progress"]) == 0
    rows = Store(out).rows()
    # the exact backend takes no rows G x ≤ h: no minmax run for it
    assert sorted((r["solver"], r["objective"]) for r in rows) == [
        ("clarabel", "activation:3"), ("clarabel", "minmax"), ("exact", "activation:3")]
    exact = next(r for r in rows if r["solver"] == "exact")
    assert exact["failed_frames"] == 0  # the sequence of QPs, certified by Σ a³'s own KKT
    report = (out / "report.md").read_text()
    assert "objective `minmax`" in report and "objective `activation:3`" in report
    assert main(["bench", "--cases", "case1", "--objectives", "activation:0", "--out",
                 str(tmp_path / "bad"), "--no-progress"]) == 2
