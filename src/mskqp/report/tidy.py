"""The results as one long ("tidy") table: case, time, MTU, quantity, value, unit.

One row per case, frame, MTU and quantity of the data report (:data:`~.series.QUANTITIES`),
in SI units; frames that failed certification have ``nan`` values. This is the shape
analysis code (pandas, R, spreadsheets) filters and groups best.

``OUT/tidy.csv`` covers every mskqp case folder in OUT: :func:`update_tidy` rebuilds it from
the folders' own files (:mod:`.reader`), so it holds exactly the values of the reports there,
whichever runs wrote them, and a run of one case keeps the others' rows. mskqp replaces only a
``tidy.csv`` it wrote: the hidden ``.tidy.csv.mskqp`` beside it records the SHA-256 of what
mskqp wrote, and a file with other contents (the user's own, or one edited since) is refused,
as a case folder holding the user's files is. The record is also the lock that lets one run
at a time rebuild the table, so concurrent runs into one OUT leave a table of all folders.
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import os
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import IO, TYPE_CHECKING, Iterable

import numpy as np

from ..errors import MskqpError
from ..io.files import OutputError, atomic_write, reason
from ..io.version import __version__
from .folder import check_output_root, written_by_mskqp
from .reader import read_case
from .series import QUANTITIES, CaseSeries, series_of

try:
    import fcntl
except ImportError:  # Windows: no advisory locks; concurrent tidy writes are not serialised
    fcntl = None

if TYPE_CHECKING:
    import pandas

    from ..pipeline.result import Result

TIDY = "tidy.csv"
TIDY_COLUMNS = ("case", "time", "mtu", "quantity", "value", "unit")
_READS = 10  # attempts at reading a folder another run keeps swapping


def tidy_columns(s: CaseSeries) -> dict[str, np.ndarray]:
    """The tidy table of one case as columns (rows ordered by quantity, MTU, time)."""
    F, nm = s.t.size, len(s.mtu_names)
    quantities = list(QUANTITIES)
    n = F * nm * len(quantities)
    return {
        "case": np.full(n, s.case, dtype=object),
        "time": np.tile(s.t, nm * len(quantities)),
        "mtu": np.tile(np.repeat(np.array(s.mtu_names, dtype=object), F), len(quantities)),
        "quantity": np.repeat(np.array(quantities, dtype=object), F * nm),
        "value": np.concatenate([s.values[q].T.ravel() for q in quantities]),
        "unit": np.repeat(np.array([QUANTITIES[q] for q in quantities], dtype=object), F * nm),
    }


def tidy_text(series: Iterable[CaseSeries]) -> str:
    """The tidy table of several cases as CSV text with a header row (RFC 4180 quoting:
    names holding commas or quotes stay one field)."""
    buffer = io.StringIO()
    out = csv.writer(buffer, lineterminator="\n")
    out.writerow(TIDY_COLUMNS)
    for s in series:
        c = tidy_columns(s)
        out.writerows((case, repr(t), mtu, q, repr(v), u) for case, t, mtu, q, v, u in
                      zip(*(c[k].tolist() for k in TIDY_COLUMNS)))
    return buffer.getvalue()


def _record_path(path: Path) -> Path:
    return path.with_name(f".{path.name}.mskqp")


def _digest(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def _recorded(text: str) -> set[str]:
    try:
        data = json.loads(text)
    except ValueError:
        return set()
    digests = data.get("sha256") if isinstance(data, dict) else None
    return {d for d in digests if isinstance(d, str)} if isinstance(digests, list) else set()


def _read_record(path: Path) -> set[str]:
    """The digests recorded beside ``path`` (none if there is no record), read under a
    shared lock: never half of a record being rewritten."""
    try:
        with open(_record_path(path), encoding="utf-8") as fh:
            _lock(fh, shared=True)
            return _recorded(fh.read())
    except FileNotFoundError:
        return set()
    except (OSError, ValueError) as exc:
        raise OutputError(f"{_record_path(path)}: cannot read it "
                          f"({reason(exc) if isinstance(exc, OSError) else exc})") from None


def _lock(fh: IO[str], shared: bool = False) -> None:
    """Lock the open record (released when it is closed)."""
    if fcntl is not None:
        fcntl.flock(fh.fileno(), fcntl.LOCK_SH if shared else fcntl.LOCK_EX)


def _check_replaceable(path: Path, recorded: set[str]) -> str | None:
    """The digest of the tidy table mskqp wrote at ``path`` (None if nothing is there);
    refuses anything else there."""
    if not os.path.lexists(path):
        return None
    if os.path.islink(path) or not os.path.isfile(path):
        what = "a folder" if os.path.isdir(path) and not os.path.islink(path) else \
            "not a regular file"
        raise OutputError(f"{path}: is {what}, where mskqp writes the tidy table; move it or "
                          "choose another --out")
    try:
        digest = _digest(path.read_bytes())
    except OSError as exc:
        raise OutputError(f"{path}: cannot read it ({reason(exc)})") from None
    if digest not in recorded:
        raise OutputError(f"{path}: not a tidy table mskqp wrote (or changed since); mskqp "
                          "replaces only its own: move it or choose another --out")
    return digest


def tidy_folders(out: str | Path) -> list[Path]:
    """The mskqp case folders in ``out``, by name (hidden and linked folders are not)."""
    try:
        entries = sorted(Path(out).iterdir())
    except FileNotFoundError:
        return []
    except OSError as exc:
        raise OutputError(f"{out}: cannot read the folder ({reason(exc)})") from None
    return [p for p in entries if not p.name.startswith(".") and not p.is_symlink()
            and p.is_dir() and written_by_mskqp(p) is not None]


def check_tidy_target(out: str | Path, replacing: Iterable[str] = ()) -> Path:
    """Refuse, before anything is solved or written, an ``OUT/tidy.csv`` mskqp may not
    replace (a folder, a link, a file mskqp did not write or one changed since) and case
    folders in ``out`` the table cannot be read from (but those named in ``replacing``,
    which the run replaces). Returns the table's path."""
    path = check_output_root(out) / TIDY
    record = _record_path(path)
    if os.path.lexists(record) and (os.path.islink(record) or not os.path.isfile(record)):
        raise OutputError(f"{record}: is not a regular file, where mskqp keeps the record of "
                          "its tidy table; move it or choose another --out")
    _check_replaceable(path, _read_record(path))
    skip = set(replacing)
    for folder in tidy_folders(out):
        if folder.name not in skip:
            _read_settled(folder)
    return path


