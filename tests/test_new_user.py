"""What a new user meets on the command line: the run summary's labels, several cases in
one run, hints on failed frames, and the messages of the smaller commands."""

from __future__ import annotations

import json

import numpy as np
import pytest

from mskqp.cli import main


def _line(out: str, start: str) -> str:
    return next(ln for ln in out.splitlines() if ln.strip().startswith(start))


def _value(line: str, label: str) -> float:
    return float(line.split(label + " ", 1)[1].split()[0].rstrip(","))


@pytest.mark.parametrize("form, solver, backend_eom", [
    ("reduced", "exact", "moment balance"), ("full", "proxqp:tight", "EOM residual")])
def test_summary_names_the_backends_and_the_reported_residuals_apart(tmp_path, capsys, form,
                                                                     solver, backend_eom):
    assert main(["run", "case5", "--out", str(tmp_path), "--form", form,
                 "--solver", solver]) == 0
    out = capsys.readouterr().out
    folder = tmp_path / "case5"
    backend = _line(out, "largest, backend answers")
    reported = _line(out, "largest, reported answer")
    # the backend line is optimization.txt's eom_residual column, labelled by what it is
    rows = np.genfromtxt(folder / "optimization.txt", comments="#", delimiter="\t",
                         usecols=7)
    assert _value(backend, backend_eom) == pytest.approx(float(f"{rows.max():.1e}"))
    unit = " N·m" if form == "reduced" else " N"
    assert f"{backend_eom} {rows.max():.1e}{unit}" in backend
    # the reported line is summary.json's "max"
    summary = json.loads((folder / "summary.json").read_text())
    assert _value(reported, "EOM residual") == pytest.approx(
        float(f"{summary['max']['eom_residual_N']:.1e}"))
    if form == "reduced":
        assert "EOM residual" not in backend


def test_run_takes_several_cases(tmp_path, capsys):
    assert main(["run", "case1", "case3", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "case1: 201 frames, 0 failed" in out and "case3: 201 frames, 0 failed" in out
    for name in ("case1", "case3"):
        summary = json.loads((tmp_path / name / "summary.json").read_text())
        assert summary["case"] == name and summary["certified_frames"] == 201
    assert sorted(p.name for p in tmp_path.iterdir()) == ["case1", "case3"]


@pytest.mark.parametrize("argv, message", [
    (["case1", "nosuch"], "nosuch: no such file and no shipped case of that name"),
    (["case1", "all"], "case1: case case1 is named twice"),
])
def test_several_cases_are_all_checked_before_any_is_solved(tmp_path, capsys, argv, message):
    out = tmp_path / "out"
    assert main(["run", *argv, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1
    assert not out.exists()  # nothing solved, nothing written
