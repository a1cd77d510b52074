"""User-facing tools: figures, the data report reader, tidy output, the run summary,
--quiet/--json, progress on terminals only, and the inspection commands."""

from __future__ import annotations

import mskqp

import csv
import json
import sys

import numpy as np
import pytest

from mskqp import load_case
from mskqp.cli import main
from mskqp.errors import MskqpError
from mskqp.cli.show import degrees_of_freedom
from mskqp.report.reader import case_folders, read_case
from mskqp.report.series import QUANTITIES, series_of
from mskqp.report.tidy import TIDY_COLUMNS, tidy_columns
from support import CASES, solved


@pytest.fixture(scope="module")
def reports(tmp_path_factory):
    """case1 and case5 as 'mskqp run' writes them."""
    out = tmp_path_factory.mktemp("results")
    for name in ("case1", "case5"):
        mskqp.write_report(solved(name), out)
    return out


def test_reader_gives_back_the_result(reports):
    r = solved("case5")
    s = read_case(reports / "case5")
    assert s.case == "case5" and s.mtu_names == r.mtu_names
    assert np.array_equal(s.t, r.t)
    fresh = series_of(r)
    for q in QUANTITIES:  # the report keeps 15 significant digits
        assert np.allclose(s.values[q], fresh.values[q], rtol=1e-14, atol=1e-300), q
    assert case_folders(reports) == [reports / "case1", reports / "case5"]
    assert case_folders(reports / "case5") == [reports / "case5"]
    with pytest.raises(MskqpError, match="no mskqp results here"):
        case_folders(reports / "case5" / "nothing")


def _png_size(path):
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    return int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")


def test_plot_command_writes_both_figures(reports, tmp_path, capsys):
    pytest.importorskip("matplotlib", reason="figures need the [plot] extra")
    out = tmp_path / "fig" / "c5.png"
    assert main(["plot", str(reports / "case5"), "--out", str(out)]) == 0
    kin = tmp_path / "fig" / "c5-kinematics.png"
    for path in (out, kin):
        width, height = _png_size(path)
        assert width > 600 and height > 600 and path.stat().st_size > 20_000
    assert f"wrote {out}" in capsys.readouterr().out
    assert main(["plot", str(reports)]) == 0  # a folder of cases, default names
    assert (reports / "case1" / "case1-forces.png").stat().st_size > 20_000
    assert (reports / "case5" / "case5-kinematics.png").stat().st_size > 20_000


def test_figures_hold_the_data_with_one_colour_per_mtu():
    pytest.importorskip("matplotlib", reason="figures need the [plot] extra")
    from mskqp.report.plots import forces_figure, kinematics_figure

    r = solved("case5")
    fig = forces_figure(r)
    axes = [ax for ax in fig.axes if ax.lines]
    assert [ax.get_ylabel() for ax in axes] == ["activation a [-]", "MTU force F_MT [N]",
                                                 "CE force F_CE [N]",
                                                 "PE force F_PE [N] (log above 0.01)"]
    for ax, data in zip(axes, (r.a, r.F_mt, r.F_ce, r.F_pe)):
        assert [ln.get_label() for ln in ax.lines] == r.mtu_names
        for i, line in enumerate(ax.lines):
            assert np.array_equal(line.get_xdata(), r.t)
            assert np.array_equal(line.get_ydata(), data[:, i])
    colours = [[ln.get_color() for ln in ax.lines] for ax in axes]
    assert all(c == colours[0] for c in colours) and len(set(map(str, colours[0]))) == 5
    kin = [ax for ax in kinematics_figure(r).axes if ax.lines]
    assert len(kin) == 6 and kin[2].get_ylabel() == "pennation angle α [°]"
    assert np.allclose(kin[2].lines[4].get_ydata(), np.degrees(r.muscles.alpha[:, 4]))
    one = forces_figure(r, mtus=["E12"])
    assert [ln.get_label() for ln in one.axes[0].lines] == ["E12"]
    with pytest.raises(MskqpError, match="has no MTU X"):
        forces_figure(r, mtus=["X"])


