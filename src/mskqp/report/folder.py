"""A case's results folder, replaced as a whole or not at all.

A case is written into a hidden staging folder ``OUT/.<case>.partial-*`` beside its
target (:func:`mskqp.io.files.temporary`), then swapped into place in one step: on Linux
by ``renameat2(RENAME_EXCHANGE)``, which exchanges the two folders atomically, so the
target holds a complete report at every instant (the earlier one, then the new one) and
the earlier one ends at the staging name, to be removed. Where the system or file system
cannot exchange, the earlier report is renamed aside to ``.<case>.old-*`` and the new one
into place; an interruption between the two puts the earlier one back, and a run killed
there leaves it for the next run into the same place to put back. So an interrupted run
(Ctrl-C, a crash, a kill) never leaves a folder that looks complete but is not, never loses
the earlier report, and a folder is never a mix of two runs. Concurrent runs into one
folder each swap whole reports (the last one stays); none removes another's live staging
folder (only temporaries whose owner is gone are removed).

A folder from an earlier run is replaced only when everything in it was written by mskqp
(the files its ``summary.json`` lists, and the figures ``mskqp plot`` draws from them into
it, stale once the data are replaced); a folder holding anything else is refused, so no file
of the user's is ever deleted. What can be checked before solving is checked by
:func:`check_target`: the output folder (:func:`check_output_root`), the lengths of the
report's file names (:func:`check_report_names`) and the case folder's contents. A failure
while writing (a full disk, ...) ends as one line, :class:`OutputError`, nothing left behind.
"""

from __future__ import annotations

import ctypes
import errno
import json
import os
import sys
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from functools import cache
from pathlib import Path
from typing import Any, NamedTuple

from ..io.files import (OutputError, existing_ancestor, leftovers, longest_temporary,
                        name_bytes, name_max, owned, reason, remove, temp_path, temporary)
from .storage import storage_names

__all__ = ["OutputError", "SUMMARY", "FileName", "check_output_root", "check_report_names",
           "check_target", "recover", "report_name_fits", "report_names", "staged",
           "written_by_mskqp"]

SUMMARY = "summary.json"
# Files other mskqp commands derive from a case folder into it: mskqp plot's figures.
DERIVED = ("{case}-forces.png", "{case}-kinematics.png")
PATH_MAX = 4096  # bytes in a path (with its final NUL) where the system does not say
_AT_FDCWD = -100
_RENAME_NOREPLACE, _RENAME_EXCHANGE = 1, 2
_UNSUPPORTED = {errno.EINVAL, errno.ENOSYS, errno.EOPNOTSUPP, getattr(errno, "ENOTSUP", -1)}
_REPLACED = {errno.EEXIST, errno.ENOTEMPTY, errno.ENOENT}  # another run swapped meanwhile
_ATTEMPTS = 100


def _clip(text: str, n: int = 40) -> str:
    return text if len(text) <= n else text[:n - 1] + "…"


# -- before solving ------------------------------------------------------------------------

def check_output_root(out: str | Path) -> Path:
    """Refuse an output folder that cannot hold reports, before anything is solved: a file,
    a path below a file, a dangling symbolic link, a folder name too long, a read-only file
    system, no permission or a full disk. Returns ``out`` as a path; creates nothing."""
    if isinstance(out, str) and not out.strip():
        raise OutputError("--out is empty: give a folder ('.' for the current one)")
    out = Path(out)
    path = out
    while not os.path.exists(path):
        if os.path.islink(path):
            raise OutputError(f"{path}: a symbolic link to {os.readlink(path)}, which leads to "
                              "no folder: create its target, remove the link or choose another "
                              "--out")
        if path == path.parent:
            break
        path = path.parent
    if not os.path.isdir(path):
        what = ("exists and is not a folder" if path == out
                else f"is a file, so {out} cannot be made below it")
        raise OutputError(f"{path}: {what}; choose another --out")
    limit = name_max(path)
    for part in out.parts[len(path.parts):]:
        if part not in (".", "..") and name_bytes(part) > limit:
            raise OutputError(f"{out}: the folder name '{_clip(part)}' is {name_bytes(part)} "
                              f"bytes long, above the {limit} a file name may have there; "
                              "choose another --out")
    why = _unwritable(path)
    if why:
        where = "" if path == out else f" in {path}"
        raise OutputError(f"{out}: cannot write the report there ({why}{where}); choose "
                          "another --out")
    return out


