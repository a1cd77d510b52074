"""A case's results folder, replaced as a whole or not at all.

A case is written into a hidden staging folder ``OUT/.<case>.partial-*`` beside its
target, then renamed into place: an interrupted run (Ctrl-C, a crash, a kill)
never leaves a folder that looks complete, and a folder is never a mix of two
runs. A folder from an earlier run is replaced only when everything in it was
written by mskqp (the files its ``summary.json`` lists, and the figures ``mskqp
plot`` draws from them into it, stale once the data are replaced); a folder holding
anything else is refused, so no file of the user's is ever deleted. Staging folders left by
a killed run are removed by the next run into the same place.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from ..errors import MskqpError

SUMMARY = "summary.json"
# Files other mskqp commands derive from a case folder into it: mskqp plot's figures.
DERIVED = ("{case}-forces.png", "{case}-kinematics.png")


class OutputError(MskqpError):
    """The results folder cannot be written without losing someone's files."""


def _written_by_mskqp(folder: Path) -> set[str] | None:
    """The files an earlier mskqp run lists in ``folder``'s summary, or None if it has none."""
    try:
        data = json.loads((folder / SUMMARY).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    files = data.get("files") if isinstance(data, dict) and "mskqp_version" in data else None
    if not isinstance(files, list):
        return None
    return set(files) | {SUMMARY} | {d.format(case=data.get("case")) for d in DERIVED}


def check_target(folder: Path) -> None:
    """Refuse ``folder`` unless it is absent, empty, or wholly an earlier mskqp report."""
    if folder.is_symlink() or (folder.exists() and not folder.is_dir()):
        raise OutputError(f"{folder}: exists and is not a folder; remove it or choose "
                          "another --out")
    if not folder.exists():
        return
    present = {p.name for p in folder.iterdir()}
    if not present:
        return
    ours = _written_by_mskqp(folder)
    if ours is None:
        raise OutputError(f"{folder}: exists and is not an mskqp results folder; mskqp "
                          "replaces only its own folders: remove it or choose another --out")
    foreign = sorted(present - ours)
    if foreign:
        raise OutputError(f"{folder}: holds files mskqp did not write ({', '.join(foreign[:5])}"
                          f"{', …' if len(foreign) > 5 else ''}); move them or choose "
                          "another --out")


def _remove_leftovers(parent: Path, name: str) -> None:
    for kind in ("partial", "old"):
        for stale in parent.glob(f".{name}.{kind}-*"):
            shutil.rmtree(stale, ignore_errors=True)


@contextmanager
def staged(folder: Path) -> Iterator[Path]:
    """Yield an empty staging folder; on success it replaces ``folder``, else it vanishes."""
    check_target(folder)
    parent = folder.parent
    parent.mkdir(parents=True, exist_ok=True)
    _remove_leftovers(parent, folder.name)
    stage = Path(tempfile.mkdtemp(prefix=f".{folder.name}.partial-", dir=parent))
    try:
        yield stage
        if folder.exists():
            old = Path(tempfile.mkdtemp(prefix=f".{folder.name}.old-", dir=parent))
            os.replace(folder, old / folder.name)
            os.replace(stage, folder)
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.replace(stage, folder)
    finally:
        if stage.exists():
            shutil.rmtree(stage, ignore_errors=True)
