"""The results as one long ("tidy") table: case, time, MTU, quantity, value, unit.

One row per case, frame, MTU and quantity of the data report (:data:`~.series.QUANTITIES`),
in SI units; frames that failed certification have ``nan`` values. This is the shape
analysis code (pandas, R, spreadsheets) filters and groups best.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Iterable

import numpy as np

from ..errors import MskqpError
from ..io.files import atomic_write
from .series import QUANTITIES, CaseSeries, series_of

if TYPE_CHECKING:
    import pandas

    from ..pipeline.result import Result

TIDY_COLUMNS = ("case", "time", "mtu", "quantity", "value", "unit")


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
    """The tidy table of several cases as CSV text with a header row."""
    lines = [",".join(TIDY_COLUMNS)]
    for s in series:
        c = tidy_columns(s)
        lines += [f"{case},{t!r},{mtu},{q},{v!r},{u}" for case, t, mtu, q, v, u in
                  zip(*(c[k].tolist() for k in TIDY_COLUMNS))]
    return "\n".join(lines) + "\n"


def write_tidy(path: Path, series: Iterable[CaseSeries]) -> Path:
    atomic_write(path, tidy_text(series))
    return path


def to_frame(data: "CaseSeries | Result") -> "pandas.DataFrame":
    """The tidy table of one case (a Result or its written series) as a pandas DataFrame
    (needs pandas, the ``[pandas]`` extra)."""
    try:
        import pandas
    except ImportError:
        raise MskqpError("to_frame needs pandas: pip install 'mskqp[pandas]'") from None
    s = data if isinstance(data, CaseSeries) else series_of(data)
    return pandas.DataFrame(tidy_columns(s), columns=list(TIDY_COLUMNS))
