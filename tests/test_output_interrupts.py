"""A case folder under interrupts, kills and concurrent runs: an interrupt or a kill at
every file-system step of a write leaves a complete report (the earlier or the new one) and
the next run settles the rest; real SIGINTs land anywhere; concurrent processes writing one
folder, or one OUT, never break each other's writes."""

from __future__ import annotations

import json
import os
import queue
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

import mskqp
import mskqp.io.files as files
import mskqp.report.folder as folder_module
from mskqp.io.files import atomic_write, temp_path, temporary
from mskqp.report.folder import recover, staged
from mskqp.report.reader import read_case
from mskqp.report.tidy import check_tidy_target, tidy_folders, tidy_text
from support import edited, solved

POSIX = pytest.mark.skipif(sys.platform == "win32", reason="POSIX processes and signals")
# every call that changes (or reads) the file system while a report is written
STEPS = [(os, "mkdir"), (os, "open"), (os, "replace"), (os, "rename"), (os, "rmdir"),
         (os, "unlink"), (shutil, "rmtree"), (folder_module, "_renameat2")]
MODES = ("exchange", "renames")  # renameat2(RENAME_EXCHANGE), or the two renames without it


def snapshot(folder: Path) -> dict[str, bytes] | None:
    if not folder.is_dir():
        return None
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


def hidden(out: Path) -> list[str]:
    return sorted(p.name for p in out.iterdir() if p.name.startswith(".")) if out.is_dir() else []


def complete(folder: Path) -> bool:
    listed = set(json.loads((folder / "summary.json").read_text())["files"])
    return listed == {p.name for p in folder.iterdir()}


def small_report(out: Path, mtus: tuple[str, ...], tag: str) -> Path:
    """A small report written as the data report is (staged, file by file, summary last)."""
    with staged(out / "case1") as stage:
        for m in mtus:
            atomic_write(stage / f"{m}.txt", f"{tag} {m}\n")
        atomic_write(stage / "summary.json", json.dumps(
            {"mskqp_version": "0", "case": "case1",
             "files": sorted([f"{m}.txt" for m in mtus] + ["summary.json"])}))
    return out / "case1"


OLD, NEW = (("Flexor", "E"), "old"), (("F", "E"), "new")


class Steps:
    """Counts the file-system steps of a write; at step ``at`` (before or after the real
    call) ``act`` simulates the fault: an interrupt, or the process dying."""

    def __init__(self, at: int = 0, when: str = "after", act=None) -> None:
        self.n, self.at, self.when, self.act = 0, at, when, act

    def install(self, patch) -> None:
        for module, name in STEPS:
            patch(module, name, self._wrap(getattr(module, name)))

    def _wrap(self, real):
        def step(*args, **kwargs):
            self.n += 1
            k = self.n
            if k == self.at and self.when == "before":
                self.act()
            try:
                return real(*args, **kwargs)
            finally:  # after the call, whether it succeeded or raised
                if k == self.at and self.when == "after":
                    self.act()
        return step


def _mode(patch, mode: str) -> None:
    if mode == "renames":  # as where renameat2 is missing (other systems, some file systems)
        patch(folder_module, "_renameat2", lambda src, dst, flag: False)


def _interrupt():
    raise KeyboardInterrupt


def _prepare(out: Path, reference: Path | None) -> None:
    shutil.rmtree(out, ignore_errors=True)
    if reference is not None:
        shutil.copytree(reference, out, symlinks=True)


def _references(tmp_path: Path):
    old = small_report(tmp_path / "ref-old", *OLD)
    new = small_report(tmp_path / "ref-new", *NEW)
    return old.parent, snapshot(old), snapshot(new)


def _setting(tmp_path: Path, monkeypatch, mode: str, earlier: bool):
    """The run both step-by-step tests make: its output folder, the report it replaces
    (None: the first), the snapshots of the old and new reports, and its number of steps."""
    ref, old, new = _references(tmp_path)
    start = ref if earlier else None
    out = tmp_path / "out"
    _mode(monkeypatch.setattr, mode)
    _prepare(out, start)
    with monkeypatch.context() as m:
        counter = Steps()
        counter.install(m.setattr)
        small_report(out, *NEW)
    assert counter.n > 10
    return out, start, old, new, counter.n


