"""`mskqp run` and the data report files it writes."""

from __future__ import annotations

import json

import numpy as np
import pytest

from mskqp.cli import main
from mskqp.report.writer import BODY_COLUMNS, MTU_COLUMNS
from support import solved


def _read(path):
    lines = path.read_text().splitlines()
    header = [ln for ln in lines if ln.startswith("#")]
    rows = np.array([[float(v) for v in ln.split("\t")] for ln in lines if not ln.startswith("#")])
    return header, rows


def test_run_writes_the_data_report(tmp_path, capsys):
    assert main(["run", "case5", "--out", str(tmp_path)]) == 0
    folder = tmp_path / "case5"
    names = {"F1", "E1", "F2", "E2", "E12"}
    assert {p.stem for p in folder.glob("*.txt")} == names | {
        "optimization", "reactions", "joint_moments", "moment_arms"}
    header, rows = _read(folder / "E12.txt")
    assert rows.shape == (201, len(MTU_COLUMNS) + 3 * len(BODY_COLUMNS))
    columns = header[-1].lstrip("# ").split("\t")
    assert columns[:3] == ["t [s]", "a [-]", "F_MT [N]"]
    assert columns[-1] == "body3.v_z [m/s]"
    assert any("solver: exact" in h and "max_iter" in h for h in header)
    # the file holds what the library computed
    r = solved("case5")
    i = r.mtu_names.index("E12")
    assert np.allclose(rows[:, 1], r.a[:, i], rtol=1e-14, atol=1e-15)
    assert np.allclose(rows[:, 2], r.F_mt[:, i], rtol=1e-14)
    assert np.allclose(rows[:, 0], np.arange(201) / 100, atol=1e-15)
    summary = json.loads((folder / "summary.json").read_text())
    assert summary["ok"] and summary["certified_frames"] == 201
    assert summary["peak_activation"]["E12"] == pytest.approx(np.max(r.a[:, i]), abs=1e-15)
    opt = (folder / "optimization.txt").read_text().splitlines()
    assert sum(not ln.startswith("#") for ln in opt) == 201
    assert all(ln.split("\t")[-2] == "yes" for ln in opt if not ln.startswith("#"))
    assert "case5: 201 frames, 0 failed" in capsys.readouterr().out


def test_run_reduced_and_full_forms_write_the_same_activations(tmp_path):
    # two different QPs (activations only; activations and multipliers) through two
    # different solvers, each frame certified within 1e-9 of the exact optimum
    assert main(["run", "case1", "--form", "reduced", "--out", str(tmp_path / "r")]) == 0
    assert main(["run", "case1", "--form", "full", "--solver", "proxqp:tight",
                 "--out", str(tmp_path / "f")]) == 0
    head_r, reduced = _read(tmp_path / "r" / "case1" / "F.txt")
    head_f, full = _read(tmp_path / "f" / "case1" / "F.txt")
    assert any("form: reduced" in h for h in head_r) and any("form: full" in h for h in head_f)
    assert not any("form: full" in h for h in head_r)
    assert np.max(np.abs(reduced[:, 1] - full[:, 1])) <= 2e-9
    assert np.max(reduced[:, 1]) > 0.01  # muscles at work, not two rows of zeros
    # formulation.md's check value: the flexor's l_MT at t = 0 is 1.100 m
    l_mt = head_r[-1].lstrip("# ").split("\t").index("l_MT [m]")
    assert reduced[0, l_mt] == pytest.approx(1.100, abs=1e-12)


def test_failed_frames_give_exit_1_and_nan(tmp_path, capsys):
    # OSQP at its loose 1e-3 default cannot meet the 1e-9 certification
    assert main(["run", "case1", "--solver", "osqp", "--out", str(tmp_path)]) == 1
    err = capsys.readouterr().err
    assert "FAILED frame" in err and "failed certification" in err
    _, rows = _read(tmp_path / "case1" / "F.txt")
    assert np.isnan(rows[:, 1]).any()
    summary = json.loads((tmp_path / "case1" / "summary.json").read_text())
    assert not summary["ok"] and summary["failed_frames"]


@pytest.mark.parametrize("argv, message", [
    (["run", "nosuchcase"], "no such file and no shipped case"),
    (["run", "case1", "--solver", "nosolver"], "unknown solver 'nosolver'; available here:"),
    (["run", "case1", "--solver", "proxqp:ultra"], "has no profile 'ultra'"),
])
def test_user_errors_are_one_line_with_exit_2(tmp_path, capsys, argv, message):
    assert main(argv + ["--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert not any(tmp_path.iterdir())
