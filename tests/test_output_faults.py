"""Output faults: names at and past the file-name limit, a bad or failing output folder
(file, link, permission, read-only, full disk), the tidy table's coverage and ownership, and
the modes of what is written. Every failure is one line, leaves the earlier report as it
was and nothing else behind."""

from __future__ import annotations

import csv
import errno
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import mskqp
import mskqp.report.folder as folder_module
from mskqp.cli import main
from mskqp.io.files import (OutputError, atomic_write, longest_temporary, name_bytes,
                            short_name, temp_path)
from mskqp.report.folder import (check_output_root, check_report_names, check_target,
                                 report_name_fits, staged)
from mskqp.report.reader import read_case
from mskqp.report.series import CaseSeries, series_of
from mskqp.report.tidy import (TIDY_COLUMNS, check_tidy_target, tidy_text, update_tidy,
                               write_tidy)
from support import edited, solved

# OpenSim's static-optimization file name is the longest a case name makes (34 bytes added)
STO_SUFFIX = "_StaticOptimization_activation.sto"
LONGEST_CASE = 255 - len(STO_SUFFIX)  # 221 bytes
LONGEST_MTU = 255 - len(".txt")  # 251 bytes
MULTIBYTE = ["é", "水", "😀"]  # 2, 3 and 4 bytes in UTF-8