@pytest.mark.parametrize("earlier", [True, False], ids=["replace", "first"])
@pytest.mark.parametrize("mode", MODES)
def test_an_interrupt_at_every_step_leaves_a_complete_report(tmp_path, monkeypatch, mode,
                                                             earlier):
    out, start, old, new, n = _setting(tmp_path, monkeypatch, mode, earlier)
    allowed = [old, new] if earlier else [None, new]
    for k in range(1, n + 1):
        for when in ("before", "after"):
            _prepare(out, start)
            with monkeypatch.context() as m:
                Steps(k, when, _interrupt).install(m.setattr)
                with pytest.raises(KeyboardInterrupt):
                    small_report(out, *NEW)
            state = snapshot(out / "case1")
            assert state in allowed, (k, when)
            assert hidden(out) == [], (k, when)  # one interrupt leaves nothing half done
            small_report(out, *NEW)  # the next run
            assert snapshot(out / "case1") == new and hidden(out) == [], (k, when)


@POSIX
@pytest.mark.parametrize("earlier", [True, False], ids=["replace", "first"])
@pytest.mark.parametrize("mode", MODES)
def test_a_kill_at_every_step_loses_no_report_and_the_next_run_settles_it(tmp_path,
                                                                         monkeypatch, mode,
                                                                         earlier):
    out, start, old, new, n = _setting(tmp_path, monkeypatch, mode, earlier)
    restored = 0
    for k in range(1, n + 1):
        for when in ("before", "after"):
            _prepare(out, start)
            pid = os.fork()
            if pid == 0:  # the child dies at step k, as under kill -9: no clean-up at all
                try:
                    Steps(k, when, lambda: os._exit(137)).install(
                        lambda module, name, value: setattr(module, name, value))
                    small_report(out, *NEW)
                finally:
                    os._exit(0)
            _, status = os.waitpid(pid, 0)
            assert os.waitstatus_to_exitcode(status) == 137, (k, when)
            state = snapshot(out / "case1")
            if earlier and state is None:
                # only between the two renames: the earlier report is set aside, whole
                assert mode == "renames", (k, when)
                aside = [out / h for h in hidden(out) if ".old-" in h]
                assert [snapshot(p) for p in aside] == [old], (k, when)
                recover(out, "case1")  # the next run puts it back first
                assert snapshot(out / "case1") == old and hidden(out) == [], (k, when)
                restored += 1
            else:
                assert state in ([old, new] if earlier else [None, new]), (k, when)
            small_report(out, *NEW)  # the next run: the dead run's leftovers go
            assert snapshot(out / "case1") == new and hidden(out) == [], (k, when)
    assert restored == (2 if mode == "renames" and earlier else 0)  # after (1), before (2)


def test_an_interrupt_right_after_the_staging_folder_is_made_leaves_nothing(tmp_path,
                                                                           monkeypatch):
    real = os.mkdir

    def mkdir(path, *args, **kwargs):
        real(path, *args, **kwargs)
        if ".partial-" in os.fspath(path):
            raise KeyboardInterrupt
    monkeypatch.setattr(os, "mkdir", mkdir)
    with pytest.raises(KeyboardInterrupt):
        mskqp.write_report(solved("case1"), tmp_path / "out")
    assert list(tmp_path.iterdir()) == []  # neither the staging folder nor the OUT it made


def test_the_real_report_under_an_interrupt_at_every_step(tmp_path, monkeypatch):
    r = solved("case1")
    out = tmp_path / "out"
    old_model = tmp_path / "old.toml"
    old_model.write_text(edited(('name = "F"', 'name = "Flexor"')))
    import mskqp
    ref = mskqp.write_report(mskqp.solve(old_model), tmp_path / "ref").parent
    new = snapshot(mskqp.write_report(r, tmp_path / "ref-new"))
    old = snapshot(ref / "case1")
    _prepare(out, ref)
    with monkeypatch.context() as m:
        counter = Steps()
        counter.install(m.setattr)
        mskqp.write_report(r, out)
    for k in range(1, counter.n + 1):
        _prepare(out, ref)
        with monkeypatch.context() as m:
            Steps(k, "after", _interrupt).install(m.setattr)
            with pytest.raises(KeyboardInterrupt):
                mskqp.write_report(r, out)
        state = snapshot(out / "case1")
        assert state in (old, new) and hidden(out) == [], k
        assert complete(out / "case1")


# -- leftovers: whose they are ---------------------------------------------------------------

def _dead_pid() -> int:
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid


