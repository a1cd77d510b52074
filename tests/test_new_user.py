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
