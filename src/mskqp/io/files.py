"""Writing output files safely: every file goes to a temporary name, then is renamed.

Temporary names are hidden and tell their owner: ``.<name>.<kind>-<host>-<pid>-<random>``
(kind: ``tmp`` for a file being written, ``partial`` and ``old`` for the folders of
:mod:`mskqp.report.folder`; host: a tag of the machine's name). They fit the file-name limit of
their folder whatever ``name`` is: a name too long for them is cut and given a hash of the
whole. A temporary is removed by its owner; one left by a killed process (its owner provably
gone: the same machine, and no process of that id running) is removed by the next write of the
same name. A temporary of another live process is never touched, so concurrent runs are safe.

Files and folders are created with the modes the umask allows (``0o666`` and ``0o777``
before it), as any other program's files, so reports can be shared.
"""

from __future__ import annotations

import errno
import hashlib
import os
import re
import secrets
import shutil
import socket
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from functools import cache
from pathlib import Path

from ..errors import MskqpError

NAME_MAX = 255  # bytes in a file name where the file system does not say (POSIX's usual limit)
KINDS = ("tmp", "partial", "old")
_OWNER = re.compile(r"(?P<host>[0-9a-f]{6})-(?P<pid>[0-9]{1,10})-[0-9a-f]{8}")
# tempfile's names, as mskqp versions before the owner tags made them: owner unknown
_UNTAGGED = re.compile(r"[a-z0-9_]+")
# '.' name '.' kind '-' host(6) '-' pid(≤10) '-' random(8)
_OVERHEAD = 2 + max(map(len, KINDS)) + 1 + 6 + 1 + 10 + 1 + 8
_HASH = 12  # hex digits of the hash a shortened name ends with
# the names of the temporaries this process owns now (unique by their random part): its
# own leftovers, from an interrupted write, are the names not in here
_LIVE: set[str] = set()


class OutputError(MskqpError):
    """An output file or folder that cannot be written, or only by losing someone's files."""


def reason(exc: OSError) -> str:
    """The system's words for ``exc`` ('No space left on device'), with the name too long."""
    text = exc.strerror or (os.strerror(exc.errno) if exc.errno else str(exc))
    if exc.errno == errno.ENAMETOOLONG and (exc.filename2 or exc.filename):
        text += f": {Path(os.fsdecode(exc.filename2 or exc.filename)).name}"
    return text


def existing_ancestor(path: str | Path) -> Path:
    """``path`` itself if it exists, else its nearest ancestor that does."""
    path = Path(path)
    while not os.path.exists(path) and path != path.parent:
        path = path.parent
    return path


def name_max(directory: str | Path) -> int:
    """The longest file name, in bytes, in ``directory`` (or the nearest existing ancestor)."""
    try:
        return int(os.pathconf(existing_ancestor(directory), "PC_NAME_MAX"))
    except (OSError, ValueError, AttributeError):  # AttributeError: no pathconf (Windows)
        return NAME_MAX


def name_bytes(name: str) -> int:
    """The length of ``name`` as a file name, in bytes (UTF-8 on every usual system)."""
    return len(os.fsencode(name))


def short_name(name: str, limit: int = NAME_MAX) -> str:
    """``name``, or its head and a hash of it when a temporary of it would pass ``limit``."""
    budget = max(limit - _OVERHEAD, _HASH + 2)
    raw = os.fsencode(name)
    if len(raw) <= budget:
        return name
    head = raw[:budget - _HASH - 1].decode("utf-8", errors="ignore")  # no cut character
    return f"{head}~{hashlib.sha256(raw).hexdigest()[:_HASH]}"


@cache
def _host() -> str:
    return hashlib.sha256(socket.gethostname().encode()).hexdigest()[:6]


def _running(pid: int) -> bool:
    if os.name != "posix":
        return True  # no safe probe (os.kill would end the process): never judged gone
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:  # EPERM: someone else's process
        return True
    return True


def _owner_gone(name: str, owner: str) -> bool:
    m = _OWNER.fullmatch(owner)
    if m is None:
        return _UNTAGGED.fullmatch(owner) is not None
    if m["host"] != _host():
        return False  # another machine's (a shared folder): its owner cannot be checked here
    pid = int(m["pid"])
    if pid == os.getpid():
        return name not in _LIVE
    return not _running(pid)


def leftovers(directory: Path, name: str, kinds: Iterable[str] = KINDS) -> list[tuple[str, Path]]:
    """The temporaries of ``name`` in ``directory`` whose owner is gone, as (kind, path)."""
    prefix = f".{short_name(name, name_max(directory))}."
    kinds = tuple(kinds)
    found = []
    try:
        entries = list(os.scandir(directory))
    except FileNotFoundError:
        return []
    for entry in entries:
        if not entry.name.startswith(prefix):
            continue
        kind, dash, owner = entry.name[len(prefix):].partition("-")
        if dash and kind in kinds and _owner_gone(entry.name, owner):
            found.append((kind, Path(entry.path)))
    return sorted(found, key=lambda kp: kp[1].name)


def remove(path: Path) -> None:
    """Remove a file or a whole folder at ``path``, if anything is there. An interrupt
    (Ctrl-C) while removing is raised again once the removal is finished: one Ctrl-C
    leaves nothing half removed."""
    try:
        _remove(path)
    except KeyboardInterrupt:
        _remove(path)
        raise


def _remove(path: Path) -> None:
    if os.path.isdir(path) and not os.path.islink(path):
        shutil.rmtree(path, ignore_errors=True)
    else:
        try:
            os.unlink(path)
        except FileNotFoundError:
            pass


def temp_path(directory: Path, name: str, kind: str) -> Path:
    """A fresh temporary name of ``name`` in ``directory`` (nothing is created)."""
    return directory / (f".{short_name(name, name_max(directory))}.{kind}-{_host()}-"
                        f"{os.getpid()}-{secrets.token_hex(4)}")


def longest_temporary(name: str, limit: int = NAME_MAX) -> int:
    """The most bytes a temporary name of ``name`` takes (within ``limit`` by construction)."""
    return name_bytes(short_name(name, limit)) + _OVERHEAD


@contextmanager
def owned(path: Path) -> Iterator[Path]:
    """Mark the temporary ``path`` as this process's own while the block runs (what is left
    there afterwards is a leftover any later write of the name may settle)."""
    _LIVE.add(path.name)  # before anything exists there: no instant it looks abandoned
    try:
        yield path
    finally:
        _LIVE.discard(path.name)


@contextmanager
def temporary(directory: Path, name: str, kind: str) -> Iterator[Path]:
    """A fresh temporary name of ``name`` in ``directory``, owned by this process while the
    block runs. The block creates what it needs there; whatever is left at the name when
    the block ends, however it ends, is removed."""
    with owned(temp_path(directory, name, kind)) as path:
        try:
            yield path
        finally:
            remove(path)


def atomic_write(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` so that no reader ever sees a half-written file.

    A failure (a full disk, a read-only file system, no permission) raises
    :class:`OutputError` in one line, the cause kept as ``__cause__``; nothing is left."""
    path = Path(path)
    try:
        for _, stale in leftovers(path.parent, path.name, ("tmp",)):
            remove(stale)
        with temporary(path.parent, path.name, "tmp") as tmp:
            fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_CLOEXEC", 0),
                         0o666)  # the umask applies, as to any program's files
            with os.fdopen(fd, "w", encoding="utf-8", newline="\n") as fh:
                fh.write(text)
            os.replace(tmp, path)
    except OSError as exc:
        raise OutputError(f"{path}: cannot write the file ({reason(exc)})") from exc
