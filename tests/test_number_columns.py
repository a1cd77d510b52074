"""Whole tables formatted at once give exactly the text of formatting number by number."""

import math

import numpy as np

from mskqp.io.storage import Storage, read_storage, storage_text
from mskqp.report.writer import _table_text

EDGES = [0.0, -0.0, math.nan, math.inf, -math.inf, 5e-324, -1e-320, 1 / 3, 0.1, 2.5, -2.5,
         1e16, 2.0**53 + 1, 123456789012345678.0, 1e-300, -7e300]


def _values(rows: int, cols: int) -> np.ndarray:
    rng = np.random.default_rng(1)
    x = rng.standard_normal(rows * cols) * 10.0 ** rng.integers(-300, 300, rows * cols)
    x[:len(EDGES)] = EDGES
    return x.reshape(rows, cols)


def test_report_tables_write_each_number_with_15_significant_digits():
    table = _values(40, 7)
    expected = "".join(
        "\t".join("nan" if not math.isfinite(v) else f"{v + 0.0:.15g}" for v in row) + "\n"
        for row in table)
    assert _table_text(table) == expected
    assert _table_text(np.zeros((0, 3))) == ""


def test_storage_files_write_each_number_as_its_shortest_round_trip(tmp_path):
    data = _values(30, 4)
    time = np.arange(30, dtype=float)
    text = storage_text(Storage("t", ["a", "b", "c", "d"], time, data, False))
    body = text.split("endheader\n", 1)[1].splitlines()[1:]
    expected = ["\t".join(repr(float(v) + 0.0) for v in row)
                for row in np.column_stack([time, data])]
    assert body == expected
    path = tmp_path / "x.sto"
    path.write_text(text)
    back = read_storage(path, to_radians=False)
    same = (back.data == data) | (np.isnan(back.data) & np.isnan(data))
    assert same.all()
