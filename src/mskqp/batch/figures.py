"""Figures of a batch: the spread of each MTU's activation over the trials of a model.

Per model one PNG with one panel per MTU: the median activation over the trials at
each time and the band between the 5th and 95th percentiles. Frames that failed
certification (NaN) are left out of the percentiles of their time; a time no trial
certified is a gap. Drawn without pyplot (no display needed).
"""

from __future__ import annotations

import math
import os
import threading
import warnings
from importlib.util import find_spec
from pathlib import Path

import numpy as np

from ..errors import MskqpError

PERCENTILES = (5.0, 50.0, 95.0)


def bands(a: np.ndarray) -> np.ndarray:
    """(3, frames, MTUs): the 5th, 50th and 95th percentiles over trials of activations
    ``a`` (trials, frames, MTUs), NaN-aware (linear interpolation between order statistics,
    NumPy's default)."""
    if not np.isnan(a).any():  # the same numbers, one sort instead of one per column
        return np.percentile(a, PERCENTILES, axis=0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # a time no trial certified: NaN
        return np.nanpercentile(a, PERCENTILES, axis=0)


def require() -> None:
    """Raise a one-line hint if matplotlib is missing (checked before a batch starts, without
    importing it: that is done while the trials run, :func:`load_in_background`)."""
    if find_spec("matplotlib") is None:
        raise MskqpError("the batch figures need matplotlib: pip install 'mskqp[batch]'")


def load_in_background() -> None:
    """Import what drawing needs in a thread of its own, while the trials run (the batch's
    process mostly waits for its workers then; the import would otherwise delay the end)."""
    def load() -> None:
        from matplotlib.figure import Figure  # noqa: F401

    threading.Thread(target=load, name="mskqp-load-matplotlib", daemon=True).start()


def band_figure(path: Path, plan: str, model: str,
                series: list[tuple[tuple[str, ...], tuple[np.ndarray, np.ndarray]]]) -> Path:
    """Draw the bands of ``series`` (per trial: MTU names, and t (frames,) with activations
    (frames, MTUs)) into ``path``, replacing it whole."""
    require()
    from matplotlib.figure import Figure

    mtus, (t, _) = series[0]
    p5, p50, p95 = bands(np.stack([a for _, (_, a) in series]))
    cols = min(len(mtus), 3)
    rows = math.ceil(len(mtus) / cols)
    width, height = 4.0 * cols, 2.6 * rows + 0.6
    fig = Figure(figsize=(width, height))
    # margins in inches, fixed: a layout engine would measure every label (it took three
    # times as long as drawing, and a batch draws its figures after the last trial)
    axes = fig.subplots(rows, cols, squeeze=False, sharex=True, gridspec_kw=dict(
        left=0.75 / width, right=1 - 0.15 / width, bottom=0.5 / height, top=1 - 0.6 / height,
        wspace=0.3, hspace=0.35))
    for j, name in enumerate(mtus):
        ax = axes.flat[j]
        ax.fill_between(t, p5[:, j], p95[:, j], alpha=0.3, linewidth=0, label="5–95 %")
        ax.plot(t, p50[:, j], linewidth=1.2, label="median")
        ax.set_title(name)
        ax.set_ylim(bottom=0.0)
        if j % cols == 0:
            ax.set_ylabel("activation a [-]")
        if j >= len(mtus) - cols:  # the lowest panel of its column
            ax.set_xlabel("t [s]")
            ax.xaxis.set_tick_params(labelbottom=True)
    for ax in list(axes.flat)[len(mtus):]:
        ax.set_visible(False)
    axes.flat[0].legend(loc="upper left", fontsize="small")
    fig.suptitle(f"{plan}: {model}, activation over {len(series)} trials "
                 "(median, 5–95 % band)")
    tmp = path.with_name(f".{path.name}.partial")
    fig.savefig(tmp, format="png", dpi=100, metadata={"Software": None})
    os.replace(tmp, path)
    return path
