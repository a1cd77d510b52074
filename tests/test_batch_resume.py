"""A batch killed mid-run (Ctrl-C, SIGKILL) resumes with the same command: every trial is
run exactly once, nothing is lost, and the trials finished before the kill stay untouched."""

from __future__ import annotations

import hashlib
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

import mskqp.batch
from mskqp.cli import main

from test_batch import assert_same_results, f0_plan, rows

N = 16
PLAN = f0_plan("resume", N, seed=3, lo=0.8, hi=1.2)
CLI = "import sys; from mskqp.cli import main; sys.exit(main())"


def finished(out: Path) -> dict[str, tuple[int, int, str]]:
    """Each finished trial folder: (inode, mtime, hash of every file in it)."""
    trials = out / "trials"
    found = {}
    for folder in sorted(trials.iterdir()) if trials.is_dir() else ():
        if folder.name.startswith("."):
            continue
        digest = hashlib.sha256()
        for path in sorted(folder.rglob("*")):
            digest.update(path.name.encode() + path.read_bytes())
        stat = folder.stat()
        found[folder.name] = (stat.st_ino, stat.st_mtime_ns, digest.hexdigest())
    return found


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The plan run without interruption."""
    folder = tmp_path_factory.mktemp("resume")
    plan = folder / "plan.toml"
    plan.write_text(PLAN)
    mskqp.batch.run(plan, out=folder / "whole", jobs=1)
    return plan, folder / "whole"


@pytest.mark.parametrize("sig, group", [(signal.SIGINT, False), (signal.SIGINT, True),
                                        (signal.SIGKILL, False)],
                         ids=["SIGINT", "Ctrl-C (SIGINT to the process group)", "SIGKILL"])
def test_a_killed_batch_resumes_and_runs_every_trial_once(reference, tmp_path, sig, group):
    plan, whole = reference
    out = tmp_path / "out"
    with open(tmp_path / "stderr", "w") as err:  # a file: orphans could hold a pipe open
        proc = subprocess.Popen([sys.executable, "-c", CLI, "batch", str(plan), "--out",
                                 str(out), "--jobs", "2"], stdout=subprocess.DEVNULL,
                                stderr=err, start_new_session=True)
        deadline = time.monotonic() + 120
        while not finished(out) and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.005)
        if group:  # what a terminal does: the batch and its workers get the signal
            os.killpg(proc.pid, sig)
        else:
            proc.send_signal(sig)
        code = proc.wait(timeout=60)
    time.sleep(1.0)  # the workers' own ends (they follow the batch within 0.5 s)
    message = (tmp_path / "stderr").read_text()
    if sig == signal.SIGINT:
        assert code == 130 and message == "mskqp: interrupted\n", message
    else:
        assert code == -signal.SIGKILL and message == "", message
    before = finished(out)
    assert 0 < len(before) < N, "the kill came after the batch ended: nothing was tested"
    assert not (out / "trials.csv").exists()

    summary = mskqp.batch.run(plan, out=out, jobs=1)  # resumed with other --jobs: no matter
    assert (summary.ran, summary.reused, summary.failed) == (N - len(before), len(before), [])
    after = finished(out)
    assert len(after) == N
    assert {k: after[k] for k in before} == before  # not rewritten, not even touched
    assert [r["id"] for r in rows(out)] == [r["id"] for r in rows(whole)]
    assert_same_results(whole, out)


def test_half_written_leftovers_are_cleared_and_the_tables_remade(reference, tmp_path, capsys):
    plan, whole = reference
    out = tmp_path / "out"
    shutil.copytree(whole, out)
    # what a kill between a trial's files, or before the tables, leaves behind
    first = rows(out)[0]["id"]
    stage = out / "trials" / f".{first}.partial-x1y2z3"
    stage.mkdir()
    (stage / "E1.txt").write_text("half")
    (out / "trials.csv").unlink()
    before = finished(out)
    assert main(["batch", str(plan), "--out", str(out)]) == 0
    assert f"{N} trials, 0 run now" in capsys.readouterr().out
    assert not stage.exists()
    assert finished(out) == before
    assert_same_results(whole, out)


def test_a_trial_folder_with_a_broken_record_is_run_again_and_replaced_whole(reference,
                                                                           tmp_path):
    plan, whole = reference
    out = tmp_path / "out"
    shutil.copytree(whole, out)
    broken = out / "trials" / rows(out)[1]["id"]
    (broken / "trial.json").write_text("{")  # unreadable: the trial is not finished
    (broken / "E1.txt").write_text("stale")
    before = finished(out)
    summary = mskqp.batch.run(plan, out=out, jobs=1)
    assert (summary.ran, summary.reused) == (1, N - 1)
    after = finished(out)
    assert {k: v for k, v in after.items() if k != broken.name} == \
        {k: v for k, v in before.items() if k != broken.name}
    assert after[broken.name] != before[broken.name]
    assert_same_results(whole, out)


def test_a_failure_while_the_tables_are_made_stops_the_trials_and_resume_completes(
        reference, tmp_path, monkeypatch):
    # the tables take each trial as it comes back; a failure there (here: the third trial's
    # values cannot be read) stops the batch at once, and the same command then finishes it
    from mskqp.batch import store
    from mskqp.errors import MskqpError

    plan, whole = reference
    out = tmp_path / "out"
    read, calls = store.read_values, []

    def failing(path):
        calls.append(path)
        if len(calls) == 3:
            raise MskqpError(f"{path}: cannot read the trial's values (a simulated fault)")
        return read(path)

    monkeypatch.setattr(store, "read_values", failing)
    with pytest.raises(MskqpError, match="simulated fault"):
        mskqp.batch.run(plan, out=out, jobs=1)
    assert len(finished(out)) == 3  # in this process, one trial runs per one the tables take
    assert not (out / "results.parquet").exists() and not (out / "trials.csv").exists()
    monkeypatch.setattr(store, "read_values", read)
    summary = mskqp.batch.run(plan, out=out, jobs=1)
    assert (summary.ran, summary.reused) == (N - 3, 3)
    assert_same_results(whole, out)