def test_plot_without_matplotlib_says_what_to_install(reports, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "matplotlib", None)  # simulates a missing package
    monkeypatch.setitem(sys.modules, "matplotlib.figure", None)
    assert main(["plot", str(reports / "case5")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "pip install 'mskqp[plot]'" in err


def test_tidy_table_and_to_frame(tmp_path):
    r = solved("case1")
    cols = tidy_columns(series_of(r))
    n = 201 * 2 * len(QUANTITIES)
    assert all(len(v) == n for v in cols.values())
    sel = (cols["mtu"] == "E") & (cols["quantity"] == "F_MT")
    assert np.array_equal(cols["time"][sel], r.t)
    assert np.array_equal(cols["value"][sel], r.F_mt[:, 1])
    assert set(cols["unit"][cols["quantity"] == "alpha"]) == {"rad"}
    pd = pytest.importorskip("pandas", reason="to_frame needs the [pandas] extra")
    df = mskqp.to_frame(r)
    assert list(df.columns) == list(TIDY_COLUMNS) and len(df) == n
    peak = df[df.quantity == "a"].groupby("mtu")["value"].max()
    assert peak["F"] == pytest.approx(np.max(r.a[:, 0]), abs=0)
    assert isinstance(df, pd.DataFrame)


def test_run_format_tidy_writes_one_long_csv(tmp_path, capsys):
    assert main(["run", "case1", "--out", str(tmp_path), "--format", "tidy"]) == 0
    with open(tmp_path / "tidy.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert list(rows[0]) == list(TIDY_COLUMNS) and len(rows) == 201 * 2 * len(QUANTITIES)
    r = solved("case1")
    a_E = [float(row["value"]) for row in rows if row["mtu"] == "E" and row["quantity"] == "a"]
    assert np.allclose(a_E, r.a[:, 1], rtol=1e-12, atol=1e-15)
    assert (tmp_path / "case1" / "summary.json").exists()  # the report is still written
    assert "tidy table ->" in capsys.readouterr().out


def test_run_summary_table_quiet_and_json(tmp_path, capsys):
    assert main(["run", "case5", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    r = solved("case5")
    assert "case5: 201 frames, 0 failed" in out and "largest, reported answer" in out
    # the table's E12 row: its peak activation (4 decimals) and when it occurs (0.01 s)
    i = r.mtu_names.index("E12")
    k = int(np.argmax(r.a[:, i]))
    row = next(ln.split() for ln in out.splitlines() if ln.split()[:1] == ["E12"])
    assert float(row[1]) == pytest.approx(r.a[k, i], abs=5e-5)
    assert float(row[2]) == pytest.approx(r.t[k], abs=5e-3)
    assert main(["run", "case1", "--out", str(tmp_path), "--quiet"]) == 0
    assert capsys.readouterr().out == ""
    assert main(["run", "case1", "--out", str(tmp_path), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc[0]["case"] == "case1" and doc[0]["ok"]
    assert doc[0]["folder"] == str(tmp_path / "case1")
    assert doc[0]["peak_activation"]["F"] == pytest.approx(float(np.max(solved("case1").a[:, 0])),
                                                         abs=1e-15)


def test_progress_bar_only_on_a_terminal(tmp_path, capsys, monkeypatch):
    assert main(["run", "case1", "--out", str(tmp_path)]) == 0
    assert "mskqp run" not in capsys.readouterr().err  # captured stderr is no terminal
    monkeypatch.setattr(sys.stderr, "isatty", lambda: True)
    assert main(["run", "case1", "--out", str(tmp_path)]) == 0
    assert "mskqp run" in capsys.readouterr().err
    assert main(["run", "case1", "--out", str(tmp_path), "--json"]) == 0
    assert "mskqp run" not in capsys.readouterr().err


def test_cases_lists_every_shipped_case(capsys):
    assert main(["cases"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert [ln.split()[0] for ln in lines[:len(CASES)]] == list(CASES)
    assert load_case("case5").model.description in lines[4]
    assert lines[len(CASES):] == ["", "generated chains: chain:bodies=N,mtus=K[,seed=S,…] "
                                  "(N bodies, K MTUs per joint; docs/model-format.md)"]


def test_show_prints_the_model(capsys):
    assert main(["show", "case5"]) == 0
    out = capsys.readouterr().out
    assert "degrees of freedom: 2" in out
    assert "E12: F0 100 N, l0 0.26875 m, l_s 0.80625 m, α0 10°" in out
    assert "spans J1, J2" in out and "F2: F0 100 N" in out
    assert "tip_load: (0, 0, 20) N" in out
    assert main(["show", "nosuchcase"]) == 2


@pytest.mark.parametrize("name, dof", [("case1", 1), ("case4", 2), ("case5", 2)])
def test_degrees_of_freedom(name, dof):
    # revolute: 1 per joint, universal: 2; the fixed joint removes all six
    assert degrees_of_freedom(load_case(name)) == dof


def test_version(capsys):
    with pytest.raises(SystemExit) as exit_:
        main(["--version"])
    assert exit_.value.code == 0 and capsys.readouterr().out.startswith("mskqp ")


def test_the_mskqp_program_writes_what_main_writes_and_exits_with_its_code(tmp_path, capsys):
    # the installed program is console(): main, then gc.freeze before the interpreter exits
    import subprocess
    from importlib.metadata import entry_points

    (script,) = [e for e in entry_points(group="console_scripts") if e.name == "mskqp"]
    assert script.value == "mskqp.cli:console"
    program = "import sys; from mskqp.cli import console; sys.exit(console())"
    done = subprocess.run([sys.executable, "-c", program, "run", "case1", "--out",
                           str(tmp_path / "program")], capture_output=True, text=True)
    assert main(["run", "case1", "--out", str(tmp_path / "main")]) == done.returncode == 0
    # the same line (but its run time and folder): printed output reaches the pipe
    assert (done.stdout.split(",")[:2] == capsys.readouterr().out.split(",")[:2]
            == ["case1: 201 frames", " 0 failed"])
    files = sorted(p.name for p in (tmp_path / "main" / "case1").iterdir())
    assert files == sorted(p.name for p in (tmp_path / "program" / "case1").iterdir())
    for name in set(files) - {"optimization.txt"}:  # run times: see output-files.md
        assert ((tmp_path / "program" / "case1" / name).read_bytes()
                == (tmp_path / "main" / "case1" / name).read_bytes()), name
    wrong = subprocess.run([sys.executable, "-c", program, "rnu"], capture_output=True,
                           text=True)
    assert wrong.returncode == 2 and "did you mean 'run'" in wrong.stderr


def test_the_documented_example_is_case1():
    import re
    import tomllib
    from pathlib import Path

    from mskqp import solve
    from mskqp.model import parse_case

    doc = (Path(__file__).resolve().parent.parent / "docs" / "model-format.md").read_text()
    block = re.search(r"```toml\n(.*?)```", doc, re.S).group(1)
    r = solve(parse_case(tomllib.loads(block), source="docs/model-format.md"))
    assert r.ok and r.mtu_names == ["F", "E"]
    assert np.allclose(r.a, solved("case1").a, rtol=0, atol=1e-9)


def test_readme_fig8_commands(tmp_path, monkeypatch):
    # The README's two commands, as written there (the pip part installs the [plot] extra).
    import re
    import shlex
    from pathlib import Path

    pytest.importorskip("matplotlib", reason="figures need the [plot] extra")
    readme = (Path(__file__).resolve().parent.parent / "README.md").read_text()
    block = re.search(r"## Fig\. 8 of the benchmark in two commands\n\n```bash\n(.*?)```",
                      readme, re.S).group(1)
    first, second = block.strip().splitlines()
    assert first.startswith('pip install ".[plot]" && ')
    monkeypatch.chdir(tmp_path)
    for line in (first.split(" && ", 1)[1], second):
        argv = shlex.split(line)
        assert argv[0] == "mskqp" and main(argv[1:]) == 0
    assert _png_size(tmp_path / "case5.png")[0] > 600
    assert (tmp_path / "case5-kinematics.png").stat().st_size > 20_000


def test_show_reads_a_model_file(capsys):
    from mskqp.io.data import data_dir

    assert main(["show", str(data_dir("cases") / "case4.toml")]) == 0
    out = capsys.readouterr().out
    assert "J1: universal body1" in out and "phi_J1: J1.axis1, constant 0°" in out
    assert "theta_J1: J1.axis2, sine: 0° - 30°·sin(2πt/2 s)" in out


def test_plot_show_without_a_display_writes_the_figures_then_says_so(reports, monkeypatch,
                                                                      capsys, tmp_path):
    pytest.importorskip("matplotlib", reason="figures need the [plot] extra")
    monkeypatch.setenv("MPLBACKEND", "Agg")
    import matplotlib

    monkeypatch.setitem(matplotlib.rcParams, "backend", "Agg")
    target = tmp_path / "fig.png"
    assert main(["plot", str(reports / "case5"), "--show", "--out", str(target)]) == 0
    out, err = capsys.readouterr()
    assert _png_size(target)[0] > 600 and _png_size(tmp_path / "fig-kinematics.png")[0] > 600
    assert f"wrote {target}" in out
    err = err.strip()
    assert len(err.splitlines()) == 1 and "--show: matplotlib's backend 'agg' draws no window" \
        in err.replace("Agg", "agg") and "the figures are written" in err


def test_plot_of_failed_frames_leaves_them_blank(tmp_path, capsys):
    pytest.importorskip("matplotlib", reason="figures need the [plot] extra")
    from mskqp.report.plots import forces_figure

    # OSQP at its loose default fails certification on every frame of case 1
    assert main(["run", "case1", "--solver", "osqp", "--out", str(tmp_path), "--quiet"]) == 1
    series = read_case(tmp_path / "case1")
    assert series.failed_frames == 201 and np.isnan(series.values["a"]).all()
    assert np.isfinite(series.values["l_MT"]).all()  # activation-independent values stay
    fig = forces_figure(series)
    assert "201 failed frames left blank" in fig.get_suptitle()
    assert main(["plot", str(tmp_path / "case1")]) == 0