def _unwritable(folder: Path) -> str | None:
    """Why nothing can be created in the existing ``folder``, in the system's words, or None."""
    try:
        st = os.statvfs(folder)
    except (OSError, AttributeError):  # AttributeError: no statvfs (Windows)
        st = None
    if st is not None and st.f_flag & os.ST_RDONLY:
        return os.strerror(errno.EROFS)
    effective = os.access in os.supports_effective_ids
    if not os.access(folder, os.W_OK | os.X_OK, effective_ids=effective):
        return os.strerror(errno.EACCES)
    if st is not None:
        free = st.f_bfree if os.geteuid() == 0 else st.f_bavail  # root may use the reserve
        if (st.f_blocks and not free) or (st.f_files and not st.f_favail):
            return os.strerror(errno.ENOSPC)
    return None


class FileName(NamedTuple):
    """A name in a case's report: the name, its length in bytes, whether the file system
    of the output folder takes it."""
    name: str
    size: int
    fits: bool


def report_names(case: str, mtu_names: Iterable[str] = ()) -> list[str]:
    """The names in the report of case ``case`` that depend on the case and MTU names: the
    case folder, then the files in it (the others, as ``optimization.txt``, are short)."""
    return [case, *(f"{m}.txt" for m in mtu_names), *storage_names(case).values(),
            *(d.format(case=case) for d in DERIVED)]


def report_name_fits(case: str, mtu_names: Iterable[str], out: str | Path) -> list[FileName]:
    """Each of :func:`report_names` with its length and whether it fits in ``out``
    (``os.pathconf``'s ``PC_NAME_MAX`` there, 255 bytes where the system does not say)."""
    limit = name_max(out)
    return [FileName(n, name_bytes(n), name_bytes(n) <= limit)
            for n in report_names(case, mtu_names)]


def check_report_names(case: str, mtu_names: Iterable[str] = (), out: str | Path = ".",
                       source: str | Path | None = None) -> None:
    """Refuse, before anything is solved, a case or MTU name whose report file name would
    not fit the file system of ``out``, or an ``out`` so deep that the report's paths pass
    the system's limit. ``source``, the model file, locates the name in the message."""
    mtu_names = list(mtu_names)
    limit = name_max(out)
    by_mtu = {f"{m}.txt": m for m in mtu_names}
    names = report_names(case, mtu_names)
    for entry in sorted(names, key=lambda n: (n in by_mtu, -name_bytes(n))):
        size = name_bytes(entry)
        if size > limit:
            mtu = by_mtu.get(entry)
            key = f"mtus.{_clip(mtu)}" if mtu is not None else "name"
            where = (f"{source}: {key}" if source else
                     f"MTU '{_clip(mtu)}'" if mtu is not None else f"case '{_clip(case)}'")
            raise OutputError(f"{where}: the report file '{_clip(entry)}' would be {size} "
                              f"bytes long, above the {limit} a file name may have in "
                              f"{existing_ancestor(out)}: shorten the name by "
                              f"{size - limit} bytes")
    try:
        path_max = int(os.pathconf(existing_ancestor(out), "PC_PATH_MAX"))
    except (OSError, ValueError, AttributeError):
        path_max = PATH_MAX
    inner = max(max(name_bytes(n), longest_temporary(n, limit)) for n in names[1:] + [SUMMARY])
    deepest = (name_bytes(str(out)) + 1 + max(name_bytes(case), longest_temporary(case, limit))
               + 1 + inner)
    if deepest >= path_max:
        raise OutputError(f"{out}: the report's paths would be up to {deepest} bytes long, above "
                          f"the {path_max - 1} this system allows; choose a shorter --out")


def check_target(folder: Path, mtu_names: Iterable[str] = (),
                 source: str | Path | None = None) -> None:
    """Refuse, before anything is solved, a case folder a report cannot be written to: its
    output folder (:func:`check_output_root`), the report's names (:func:`check_report_names`,
    with the MTU names when given), and ``folder`` itself: it must be absent, empty, or
    wholly an earlier mskqp report."""
    folder = Path(folder)
    check_output_root(folder.parent)
    check_report_names(folder.name, mtu_names, folder.parent, source)
    _check_replaceable(folder)


