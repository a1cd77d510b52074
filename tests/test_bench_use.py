"""`mskqp bench` as a newcomer meets it: a quick mode, a quiet terminal, closing lines that
say what failed frames mean, and figures a reader can trust."""

from __future__ import annotations

import subprocess
import sys

import pytest

from mskqp.bench.store import Store
from mskqp.cli import main

pytest.importorskip("matplotlib")


def test_quick_mode_runs_the_high_profile_on_the_reduced_form(tmp_path, capsys):
    out = tmp_path / "quick"
    assert main(["bench", "--quick", "--cases", "case1", "--solvers", "daqp", "exact",
                 "--out", str(out), "--no-progress"]) == 0
    rows = Store(out).rows()
    assert {(r["profile"], r["form"]) for r in rows} == {("high", "reduced")}
    assert {(r["solver"], r["path"]) for r in rows} == {("daqp", "native"), ("daqp", "qpsolvers"),
                                                        ("exact", "native")}
    text = capsys.readouterr().out
    assert f"3 runs (603 frames) in {out / 'results.csv'}" in text
    # explicit choices win over --quick's
    assert main(["bench", "--quick", "--cases", "case1", "--solvers", "daqp/native",
                 "--forms", "full", "--out", str(tmp_path / "q2"), "--no-progress"]) == 0
    assert {(r["profile"], r["form"]) for r in Store(tmp_path / "q2").rows()} == \
        {("high", "full")}


def test_closing_lines_explain_failed_frames(tmp_path, capsys):
    # OSQP at its loose defaults fails the judging of many frames of case 1
    assert main(["bench", "--cases", "case1", "--solvers", "osqp/native", "--profiles",
                 "default", "--forms", "reduced", "--out", str(tmp_path), "--no-progress"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    rows = Store(tmp_path).rows()
    bad = int(rows[0]["failed_frames"])
    assert bad > 0
    assert lines[-1].startswith(f"1 of the runs have frames the judging failed ({bad} frames")
    assert "what the comparison measures, not an error of the bench" in lines[-1]


def test_highs_prints_no_banner(tmp_path):
    pytest.importorskip("highspy", reason="HiGHS is the [highs] extra")
    # a fresh process: HiGHS writes its banner once per process, on its first solver object
    command = "import sys; from mskqp.cli import main; sys.exit(main(sys.argv[1:]))"
    run = subprocess.run([sys.executable, "-c", command, "bench", "--cases", "case1",
                          "--solvers", "highs", "--profiles", "high", "--forms", "reduced",
                          "--out", str(tmp_path / "b"), "--no-progress"],
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr
    assert "HiGHS" not in run.stdout + run.stderr and "Copyright" not in run.stdout
    assert run.stdout.startswith("1 runs (201 frames)")