@POSIX
def test_only_leftovers_of_gone_owners_are_removed(tmp_path):
    host = files._host()
    sleeper = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        dead = _dead_pid()
        other_host = "0" * 6 if host != "0" * 6 else "1" * 6
        entries = {
            f".case1.partial-{host}-{sleeper.pid}-0000aaaa": True,  # a live run's
            f".case1.partial-{host}-{dead}-0000bbbb": False,  # a killed run's
            f".case1.old-{host}-{dead}-0000cccc": False,
            f".case1.partial-{other_host}-{dead}-0000dddd": True,  # another machine's
            f".case1.partial-{host}-{os.getpid()}-0000eeee": False,  # this process's, not live
            ".case1.partial-x1y2": False,  # an earlier mskqp version's
            # another case's ("case1.partial-b"), which only looks alike
            f".case1.partial-b.partial-{host}-{dead}-0000ffff": True,
            f".case10.partial-{host}-{dead}-00001111": True,
            f".case1.tmp-{host}-{dead}-00002222": False,
            ".case1.partial-": True,  # no owner at all: not a temporary name of mskqp's
        }
        for name in entries:
            (tmp_path / name).mkdir()
            (tmp_path / name / "F.txt").write_text("half")
        (tmp_path / f".case1.tmp-{host}-{dead}-00002222" / "F.txt").unlink()
        with temporary(tmp_path, "case1", "partial") as live:
            live.mkdir()
            recover(tmp_path, "case1")
            assert live.is_dir()  # this process's own live staging folder
        kept = {name for name, keep in entries.items() if keep}
        assert set(hidden(tmp_path)) == kept
        recover(tmp_path, "case1.partial-b")
        assert set(hidden(tmp_path)) == kept - {f".case1.partial-b.partial-{host}-{dead}-0000ffff"}
    finally:
        sleeper.kill()
        sleeper.wait()


@POSIX
def test_the_next_run_puts_back_a_report_a_killed_run_set_aside(tmp_path):
    host, dead = files._host(), _dead_pid()
    ref = small_report(tmp_path / "ref", *OLD)
    out = tmp_path / "out"
    out.mkdir()
    # set aside whole by a run killed between its two renames: put back
    shutil.copytree(ref, out / f".case1.old-{host}-{dead}-0000aaaa")
    recover(out, "case1")
    assert snapshot(out / "case1") == snapshot(ref) and hidden(out) == []
    # as an earlier mskqp version set it aside (inside a folder of its own): put back too
    shutil.rmtree(out / "case1")
    shutil.copytree(ref, out / ".case1.old-k3j2h1g0" / "case1")
    recover(out, "case1")
    assert snapshot(out / "case1") == snapshot(ref) and hidden(out) == []
    # not whole (a listed file missing): not a report, removed
    shutil.rmtree(out / "case1")
    shutil.copytree(ref, out / f".case1.old-{host}-{dead}-0000bbbb")
    (out / f".case1.old-{host}-{dead}-0000bbbb" / "E.txt").unlink()
    recover(out, "case1")
    assert list(out.iterdir()) == []
    # a complete staging folder of a killed run is not put back: that run did not finish
    shutil.copytree(ref, out / f".case1.partial-{host}-{dead}-0000cccc")
    recover(out, "case1")
    assert list(out.iterdir()) == []
    # with a report in place, a set-aside one is only removed
    small_report(out, *NEW)
    new = snapshot(out / "case1")
    shutil.copytree(ref, out / f".case1.old-{host}-{dead}-0000dddd")
    recover(out, "case1")
    assert snapshot(out / "case1") == new and hidden(out) == []


def test_a_temporary_is_the_owners_while_live(tmp_path):
    with temporary(tmp_path, "x.txt", "tmp") as path:
        path.write_text("live")
        assert files.leftovers(tmp_path, "x.txt") == []
    assert list(tmp_path.iterdir()) == []  # removed when the block ends
    assert temp_path(tmp_path, "x.txt", "tmp") != temp_path(tmp_path, "x.txt", "tmp")


# -- real signals and concurrent processes ---------------------------------------------------

CHILD = """
import sys
from pathlib import Path
import mskqp
out = Path(sys.argv[1])
results = [mskqp.solve(m) for m in sys.argv[2:]]
for r in results:  # the lazy imports done (CPython can lose a Ctrl-C inside xml.etree's)
    mskqp.write_report(r, out)
print("ready", flush=True)
k = 0
while True:
    try:
        print("resumed", flush=True)
        while True:
            mskqp.write_report(results[k % len(results)], out)
            k += 1
    except KeyboardInterrupt:
        print(f"stopped {k}", flush=True)
        if sys.stdin.readline().strip() != "continue":
            break
"""


class Lines:
    """The lines a child prints, read with a time-out: a child that stops answering fails
    the test instead of hanging it."""

    def __init__(self, stream) -> None:
        self._queue: queue.Queue[str] = queue.Queue()
        threading.Thread(target=lambda: [self._queue.put(ln) for ln in stream],
                         daemon=True).start()

    def next(self) -> str:
        try:
            return self._queue.get(timeout=120).strip()
        except queue.Empty:
            raise AssertionError("the child stopped answering") from None


