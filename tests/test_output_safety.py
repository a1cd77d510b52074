"""Output safety and determinism: a case folder is replaced whole or not at all, never
mixed with an earlier run, never left looking complete by an interruption; the same
inputs give bit-identical files, except the run record optimization.txt."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import mskqp
import mskqp.report.writer as writer
from mskqp.cli import main
from mskqp.report.folder import OutputError
from support import FULL_FORM_SOLVER, case_text, solved

CASE1 = case_text("case1")


def snapshot(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


def complete(folder: Path) -> bool:
    """A folder is a complete report when its summary lists exactly the files in it."""
    listed = set(json.loads((folder / "summary.json").read_text())["files"])
    return listed == {p.name for p in folder.iterdir()}


def test_interrupted_write_leaves_the_earlier_report_untouched(tmp_path, monkeypatch):
    r = solved("case1")
    folder = mskqp.write_report(r, tmp_path)
    before = snapshot(folder)

    def interrupted(result):
        raise KeyboardInterrupt  # as Ctrl-C during the last file

    monkeypatch.setattr(writer, "summary", interrupted)
    with pytest.raises(KeyboardInterrupt):
        mskqp.write_report(r, tmp_path)
    assert snapshot(folder) == before
    assert [p.name for p in tmp_path.iterdir()] == ["case1"]  # no staging folder left


def test_interrupted_first_write_leaves_nothing(tmp_path, monkeypatch):
    monkeypatch.setattr(writer, "summary", lambda result: 1 / 0)
    with pytest.raises(ZeroDivisionError):
        mskqp.write_report(solved("case1"), tmp_path)
    assert list(tmp_path.iterdir()) == []


def test_a_new_run_replaces_the_old_report_whole(tmp_path):
    # The same case name with other MTUs: the old MTU files must not survive.
    old = tmp_path / "old.toml"
    old.write_text(CASE1.replace('name = "F"', 'name = "Flexor"'))
    assert main(["run", str(old), "--out", str(tmp_path / "out")]) == 0
    assert (tmp_path / "out" / "case1" / "Flexor.txt").exists()
    assert main(["run", "case1", "--out", str(tmp_path / "out")]) == 0
    folder = tmp_path / "out" / "case1"
    assert not (folder / "Flexor.txt").exists() and (folder / "F.txt").exists()
    assert complete(folder)
    assert [p.name for p in (tmp_path / "out").iterdir()] == ["case1"]


def test_leftovers_of_a_killed_run_are_removed(tmp_path):
    stale = tmp_path / ".case1.partial-x1y2"
    stale.mkdir()
    (stale / "F.txt").write_text("half a file")
    mskqp.write_report(solved("case1"), tmp_path)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["case1"]


@pytest.mark.parametrize("setup, message", [
    (lambda d: (d / "notes.txt").write_text("mine"), "is not an mskqp results folder"),
    (lambda d: (d / "summary.json").write_text('{"files": []}'), "is not an mskqp results folder"),
])
def test_a_folder_mskqp_did_not_write_is_refused(tmp_path, capsys, setup, message):
    folder = tmp_path / "case1"
    folder.mkdir()
    setup(folder)
    before = snapshot(folder)
    assert main(["run", "case1", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1
    assert snapshot(folder) == before


def test_a_user_file_inside_a_report_is_never_deleted(tmp_path):
    folder = mskqp.write_report(solved("case1"), tmp_path)
    (folder / "plot.png").write_bytes(b"\x89PNG")
    with pytest.raises(OutputError, match=r"holds files mskqp did not write \(plot.png\)"):
        mskqp.write_report(solved("case1"), tmp_path)
    assert (folder / "plot.png").read_bytes() == b"\x89PNG" and complete_but(folder, "plot.png")


def test_figures_mskqp_plot_drew_go_with_the_data_they_show(tmp_path):
    folder = mskqp.write_report(solved("case1"), tmp_path)
    (folder / "case1-forces.png").write_bytes(b"\x89PNG")  # as mskqp plot names it
    mskqp.write_report(solved("case1"), tmp_path)
    assert not (folder / "case1-forces.png").exists() and complete(folder)


def complete_but(folder: Path, extra: str) -> bool:
    listed = set(json.loads((folder / "summary.json").read_text())["files"])
    return listed | {extra} == {p.name for p in folder.iterdir()}


@pytest.mark.skipif(sys.platform == "win32", reason="POSIX signals")
def test_ctrl_c_mid_run_leaves_only_complete_folders(tmp_path):
    # Wherever the interrupt lands, every case folder present is a complete report.
    out = tmp_path / "out"
    program = "import sys; from mskqp.cli import main; sys.exit(main())"
    proc = subprocess.Popen([sys.executable, "-c", program, "run", "all", "--out", str(out)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                            env={**os.environ, "PYTHONUNBUFFERED": "1"})
    deadline = time.monotonic() + 60
    while not (out / "case2").exists() and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.005)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode in (0, 130), err  # 0 when the run had finished anyway
    if proc.returncode == 130:
        assert err.strip().splitlines()[-1] == "mskqp: interrupted"
    present = sorted(p.name for p in out.iterdir())
    assert all(not name.startswith(".") for name in present), present
    assert "case1" in present and all(complete(out / name) for name in present)


def _run_twice(tmp_path, *args: str) -> tuple[dict[str, bytes], dict[str, bytes]]:
    for run in ("a", "b"):
        assert main(["run", *args, "--out", str(tmp_path / run)]) == 0
    name = args[0]
    return snapshot(tmp_path / "a" / name), snapshot(tmp_path / "b" / name)


@pytest.mark.parametrize("args", [("case5",), ("case1", "--reserves", "0.01", "--form",
                                                "reduced")])
def test_same_inputs_give_bit_identical_files(tmp_path, capsys, args):
    a, b = _run_twice(tmp_path, *args)
    assert a.keys() == b.keys()
    differing = [name for name in a if a[name] != b[name]]
    assert set(differing) <= {"optimization.txt"}, differing
    # optimization.txt says so, and is the one place with wall times
    header = a["optimization.txt"].decode().splitlines()
    assert any("run record: measured while solving" in ln for ln in header)
    assert any(ln.startswith("# wall time: kinematics_s") for ln in header)
    summary = json.loads(a["summary.json"])
    assert "timing_s" not in summary and summary["run_record"] == "optimization.txt"


def test_reported_answer_is_the_verified_optimum_within_the_backends_tolerance():
    # a backend whose own answer differs from the optimum in its last digits
    polished = solved("case5", "full")
    raw = mskqp.solve("case5", solver=FULL_FORM_SOLVER, form="full", polish=False)
    assert polished.polished and not raw.polished
    err = np.array([m.check.activation_error for m in raw.metrics])
    assert np.all(np.abs(polished.a - raw.a).max(axis=1) <= err + 1e-15)
    # the exact optimum balances the equations to rounding: eps·cond(Φ_q) times the
    # largest term of B a + Φ_qᵀλ = c, per frame
    so, eps = polished.problem, np.finfo(float).eps
    for k in range(so.frames):
        t = so.terms(k)
        terms = (t.B @ polished.a[k], t.phi_q.T @ polished.multipliers[k], t.c)
        scale = max(float(np.abs(v).max()) for v in terms)
        assert polished.eom_residual[k] <= 10 * eps * np.linalg.cond(t.phi_q) * scale
    assert np.nanmax(raw.eom_residual) == pytest.approx(raw.max_metric("eom_residual"), rel=1e-6)