@contextmanager
def _locked_record(path: Path) -> Iterator[IO[str]]:
    """The record beside ``path``, open and locked: one tidy write into a folder at a time.
    It is made if missing, unless a table is there without one (the user's: refused, and
    nothing made)."""
    record = _record_path(path)
    while True:
        try:
            fh = open(record, "r+", encoding="utf-8")
            break
        except FileNotFoundError:
            if not os.path.lexists(path):
                fh = open(record, "a+", encoding="utf-8")
                break
            if not os.path.lexists(record):  # (another run may have made both meanwhile)
                _check_replaceable(path, set())
    with fh:
        _lock(fh)
        fh.seek(0)
        yield fh


def _set_recorded(fh: IO[str], digests: set[str]) -> None:
    fh.seek(0)
    fh.truncate()
    fh.write(json.dumps({"mskqp_version": __version__, "file": TIDY,
                         "sha256": sorted(digests)}) + "\n")
    fh.flush()


def _replace(path: Path, text_of: Callable[[], str]) -> Path:
    """Write ``text_of()`` at ``path`` if what is there is mskqp's, holding the record's lock."""
    try:
        with _locked_record(path) as record:
            current = _check_replaceable(path, _recorded(record.read()))
            text = text_of()
            new = _digest(text.encode("utf-8"))
            # both until the file is replaced: either one found there after a crash is mskqp's
            _set_recorded(record, {d for d in (current, new) if d})
            atomic_write(path, text)
            _set_recorded(record, {new})
    except OSError as exc:
        raise OutputError(f"{path}: cannot write the tidy table ({reason(exc)})") from None
    return path


def write_tidy(path: Path, series: Iterable[CaseSeries]) -> Path:
    """Write the tidy table of ``series`` to ``path``, replacing only a table mskqp wrote."""
    return _replace(Path(path), lambda: tidy_text(series))


def update_tidy(out: str | Path) -> Path:
    """Rebuild ``OUT/tidy.csv``: the tidy table of every mskqp case folder in ``out``, read
    from their own files. Returns its path."""
    out = Path(out)
    return _replace(out / TIDY, lambda: tidy_text(
        s for s in map(_read_settled, tidy_folders(out)) if s is not None))


def _identity(folder: Path) -> tuple[int, int, int] | None:
    try:
        st = os.stat(folder)
    except OSError:
        return None
    return st.st_dev, st.st_ino, st.st_ctime_ns


def _read_settled(folder: Path) -> CaseSeries | None:
    """The case in ``folder``, read again if another run swapped the folder meanwhile (a
    read spanning two reports); None if the folder is gone."""
    for _ in range(_READS):
        before = _identity(folder)
        if before is None:
            return None
        try:
            series = read_case(folder)
        except MskqpError as exc:
            if _identity(folder) == before:
                raise OutputError(f"{folder}: cannot add it to the tidy table ({exc})") from None
            continue
        if _identity(folder) == before:
            return series
    raise OutputError(f"{folder}: other runs kept replacing it while the tidy table was read; "
                      "run again")


def to_frame(data: "CaseSeries | Result") -> "pandas.DataFrame":
    """The tidy table of one case (a Result or its written series) as a pandas DataFrame
    (needs pandas, the ``[pandas]`` extra)."""
    try:
        import pandas
    except ImportError:
        raise MskqpError("to_frame needs pandas: pip install 'mskqp[pandas]'") from None
    s = data if isinstance(data, CaseSeries) else series_of(data)
    return pandas.DataFrame(tidy_columns(s), columns=list(TIDY_COLUMNS))