@POSIX
def test_real_ctrl_c_anywhere_in_repeated_writes_leaves_a_complete_report(tmp_path):
    flexor = tmp_path / "case1.toml"
    flexor.write_text(edited(('name = "F"', 'name = "Flexor"')))
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-c", CHILD, str(out), "case1", str(flexor)],
                            stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    lines = Lines(proc.stdout)
    try:
        assert lines.next() == "ready"
        for round_ in range(31):
            assert lines.next() == "resumed"
            time.sleep(0.0017 * round_)  # lands at a different point of a write each round
            proc.send_signal(signal.SIGINT)
            assert lines.next().startswith("stopped"), round_
            assert complete(out / "case1"), round_
            proc.stdin.write("continue\n" if round_ < 30 else "stop\n")
            proc.stdin.flush()
        assert proc.wait(timeout=60) == 0
        assert "Traceback" not in proc.stderr.read()
    finally:
        proc.kill()
    # whatever an interrupt left (at worst a temporary whose clean-up it cut) goes next run
    mskqp.write_report(solved("case1"), out)
    assert hidden(out) == [] and complete(out / "case1")


WRITER = """
import sys, time
from pathlib import Path
import mskqp
from mskqp.report.tidy import update_tidy
out, n, tidy = Path(sys.argv[1]), int(sys.argv[2]), sys.argv[3] == "tidy"
if sys.argv[4] == "renames":  # as where renameat2 is missing
    import mskqp.report.folder
    mskqp.report.folder._renameat2 = lambda src, dst, flag: False
results = [mskqp.solve(m) for m in sys.argv[5:]]
go = out.parent / "go"
while not go.exists():
    time.sleep(0.001)
for k in range(n):
    mskqp.write_report(results[k % len(results)], out)
    if tidy:
        update_tidy(out)
"""


def _start_together(tmp_path: Path, args_of: list[list[str]]) -> list[subprocess.Popen]:
    procs = [subprocess.Popen([sys.executable, "-c", WRITER, *args], stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True) for args in args_of]
    time.sleep(0.5)  # not a measurement: gives every process time to load before the start
    (tmp_path / "go").touch()
    return procs


def _finish(procs: list[subprocess.Popen]) -> None:
    for p in procs:
        _, err = p.communicate(timeout=300)
        assert p.returncode == 0 and err == "", err


@POSIX
@pytest.mark.parametrize("mode", MODES)
def test_concurrent_processes_writing_one_case_folder(tmp_path, mode):
    # one case name, two models (other MTU files): each swap is whole, none breaks another
    flexor = tmp_path / "flexor.toml"
    flexor.write_text(edited(('name = "F"', 'name = "Flexor"')))
    out = tmp_path / "out"
    _finish(_start_together(tmp_path, [[str(out), "25", "-", mode, "case1", str(flexor)],
                                       [str(out), "25", "-", mode, str(flexor), "case1"],
                                       [str(out), "25", "-", mode, "case1"]]))
    assert complete(out / "case1") and hidden(out) == []
    assert [p.name for p in out.iterdir()] == ["case1"]


@POSIX
def test_concurrent_processes_rebuilding_one_tidy_table(tmp_path):
    out = tmp_path / "out"
    _finish(_start_together(tmp_path, [[str(out), "6", "tidy", "exchange", "case1"],
                                       [str(out), "6", "tidy", "exchange", "case3"],
                                       [str(out), "6", "tidy", "exchange", "case1", "case2"]]))
    expected = tidy_text(read_case(f) for f in tidy_folders(out))
    assert (out / "tidy.csv").read_text() == expected  # every folder, as it is now
    assert check_tidy_target(out) == out / "tidy.csv"  # and still known as mskqp's
    assert hidden(out) == [".tidy.csv.mskqp"]


@POSIX
def test_concurrent_mskqp_run_all_into_one_out(tmp_path):
    out = tmp_path / "out"
    program = "import sys; from mskqp.cli import main; sys.exit(main())"
    for round_ in range(3):
        procs = [subprocess.Popen([sys.executable, "-c", program, "run", "all", "--out", str(out),
                                   "-q", "--format", "tidy"], stdout=subprocess.PIPE,
                                  stderr=subprocess.PIPE, text=True) for _ in range(2)]
        for p in procs:
            _, err = p.communicate(timeout=300)
            assert p.returncode == 0 and err == "", (round_, err)
        names = sorted(p.name for p in out.iterdir())
        assert names == [".tidy.csv.mskqp", "case1", "case2", "case3", "case4", "case5",
                         "tidy.csv"], round_
        assert all(complete(out / f"case{i}") for i in range(1, 6))