def _check_replaceable(folder: Path) -> None:
    if os.path.islink(folder) or (os.path.lexists(folder) and not os.path.isdir(folder)):
        raise OutputError(f"{folder}: exists and is not a folder; remove it or choose "
                          "another --out")
    snapshot = _snapshot(folder)
    if snapshot is None or not snapshot[0]:
        return
    present, summary = snapshot
    ours = _ours(summary)
    if ours is None:
        raise OutputError(f"{folder}: exists and is not an mskqp results folder; mskqp "
                          "replaces only its own folders: remove it or choose another --out")
    foreign = sorted(present - ours)
    if foreign:
        raise OutputError(f"{folder}: holds files mskqp did not write ({', '.join(foreign[:5])}"
                          f"{', …' if len(foreign) > 5 else ''}); move them or choose "
                          "another --out")


# -- what a folder holds --------------------------------------------------------------------

def _snapshot(folder: Path) -> tuple[set[str], Any] | None:
    """The names in ``folder`` and its parsed summary (None if unreadable), both read from
    the one folder that is at ``folder`` while they are read, even while other runs swap
    theirs in (and remove the one they swapped out); None if there is no folder."""
    try:
        if not (os.listdir in os.supports_fd and os.open in os.supports_dir_fd):
            return _parsed(set(os.listdir(folder)),
                           _read_text(lambda: os.open(folder / SUMMARY, os.O_RDONLY)))
        for _ in range(_ATTEMPTS):
            fd = os.open(folder, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
            try:
                present = set(os.listdir(fd))
                text = _read_text(lambda: os.open(SUMMARY, os.O_RDONLY, dir_fd=fd))
                read, now = os.fstat(fd), os.stat(folder)  # fd open: no reuse of its number
            finally:
                os.close(fd)
            if (now.st_dev, now.st_ino) == (read.st_dev, read.st_ino):
                return _parsed(present, text)
        raise OutputError(f"{folder}: other runs replaced it {_ATTEMPTS} times while this one "
                          "read it; run again")
    except (FileNotFoundError, NotADirectoryError):
        return None
    except OSError as exc:
        raise OutputError(f"{folder}: cannot read the folder ({reason(exc)})") from None


def _parsed(present: set[str], text: str | None) -> tuple[set[str], Any]:
    try:
        return present, json.loads(text) if text is not None else None
    except ValueError:
        return present, None


def _read_text(opener: Callable[[], int]) -> str | None:
    """The UTF-8 text of the file ``opener`` opens, or None if it cannot be read."""
    try:
        fd = opener()
    except OSError:
        return None
    try:
        with os.fdopen(fd, "rb") as fh:
            return fh.read().decode("utf-8")
    except (OSError, ValueError):
        return None


def _listed(summary: Any) -> set[str] | None:
    """The files an mskqp summary lists, or None if it is not one."""
    files = summary.get("files") if isinstance(summary, dict) and "mskqp_version" in summary \
        else None
    if not isinstance(files, list) or not all(isinstance(f, str) for f in files):
        return None
    return set(files)


def _ours(summary: Any) -> set[str] | None:
    listed = _listed(summary)
    if listed is None:
        return None
    return listed | {SUMMARY} | {d.format(case=summary.get("case")) for d in DERIVED}


def written_by_mskqp(folder: Path) -> set[str] | None:
    """The files an earlier mskqp run lists in ``folder``'s summary (with the summary and
    the figures mskqp plot derives), or None if ``folder`` is not an mskqp report."""
    snapshot = _snapshot(folder)
    return None if snapshot is None else _ours(snapshot[1])


def _complete(folder: Path) -> bool:
    """Whether ``folder`` is a whole mskqp report: every file its summary lists, nothing else."""
    snapshot = _snapshot(folder)
    if snapshot is None:
        return False
    present, summary = snapshot
    listed, ours = _listed(summary), _ours(summary)
    return listed is not None and listed <= present <= ours


# -- writing -----------------------------------------------------------------------------

@cache
def _renameat2_function() -> Any:
    if not sys.platform.startswith("linux"):
        return None
    try:
        fn = ctypes.CDLL(None, use_errno=True).renameat2  # glibc ≥ 2.28, musl ≥ 1.1.24
    except (OSError, AttributeError):
        return None
    fn.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_uint]
    fn.restype = ctypes.c_int
    return fn


def _renameat2(src: Path, dst: Path, flag: int) -> bool:
    """Rename with a Linux ``renameat2`` flag; False where the system or the file system
    has no such rename (then nothing was done)."""
    fn = _renameat2_function()
    if fn is None:
        return False
    if fn(_AT_FDCWD, os.fsencode(src), _AT_FDCWD, os.fsencode(dst), flag) == 0:
        return True
    err = ctypes.get_errno()
    if err in _UNSUPPORTED:
        return False
    raise OSError(err, os.strerror(err), str(src), None, str(dst))


