"""`mskqp bench` as a newcomer meets it: a quick mode, a quiet terminal, closing lines that
say what failed frames mean, and figures a reader can trust."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from mskqp.bench.store import Store
from mskqp.cli import main

pytest.importorskip("matplotlib")


def test_quick_mode_runs_the_high_profile_on_the_reduced_form(tmp_path, capsys):
    out = tmp_path / "quick"
    assert main(["bench", "--quick", "--cases", "case1", "--solvers", "daqp", "exact",
                 "--out", str(out), "--no-progress"]) == 0
    rows = Store(out).rows()
    assert {(r["profile"], r["form"]) for r in rows} == {("high", "reduced")}
    assert {(r["solver"], r["path"]) for r in rows} == {("daqp", "native"), ("daqp", "qpsolvers"),
                                                        ("exact", "native")}
    text = capsys.readouterr().out
    assert f"3 runs (603 frames) in {out / 'results.csv'}" in text
    # explicit choices win over --quick's
    assert main(["bench", "--quick", "--cases", "case1", "--solvers", "daqp/native",
                 "--forms", "full", "--out", str(tmp_path / "q2"), "--no-progress"]) == 0
    assert {(r["profile"], r["form"]) for r in Store(tmp_path / "q2").rows()} == \
        {("high", "full")}


def test_closing_lines_explain_failed_frames(tmp_path, capsys):
    # OSQP at its loose defaults fails the judging of many frames of case 1
    assert main(["bench", "--cases", "case1", "--solvers", "osqp/native", "--profiles",
                 "default", "--forms", "reduced", "--out", str(tmp_path), "--no-progress"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    rows = Store(tmp_path).rows()
    bad = int(rows[0]["failed_frames"])
    assert bad > 0
    assert lines[-1].startswith(f"1 of the runs have frames the judging failed ({bad} frames")
    assert "what the comparison measures, not an error of the bench" in lines[-1]


def test_highs_prints_no_banner(tmp_path):
    pytest.importorskip("highspy", reason="HiGHS is the [highs] extra")
    # a fresh process: HiGHS writes its banner once per process, on its first solver object
    command = "import sys; from mskqp.cli import main; sys.exit(main(sys.argv[1:]))"
    run = subprocess.run([sys.executable, "-c", command, "bench", "--cases", "case1",
                          "--solvers", "highs", "--profiles", "high", "--forms", "reduced",
                          "--out", str(tmp_path / "b"), "--no-progress"],
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr
    assert "HiGHS" not in run.stdout + run.stderr and "Copyright" not in run.stdout
    assert run.stdout.startswith("1 runs (201 frames)")


@pytest.fixture(scope="module")
def judged(tmp_path_factory):
    """A comparison with certified, partly failed and wholly failed runs: the exact solve
    and DAQP (every frame certified), OSQP at its loose defaults judged at 1e-3 and at
    high (some frames failed), HiGHS on the full form (no frame certified)."""
    pytest.importorskip("highspy", reason="HiGHS is the [highs] extra")
    out = tmp_path_factory.mktemp("judged")
    common = ["--cases", "case1", "--out", str(out), "--no-progress"]
    assert main(["bench", "--solvers", "exact", "daqp/native", "osqp/native",
                 "--profiles", "default", "high", *common]) == 0
    assert main(["bench", "--solvers", "highs", "--profiles", "high", "--forms", "full",
                 *common]) == 0
    return Store(out)


def _drawn(fig):
    fig.canvas.draw()
    return fig


def _overlaps(labels) -> list[tuple[str, str]]:
    boxes = [(t.get_text(), t.get_window_extent()) for t in labels
             if t.get_visible() and t.get_text()]
    return [(a, b) for i, (a, ba) in enumerate(boxes) for b, bb in boxes[i + 1:]
            if ba.overlaps(bb)]


def _figures(store):
    from mskqp.bench.plots import error_vs_time_figure, time_per_frame_figure

    return _drawn(time_per_frame_figure(store)), _drawn(error_vs_time_figure(store))


def test_bench_figures_keep_legends_and_tick_labels_readable(judged):
    for fig in _figures(judged):
        inside = fig.bbox
        (legend,) = fig.legends
        box = legend.get_window_extent()
        assert box.x0 >= inside.x0 and box.x1 <= inside.x1 and box.y0 >= inside.y0, \
            (box, inside)
        for ax in fig.axes:
            assert not _overlaps(ax.get_xticklabels()), _overlaps(ax.get_xticklabels())
            assert not _overlaps(ax.get_yticklabels()), _overlaps(ax.get_yticklabels())
    time_fig, error_fig = _figures(judged)
    labels = {t.get_text() for t in error_fig.legends[0].get_texts()}
    assert {"exact", "daqp", "osqp"} <= labels and "highs" not in labels  # highs: no point


def test_each_solver_has_one_colour_in_both_figures_and_every_folder(judged, tmp_path):
    from matplotlib.colors import to_hex

    from mskqp.bench.plots import solver_colours

    def colours(store):
        time_fig, error_fig = _figures(store)
        seen: dict[str, set[str]] = {}
        for fig in (time_fig, error_fig):
            for ax in fig.axes:
                for line in ax.lines:
                    label = line.get_label()
                    if label.startswith("_"):
                        continue
                    solver = label.split()[-2 if " " in label else 0].split("/")[0]
                    seen.setdefault(solver, set()).add(to_hex(line.get_color()))
        return seen

    seen = colours(judged)
    assert set(seen) == {"exact", "daqp", "osqp"}
    assert all(len(c) == 1 for c in seen.values())
    assert len({next(iter(c)) for c in seen.values()}) == 3
    # another folder with other solvers: the same colour for the same solver
    other = tmp_path / "other"
    assert main(["bench", "--solvers", "osqp/native", "proxqp/native", "--profiles", "high",
                 "--forms", "reduced", "--cases", "case1", "--out", str(other),
                 "--no-progress"]) == 0
    again = colours(Store(other))
    assert again["osqp"] == seen["osqp"]
    assert next(iter(seen["exact"])) == to_hex(solver_colours()["exact"])


def test_time_figure_shows_both_forms_and_only_certified_frames(judged):
    time_fig, error_fig = _figures(judged)
    titles = [ax.get_title() for ax in time_fig.axes]
    assert any(t.startswith("case1, full form") for t in titles)
    assert any(t.startswith("case1, reduced form") for t in titles)
    reduced = next(ax for ax in time_fig.axes if ax.get_title().startswith("case1, reduced"))
    full = next(ax for ax in time_fig.axes if ax.get_title().startswith("case1, full"))
    assert "exact/native" in [ln.get_label() for ln in reduced.lines]  # the default solver
    # HiGHS certified no frame of the full form: no line, and said so under the title
    assert "highs/qpsolvers" not in [ln.get_label() for ln in full.lines]
    assert "no frame certified, not drawn: highs/qpsolvers" in " ".join(full.get_title().split())
    # a run with failed frames: its line is a gap on exactly those frames
    row = next(r for r in judged.rows() if r["solver"] == "osqp" and r["profile"] == "high"
               and r["form"] == "full")
    frames = judged.frames(row)
    failed = np.array([not f["success"] for f in frames])
    assert 0 < failed.sum() < len(frames)
    (line,) = [ln for ln in full.lines if ln.get_label() == "osqp/native"]
    y = np.asarray(line.get_ydata(), dtype=float)
    assert np.array_equal(np.isnan(y), failed)
    assert np.allclose(y[~failed], [f["solve_us"] for f, bad in zip(frames, failed) if not bad])
    # in the accuracy figure: no point for HiGHS, hollow points for runs with failed frames
    points = {ln.get_label(): ln for ax in error_fig.axes for ln in ax.lines}
    assert not any("highs" in label for label in points)
    assert any("highs/qpsolvers full (case1)" in " ".join(ax.get_title().split())
               for ax in error_fig.axes)
    for r in judged.rows():
        label = f"{r['case']} {r['solver']}/{r['path']} {r['form']}"
        if r["solver"] == "highs":
            continue
        hollow = points_of(error_fig, label, r["profile"])
        assert hollow == (r["failed_frames"] > 0), label


def points_of(fig, label: str, profile: str) -> bool:
    """Whether the point ``label`` of the panel of ``profile`` is hollow."""
    ax = next(ax for ax in fig.axes if ax.get_title().startswith(f"{profile} ("))
    (line,) = [ln for ln in ax.lines if ln.get_label() == label]
    return line.get_markerfacecolor() == "none"