def snapshot(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


def tree(root: Path) -> dict[str, bytes | str | None]:
    """Every entry below ``root`` (folders as None, links as their target): what a failed
    write must not change."""
    return {str(p.relative_to(root)): (os.readlink(p) if p.is_symlink() else None if p.is_dir()
                                       else p.read_bytes())
            for p in sorted(root.rglob("*"))}


def complete(folder: Path) -> bool:
    listed = set(json.loads((folder / "summary.json").read_text())["files"])
    return listed == {p.name for p in folder.iterdir()}


def one_line(text: str) -> str:
    lines = text.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in text, text
    return lines[0]


def case_file(tmp_path: Path, name: str = "case1", mtu: str = "F") -> Path:
    """Case 1 under another case name and with its flexor renamed."""
    path = tmp_path / "model.toml"
    path.write_text(edited(('name = "case1"', f'name = "{name}"'),
                           ('name = "F"', f'name = "{mtu}"')), encoding="utf-8")
    return path


def no_solve(monkeypatch):
    """Make solving fail loudly: what is refused must be refused before it."""
    import mskqp.cli.run as run

    def solve(*args, **kwargs):
        raise AssertionError("solved before the output was checked")

    monkeypatch.setattr(run, "solve", solve)


# -- names at and past the limit ---------------------------------------------------------

NAMES = ["a", "x" * 200, "x" * LONGEST_CASE, "x" * 255, "é" * 127, "水" * 85, "😀" * 63,
         "y" * 254 + "é"]


@pytest.mark.parametrize("name", NAMES, ids=lambda n: f"{len(n)}ch-{name_bytes(n)}B")
def test_temporary_names_fit_the_limit_whatever_the_name(tmp_path, name):
    for limit in (255, 143, 64):  # ext4/tmpfs, eCryptfs, a small one
        short = short_name(name, limit)
        os.fsencode(short).decode("utf-8")  # no character cut in two
        for kind in ("tmp", "partial", "old"):
            # the longest owner tag: a 10-digit process id
            worst = f".{short}.{kind}-abcdef-4294967295-0123abcd"
            assert name_bytes(worst) <= limit and longest_temporary(name, limit) <= limit
    for kind in ("tmp", "partial", "old"):
        assert name_bytes(temp_path(tmp_path, name, kind).name) <= 255
    # shortened names stay apart: same head, different tails
    if name_bytes(name) > 255 - 60:
        assert short_name(name + "1") != short_name(name + "2")
        assert short_name(name) == short_name(name)


@pytest.mark.parametrize("name", ["z" * 251 + ".txt", "é" * 125 + ".txt", "😀" * 62 + ".sto"])
def test_atomic_write_with_a_name_at_the_limit(tmp_path, name):
    assert name_bytes(name) in range(250, 256)
    atomic_write(tmp_path / name, "text\n")
    assert snapshot(tmp_path) == {name: b"text\n"}


def test_which_report_names_fit(tmp_path):
    fits = report_name_fits("c" * LONGEST_CASE, ["m" * LONGEST_MTU, "E"], tmp_path)
    assert all(f.fits for f in fits) and max(f.size for f in fits) == 255
    assert {f.name for f in fits} >= {"c" * LONGEST_CASE + STO_SUFFIX, "m" * LONGEST_MTU + ".txt"}
    over = {f.name: f for f in report_name_fits("c" * (LONGEST_CASE + 1), ["E"], tmp_path)}
    assert not over["c" * (LONGEST_CASE + 1) + STO_SUFFIX].fits
    assert over["c" * (LONGEST_CASE + 1) + STO_SUFFIX].size == 256
    assert over["E.txt"].fits
    # bytes, not characters: 110 two-byte letters fit, 111 do not
    assert all(f.fits for f in report_name_fits("é" * 110, [], tmp_path))
    assert not all(f.fits for f in report_name_fits("é" * 111, [], tmp_path))
    assert not all(f.fits for f in report_name_fits("k", ["水" * 84], tmp_path))  # 252 + 4


@pytest.mark.parametrize("case, mtus, key", [
    ("c" * (LONGEST_CASE + 1), ["F"], "name"),
    ("é" * 111, ["F"], "name"),
    ("case1", ["F", "m" * (LONGEST_MTU + 1)], "mtus.mmm"),
    ("case1", ["😀" * 63], "mtus.😀"),
    ("x" * 256, [], "name"),
])
def test_a_name_too_long_is_one_located_line(tmp_path, case, mtus, key):
    with pytest.raises(OutputError) as info:
        check_report_names(case, mtus, tmp_path, source="model.toml")
    msg = one_line(str(info.value))
    assert msg.startswith(f"model.toml: {key}") and "above the 255" in msg
    assert "shorten the name by" in msg
    with pytest.raises(OutputError, match="case '|MTU '"):
        check_report_names(case, mtus, tmp_path)  # without a file: the name itself


def test_the_longest_names_run_end_to_end(tmp_path, capsys):
    name, mtu = "c" * LONGEST_CASE, "m" * LONGEST_MTU
    out = tmp_path / "out"
    assert main(["run", str(case_file(tmp_path, name, mtu)), "--out", str(out), "-q"]) == 0
    folder = out / name
    assert complete(folder) and {mtu + ".txt", name + STO_SUFFIX} <= set(snapshot(folder))
    assert [p.name for p in out.iterdir()] == [name]  # no temporaries left
    r = solved("case1")
    a = np.loadtxt(folder / f"{mtu}.txt", comments="#")[:, 1]
    assert np.allclose(a, r.a[:, 0], rtol=1e-14, atol=1e-300)  # the flexor's activations


@pytest.mark.parametrize("name", ["c" * (LONGEST_CASE + 1), "é" * 111, "d" * 255])
def test_a_case_name_too_long_is_refused_before_solving(tmp_path, capsys, monkeypatch, name):
    no_solve(monkeypatch)
    model = case_file(tmp_path, name)
    assert main(["run", str(model), "--out", str(tmp_path / "out")]) == 2
    assert "shorten the name" in one_line(capsys.readouterr().err)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["model.toml"]


def test_an_mtu_name_too_long_fails_in_one_line_leaving_nothing(tmp_path, capsys):
    model = case_file(tmp_path, "case1", "m" * (LONGEST_MTU + 1))
    assert main(["run", str(model), "--out", str(tmp_path / "out")]) == 2
    line = one_line(capsys.readouterr().err)
    assert "m" * 20 in line and ("shorten the name" in line or "File name too long" in line)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["model.toml"]  # no empty OUT


def test_an_mtu_name_too_long_is_refused_before_solving(tmp_path, capsys, monkeypatch):
    no_solve(monkeypatch)
    model = case_file(tmp_path, "case1", "m" * (LONGEST_MTU + 1))
    assert main(["run", str(model), "--out", str(tmp_path / "out")]) == 2
    assert f"{model}: mtus.mmm" in one_line(capsys.readouterr().err)


def test_an_output_folder_too_deep_for_the_system(tmp_path):
    deep = tmp_path.joinpath(*["d" * 200] * 20)  # about 4 kB of path
    with pytest.raises(OutputError, match="choose a shorter --out"):
        check_report_names("case1", ["F", "E"], deep)
    check_report_names("case1", ["F", "E"], tmp_path)


# -- a bad output folder, found before solving --------------------------------------------

def _file(d: Path) -> Path:
    (d / "f").write_text("mine")
    return d / "f"


def _dangling(d: Path) -> Path:
    (d / "link").symlink_to(d / "nowhere")
    return d / "link"


def _loop(d: Path) -> Path:
    (d / "a").symlink_to(d / "b")
    (d / "b").symlink_to(d / "a")
    return d / "a" / "out"


def _link_to_file(d: Path) -> Path:
    (d / "link").symlink_to(_file(d))
    return d / "link"


BAD_OUT = {
    "a regular file": (_file, "exists and is not a folder"),
    "below a file": (lambda d: _file(d) / "out", "is a file, so"),
    "below a file, deeper": (lambda d: _file(d) / "a" / "b", "is a file, so"),
    "through a file and ..": (lambda d: _file(d) / ".." / "out", "is a file, so"),
    "a dangling link": (_dangling, "which leads to no folder"),
    "below a dangling link": (lambda d: _dangling(d) / "out", "which leads to no folder"),
    "a link loop": (_loop, "which leads to no folder"),
    "a link to a file": (_link_to_file, "exists and is not a folder"),
    "a folder name too long": (lambda d: d / ("n" * 256) / "out", "bytes long, above the 255"),
    "a multi-byte folder name too long": (lambda d: d / ("水" * 86), "258 bytes long"),
}


@pytest.mark.parametrize("kind", BAD_OUT)
def test_a_bad_output_folder_is_one_line_before_solving(tmp_path, capsys, monkeypatch, kind):
    make, words = BAD_OUT[kind]
    out = make(tmp_path)
    before = tree(tmp_path)
    with pytest.raises(OutputError, match=words) as info:
        check_output_root(out)
    one_line(str(info.value))
    no_solve(monkeypatch)
    assert main(["run", "case1", "--out", str(out)]) == 2
    assert words in one_line(capsys.readouterr().err)
    assert tree(tmp_path) == before


def test_an_empty_out_is_refused():
    with pytest.raises(OutputError, match="--out is empty"):
        check_output_root("")


@pytest.mark.parametrize("make", [lambda d: d, lambda d: d / "new" / "deeper",
                                  lambda d: (d / "to").symlink_to(d) or d / "to"])
def test_good_output_folders_pass_and_nothing_is_made(tmp_path, make):
    out = make(tmp_path)
    before = tree(tmp_path)
    assert check_output_root(out) == Path(out)
    assert tree(tmp_path) == before


def _statvfs(**changes):
    real = os.statvfs

    def fake(path):
        st = real(path)
        fields = {k: getattr(st, k) for k in ("f_bsize", "f_frsize", "f_blocks", "f_bfree",
                                               "f_bavail", "f_files", "f_ffree", "f_favail",
                                               "f_flag", "f_namemax")}
        fields.update(changes)
        return os.statvfs_result(tuple(fields.values()))
    return fake


@pytest.mark.skipif(not hasattr(os, "statvfs"), reason="POSIX statvfs")
@pytest.mark.parametrize("changes, words", [
    ({"f_flag": os.ST_RDONLY if hasattr(os, "ST_RDONLY") else 1}, "Read-only file system"),
    ({"f_bavail": 0, "f_bfree": 0}, "No space left on device"),
    ({"f_favail": 0, "f_ffree": 0}, "No space left on device"),  # no inodes left
])
def test_a_read_only_or_full_file_system_is_refused_before_solving(tmp_path, capsys,
                                                                     monkeypatch, changes, words):
    monkeypatch.setattr(os, "statvfs", _statvfs(**changes))  # simulates the file system state
    with pytest.raises(OutputError, match=words):
        check_output_root(tmp_path / "out")
    no_solve(monkeypatch)
    assert main(["run", "case1", "--out", str(tmp_path / "out")]) == 2
    assert words in one_line(capsys.readouterr().err)
    assert list(tmp_path.iterdir()) == []


def _without_permission_override() -> list[str] | None:
    """A command prefix under which the kernel refuses writes the permissions forbid: none
    is needed for a plain user; root gives up its override capabilities (setpriv)."""
    if os.geteuid() != 0:
        return []
    if shutil.which("setpriv") is None:
        return None
    return ["setpriv", "--bounding-set=-dac_override,-dac_read_search,-fowner", "--inh-caps=-all"]


@pytest.mark.skipif(sys.platform == "win32" or _without_permission_override() is None,
                    reason="POSIX permissions, and setpriv when run as root")
def test_no_permission_is_refused_before_solving(tmp_path):
    base = tmp_path / "locked"
    base.mkdir()
    base.chmod(0o555)
    try:
        program = ("import sys; from mskqp.cli import main; import mskqp.cli.run as run; "
                   "run.solve = lambda *a, **k: sys.exit('solved before the check'); "
                   "sys.exit(main(['run', 'case1', '--out', sys.argv[1]]))")
        proc = subprocess.run([*_without_permission_override(), sys.executable, "-c", program,
                               str(base / "out")], capture_output=True, text=True, timeout=120)
        assert proc.returncode == 2, proc.stderr
        line = one_line(proc.stderr)
        assert "Permission denied" in line and str(base / "out") in line
        assert list(base.iterdir()) == []
    finally:
        base.chmod(0o755)


def _namespaces() -> bool:
    if shutil.which("unshare") is None:
        return False
    probe = subprocess.run(["unshare", "-rm", "sh", "-c", "d=$(mktemp -d) && mount -t tmpfs "
                            "-o size=64k tmpfs $d && umount $d && rmdir $d"],
                           capture_output=True, timeout=30)
    return probe.returncode == 0


@pytest.mark.skipif(sys.platform != "linux" or not _namespaces(),
                    reason="needs unshare and mount in a user namespace")
@pytest.mark.parametrize("options, words, before_solving", [
    ("size=64k", "No space left on device", False),  # the report of case 1 needs ~180 kB
    ("size=64k,ro", "Read-only file system", True),
])
def test_real_full_and_read_only_file_systems(tmp_path, options, words, before_solving):
    mnt = tmp_path / "mnt"
    mnt.mkdir()
    program = ("import json, os, sys\n"
               "from mskqp.cli import main\n"
               "import mskqp.cli.run as run\n"
               f"if {before_solving}:\n"
               "    run.solve = lambda *a, **k: sys.exit('solved before the check')\n"
               "code = main(['run', 'case1', '--out', sys.argv[1] + '/out'])\n"
               "print(json.dumps({'code': code, 'left': os.listdir(sys.argv[1])}))\n")
    script = tmp_path / "run.py"
    script.write_text(program)
    proc = subprocess.run(["unshare", "-rm", "sh", "-c",
                           f'mount -t tmpfs -o {options} tmpfs "$1" && "$2" "$3" "$1"',
                           "sh", str(mnt), sys.executable, str(script)],
                          capture_output=True, text=True, timeout=120)
    result = json.loads(proc.stdout.strip().splitlines()[-1])
    assert result == {"code": 2, "left": []}, proc.stderr
    assert words in one_line(proc.stderr)


# -- failures while writing -----------------------------------------------------------------

def _raising(err: int):
    def fail(*args, **kwargs):
        raise OSError(err, os.strerror(err))
    return fail


class _FailingFile:
    """A text file whose writes fail with ``err`` (as a full disk makes them fail)."""

    def __init__(self, fh, err):
        self._fh, self._err = fh, err

    def write(self, text):
        raise OSError(self._err, os.strerror(self._err))

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self._fh.close()


def _inject(monkeypatch, point: str, err: int) -> None:
    """Make one step of writing a report fail with ``err`` (a simulated file-system fault)."""
    if point == "file write":
        real = os.fdopen

        def fdopen(fd, mode="r", *args, **kwargs):
            fh = real(fd, mode, *args, **kwargs)
            return _FailingFile(fh, err) if "w" in mode else fh
        monkeypatch.setattr(os, "fdopen", fdopen)
    elif point == "file create":
        real_open = os.open

        def open_(path, flags, *args, **kwargs):
            if flags & os.O_CREAT:
                raise OSError(err, os.strerror(err), str(path))
            return real_open(path, flags, *args, **kwargs)
        monkeypatch.setattr(os, "open", open_)
    elif point == "file rename":
        monkeypatch.setattr(os, "replace", _raising(err))
    elif point == "staging folder":
        real_mkdir = os.mkdir

        def mkdir(path, *args, **kwargs):
            if ".partial-" in os.fspath(path):
                raise OSError(err, os.strerror(err), str(path))
            return real_mkdir(path, *args, **kwargs)
        monkeypatch.setattr(os, "mkdir", mkdir)
    elif point == "swap":
        monkeypatch.setattr(folder_module, "_renameat2", _raising(err))
        monkeypatch.setattr(os, "rename", _raising(err))
    else:
        raise ValueError(point)


POINTS = ("file create", "file write", "file rename", "staging folder", "swap")
ERRNOS = (errno.ENOSPC, errno.EROFS, errno.EACCES, errno.EDQUOT, errno.EIO)


@pytest.mark.parametrize("point", POINTS)
@pytest.mark.parametrize("err", ERRNOS, ids=errno.errorcode.get)
def test_a_failure_while_writing_is_one_line_and_keeps_the_earlier_report(tmp_path, monkeypatch,
                                                                          point, err):
    r = solved("case1")
    folder = mskqp.write_report(r, tmp_path)
    before = tree(tmp_path)
    _inject(monkeypatch, point, err)
    with pytest.raises(OutputError) as info:
        mskqp.write_report(r, tmp_path)
    assert one_line(str(info.value)) == f"{folder}: cannot write the report ({os.strerror(err)})"
    monkeypatch.undo()
    assert tree(tmp_path) == before  # the earlier report, and nothing else


@pytest.mark.parametrize("point", POINTS)
def test_a_failure_in_a_first_write_leaves_no_output_folder(tmp_path, monkeypatch, point):
    _inject(monkeypatch, point, errno.ENOSPC)
    with pytest.raises(OutputError, match=r"cannot write the report \(No space left on device\)"):
        mskqp.write_report(solved("case1"), tmp_path / "new" / "out")
    monkeypatch.undo()
    assert list(tmp_path.iterdir()) == []  # the output folders this write made are gone


def test_a_full_disk_in_mskqp_run_is_one_line(tmp_path, monkeypatch, capsys):
    _inject(monkeypatch, "file write", errno.ENOSPC)
    assert main(["run", "case1", "--out", str(tmp_path / "out")]) == 2
    err = one_line(capsys.readouterr().err)
    assert err == (f"mskqp: error: {tmp_path / 'out' / 'case1'}: cannot write the report "
                   "(No space left on device)")


def test_a_file_write_failure_outside_a_report_is_one_line(tmp_path, monkeypatch):
    _inject(monkeypatch, "file write", errno.ENOSPC)
    with pytest.raises(OutputError) as info:
        atomic_write(tmp_path / "model.osim", "<OpenSimDocument/>")
    assert one_line(str(info.value)) == (f"{tmp_path / 'model.osim'}: cannot write the file "
                                         "(No space left on device)")
    assert isinstance(info.value.__cause__, OSError)
    monkeypatch.undo()
    assert list(tmp_path.iterdir()) == []


def test_check_target_refuses_an_unreadable_folder_in_one_line(tmp_path, monkeypatch):
    folder = mskqp.write_report(solved("case1"), tmp_path)
    monkeypatch.setattr(os, "listdir", _raising(errno.EACCES))
    with pytest.raises(OutputError, match=r"cannot read the folder \(Permission denied\)"):
        check_target(folder)


# -- the tidy table --------------------------------------------------------------------------

def _rows(path: Path) -> list[dict[str, str]]:
    with open(path, newline="", encoding="utf-8") as fh:
        return list(csv.DictReader(fh))


def test_the_tidy_table_covers_every_case_folder(tmp_path):
    out = tmp_path / "out"
    r1, r5 = solved("case1"), solved("case5")
    mskqp.write_report(r5, out)
    update_tidy(out)
    mskqp.write_report(r1, out)
    (out / "notes").mkdir()  # the user's folders are not cases
    (out / "notes" / "summary.json").write_text('{"files": []}')
    (out / "plain").mkdir()
    (out / "link").symlink_to(out / "case5")
    path = update_tidy(out)
    rows = _rows(path)
    assert list(rows[0]) == list(TIDY_COLUMNS)
    assert {row["case"] for row in rows} == {"case1", "case5"}
    n = len(mskqp.report.series.QUANTITIES)
    assert len(rows) == 201 * n * (len(r1.mtu_names) + len(r5.mtu_names))
    for r in (r1, r5):
        for i, mtu in enumerate(r.mtu_names):
            a = [float(row["value"]) for row in rows
                 if row["case"] == r.case.name and row["mtu"] == mtu and row["quantity"] == "a"]
            assert np.allclose(a, r.a[:, i], rtol=1e-14, atol=1e-300, equal_nan=True)
    # the case folder replaced by another model: its new MTUs, not the old ones
    other = mskqp.solve(case_file(tmp_path, "case1", "Flexor"))
    mskqp.write_report(other, out)
    rows = _rows(update_tidy(out))
    assert {row["mtu"] for row in rows if row["case"] == "case1"} == {"Flexor", "E"}
    assert {row["case"] for row in rows} == {"case1", "case5"}


def test_mskqp_run_tidy_covers_every_case_folder(tmp_path):
    assert main(["run", "case5", "--out", str(tmp_path), "--format", "tidy", "-q"]) == 0
    assert main(["run", "case3", "--out", str(tmp_path), "--format", "tidy", "-q"]) == 0
    assert {row["case"] for row in _rows(tmp_path / "tidy.csv")} == {"case3", "case5"}


def _users_own(path: Path) -> None:
    path.write_text("my,own,table\n1,2,3\n")


def _copy_of_ours(path: Path) -> None:  # looks like mskqp's, but mskqp did not write it here
    path.write_text(",".join(TIDY_COLUMNS) + "\ncase1,0.0,F,a,0.5,-\n")


def _ours_then_edited(path: Path) -> None:
    write_tidy(path, [series_of(solved("case1"))])
    with open(path, "a") as fh:
        fh.write("case1,9.0,F,a,0.5,-\n")


@pytest.mark.parametrize("make", [_users_own, _copy_of_ours, _ours_then_edited])
def test_a_tidy_csv_mskqp_did_not_write_is_never_replaced(tmp_path, capsys, make):
    path = tmp_path / "tidy.csv"
    make(path)
    before = path.read_bytes()
    for attempt in (lambda: write_tidy(path, [series_of(solved("case1"))]),
                    lambda: update_tidy(tmp_path), lambda: check_tidy_target(tmp_path)):
        with pytest.raises(OutputError, match="not a tidy table mskqp wrote") as info:
            attempt()
        one_line(str(info.value))
    assert main(["run", "case1", "--out", str(tmp_path), "--format", "tidy", "-q"]) == 2
    assert "not a tidy table mskqp wrote" in one_line(capsys.readouterr().err)
    assert path.read_bytes() == before


def test_mskqps_own_tidy_csv_is_replaced(tmp_path):
    path = write_tidy(tmp_path / "tidy.csv", [series_of(solved("case1"))])
    mskqp.write_report(solved("case5"), tmp_path)
    assert check_tidy_target(tmp_path) == path
    assert {row["case"] for row in _rows(update_tidy(tmp_path))} == {"case5"}


def _folder(path: Path) -> None:
    path.mkdir()


def _link(path: Path) -> None:
    (path.parent / "elsewhere.csv").write_text("x\n")
    path.symlink_to(path.parent / "elsewhere.csv")


def _dangling_link(path: Path) -> None:
    path.symlink_to(path.parent / "nowhere.csv")


def _record_folder(path: Path) -> None:
    (path.parent / f".{path.name}.mskqp").mkdir()


@pytest.mark.parametrize("make, words", [(_folder, "is a folder"), (_link, "not a regular file"),
                                         (_dangling_link, "not a regular file"),
                                         (_record_folder, "is not a regular file")])
def test_a_tidy_csv_that_is_no_file_is_refused_before_writing(tmp_path, make, words):
    make(tmp_path / "tidy.csv")
    before = tree(tmp_path)
    with pytest.raises(OutputError, match=words) as info:
        check_tidy_target(tmp_path)
    one_line(str(info.value))
    with pytest.raises(OutputError):
        update_tidy(tmp_path)
    assert tree(tmp_path) == before


def test_mskqp_run_tidy_into_a_folder_writes_nothing(tmp_path, capsys):
    (tmp_path / "tidy.csv").mkdir()
    assert main(["run", "case1", "--out", str(tmp_path), "--format", "tidy"]) == 2
    one_line(capsys.readouterr().err)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["tidy.csv"]


def test_a_damaged_case_folder_is_found_before_the_tidy_table_is_written(tmp_path):
    folder = mskqp.write_report(solved("case1"), tmp_path)
    (folder / "F.txt").write_text("# no columns\n1\t2\n")  # damaged, still listed
    with pytest.raises(OutputError, match="case1: cannot add it to the tidy table"):
        check_tidy_target(tmp_path)
    check_tidy_target(tmp_path, replacing=["case1"])  # the run replaces it: no matter


def test_a_tidy_write_stopped_before_its_rename_leaves_the_table_mskqps(tmp_path, monkeypatch):
    # the record names both tables while the file is replaced: either one found is mskqp's
    mskqp.write_report(solved("case1"), tmp_path)
    update_tidy(tmp_path)
    mskqp.write_report(solved("case5"), tmp_path)
    _inject(monkeypatch, "file rename", errno.ENOSPC)
    with pytest.raises(OutputError, match="No space left on device"):
        update_tidy(tmp_path)
    monkeypatch.undo()
    assert {row["case"] for row in _rows(tmp_path / "tidy.csv")} == {"case1"}
    assert {row["case"] for row in _rows(update_tidy(tmp_path))} == {"case1", "case5"}


def test_tidy_names_with_commas_and_quotes_stay_one_field():
    t = np.array([0.0, 0.5])
    names = ['flexor, deep', 'the "long" head', "plain"]
    values = {q: np.arange(6, dtype=float).reshape(2, 3) for q in mskqp.report.series.QUANTITIES}
    text = tidy_text([CaseSeries("case,one", "", t, names, values)])
    rows = list(csv.reader(text.splitlines()))
    assert all(len(row) == len(TIDY_COLUMNS) for row in rows)
    assert {row[2] for row in rows[1:]} == set(names) and {row[0] for row in rows[1:]} == \
        {"case,one"}


def test_tidy_values_are_the_report_files_values(tmp_path):
    folder = mskqp.write_report(solved("case5"), tmp_path)
    s = read_case(folder)
    rows = _rows(update_tidy(tmp_path))
    f_mt = [float(row["value"]) for row in rows
            if row["mtu"] == s.mtu_names[2] and row["quantity"] == "F_MT"]
    assert np.array_equal(np.array(f_mt), s.values["F_MT"][:, 2])  # bit for bit


# -- modes ---------------------------------------------------------------------------------

@pytest.mark.skipif(sys.platform == "win32", reason="POSIX modes")
@pytest.mark.parametrize("umask", [0o022, 0o077, 0o002, 0o027])
def test_modes_follow_the_umask(tmp_path, umask):
    previous = os.umask(umask)
    try:
        out = tmp_path / "shared" / "out"
        folder = mskqp.write_report(solved("case1"), out)
        update_tidy(out)
    finally:
        os.umask(previous)

    def mode(p: Path) -> int:
        return p.stat().st_mode & 0o777
    for d in (tmp_path / "shared", out, folder):
        assert mode(d) == 0o777 & ~umask, d
    written = [*folder.iterdir(), out / "tidy.csv", out / ".tidy.csv.mskqp"]
    assert len(written) > 5
    for f in written:
        assert mode(f) == 0o666 & ~umask, f


def test_staged_folders_are_made_with_the_umask_too(tmp_path):
    previous = os.umask(0o027)
    try:
        with staged(tmp_path / "x") as stage:
            assert stage.stat().st_mode & 0o777 == 0o750
    finally:
        os.umask(previous)
    assert (tmp_path / "x").stat().st_mode & 0o777 == 0o750
