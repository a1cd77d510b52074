"""Recorded coordinates turned into θ, θ̇, θ̈ at the analysis times.

A motion table samples each coordinate θ (rad; m for a translation) at times t (s).
Three ways to make it a function of time with first (θ̇, rad/s) and second (θ̈, rad/s²)
derivatives (:func:`process`):

``spline`` (the default)
    The quintic spline through every sample (``scipy.interpolate.make_interp_spline``,
    k = 5) with not-a-knot ends: the first and last two interior knots are dropped,
    so no derivative is forced to a value the data do not show; θ̇ and θ̈ are the
    spline's exact derivatives. For a smooth law sampled at step h the errors of θ, θ̇,
    θ̈ fall as h⁶, h⁵, h⁴ up to the ends.
``opensim`` (implied by ``lowpass``)
    What OpenSim 4.6's AnalyzeTool does with ``lowpass_cutoff_frequency_for_coordinates``
    before StaticOptimization (:func:`opensim_lowpass`): pad, resample if the steps are
    not uniform, filter with a zero-phase Butterworth low-pass, then fit natural quintic
    interpolating splines (OpenSim's ``GCVSplineSet(5, …)`` with error variance 0).
    θ and θ̇ come from the spline of the coordinates at OpenSim's time stamps
    (:attr:`ProcessedMotion.grid`); θ̈ is the derivative of the spline through those
    speeds, as StaticOptimization takes its target accelerations. Without ``lowpass``
    the same splines go through the raw samples (OpenSim's cut-off -1: no padding).
``smoothing``
    A cubic smoothing spline per column with the smoothing factor chosen by generalized
    cross-validation (``scipy.interpolate.make_smoothing_spline``); θ̇ and θ̈ are its exact
    derivatives. It passes near, not through, the samples: for recorded noise.
"""

from __future__ import annotations

import hashlib
import itertools
import math
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import TYPE_CHECKING, Literal, get_args

import numpy as np

# scipy's splines and filters are imported where used: a run without a recorded motion
# starts without them
if TYPE_CHECKING:
    from scipy import interpolate

from ..errors import ModelError, MskqpError
from ..io.storage import Storage
from ..io.tables import check_samples

Method = Literal["spline", "opensim", "smoothing"]
METHODS: tuple[Method, ...] = get_args(Method)

DEGREE = 5
MIN_ROWS = DEGREE + 1  # the not-a-knot quintic needs six samples
# natural quintic spline: θ''' = θ'''' = 0 at both ends, the limit of OpenSim's GCVSpline
NATURAL_ORDERS = (3, 4)
FILTER_ORDER = 3  # OpenSim's Signal::LowpassIIR: a third-order Butterworth filter
RESAMPLE_TOLERANCE = np.finfo(float).eps  # SimTK::Eps: steps closer than this are uniform
MAX_RESAMPLE_ROWS = 100_000  # OpenSim's Storage::MAX_RESAMPLE_SIZE
# s: a time this close to the data's ends is inside it (grids built by adding steps to a
# start miss the last sample by rounding); the splines continue smoothly that far
TIME_TOLERANCE = 1e-9


