"""The figures read as a researcher reads them: every MTU visible where curves coincide,
small passive forces readable, the driven joint angles shown; checked on the artists."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

import mskqp
from mskqp.report.reader import read_case
from support import solved

pytest.importorskip("matplotlib", reason="figures need the [plot] extra")

from mskqp.report.plots import forces_figure, kinematics_figure  # noqa: E402


def _marked(line) -> set[int]:
    """The frames a line puts a marker on."""
    every = line.get_markevery()
    n = len(line.get_xdata())
    if every is None:
        return set(range(n))
    start, step = every
    return set(range(start, n, step))


def _mtu_axes(fig, names):
    return [ax for ax in fig.axes if [ln.get_label() for ln in ax.lines] == names]


@pytest.mark.parametrize("make", [forces_figure, kinematics_figure])
def test_coinciding_curves_stay_apart_by_style_and_marker_frames(make):
    r = solved("case5")
    fig = make(r)
    axes = _mtu_axes(fig, r.mtu_names)
    assert len(axes) == (4 if make is forces_figure else 5)
    for ax in axes:
        for one, other in itertools.combinations(ax.lines, 2):
            assert (one.get_linestyle(), one.get_marker()) != \
                (other.get_linestyle(), other.get_marker()), (one.get_label(), other.get_label())
            assert one.get_marker() not in ("", "None")
            # markers on different frames: two curves at 0 (F1, F2) show both markers
            assert not _marked(one) & _marked(other)
    # F1 and F2 are both inactive in case 5: their activation curves coincide at 0 ...
    a = {ln.get_label(): ln.get_ydata() for ln in axes[0].lines} if make is forces_figure \
        else None
    if a is not None:
        assert np.all(a["F1"] == 0) and np.all(a["F2"] == 0)
    # ... and so do the paths of F2 and E2 (one via point pattern, the same lengths)
    if make is kinematics_figure:
        lengths = {ln.get_label(): ln.get_ydata() for ln in axes[0].lines}
        assert np.allclose(lengths["F2"], lengths["E2"], rtol=0, atol=1e-12)


def test_small_passive_forces_take_a_readable_share_of_their_panel():
    r = solved("case5")
    fig = forces_figure(r)
    fig.canvas.draw()
    (pe,) = [ax for ax in fig.axes if ax.get_ylabel().startswith("PE force")]
    height = pe.get_window_extent().height
    peaks = {}
    for line in pe.lines:
        y = line.get_ydata()
        shown = pe.transData.transform(np.column_stack([line.get_xdata(), y]))[:, 1]
        peaks[line.get_label()] = (float(np.max(y)), (shown.max() - shown.min()) / height)
    # E1's and E12's passive forces peak at 0.17 and 0.35 N beside F1's 3.9 N: on a linear
    # axis they would span under a tenth of the panel; here at least a third
    assert peaks["F1"][0] > 10 * peaks["E1"][0] > 0
    for name in ("E1", "E12"):
        assert peaks[name][1] > 0.33, (name, peaks[name])


def _angle_axes(fig):
    (ax,) = [ax for ax in fig.axes if ax.get_ylabel() == "joint angle θ [°]"]
    return ax


@pytest.mark.parametrize("source", ["result", "files"])
def test_kinematics_figure_shows_the_driven_angles(source, tmp_path):
    r = solved("case5")
    data = r if source == "result" else read_case(mskqp.write_report(r, tmp_path))
    ax = _angle_axes(kinematics_figure(data))
    case = mskqp.load_case("case5")
    drivers = [d.name for d in case.model.drivers]
    assert [ln.get_label() for ln in ax.lines] == drivers
    for i, line in enumerate(ax.lines):  # the motion laws themselves, in degrees
        expected = np.degrees(case.law(i).angles(r.t)[0])
        assert np.allclose(line.get_ydata(), expected, rtol=0, atol=1e-9)
        assert np.array_equal(line.get_xdata(), r.t)
    mtu_colours = {ln.get_color() for ln in _mtu_axes(kinematics_figure(r), r.mtu_names)[0].lines}
    assert not {str(ln.get_color()) for ln in ax.lines} & set(map(str, mtu_colours))
    assert ax.get_legend() is not None and ax.get_xlabel() == "time t [s]"
