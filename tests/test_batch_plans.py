"""Bad plans and bad requests of mskqp batch: one line, exit code 2, nothing written."""

from __future__ import annotations

import fcntl
from pathlib import Path

import pytest

from mskqp.cli import main

ARM26 = Path(__file__).parent / "data" / "opensim-models" / "arm26" / "arm26"
GOOD = """
models = ["case5"]
[sample]
method = "lhs"
n = 4
seed = 1
[[sample.vary]]
mtus = "*"
parameter = "F0"
scale = [0.9, 1.1]
"""


def edited(old: str, new: str) -> str:
    assert old in GOOD, old  # an edit that does nothing would test nothing
    return GOOD.replace(old, new, 1)


BAD_PLANS = [
    # (plan text, item, what the message says)
    (edited("models", "model"), "model", "unknown key (did you mean 'models'?)"),
    (edited("seed = 1", "sed = 1"), "sample.sed", "unknown key (did you mean 'seed'?)"),
    (edited("scale =", "scales ="), "sample.vary[0].scales", "(did you mean 'scale'?)"),
    (edited('"F0"', '"F00"'), "sample.vary[0].parameter",
     "unknown parameter 'F00' (did you mean 'F0'?); choose one of F0, l0, l_s"),
    (edited('"F0"', '"damping"'), "sample.vary[0].parameter", "unknown parameter 'damping'"),
    (edited('"*"', '"X*"'), "sample.vary[0].mtus",
     "'X*' matches no MTU of case5; its MTUs: F1, E1, F2, E2, E12"),
    (edited("n = 4", "n = 0"), "sample.n", "must be at least 1, got 0"),
    (edited("n = 4", "n = 2.5"), "sample.n", "must be an integer, got a float"),
    (edited("method = \"lhs\"\nn = 4", "method = \"lhs\""), "sample.n", "missing"),
    (edited("[0.9, 1.1]", "[0.0, 1.1]"), "sample.vary[0].scale", "factors must be positive"),
    (edited("[0.9, 1.1]", "[-1.0, 1.1]"), "sample.vary[0].scale", "factors must be positive"),
    (edited("[0.9, 1.1]", "[1.1, 0.9]"), "sample.vary[0].scale", "lo must not exceed hi"),
    (edited("[0.9, 1.1]", "[0.9]"), "sample.vary[0].scale", "must be [lo, hi]"),
    (edited("scale = [0.9, 1.1]", "range = [-5.0, 100.0]"), "sample.vary[0].range",
     "F0 must be > 0, got -5"),
    (edited("scale = [0.9, 1.1]", "values = []"), "sample.vary[0].values",
     "must be a non-empty array"),
    (edited('parameter = "F0"\nscale = [0.9, 1.1]', 'parameter = "alpha0_deg"\nvalues = [95.0]'),
     "sample.vary[0].values[0]", "alpha0_deg must be [0, 90), got 95"),
    (edited("scale = [0.9, 1.1]", "scale = [0.9, 1.1]\nrange = [1.0, 2.0]"), "sample.vary[0]",
     "give exactly one of scale"),
    (edited("scale = [0.9, 1.1]", ""), "sample.vary[0]", "give exactly one of scale"),
    (edited('mtus = "*"\nparameter = "F0"', 'mtus = "*"\nparameter = "specific_tension"'),
     "sample.vary[0].mtus", "specific_tension is a parameter of the whole model"),
    (GOOD + '[[sample.vary]]\nmtus = "E*"\nparameter = "F0"\nscale = [1.0, 2.0]\n',
     "sample.vary[1]", "F0 of E1 (case5) is varied by sample.vary[0] already"),
    (edited('method = "lhs"', 'method = "lhc"'), "sample.method",
     "unknown value 'lhc' (did you mean 'lhs'?); choose one of lhs, random, grid"),
    (GOOD.split("[[sample.vary]]")[0], "sample.vary", "missing: give at least one"),
    (edited('models = ["case5"]', ""), "models", "missing"),
    (edited('models = ["case5"]', "models = []"), "models", "must be a non-empty array"),
    (edited('"case5"', '"case9"'), "models[0]", "case9: no such file and no shipped case"),
    (edited('models = ["case5"]', 'models = ["case5"]\nmotions = ["walk.mot"]'), "motions[0]",
     "walk.mot: no such file"),
    (edited('models = ["case5"]', 'models = ["case5"]\nobjective = "stres"'), "objective",
     "unknown objective 'stres'"),
    (edited('models = ["case5"]', 'models = ["case5"]\ncurves = "silva"'), "curves",
     "unknown value 'silva' (did you mean 'silva2003'?)"),
    (edited('models = ["case5"]', f'models = ["{ARM26}.osim"]\nmotions = '
                                  f'["{ARM26}_InverseKinematics.mot"]'),
     "models[0] with motions[0]", "an OpenSim model; a batch runs mskqp's own models"),
    (edited('models = ["case5"]', 'models = ["case5"]\nlowpas = 6'), "lowpas",
     "unknown key (did you mean 'lowpass'?)"),
    (edited('"F0"', '"lowpass"'), "sample.vary[0].mtus",
     "lowpass is a parameter of the whole recorded motion"),
    (edited('mtus = "*"\nparameter = "F0"', 'parameter = "lowpass"'), "sample.vary[0].scale",
     "lowpass takes values in Hz"),
    (edited('mtus = "*"\nparameter = "F0"\nscale = [0.9, 1.1]',
            'parameter = "lowpass"\nvalues = [6.0]'), "models[0]",
     "applies to a recorded motion, and none is given"),
    (edited('models = ["case5"]', 'models = ["case5"]\nsolver = "nosuch"'), "solver",
     "unknown solver 'nosuch'"),
    (edited('models = ["case5"]', 'models = ["case5"]\nfallback = ["osqp", "nosuch"]'),
     "fallback[1]", "unknown solver 'nosuch'"),
    (edited('models = ["case5"]', 'models = ["case5"]\nform = "fast"'), "form",
     "unknown value 'fast'; choose one of full, reduced"),
    (edited('models = ["case5"]', 'models = ["case5"]\nreserves = -1'), "reserves",
     "must be positive, got -1"),
    (edited('models = ["case5"]', 'models = ["case5"]\ntime-limit = 1'), "time-limit",
     "unknown key (did you mean 'time_limit'?)"),
]


