"""The long-form values of trials as Arrow tables and Parquet files.

One row per trial, quantity, MTU and frame (in that order): ``trial`` (the id),
``frame``, ``t`` (s), ``mtu``, ``quantity`` (:data:`~.adapter.QUANTITIES`), ``unit``
and ``value`` (SI; NaN on frames that failed certification). Each trial's rows are
one Parquet file in its folder; ``results.parquet`` is all of them in plan order.
"""

from __future__ import annotations

from collections.abc import Iterable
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
    columns = {
        "trial": pa.array([trial] * n, pa.string()),
        "frame": np.tile(np.arange(F, dtype=np.int32), nm * nq),
        "t": np.tile(np.asarray(t, dtype=float), nm * nq),
        "mtu": pa.array(np.tile(np.repeat(np.array(mtus, dtype=object), F), nq), pa.string()),
        "quantity": pa.array(np.repeat(np.array(list(QUANTITIES), dtype=object), F * nm),
                             pa.string()),
        "unit": pa.array(np.repeat(np.array(list(QUANTITIES.values()), dtype=object), F * nm),
                         pa.string()),
        "value": np.concatenate([np.asarray(values[q], dtype=float).T.ravel()
                                 for q in QUANTITIES]),
    }
    return pa.table(columns, schema=schema())


def table_bytes(table: "pyarrow.Table") -> bytes:
    pa, pq = arrow()
    sink = pa.BufferOutputStream()
    pq.write_table(table, sink, compression=COMPRESSION)
    return sink.getvalue().to_pybytes()


def read_values(path: Path) -> "pyarrow.Table":
    _, pq = arrow()
    return pq.read_table(path, schema=schema())


def activations(table: "pyarrow.Table", mtus: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray]:
    """t (frames,) and activations (frames, MTUs) of one trial's rows."""
    F = len(table) // (len(mtus) * len(QUANTITIES))
    rows = list(QUANTITIES).index("a") * F * len(mtus)
    value = table.column("value").to_numpy()[rows:rows + F * len(mtus)]
    return table.column("t").to_numpy()[:F], value.reshape(len(mtus), F).T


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