def _place(src: Path, dst: Path) -> None:
    """Rename ``src`` to ``dst``, which must not exist (else FileExistsError)."""
    if _renameat2(src, dst, _RENAME_NOREPLACE):
        return
    if os.path.lexists(dst):
        raise FileExistsError(errno.EEXIST, os.strerror(errno.EEXIST), str(dst))
    os.rename(src, dst)


def _swap(stage: Path, folder: Path) -> None:
    """Put the complete report ``stage`` at ``folder`` in one step; what was at ``folder``
    (an earlier report) ends at ``stage``, for the caller to remove."""
    for _ in range(_ATTEMPTS):
        if not os.path.isdir(stage):
            raise OutputError(f"{folder}: its staging folder {stage.name} was removed while "
                              "being written")
        try:
            if not os.path.lexists(folder):
                _place(stage, folder)
            else:
                _check_replaceable(folder)
                if not _renameat2(stage, folder, _RENAME_EXCHANGE):
                    _swap_by_renames(stage, folder)
            return
        except OSError as exc:
            if exc.errno not in _REPLACED:
                raise
    raise OutputError(f"{folder}: other runs replaced it {_ATTEMPTS} times while this one "
                      "tried to; run again")


def _swap_by_renames(stage: Path, folder: Path) -> None:
    """The swap where folders cannot be exchanged: the earlier report aside, the new one in."""
    with owned(temp_path(folder.parent, folder.name, "old")) as old:
        try:
            os.rename(folder, old)
            os.rename(stage, folder)
        finally:
            if not os.path.lexists(folder) and os.path.lexists(old):
                os.rename(old, folder)  # stopped between the two: the earlier report back
            remove(old)  # only once a report is at folder (an exception above skips it)


def recover(parent: Path, name: str) -> None:
    """Settle what runs that were killed left of the case folder ``parent/name``: an earlier
    report they had set aside is put back when the folder is missing; every other leftover
    (staging folders, half-written files) is removed. Live runs' temporaries are untouched."""
    folder = parent / name
    for kind, path in leftovers(parent, name):
        if kind == "old" and not os.path.lexists(folder):
            # mskqp versions before the owner tags set the folder aside inside ".old-*"
            report = next((p for p in (path, path / name) if _complete(p)), None)
            if report is not None:
                try:
                    _place(report, folder)
                except FileExistsError:
                    pass
        remove(path)


def _cannot_write(folder: Path, exc: OSError) -> OutputError:
    return OutputError(f"{folder}: cannot write the report ({reason(exc)})")


@contextmanager
def staged(folder: Path) -> Iterator[Path]:
    """Yield an empty staging folder; when the block ends normally it replaces ``folder``
    whole, else it vanishes and ``folder`` is as it was. A file-system failure raises
    :class:`OutputError` in one line, and output folders this call made are removed."""
    folder = Path(folder)
    parent = folder.parent
    made = _missing(parent)
    finished = False
    try:
        check_target(folder)
        with temporary(parent, folder.name, "partial") as stage:
            _make_stage(stage, folder, made)
            yield stage
            _swap(stage, folder)  # the earlier report is now at stage, removed on leaving
        finished = True
    except OSError as exc:
        raise _cannot_write(folder, exc) from None
    except OutputError as exc:
        if isinstance(exc.__cause__, OSError):  # from atomic_write in the staging folder
            raise _cannot_write(folder, exc.__cause__) from None
        raise
    finally:
        if not finished:
            for d in reversed(made):
                try:
                    os.rmdir(d)  # only if still empty
                except OSError:
                    break


def _missing(folder: Path) -> list[Path]:
    """``folder`` and its ancestors that do not exist, outermost first."""
    missing = []
    while not os.path.lexists(folder) and folder != folder.parent:
        missing.append(folder)
        folder = folder.parent
    return missing[::-1]


def _make_stage(stage: Path, folder: Path, made: list[Path]) -> None:
    """Make the output folders missing, settle leftovers of ``folder``, make ``stage``."""
    for attempt in range(3):  # again if a failing concurrent run removed an empty parent
        for d in made:
            try:
                os.mkdir(d, 0o777)
            except FileExistsError:
                pass
        recover(folder.parent, folder.name)
        try:
            os.mkdir(stage, 0o777)  # the umask applies: a report is as shared as any file
            return
        except FileNotFoundError:
            if attempt == 2:
                raise