def one_error_line(capsys) -> str:
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1, captured.err
    assert captured.out == ""
    return lines[0]


@pytest.mark.parametrize("text, item, message", BAD_PLANS)
def test_a_bad_plan_is_one_located_line_and_writes_nothing(tmp_path, capsys, text, item,
                                                           message):
    plan = tmp_path / "plan.toml"
    plan.write_text(text)
    out = tmp_path / "out"
    assert main(["batch", str(plan), "--out", str(out)]) == 2
    line = one_error_line(capsys)
    assert line.startswith(f"mskqp: error: {plan}: {item}: "), line
    assert message in line
    assert not out.exists()


def test_a_plan_that_is_not_toml_or_not_there(tmp_path, capsys):
    plan = tmp_path / "plan.toml"
    plan.write_text("models = [case5]\n")
    assert main(["batch", str(plan), "--out", str(tmp_path / "out")]) == 2
    assert one_error_line(capsys).startswith(f"mskqp: error: {plan}: not valid TOML: ")
    assert main(["batch", str(tmp_path / "none.toml"), "--out", str(tmp_path / "out")]) == 2
    assert "none.toml: cannot read the plan" in one_error_line(capsys)
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("args, message", [
    (["--jobs", "0"], "mskqp: error: --jobs must be at least 1, got 0"),
    (["--jobs", "2", "--dask", "tcp://127.0.0.1:8786"], "--jobs and --dask exclude each other"),
])
def test_bad_engine_options(tmp_path, capsys, args, message):
    plan = tmp_path / "plan.toml"
    plan.write_text(GOOD)
    assert main(["batch", str(plan), "--out", str(tmp_path / "out"), *args]) == 2
    assert message in one_error_line(capsys)
    assert not (tmp_path / "out").exists()


def test_a_scheduler_that_is_not_there_is_one_line_and_writes_nothing(tmp_path, capsys):
    dask = pytest.importorskip("dask")
    plan = tmp_path / "plan.toml"
    plan.write_text(GOOD)
    with dask.config.set({"distributed.comm.timeouts.connect": "1s"}):
        # port 9 (discard) has no scheduler on the loopback interface
        assert main(["batch", str(plan), "--out", str(tmp_path / "out"),
                     "--dask", "tcp://127.0.0.1:9"]) == 2
    assert "--dask tcp://127.0.0.1:9: cannot reach the scheduler" in one_error_line(capsys)
    assert not (tmp_path / "out" / "trials").exists()


@pytest.mark.parametrize("package, extra", [("matplotlib", "the batch figures need matplotlib"),
                                            ("pyarrow", "mskqp batch needs pyarrow")])
def test_a_missing_package_is_named_before_anything_is_written(tmp_path, capsys, monkeypatch,
                                                               package, extra):
    import sys

    monkeypatch.setitem(sys.modules, package, None)  # simulates the package not installed
    plan = tmp_path / "plan.toml"
    plan.write_text(GOOD)
    assert main(["batch", str(plan), "--out", str(tmp_path / "out")]) == 2
    assert f"{extra}: pip install 'mskqp[batch]'" in one_error_line(capsys)
    assert not (tmp_path / "out").exists()


def test_a_folder_that_is_not_a_batch_folder_is_refused(tmp_path, capsys):
    plan = tmp_path / "plan.toml"
    plan.write_text(GOOD)
    out = tmp_path / "out"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    assert main(["batch", str(plan), "--out", str(out)]) == 2
    assert "exists and is not an mskqp batch folder" in one_error_line(capsys)
    assert sorted(p.name for p in out.iterdir()) == ["notes.txt"]


def test_a_second_batch_into_the_same_folder_is_refused(tmp_path, capsys):
    plan = tmp_path / "plan.toml"
    plan.write_text(GOOD)
    out = tmp_path / "out"
    out.mkdir()
    with open(out / ".lock", "w") as held:  # what a running batch holds
        fcntl.flock(held, fcntl.LOCK_EX)
        assert main(["batch", str(plan), "--out", str(out)]) == 2
    assert "another mskqp batch is writing into this folder" in one_error_line(capsys)
    assert sorted(p.name for p in out.iterdir()) == [".lock"]
