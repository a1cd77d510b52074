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


def test_bench_report_of_a_folder_without_bench_data_says_what_is_missing(tmp_path, capsys):
    assert main(["bench", "report", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and f"{tmp_path}: no mskqp bench data here" in err
    assert "results.csv (mskqp bench solvers)" in err and "times.csv (mskqp bench peers)" in err
    assert "no finished runs" not in err and not (tmp_path / "report.md").exists()


@pytest.mark.parametrize("option, name, message", [
    ("--out", "case5.txt", "--out must name a .osim file"),
    ("--motion", "case5.csv", "--motion must name a .mot or .sto file")])
def test_export_osim_refuses_a_file_opensim_would_not_read(tmp_path, capsys, option, name,
                                                             message):
    argv = ["export-osim", "case5", "--out", str(tmp_path / "case5.osim")]
    argv += [option, str(tmp_path / name)]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and f"{tmp_path / name}: {message}" in err
    assert list(tmp_path.iterdir()) == []  # refused before anything is written


def test_export_osim_writes_osim_and_mot(tmp_path, capsys):
    argv = ["export-osim", "case5", "--out", str(tmp_path / "m.OSIM"),
            "--motion", str(tmp_path / "m.mot")]
    assert main(argv) == 0
    assert (tmp_path / "m.OSIM").read_text().lstrip().startswith("<?xml")
    assert (tmp_path / "m.mot").stat().st_size > 1000


def test_failed_certification_says_which_option_helps(tmp_path, capsys):
    # OSQP at its own loose defaults fails every frame of case 1
    assert main(["run", "case1", "--solver", "osqp", "--out", str(tmp_path)]) == 1
    hint = _line(capsys.readouterr().err, "hint case1:")
    assert "201 frame(s) failed" in hint
    suggested = ["--fallback exact", "--solver osqp:tight", "--solver exact"]
    assert all(s in hint for s in suggested)
    for option in suggested:  # each one, taken as given, certifies every frame
        argv = ["run", "case1", "--solver", "osqp", "--out", str(tmp_path), "--quiet"]
        assert main(argv + option.split()[:2] if option.startswith("--fallback")
                    else argv[:2] + option.split() + argv[4:]) == 0, option
        assert "hint" not in capsys.readouterr().err


def test_infeasible_frames_get_no_solver_hint(tmp_path, capsys):
    from support import weak_path

    assert main(["run", str(weak_path()), "--out", str(tmp_path)]) == 1
    err = capsys.readouterr().err
    assert "INFEASIBLE" in err and "hint" not in err


def test_the_readme_command_line_examples_succeed(tmp_path, monkeypatch, capsys):
    import re
    import shlex
    from pathlib import Path

    readme = (Path(__file__).resolve().parent.parent / "README.md").read_text()
    block = re.search(r"Command line:\n\n```bash\n(.*?)```", readme, re.S).group(1)
    monkeypatch.chdir(tmp_path)
    lines = [ln.split("#", 1)[0].strip() for ln in block.strip().splitlines()]
    assert len(lines) >= 5 and all(ln.startswith("mskqp ") for ln in lines)
    for line in lines:
        assert main(shlex.split(line)[1:]) == 0, line
    capsys.readouterr()