@dataclass(frozen=True, eq=False)
class ProcessedMotion:
    """Coordinates as functions of time, ready for the analysis.

    ``grid``: the times (s) of the processed samples: the table's time stamps, or
    OpenSim's filter grid (padding included) for ``opensim`` with a low-pass.
    ``samples``: θ at ``grid``, one column per label. ``start``/``end``: the data's time
    range (s). ``description``: one line for the report saying what was done.

    Equal and hashed by content (:attr:`digest`): the same table processed the same way
    twice gives equal motions, so the caches keyed on a case (its formulation, its tree,
    its evaluated laws) serve both, as they do for analytic laws.
    """

    labels: tuple[str, ...]
    source: Path | None
    method: Method
    description: str
    grid: np.ndarray
    samples: np.ndarray
    start: float
    end: float
    position: interpolate.BSpline = field(repr=False)
    acceleration: interpolate.BSpline = field(repr=False)  # θ̈ (θ'' of position, or OpenSim's)

    @cached_property
    def digest(self) -> bytes:
        """A hash of what the motion is: its file, labels, processing, data range and the
        coefficients of its splines."""
        h = hashlib.blake2b(digest_size=20)
        h.update(repr((str(self.source), self.labels, self.method, self.description,
                       self.start, self.end)).encode())
        for spline in (self.position, self.acceleration):
            h.update(np.ascontiguousarray(spline.t).tobytes())
            h.update(np.ascontiguousarray(spline.c).tobytes())
        return h.digest()

    def __eq__(self, other: object) -> bool:
        return isinstance(other, ProcessedMotion) and self.digest == other.digest

    def __hash__(self) -> int:
        return hash(self.digest)

    def at(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """θ, θ̇, θ̈ at times ``t`` (s), each (len(t), labels); ``t`` must lie in the data
        (or at the OpenSim frames :meth:`opensim_frames` gives for the data's range)."""
        t = np.asarray(t, dtype=float)
        first = self.opensim_frames(self.start, self.end)[0] if self._padded else self.start
        if t.size:
            self._check_range(float(t.min()), float(t.max()), lo=min(first, self.start))
        return self.position(t), self.position(t, 1), self.acceleration(t)

    def check_window(self, start: float, end: float) -> None:
        """Raise :class:`~mskqp.errors.ModelError` unless the analysis window
        ``start``–``end`` (s) lies inside the data, naming both ranges."""
        self._check_range(start, end, lo=self.start)

    def opensim_frames(self, start: float, end: float) -> np.ndarray:
        """The grid times OpenSim's AnalyzeTool analyses for a window ``start``–``end``
        (s): from the last grid time at or before ``start`` to the last one at or before
        ``end`` (its ``Storage::findIndex``)."""
        self.check_window(start, end)
        first = max(int(np.searchsorted(self.grid, start, side="right")) - 1, 0)
        last = max(int(np.searchsorted(self.grid, end, side="right")) - 1, 0)
        return self.grid[first:last + 1]

    @property
    def _padded(self) -> bool:
        return bool(self.grid[0] < self.start)

    def _check_range(self, start: float, end: float, lo: float) -> None:
        if start < lo - TIME_TOLERANCE or end > self.end + TIME_TOLERANCE or start > end:
            raise ModelError(self.source, "analysis window",
                             f"{start:.9g}–{end:.9g} s reaches outside the motion's data, "
                             f"{self.start:.9g}–{self.end:.9g} s: choose a window inside the "
                             "data ([analysis] t_start and t_end, or --start and --end)")


def process(table: Storage, lowpass: float | None = None,
            method: Method | None = None) -> ProcessedMotion:
    """Make the columns of ``table`` (already in rad/m: :meth:`Storage.in_radians`)
    functions of time by ``method`` (module docstring); ``lowpass``: the cut-off (Hz)
    of OpenSim's low-pass filter, which implies and needs ``method="opensim"``.

    Raises :class:`~mskqp.errors.ModelError` for fewer rows than the quintic spline
    needs, values that are not finite, time that does not increase, or a cut-off at or
    above the Nyquist frequency of the samples.
    """
    method = method or ("opensim" if lowpass is not None else "spline")
    if lowpass is not None and method != "opensim":
        raise MskqpError(f"lowpass: the low-pass filter is OpenSim's processing; it cannot be "
                         f"combined with the '{method}' method")
    rows = table.time.shape[0]
    if rows < MIN_ROWS:
        raise ModelError(table.source, "rows", f"{rows} data rows, but the quintic spline "
                         f"needs at least {MIN_ROWS}: record a longer motion")
    from scipy import interpolate

    check_samples(table, MIN_ROWS)
    t, q = np.asarray(table.time, float), np.asarray(table.data, float)
    labels, source = tuple(table.labels), table.source
    span = (float(t[0]), float(t[-1]))
    if method == "spline":
        position = interpolate.make_interp_spline(t, q, k=DEGREE, axis=0)
        return ProcessedMotion(labels, source, method,
                               f"quintic interpolating splines (not-a-knot ends) through the "
                               f"{rows} samples", t, q, *span, position, position.derivative(2))
    if method == "smoothing":
        position = smoothing_spline(t, q)
        return ProcessedMotion(labels, source, method,
                               "cubic smoothing splines, smoothing factor of each column by "
                               "generalized cross-validation", t, q, *span, position,
                               position.derivative(2))
    if method != "opensim":
        raise MskqpError(f"unknown motion processing '{method}': {', '.join(METHODS)}")
    grid, samples = (t, q) if lowpass is None else opensim_lowpass(t, q, lowpass, source)
    position = natural_quintic(grid, samples)
    speeds = natural_quintic(grid, position(grid, 1))
    what = ("no low-pass" if lowpass is None else
            f"padded by {rows // 2} rows at each end, "
            + ("" if np.array_equal(grid, _reflect(t, rows // 2)) else
               f"resampled every {grid[1] - grid[0]:.9g} s, ")
            + f"third-order Butterworth low-pass {lowpass:g} Hz forward and backward")
    return ProcessedMotion(labels, source, method,
                           f"as OpenSim 4.6's AnalyzeTool: {what}; natural quintic splines, "
                           "accelerations from the spline of the speeds",
                           grid, samples, *span, position, speeds.derivative(1))


def natural_quintic(t: np.ndarray, values: np.ndarray) -> interpolate.BSpline:
    """The natural quintic spline through ``values`` at ``t`` (axis 0): θ''' = θ'''' = 0
    at both ends. OpenSim's ``GCVSpline`` of degree 5 with error variance 0, as its
    ``GCVSplineSet(5, storage)`` builds it, is this spline (GCVSPL's smoothing parameter
    goes to 0 and its natural splines to the interpolant)."""
    from scipy import interpolate

    zero = np.zeros(np.shape(values)[1:])  # one condition value per column
    ends = [(order, zero) for order in NATURAL_ORDERS]
    return interpolate.make_interp_spline(t, values, k=DEGREE, bc_type=(ends, ends), axis=0)


def smoothing_spline(t: np.ndarray, values: np.ndarray) -> interpolate.BSpline:
    """Cubic smoothing splines of the columns of ``values`` at ``t``, each with the
    smoothing factor generalized cross-validation picks, as one spline over all columns."""
    from scipy import interpolate

    fits = [interpolate.make_smoothing_spline(t, column) for column in values.T]
    coefficients = np.column_stack([fit.c for fit in fits])
    return interpolate.BSpline(fits[0].t, coefficients, 3, axis=0)  # knots: the samples


def opensim_lowpass(t: np.ndarray, values: np.ndarray, cutoff: float,
                    source: Path | None = None) -> tuple[np.ndarray, np.ndarray]:
    """OpenSim 4.6's low-pass filtering of coordinates, step by step; returns the filter
    grid (s) and the filtered columns on it, the padding kept (OpenSim keeps it: its
    splines and first frame use it).

    1. Pad each end with ``rows // 2`` samples reflected through the end sample (odd
       reflection, which keeps value and slope at the end; time is reflected alike).
    2. If the smallest step is shorter than the mean step by more than machine epsilon,
       resample at the smallest step (time stamps by repeated addition from the first,
       up to the last) with the natural quintic spline through the padded samples.
    3. Filter each column forward, then the reversed result again (zero phase): a
       third-order Butterworth low-pass, bilinear with pre-warping
       (``scipy.signal.butter(3, cutoff, fs=1/step)``), the recursion started with the
       first three outputs equal to the first three inputs.
    """
    if not (math.isfinite(cutoff) and cutoff > 0):
        raise ModelError(source, "lowpass", f"the cut-off must be a frequency above 0 Hz, "
                         f"got {cutoff:g}")
    pad = t.shape[0] // 2
    t, values = _reflect(t, pad), _reflect(values, pad)
    step = float(np.min(np.diff(t)))
    if (t[-1] - t[0]) / (t.shape[0] - 1) - step > RESAMPLE_TOLERANCE:
        step = max(step, (t[-1] - t[0]) / MAX_RESAMPLE_ROWS)
        stamps = itertools.accumulate(itertools.repeat(step), initial=float(t[0]))
        grid = np.fromiter(itertools.takewhile(lambda x: x <= t[-1], stamps), float)
        t, values = grid, natural_quintic(t, values)(grid)
    nyquist = 0.5 / step
    if cutoff >= nyquist:
        raise ModelError(source, "lowpass",
                         f"the cut-off {cutoff:g} Hz is at or above the Nyquist frequency "
                         f"{nyquist:.6g} Hz of the motion (sampled every {step:.6g} s): "
                         f"choose a cut-off below {nyquist:.6g} Hz")
    from scipy import signal

    b, a = signal.butter(FILTER_ORDER, cutoff, fs=1.0 / step)
    columns = values.reshape(t.shape[0], -1).T
    filtered = [_recursion(b, a, _recursion(b, a, c)[::-1])[::-1] for c in columns]
    return t, np.column_stack(filtered).reshape(values.shape)


def _reflect(x: np.ndarray, pad: int) -> np.ndarray:
    """``x`` (axis 0) with ``pad`` samples reflected through each end sample."""
    head = 2.0 * x[0] - x[pad:0:-1]
    tail = 2.0 * x[-1] - x[-2:-pad - 2:-1]
    return np.concatenate([head, x, tail])


def _recursion(b: np.ndarray, a: np.ndarray, x: np.ndarray) -> np.ndarray:
    """One pass of the filter (b, a) over ``x``, its first ``order`` outputs set to the
    inputs (OpenSim's start, instead of a zero or steady state)."""
    from scipy import signal

    order = len(a) - 1
    y = np.empty_like(x)
    y[:order] = x[:order]
    state = signal.lfiltic(b, a, y[order - 1::-1], x[order - 1::-1])
    y[order:], _ = signal.lfilter(b, a, x[order:], zi=state)
    return y
