"""The long-form values of trials as Arrow tables and Parquet files.

One row per trial, quantity, MTU and frame (in that order): ``trial`` (the id),
``frame``, ``t`` (s), ``mtu``, ``quantity`` (:data:`~.adapter.QUANTITIES`), ``unit``
and ``value`` (SI; NaN on frames that failed certification). Each trial's rows are
one Parquet file in its folder; ``results.parquet`` is all of them in plan order.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..errors import MskqpError
from .adapter import QUANTITIES

if TYPE_CHECKING:
    import pyarrow

VALUES = "values.parquet"  # a trial's rows, in its folder
ROW_GROUP_ROWS = 1 << 20  # rows gathered before results.parquet writes a row group
COMPRESSION = "zstd"
STRING_BYTES = 2**31 - 1  # bytes of text one Arrow string array holds at most


def arrow():
    """pyarrow and pyarrow.parquet, or a one-line hint to install them."""
    try:
        import pyarrow
        import pyarrow.parquet
    except ImportError:
        raise MskqpError("mskqp batch needs pyarrow: pip install 'mskqp[batch]'") from None
    return pyarrow, pyarrow.parquet


def schema() -> "pyarrow.Schema":
    pa, _ = arrow()
    return pa.schema([("trial", pa.string()), ("frame", pa.int32()), ("t", pa.float64()),
                      ("mtu", pa.string()), ("quantity", pa.string()), ("unit", pa.string()),
                      ("value", pa.float64())])


def values_table(trial: str, t: np.ndarray, mtus: tuple[str, ...],
                 values: dict[str, np.ndarray]) -> "pyarrow.Table":
    """One trial's rows; ``values[q]`` is (frames, MTUs) for each quantity q."""
    pa, _ = arrow()
    F, nm, nq = len(t), len(mtus), len(QUANTITIES)
    n = F * nm * nq
    quantity = np.repeat(np.arange(nq), F * nm)
    columns = {
        "trial": _text(pa, [trial], np.zeros(n, dtype=int)),
        "frame": _numbers(pa, np.tile(np.arange(F, dtype=np.int32), nm * nq), pa.int32()),
        "t": _numbers(pa, np.tile(np.asarray(t, dtype=float), nm * nq), pa.float64()),
        "mtu": _text(pa, mtus, np.tile(np.repeat(np.arange(nm), F), nq)),
        "quantity": _text(pa, list(QUANTITIES), quantity),
        "unit": _text(pa, list(QUANTITIES.values()), quantity),
        "value": _numbers(pa, np.concatenate([np.asarray(values[q], dtype=float).T.ravel()
                                              for q in QUANTITIES]), pa.float64()),
    }
    return pa.table(columns, schema=schema())


# The columns are built from, and read back through, their buffers: pyarrow's converters
# from and to NumPy and Python objects (pa.array, to_numpy) import pandas, when it is
# installed, to look for its types — about 0.5 s in every process that makes or reads a
# trial's values, most of a worker's first trial.
def _numbers(pa, numbers: np.ndarray, kind: "pyarrow.DataType") -> "pyarrow.Array":
    """A column of fixed-width numbers (no missing values) over a NumPy array's buffer."""
    numbers = np.ascontiguousarray(numbers)
    return pa.Array.from_buffers(kind, len(numbers), [None, pa.py_buffer(numbers)])


def _text(pa, words: Sequence[str], codes: np.ndarray
          ) -> "pyarrow.Array | pyarrow.ChunkedArray":
    """A string column whose row i is ``words[codes[i]]``: one array, or chunks of at most
    :data:`STRING_BYTES` bytes each (a string array's offsets are 32-bit)."""
    encoded = [w.encode("utf-8") for w in words]
    sizes = np.array([len(w) for w in encoded], dtype=np.int64)
    rows = max(1, STRING_BYTES // max(1, int(sizes.max(initial=0))))  # rows a chunk holds
    pieces = []
    for start in range(0, max(1, len(codes)), rows):
        part = codes[start:start + rows]
        offsets = np.zeros(len(part) + 1, dtype=np.int64)
        np.cumsum(sizes[part], out=offsets[1:])
        data = b"".join([encoded[k] for k in part.tolist()])
        pieces.append(pa.Array.from_buffers(pa.string(), len(part), [
            None, pa.py_buffer(offsets.astype(np.int32)), pa.py_buffer(data)]))
    return pieces[0] if len(pieces) == 1 else pa.chunked_array(pieces, pa.string())


def _floats(column: "pyarrow.ChunkedArray") -> np.ndarray:
    """A float64 column without missing values as one NumPy array (read-only)."""
    if column.null_count:
        raise MskqpError("a trial's values.parquet holds missing values: delete the trial's "
                         "folder to run it again")
    parts = [np.frombuffer(c.buffers()[1], dtype=np.float64, count=len(c), offset=8 * c.offset)
             for c in column.chunks]
    return parts[0] if len(parts) == 1 else np.concatenate(parts)


def table_bytes(table: "pyarrow.Table") -> bytes:
    pa, pq = arrow()
    sink = pa.BufferOutputStream()
    pq.write_table(table, sink, compression=COMPRESSION)
    return sink.getvalue().to_pybytes()


def read_values(path: Path) -> "pyarrow.Table":
    """A trial's rows from its values file (read whole, without pyarrow's dataset layer,
    which imports pandas)."""
    _, pq = arrow()
    with pq.ParquetFile(path) as f:
        table = f.read()
    if not table.schema.equals(schema()):
        raise MskqpError(f"{path}: not a trial's values ({table.schema.names}); delete the "
                         "trial's folder to run it again")
    return table


def activations(table: "pyarrow.Table", mtus: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray]:
    """t (frames,) and activations (frames, MTUs) of one trial's rows."""
    F = len(table) // (len(mtus) * len(QUANTITIES))
    rows = list(QUANTITIES).index("a") * F * len(mtus)
    value = _floats(table.column("value"))[rows:rows + F * len(mtus)]
    return _floats(table.column("t"))[:F], value.reshape(len(mtus), F).T


def write_results(path: Path, tables: Iterable["pyarrow.Table"]) -> None:
    """Every trial's rows into one Parquet file, in the order given, streamed (row groups
    of about :data:`ROW_GROUP_ROWS` rows), so a large study never sits in memory whole."""
    pa, pq = arrow()
    with pq.ParquetWriter(path, schema(), compression=COMPRESSION) as writer:
        pending, rows = [], 0
        for table in tables:
            pending.append(table)
            rows += len(table)
            if rows >= ROW_GROUP_ROWS:
                writer.write_table(pa.concat_tables(pending), row_group_size=rows)
                pending, rows = [], 0
        if pending:
            writer.write_table(pa.concat_tables(pending), row_group_size=rows)
