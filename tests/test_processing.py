"""Recorded coordinates to θ, θ̇, θ̈: the quintic spline against exact laws, OpenSim 4.6's
AnalyzeTool filtering and splines against OpenSim itself, and the error lines."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from mskqp.errors import MskqpError
from mskqp.io.storage import Storage, read_storage, write_storage
from mskqp.motion.processing import natural_quintic, process
from support import opensim_or_skip

ARM26 = Path(__file__).parent / "data" / "opensim-models" / "arm26"
EPS = np.finfo(float).eps


def sine(amplitude: float, period: float, phase: float = 0.0):
    """θ = A sin(ω t + φ) with its exact derivatives."""
    w = 2.0 * math.pi / period

    def law(t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        arg = w * t + phase
        return (amplitude * np.sin(arg), amplitude * w * np.cos(arg),
                -amplitude * w * w * np.sin(arg))
    return law, w


def sampled(law, rate: float, end: float) -> Storage:
    t = np.arange(round(end * rate) + 1) / rate
    return Storage("law", ["q"], t, law(t)[0][:, None])


@pytest.mark.parametrize("rate", [100, 150, 200, 250])
@pytest.mark.parametrize("method", ["spline", "opensim"])
def test_spline_error_against_the_exact_law(rate, method):
    # interpolation of degree 5 at step h: the error of the k-th derivative is of order
    # h^(6-k) |θ^(6)| / (6-k)! away from the ends (Taylor's remainder), plus rounding of
    # the samples amplified by 1/h^k; the analysis window keeps 0.5 s off the ends
    amplitude, period = math.radians(30.0), 0.5
    law, w = sine(amplitude, period, phase=0.3)
    motion = process(sampled(law, rate, 4.0), method=method)
    t = np.linspace(0.5, 3.5, 3001)
    h = 1.0 / rate
    for k, (got, exact) in enumerate(zip(motion.at(t), law(t))):
        bound = (h ** (6 - k) * amplitude * w ** 6 / math.factorial(6 - k)
                 + 1e3 * EPS * amplitude / h ** k)
        assert np.abs(got[:, 0] - exact).max() < bound, (k, rate)


@pytest.mark.parametrize("rate", [100, 250])
@pytest.mark.parametrize("cutoff", [6.0, 10.0])
def test_lowpass_attenuates_as_a_butterworth_filter(rate, cutoff):
    # a sine of frequency f through the zero-phase third-order Butterworth filter comes
    # out scaled by 1 / (1 + (f/fc)^6) at most (the bilinear filter attenuates less):
    # error of the k-th derivative <= A ω^k (f/fc)^6. Over one whole period the odd
    # reflection OpenSim pads with continues the sine exactly: no end effects.
    amplitude, period = math.radians(30.0), 2.0
    law, w = sine(amplitude, period)
    motion = process(sampled(law, rate, period), lowpass=cutoff)
    t = np.linspace(0.0, period, 2001)
    for k, (got, exact) in enumerate(zip(motion.at(t), law(t))):
        assert np.abs(got[:, 0] - exact).max() <= amplitude * w ** k * (period * cutoff) ** -6


def test_opensim_gcv_spline_is_the_natural_quintic_interpolant(tmp_path):
    # OpenSim's GCVSplineSet(5, storage) (error variance 0, as AnalyzeTool and
    # StaticOptimization build it) against scipy's natural quintic spline on jittered,
    # noisy samples: GCVSPL's smoothing parameter is driven to its bound, and what is left
    # of the smoothing is ~1e-11 of the values (measured), the interpolant's conditioning
    osim = opensim_or_skip()
    rng = np.random.default_rng(3)
    t = np.arange(60) * 0.01 + rng.uniform(-0.003, 0.003, 60)
    y = np.column_stack([np.sin(7 * t) + 0.1 * rng.standard_normal(60), np.cos(3 * t)])
    path = write_storage(tmp_path / "s.sto", Storage("s", ["a", "b"], t, y))
    theirs = osim.GCVSplineSet(5, osim.Storage(str(path)))
    ours = natural_quintic(t, y)
    probe = np.concatenate([t, (t[1:] + t[:-1]) / 2])
    for order in range(3):
        want = np.array([[theirs.evaluate(j, order, float(x)) for j in range(2)] for x in probe])
        assert np.abs(ours(probe, order) - want).max() <= 1e-9 * np.abs(want).max(), order
    # it passes through the samples: the GCV fit with variance 0 is interpolation
    at_samples = np.array([[theirs.evaluate(j, 0, float(x)) for j in range(2)] for x in t])
    assert np.abs(at_samples - y).max() <= 1e-9


def opensim_states(osim, model: Path, motion: Path, cutoff: float, folder: Path) -> Path:
    """The states file (q, u in rad, rad/s; 20 digits) of OpenSim 4.6's AnalyzeTool for
    ``motion`` with ``lowpass_cutoff_frequency_for_coordinates = cutoff``: every row of
    the states storage its analyses get, padding included."""
    osim.Logger.setLevelString("error")  # arm26 names geometry files that are not shipped
    loaded = osim.Model(str(model))  # kept referenced: the tool does not own it
    tool = osim.AnalyzeTool()
    tool.setModel(loaded)
    tool.setName("states")
    tool.setCoordinatesFileName(str(motion))
    tool.setLowpassCutoffFrequency(cutoff)
    tool.setInitialTime(-1e3)  # before and after every row
    tool.setFinalTime(1e3)
    tool.setResultsDir(str(folder))
    tool.setOutputPrecision(20)
    reporter = osim.StatesReporter()
    reporter.setInDegrees(False)
    loaded.addAnalysis(reporter)
    tool.setLoadModelAndInput(True)
    assert tool.run()
    return folder / "states_StatesReporter_states.sto"


def compare_with_analyze_tool(osim, motion_file: Path, cutoff: float | None, start: float,
                              end: float, folder: Path) -> None:
    table = read_storage(motion_file)  # arm26's coordinates are both rotational
    ours = process(table, lowpass=cutoff, method="opensim")
    states = opensim_states(osim, ARM26 / "arm26.osim", motion_file,
                            -1.0 if cutoff is None else cutoff, folder)
    theirs = read_storage(states)
    assert np.abs(ours.grid - theirs.time).max() <= 1e-12  # the same time stamps
    frames = ours.opensim_frames(start, end)
    rows = np.searchsorted(theirs.time, frames)
    values = [theirs.value_columns()[c] for c in table.labels]
    speeds = [theirs.speed_columns()[c] for c in table.labels]
    theta, dtheta, ddtheta = ours.at(frames)
    # the coordinates OpenSim analyses, within 1e-10 rad: what differs is the order of
    # floating-point operations (OpenSim filters in degrees) and GCVSPL's ~1e-11
    assert np.abs(theta - theirs.data[rows][:, values]).max() <= 1e-10
    assert np.abs(dtheta - theirs.data[rows][:, speeds]).max() <= 1e-9 * np.abs(dtheta).max()
    # accelerations as StaticOptimization takes them: the first derivative of
    # GCVSplineSet(5, states storage) of each speed column
    splines = osim.GCVSplineSet(5, osim.Storage(str(states)))
    want = np.array([[splines.evaluate(j, 1, float(t)) for j in speeds] for t in frames])
    assert np.abs(ddtheta - want).max() <= 1e-8 * np.abs(want).max()


def test_lowpass_as_opensim_on_arm26_inverse_kinematics(tmp_path):
    # the tutorial's motion: time stamps of 8 decimals, so the steps are not uniform and
    # OpenSim resamples after padding; its grid starts 2e-7 s before the data
    osim = opensim_or_skip()
    compare_with_analyze_tool(osim, ARM26 / "arm26_InverseKinematics.mot", 6.0, 0.0, 1.0,
                              tmp_path)
    motion = process(read_storage(ARM26 / "arm26_InverseKinematics.mot"), lowpass=6.0)
    assert "padded by 60 rows" in motion.description and "resampled" in motion.description
    assert motion.opensim_frames(0.0, 1.0).shape == (121,)


@pytest.mark.parametrize("cutoff", [6.0, None])
def test_opensim_processing_of_a_uniform_table(tmp_path, cutoff):
    # a table sampled at 100 Hz from a law: uniform steps, filtered without resampling;
    # without a cut-off OpenSim splines the raw samples
    osim = opensim_or_skip()
    t = np.arange(201) / 100.0
    degrees = np.column_stack([20.0 * np.sin(math.pi * t), 60.0 + 40.0 * np.sin(math.pi * t)])
    path = write_storage(tmp_path / "law.mot",
                         Storage("law", ["r_shoulder_elev", "r_elbow_flex"], t, degrees,
                                 in_degrees=True))
    assert "resampled" not in process(read_storage(path), lowpass=cutoff).description
    compare_with_analyze_tool(osim, path, cutoff, 0.25, 1.75, tmp_path)


def test_noise_is_reduced_by_the_smoothing_spline():
    # white noise of 0.05° on 401 samples of a smooth law: cross-validated smoothing
    # leaves far less than the noise (a spline with few effective degrees of freedom
    # averages many samples); the interpolating spline keeps all of it
    law, _ = sine(math.radians(30.0), 2.0)
    table = sampled(law, 100, 4.0)
    noise = math.radians(0.05) * np.random.default_rng(12).standard_normal(table.time.shape)
    noisy = Storage("n", ["q"], table.time, table.data + noise[:, None])
    t = table.time[50:-50]
    rms = {m: math.sqrt(np.mean((process(noisy, method=m).at(t)[0][:, 0] - law(t)[0]) ** 2))
           for m in ("spline", "smoothing")}
    assert rms["smoothing"] < 0.5 * math.radians(0.05) < rms["spline"]


def test_bad_processing_requests_get_one_line():
    law, _ = sine(1.0, 1.0)
    table = sampled(law, 100, 1.0)
    with pytest.raises(MskqpError, match="lowpass: the cut-off 60 Hz is at or above the "
                       "Nyquist frequency 50 Hz of the motion"):
        process(table, lowpass=60.0)
    exact = sampled(law, 64, 1.0)  # steps of 1/64 s are exact: the Nyquist frequency is 32 Hz
    with pytest.raises(MskqpError, match="the cut-off 32 Hz is at or above the Nyquist "
                       "frequency 32 Hz"):
        process(exact, lowpass=32.0)
    with pytest.raises(MskqpError, match="lowpass: the cut-off must be a frequency above 0"):
        process(table, lowpass=-1.0)
    with pytest.raises(MskqpError, match="cannot be combined with the 'smoothing' method"):
        process(table, lowpass=6.0, method="smoothing")
    short = Storage("s", ["q"], np.arange(5) / 100.0, np.zeros((5, 1)))
    with pytest.raises(MskqpError, match="rows: 5 data rows, but the quintic spline needs at "
                       "least 6"):
        process(short)
    motion = process(table)
    with pytest.raises(MskqpError, match="analysis window: -0.1–0.5 s reaches outside the "
                       "motion's data, 0–1 s"):
        motion.check_window(-0.1, 0.5)
    with pytest.raises(MskqpError, match="analysis window: 0.5–1.5 s reaches outside"):
        motion.at(np.array([0.5, 1.5]))
    with pytest.raises(MskqpError, match=r"data row 3 \(t = 0.01 s\): time does not increase"):
        process(Storage("s", ["q"], np.array([0, 0.01, 0.01, 0.02, 0.03, 0.04, 0.05]),
                        np.zeros((7, 1))))
