"""The fault matrix: each class of bad input ends as the one located line (exit code 2,
nothing written, no traceback), or, for values that are valid but extreme, as nan frames
with their reasons (exit code 1) — never a traceback, a warning or a corrupted report."""

from __future__ import annotations

import os
import re
import subprocess
import sys
import tempfile
import tomllib
import warnings
from pathlib import Path

import numpy as np
import pytest

import mskqp
from mskqp.cli import main
from mskqp.model.loader import MAX_FILE_BYTES
from support import case_text, edited, solved, time_bound

CASE1 = case_text("case1")
MSKQP = [sys.executable, "-c", "import sys; from mskqp.cli import main; sys.exit(main())"]
FAST = ("rate = 100.0", "rate = 10.0")  # case 1 at 21 frames: the faults, not the solve, matter


def run_model(tmp_path: Path, text: str | bytes, capsys, *extra: str,
              name: str = "model.toml") -> tuple[int, str, Path]:
    """``mskqp run`` of a model file with ``text``: exit code, stderr and the model's path.
    Whatever the exit code, no traceback; exit code 2: one line and nothing written."""
    path = tmp_path / name
    path.write_bytes(text if isinstance(text, bytes) else text.encode())
    out = tmp_path / "out"
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        code = main(["run", str(path), "--out", str(out), "--quiet", *extra])
    assert not [w for w in caught if issubclass(w.category, RuntimeWarning)], \
        [str(w.message) for w in caught]
    err = capsys.readouterr().err
    assert "Traceback" not in err and "Warning" not in err, err
    if code == 2:
        assert len(err.strip().splitlines()) == 1, err
        assert not out.exists(), "nothing may be written for a bad input"
    return code, err.strip(), path


def refused(tmp_path: Path, text: str | bytes, capsys, key: str, *extra: str,
            name: str = "model.toml") -> str:
    """The one line a bad model file gets, checked to start with ``FILE: KEY:``."""
    code, err, path = run_model(tmp_path, text, capsys, *extra, name=name)
    assert code == 2, err
    where = f"mskqp: error: {path}: " + (f"{key}: " if key else "")
    assert err.startswith(where), err
    return err


def body_renamed(new: str) -> str:
    """Case 1 with body2 renamed to ``new`` everywhere it is named."""
    text = edited(FAST)
    return text.replace('"body2"', f'"{new}"')


def toml_string(text: str) -> str:
    """``text`` as a TOML basic string: every character that is not printable escaped."""
    out = []
    for ch in text:
        if ch in '"\\':
            out.append("\\" + ch)
        elif ch.isprintable():
            out.append(ch)
        else:
            out.append(f"\\u{ord(ch):04x}" if ord(ch) < 0x10000 else f"\\U{ord(ch):08x}")
    return '"' + "".join(out) + '"'


# -- A. a traceback instead of the one-line error ---------------------------------------
NAMES = [  # (what, model text, key, what the line says)
    ("blank in an MTU", edited(FAST, ('name = "F"', 'name = "flexor medialis"')),
     "mtus.flexor medialis", "'flexor medialis' holds a blank"),
    ("line break in an MTU", edited(FAST, ('name = "F"', r'name = "flexor\nmedialis"')),
     r"mtus.flexor\nmedialis", r"'flexor\nmedialis' holds a line break"),
    ("tab in an MTU", edited(FAST, ('name = "E"', r'name = "ext\tensor"')),
     r"mtus.ext\tensor", "holds a tab"),
    ("blank in a driver", edited(FAST, ('name = "theta_J1"', 'name = "elbow flexion"')),
     "drivers.elbow flexion", "'elbow flexion' holds a blank: names become OpenSim names"),
    ("line break in a driver", edited(FAST, ('name = "theta_J1"', r'name = "elbow\r\nflexion"')),
     r"drivers.elbow\r\nflexion", r"holds a line break, '\r'"),
    ("tab in a body", body_renamed(r"body\t2"), r"bodies.body\t2", "holds a tab"),
    ("blank in a joint", edited(FAST, ('name = "J1"', 'name = "J 1"'), ('joint = "J1"',
                                                                        'joint = "J 1"')),
     "joints.J 1", "holds a blank"),
    ("no-break space in a body", body_renamed("body\u00a02"), r"bodies.body\xa02",
     r"holds '\xa0'"),
    ("control character in an MTU", edited(FAST, ('name = "F"', r'name = "F\u0007"')),
     r"mtus.F\x07", r"holds '\x07'"),
    ("line separator in an MTU", edited(FAST, ('name = "F"', r'name = "F\u2028x"')),
     r"mtus.F\u2028x", r"holds '\u2028'"),
    ("OpenSim's '+' in a body", body_renamed("body+2"), "bodies.body+2", "holds '+'"),
    ("OpenSim's '*' in a driver", edited(FAST, ('name = "theta_J1"', 'name = "theta*"')),
     "drivers.theta*", "holds '*'"),
    ("a slash in a body", body_renamed("body/2"), "bodies.body/2", "holds '/'"),
    ("a colon in an MTU (a file name)", edited(FAST, ('name = "F"', 'name = "F:1"')),
     "mtus.F:1", "holds ':'"),
    ("a blank in the case name", edited(FAST, ('name = "case1"', 'name = "my case"')),
     "name", "'my case' holds a blank"),
    ("a hidden case folder", edited(FAST, ('name = "case1"', 'name = ".case1"')),
     "name", "may not start with '.'"),
]


@pytest.mark.parametrize("what, text, key, expected", NAMES, ids=[n[0] for n in NAMES])
def test_names_that_cannot_become_labels_or_file_names_are_refused(tmp_path, capsys, what,
                                                                   text, key, expected):
    err = refused(tmp_path, text, capsys, key)
    assert expected in err, err


def test_a_case_named_after_a_file_name_with_a_blank_says_to_give_a_name(tmp_path, capsys):
    text = re.sub(r'^name = "case1"\n', "", edited(FAST), flags=re.M)
    err = refused(tmp_path, text, capsys, "name", name="my model.toml")
    assert "'my model' holds a blank (the case is named after its file: give it a name" in err


def test_a_name_with_other_punctuation_runs_and_reads_back(tmp_path, capsys):
    # what OpenSim and file systems take: '-', '.', '[', ',' … stay allowed
    text = edited(FAST, ('name = "F"', 'name = "flexor-1.a[2],b"'))
    code, _, _ = run_model(tmp_path, text, capsys)
    assert code == 0
    from mskqp.report.reader import read_case

    series = read_case(tmp_path / "out" / "case1")
    assert series.mtu_names == ["flexor-1.a[2],b", "E"]


HUGE = "1" + "0" * 400  # 1e400: beyond float64


@pytest.mark.parametrize("pairs, key, expected", [
    ((("F0 = 100.0", f"F0 = {HUGE}"),), "mtus.F.F0", "an integer of about 401 digits"),
    ((("F0 = 100.0", f"F0 = -{HUGE}"),), "mtus.F.F0", "an integer of about 401 digits"),
    ((("gravity = [0.0, 0.0, -9.81]", f"gravity = [0, 0, -{HUGE}]"),), "gravity[2]",
     "beyond the range of float64"),
    ((("t_end = 2.0", f"t_end = {HUGE}"),), "analysis.t_end", "beyond the range"),
    ((("mass = 1.0", "mass = 1e400"),), "bodies.body1.mass", "a number beyond ±1.8e308"),
])
def test_numbers_beyond_float64_are_refused_at_their_key(tmp_path, capsys, pairs, key, expected):
    err = refused(tmp_path, edited(FAST, *pairs), capsys, key)
    assert expected in err, err


def test_an_integer_too_long_to_read_names_its_line(tmp_path, capsys):
    text = edited(FAST, ("F0 = 100.0", "F0 = 1" + "0" * 5000))
    line = text[:text.index("F0 = 1000")].count("\n") + 1
    err = refused(tmp_path, text, capsys, f"line {line}")
    assert "a number with thousands of digits" in err


@pytest.mark.parametrize("nested", [
    "[" * 500 + "]" * 500,
    "{ a = " * 500 + "1" + " }" * 500,
    "[" * 200 + "{ a = " * 200 + "1" + " }" * 200 + "]" * 200,
])
def test_nesting_too_deep_for_the_reader_is_one_line(tmp_path, capsys, nested):
    err = refused(tmp_path, edited(FAST, ("F0 = 100.0", f"F0 = 100.0\nextra = {nested}")),
                  capsys, "")
    assert "nested too deeply" in err


DEEP = "[" * 60 + "1.0" + "]" * 60  # deep, but within what the TOML reader takes


@pytest.mark.parametrize("pair, key, expected", [
    (("gravity = [0.0, 0.0, -9.81]", f"gravity = [{DEEP}, 0.0, 0.0]"), "gravity[0]",
     "must be a number, got an array"),
    (("local = [0.075, 0.0, 0.500]", f"local = {DEEP}"), "mtus.F.points[0].local",
     "must be an array of 3 numbers, got an array of length 1"),
    (("[analysis]", f"[analysis]\nextra = {DEEP}"), "analysis.extra", "unknown key"),
])
def test_nesting_the_reader_takes_is_refused_at_its_key(tmp_path, capsys, pair, key, expected):
    err = refused(tmp_path, edited(FAST, pair), capsys, key)
    assert expected in err, err


def test_endless_and_special_files_are_refused_before_reading(tmp_path, capsys):
    for path, expected in ((Path("/dev/zero"), "is not a regular file (a device, pipe or "
                                               "socket)"),
                           (tmp_path, "is a folder, not a model file")):
        if not path.exists():
            continue
        assert main(["run", str(path), "--out", str(tmp_path / "out")]) == 2
        err = capsys.readouterr().err.strip()
        assert err == f"mskqp: error: {path}: {expected}; give a model file (.toml)" \
            if "regular" in expected else err == f"mskqp: error: {path}: {expected} (.toml)"
    assert not (tmp_path / "out").exists()


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="named pipes are POSIX")
def test_a_named_pipe_is_refused_without_waiting_for_a_writer(tmp_path):
    fifo = tmp_path / "model.toml"
    os.mkfifo(fifo)
    # a subprocess, so that a regression (a read that blocks) fails on the timeout
    done = subprocess.run([*MSKQP, "run", str(fifo), "--out", str(tmp_path / "out")],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 2
    assert done.stderr.strip() == f"mskqp: error: {fifo}: is not a regular file (a device, " \
                                  "pipe or socket); give a model file (.toml)"


def test_a_file_larger_than_a_model_is_refused_after_reading_the_cap(tmp_path, capsys):
    path = tmp_path / "big.toml"
    with open(path, "wb") as fh:  # sparse: no disk space used
        fh.truncate(MAX_FILE_BYTES + 1)
    assert main(["run", str(path), "--out", str(tmp_path / "out")]) == 2
    assert f"{path}: is larger than {MAX_FILE_BYTES // 2**20} MiB" in capsys.readouterr().err


def test_a_file_that_is_not_utf8_names_the_line_and_the_byte(tmp_path, capsys):
    text = CASE1.encode().replace(b'name = "E"', b'name = "\xe9"')
    line = text[:text.index(b'name = "\xe9"')].count(b"\n") + 1
    err = refused(tmp_path, text, capsys, "")
    assert err.endswith(f"is not UTF-8 text (line {line}: byte 0xe9); save it as UTF-8"), err


def test_a_byte_order_mark_is_read_as_utf8(tmp_path):
    path = tmp_path / "case1.toml"
    path.write_bytes(b"\xef\xbb\xbf" + CASE1.encode())
    with_bom = mskqp.load_case(path)
    plain = mskqp.load_case("case1")
    assert with_bom.motion == plain.motion
    assert with_bom.model.mtus == plain.model.mtus and with_bom.model.joints == plain.model.joints


def test_a_file_path_with_a_line_break_stays_on_one_line(tmp_path, capsys):
    code, err, _ = run_model(tmp_path, edited(("mass = 1.0", "mass = -1.0")), capsys,
                             name="bad\nname.toml")
    assert code == 2
    assert err == f"mskqp: error: {tmp_path}/bad\\nname.toml: bodies.body1.mass: must be " \
                  "positive (kg), got -1.0", err


@pytest.mark.parametrize("what, pairs, key", [
    ("a 240-character case name", [('name = "case1"', f'name = "{"c" * 240}"')], "name"),
    ("a 252-character MTU name", [('name = "F"', f'name = "{"m" * 252}"')], "mtus.mmm"),
    ("a 126-character case name of 2-byte letters", [('name = "case1"', f'name = "{"é" * 126}"')],
     "name"),
    ("an MTU name of 84 3-byte letters", [('name = "E"', f'name = "{"水" * 84}"')], "mtus.水"),
])
def test_names_whose_report_files_pass_the_file_name_limit_are_one_line(tmp_path, capsys, what,
                                                                         pairs, key):
    # the temporaries (.NAME.partial-…, .NAME.txt.…) and the .sto names fit whatever the
    # name: what is too long for the report's own files is refused before solving
    code, err, path = run_model(tmp_path, edited(FAST, *pairs), capsys)
    assert code == 2 and err.startswith(f"mskqp: error: {path}: {key}"), err
    assert "shorten the name by" in err, err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["model.toml"]  # no empty OUT


def test_the_issues_250_character_mtu_name_runs_with_no_temporary_left(tmp_path, capsys):
    code, err, _ = run_model(tmp_path, edited(FAST, ('name = "F"', f'name = "{"m" * 250}"')),
                             capsys)
    assert code == 0, err
    folder = tmp_path / "out" / "case1"
    assert (folder / f"{'m' * 250}.txt").is_file()
    assert [p.name for p in (tmp_path / "out").iterdir()] == ["case1"]


def test_a_name_too_long_for_write_report_is_one_line_and_leaves_nothing(tmp_path):
    path = tmp_path / "model.toml"
    path.write_text(edited(FAST, ('name = "F"', f'name = "{"m" * 252}"')))
    result = mskqp.solve(path)  # the library takes it: the limit is the output's
    with pytest.raises(mskqp.MskqpError, match="shorten the name by") as raised:
        mskqp.write_report(result, tmp_path / "out")
    assert len(str(raised.value).splitlines()) == 1
    assert not (tmp_path / "out").exists()


def test_toml_string_escapes_what_toml_forbids():
    for text in ("a b", "a\nb", "a\x7fb", "a\"b\\", "\U0001f600", "\u2028"):
        assert tomllib.loads(f"x = {toml_string(text)}")["x"] == text


# -- C. accepted silently, report corrupted -----------------------------------------------
@pytest.mark.parametrize("description", [
    "line one\nline two", "windows\r\nbreaks", "a\u2028separator", "form\x0cfeed\x0bvtab",
    "a\ttab", "posing\nendheader\nas the end of a storage header", "nul\x00byte",
])
def test_a_description_over_several_lines_keeps_every_header_line_one_line(
        tmp_path, capsys, description):
    code, _, _ = run_model(tmp_path, edited(FAST, (
        'description = "Muscle contraction dynamics: flexor and extensor across a revolute '
        'joint, sine driver"', f"description = {toml_string(description)}")), capsys)
    assert code == 0
    folder = tmp_path / "out" / "case1"
    from mskqp.io.storage import read_storage
    from mskqp.report.reader import read_case, read_mtu_file

    flat = " ".join("".join(c if c.isprintable() else " " for c in description).split(" "))
    for name in ("F", "E"):
        lines = (folder / f"{name}.txt").read_text().split("\n")
        header = [ln for ln in lines if not ln[:1].isdigit() and ln]
        assert all(ln.startswith("# ") for ln in header), header[:3]
        assert header[0].endswith(f"case case1: {flat}")
        assert read_mtu_file(folder / f"{name}.txt")[2].shape == (21, 11 + 12)
    assert read_case(folder).description == description  # summary.json keeps it whole
    for sto in folder.glob("*_StaticOptimization_*.sto"):
        table = read_storage(sto)
        assert table.data.shape == (21, 2) and table.labels == ["F", "E"]


def test_opensim_reads_a_storage_file_of_a_description_posing_as_its_end(tmp_path, capsys):
    from support import opensim_or_skip

    osim = opensim_or_skip()
    code, _, _ = run_model(tmp_path, edited(FAST, (
        'description = "Muscle contraction dynamics: flexor and extensor across a revolute '
        'joint, sine driver"', r'description = "x\nendheader\ntime\tbogus"')), capsys)
    assert code == 0
    path = tmp_path / "out" / "case1" / "case1_StaticOptimization_force.sto"
    table = osim.TimeSeriesTable(str(path))
    assert table.getNumRows() == 21 and list(table.getColumnLabels()) == ["F", "E"]
    expected = solved("case1").F_mt[::10]
    got = np.array([[table.getRowAtIndex(i)[j] for j in range(2)] for i in range(21)])
    assert np.allclose(got, expected, rtol=1e-12, atol=0.0)  # the same frames at 100 Hz


@pytest.mark.parametrize("section, name", [("bodies", "body\t1"), ("bodies", "body 1"),
                                           ("mtus", "F\nx"), ("mtus", "F/x")])
def test_a_name_the_loader_refuses_in_a_model_built_in_code_is_refused_by_write_report(
        tmp_path, section, name):
    # such a model skips the loader: the writer checks its names before writing anything
    from dataclasses import replace
    from support import with_model

    case = mskqp.load_case("case1")
    if section == "bodies":
        bodies = tuple(replace(b, name=name) if b.name == "body1" else b
                       for b in case.model.bodies)
        joints = tuple(replace(j, body1=name if j.body1 == "body1" else j.body1,
                               body2=name if j.body2 == "body1" else j.body2)
                       for j in case.model.joints)
        mtus = tuple(replace(m, points=tuple(replace(p, body=name) if p.body == "body1" else p
                                             for p in m.points)) for m in case.model.mtus)
        case = with_model(case, bodies=bodies, joints=joints, mtus=mtus)
    else:
        case = with_model(case, mtus=tuple(replace(m, name=name) if m.name == "F" else m
                                           for m in case.model.mtus))
    result = mskqp.solve(case)
    with pytest.raises(mskqp.MskqpError) as raised:
        mskqp.write_report(result, tmp_path / "out")
    message = str(raised.value)
    key = f"{section}.{name}".translate({ord(c): repr(c)[1:-1] for c in name
                                         if not c.isprintable()})
    assert f": {key}: " in message and "use '_' or '-' instead" in message, message
    assert len(message.splitlines()) == 1 and not (tmp_path / "out").exists()


@pytest.mark.parametrize("amplitude", [1000.0, 1e154])
def test_a_motion_turning_more_than_half_a_turn_a_frame_reads_back(tmp_path, capsys, amplitude):
    # the report's own coordinates file is not a recording to unwrap: mskqp plot reads it
    code, err, path = run_model(tmp_path, edited(FAST, ("amplitude_deg = -30.0",
                                                        f"amplitude_deg = {amplitude!r}")), capsys)
    assert code in (0, 1), err
    from mskqp.report.reader import read_case

    series = read_case(tmp_path / "out" / "case1")
    law = mskqp.load_case(path).law(0)
    expected = law.angles(series.t)[0]
    assert np.allclose(series.coordinates["theta_J1"], expected, rtol=1e-14, atol=0.0)
    assert np.abs(np.diff(expected)).max() > np.pi  # more than 180° between two frames


@pytest.mark.parametrize("t_start, t_end, rate, steps", [
    (0.0, 2.0, 0.4, 0.8), (0.0, 2.0, 0.3, 0.6), (0.0, 1.05, 60.0, 63.0),
    (0.0, 1.01, 60.0, 60.6), (0.25, 1.0, 3.0, 2.25), (-1.0, 1.0, 0.75, 1.5),
])
def test_a_rate_that_does_not_divide_the_window_is_refused(tmp_path, capsys, t_start, t_end,
                                                           rate, steps):
    text = edited(FAST, ("t_start = 0.0", f"t_start = {t_start!r}"),
                  ("t_end = 2.0", f"t_end = {t_end!r}"), ("rate = 10.0", f"rate = {rate!r}"))
    if abs(steps - round(steps)) < 1e-9:  # whole: accepted, t_end the last frame
        path = tmp_path / "ok.toml"
        path.write_text(text)
        times = mskqp.load_case(path).motion.times
        assert len(times) == round(steps) + 1 and times[-1] == pytest.approx(t_end, abs=1e-12)
        return
    err = refused(tmp_path, text, capsys, "analysis.rate")
    n = max(round(steps), 1)
    assert f"does not divide the {t_end - t_start:g} s window into whole steps " \
           f"((t_end - t_start)·rate = {steps:.6g})" in err, err
    assert f"use rate = {n / (t_end - t_start):.10g} Hz" in err
    # the suggested t_end is whole steps of the rate away: a grid the loader takes
    suggested = float(re.search(r"t_end = ([0-9.e+-]+) s", err).group(1))
    assert abs((suggested - t_start) * rate - n) < 1e-6


@pytest.mark.parametrize("t_start, t_end, rate", [
    (0.0, 2.0, 0.4), (0.1, 0.3, 100.0), (0.0, 0.7, 30.0),
    (-3.0, 2.0, 7.3), (0.0, 1.0, 1e6), (1e5, 1e5 + 0.2, 100.0),
])
def test_the_grid_never_passes_t_end_and_reaches_it_when_it_can(t_start, t_end, rate):
    from mskqp.model.schema import Analysis

    times = Analysis(t_start, t_end, rate).times
    step = 1.0 / rate
    assert times[0] == t_start
    assert times[-1] <= t_end + 1e-6 * step  # no frame past t_end (beyond rounding)
    assert times[-1] + step > t_end + 1e-6 * step  # and no whole step left before it
    assert np.allclose(np.diff(times), step, rtol=1e-6, atol=0.0)


@pytest.mark.parametrize("t_start, rate, key", [
    (1e15, 100.0, "analysis.t_end"), (-1e15, 100.0, "analysis.t_start"),
    (1e7, 100.0, "analysis.t_end"), (1e4, 1e5, "analysis.t_end"),
])
def test_frames_the_time_stamps_cannot_tell_apart_are_refused(tmp_path, capsys, t_start, rate,
                                                              key):
    text = edited(FAST, ("t_start = 0.0", f"t_start = {t_start!r}"),
                  ("t_end = 2.0", f"t_end = {t_start + 20 / rate!r}"),
                  ("rate = 10.0", f"rate = {rate!r}"))
    err = refused(tmp_path, text, capsys, key)
    assert f"frames {1 / rate:g} s apart are too close to be told apart" in err, err


def test_time_stamps_far_from_zero_but_resolved_are_distinct_and_even(tmp_path, capsys):
    t0 = 1e5
    text = edited(FAST, ("t_start = 0.0", f"t_start = {t0!r}"),
                  ("t_end = 2.0", f"t_end = {t0 + 0.2!r}"), ("rate = 10.0", "rate = 100.0"))
    code, _, _ = run_model(tmp_path, text, capsys)
    assert code == 0
    from mskqp.report.reader import read_mtu_file

    t = read_mtu_file(tmp_path / "out" / "case1" / "F.txt")[2][:, 0]
    assert len(t) == 21 and len(set(t)) == 21
    assert abs((t - t0) - 0.01 * np.arange(21)).max() < 1e-6  # printed to 1e-4 of a step


# -- D. exit code 2, but not one located line ---------------------------------------------
J1_AXIS = "axis1 = [0.0, 1.0, 0.0]"


@pytest.mark.parametrize("axis", ["[0.0, 1e200, 0.0]", "[0.0, 1.7e308, 0.0]",
                                  "[0.0, 1e-200, 0.0]", "[0.0, 5e-324, 0.0]", "[0, 3, 0]"])
def test_an_axis_of_any_length_is_its_direction(tmp_path, capsys, axis):
    code, _, path = run_model(tmp_path, edited(FAST, (J1_AXIS, f"axis1 = {axis}")), capsys)
    assert code == 0
    assert mskqp.load_case(path).model.joints[1].axis1 == (0.0, 1.0, 0.0)


@pytest.mark.parametrize("value, expected", [
    ("[1e200, 1e200, 0.0]", (2 ** -0.5, 2 ** -0.5, 0.0)),
    ("[-1e-300, 0.0, 1e-300]", (-(2 ** -0.5), 0.0, 2 ** -0.5)),
    ("[3e154, 4e154, 0.0]", (0.6, 0.8, 0.0)),  # the squares alone overflow
])
def test_huge_and_tiny_vectors_normalise_to_unit_length(tmp_path, value, expected):
    path = tmp_path / "m.toml"
    path.write_text(edited(FAST, ("orientation = [1.0, 0.0, 0.0, 0.0]",
                                  f"orientation = [{value[1:-1]}, 0.0]")))
    got = mskqp.load_case(path).model.bodies[0].orientation
    assert np.allclose(got, (*expected, 0.0), rtol=0, atol=2e-16)
    assert abs(np.linalg.norm(got) - 1.0) <= 2.3e-16


def test_a_fixed_joint_rotation_of_huge_length_is_its_rotation(tmp_path):
    path = tmp_path / "m.toml"
    path.write_text(edited(FAST, ("point2 = [0.0, 0.0, 0.5]\n",
                                  "point2 = [0.0, 0.0, 0.5]\nrotation = [1e300, 0, 0, 0]\n")))
    assert mskqp.load_case(path).model.joints[0].rotation == (1.0, 0.0, 0.0, 0.0)


@pytest.mark.parametrize("axis", ["[0.0, 0.0, 0.0]", "[0, 0, 0]", "[-0.0, 0.0, 0.0]"])
def test_the_zero_vector_is_still_no_direction(tmp_path, capsys, axis):
    err = refused(tmp_path, edited(FAST, (J1_AXIS, f"axis1 = {axis}")), capsys, "joints.J1.axis1")
    assert err.endswith("must not be the zero vector")


@pytest.mark.parametrize("old, new, key, size", [
    ("point1 = [0.0, 0.0, -0.5]", "point1 = [0.0, 0.0, 1e308]", "joints.J1.point1", "1e+308"),
    ("point2 = [0.0, 0.0, 0.5]\naxis1", "point2 = [0.0, -1e200, 0.5]\naxis1", "joints.J1.point2",
     "1e+200"),
    ("position = [0.0, 0.0, -1.5]", "position = [0.0, 0.0, -1e5]", "bodies.body2.position",
     "100000"),
    ("local = [0.075, 0.0, 0.500]", "local = [1e10, 0.0, 0.500]", "mtus.F.points[0].local",
     "1e+10"),
    ("length = 1.0", "length = 2e3", "bodies.body1.length", "2000"),
    ("radius = 0.025", "radius = 1e300", "bodies.body1.radius", "1e+300"),
])
def test_lengths_beyond_what_float64_resolves_name_their_key(tmp_path, capsys, old, new, key,
                                                             size):
    err = refused(tmp_path, edited(FAST, (old, new)), capsys, key)
    assert f"{size} m is out of range: mskqp solves positions to 1e-12 m" in err, err
    assert "Jacobian" not in err and "dead point" not in err


def test_a_force_point_beyond_the_range_names_its_key(tmp_path, capsys):
    force = '[[forces]]\nname = "load"\nbody = "body2"\npoint = [0.0, 0.0, -5e3]\n' \
            'vector = [0.0, 0.0, -1.0]\n\n[[mtus]]'
    err = refused(tmp_path, edited(FAST, ("[[mtus]]", force)), capsys, "forces.load.point")
    assert "5000 m is out of range" in err


def test_a_model_a_hundred_times_larger_runs(tmp_path, capsys):
    # lengths within the range: case 1 at 100 times its size, every frame certified
    doc = tomllib.loads(edited(FAST))
    for b in doc["bodies"]:
        b["position"] = [100 * x for x in b["position"]]
        b["length"], b["radius"] = 100 * b["length"], 100 * b["radius"]
        b["inertia"] = [1e4 * x for x in b["inertia"]]
    for j in doc["joints"]:
        j["point1"], j["point2"] = ([100 * x for x in j[k]] for k in ("point1", "point2"))
    for m in doc["mtus"]:
        m["l_ref"] *= 100
        m["F0"] *= 100
        for pt in m["points"]:
            pt["local"] = [100 * x for x in pt["local"]]
    from mskqp.io.toml import toml_text

    code, err, _ = run_model(tmp_path, toml_text(doc), capsys)
    assert code == 0, err


def test_an_ungrounded_body_is_named(tmp_path, capsys):
    loose = '[[bodies]]\nname = "loose"\nmass = 1.0\ninertia = [0.1, 0.1, 0.1]\n\n[[joints]]'
    err = refused(tmp_path, edited(FAST, ("[[joints]]", loose)), capsys, "")
    assert err.endswith("the model has 6 degree(s) of freedom without a driver: 36 "
                        "coordinates, 30 constraints; no joint connects body 'loose' to the "
                        "ground, directly or through other bodies: join it with a joint"), err


def test_two_bodies_joined_to_each_other_but_not_to_the_ground_are_both_named(tmp_path, capsys):
    pair = ('[[bodies]]\nname = "a"\nmass = 1.0\ninertia = [0.1, 0.1, 0.1]\n\n'
            '[[bodies]]\nname = "b"\nmass = 1.0\ninertia = [0.1, 0.1, 0.1]\n\n'
            '[[joints]]\nname = "ab"\ntype = "fixed"\nbody1 = "a"\nbody2 = "b"\n\n[[joints]]')
    err = refused(tmp_path, edited(FAST, ("[[joints]]", pair)), capsys, "")
    assert "6 degree(s) of freedom without a driver" in err
    assert "no joint connects bodies 'a', 'b' to the ground" in err, err


def test_an_undriven_joint_coordinate_is_named(tmp_path, capsys):
    text = edited(FAST)
    text = text[:text.index("[[drivers]]")] + text[text.index("[[mtus]]"):]
    err = refused(tmp_path, text, capsys, "")
    assert "1 degree(s) of freedom without a driver: 24 coordinates, 23 constraints; " \
           "undriven: joint coordinate 'J1.axis1'; drive every joint angle" in err, err


@pytest.mark.parametrize("pairs, where", [
    ((('{ body = "body2", local = [0.075, 0.0, 0.400] }',
       '{ body = "body1", local = [0.075, 0.0, 0.400] }'),), "on body 'body1'"),
    ((('{ body = "body2", local = [0.075, 0.0, 0.400] }',
       '{ body = "ground", local = [0.075, 0.0, 0.400] }'),),
     "on bodies body1, ground, which fixed joints weld together"),
])
def test_an_mtu_that_spans_no_joint_that_moves_is_refused(tmp_path, capsys, pairs, where):
    text = edited(FAST, *pairs, ("l_ref = 1.100", "l_s = 0.01\nl0 = 0.05"))
    err = refused(tmp_path, text, capsys, "mtus.F")
    assert f"its path points all lie {where}: it spans no joint that moves" in err, err


def test_an_mtu_with_a_via_point_across_a_joint_spans_it(tmp_path, capsys):
    text = edited(FAST, ('{ body = "body2", local = [0.075, 0.0, 0.400] }',
                         '{ body = "body2", local = [0.075, 0.0, 0.400] },\n'
                         '  { body = "body1", local = [0.075, 0.0, 0.0] }'),
                  ("l_ref = 1.100", "l_ref = 2.0"))
    code, err, _ = run_model(tmp_path, text, capsys)
    assert code in (0, 1), err


OPTIONS = [  # (command line, what the one line says)
    (["run", "case1", "--form", "x"], "run: --form: 'x' is not one of full, reduced"),
    (["run", "case1", "--form", "ful"], "'ful' is not one of full, reduced (did you mean 'full'?)"),
    (["run", "case1", "--formulation", "lagrange"],
     "run: --formulation: 'lagrange' is not one of fcc, euler"),
    (["run", "case1", "--formulaton", "euler"],
     "run: unrecognized arguments: --formulaton euler (did you mean '--formulation'?)"),
    (["run", "case1", "--solvr=osqp"], "unrecognized argument: --solvr=osqp (did you mean "
                                       "'--solver'?)"),
    (["run", "case1", "--qiet"], "(did you mean '--quiet'?)"),
    (["run", "case1", "--fo", "full"], "run: ambiguous option: --fo could match --form, "
                                       "--formulation, --format"),
    (["run", "case1", "--format", "csv"], "run: --format: 'csv' is not one of report, tidy"),
    (["run", "case1", "--reserves"], "run: --reserves: expected one argument"),
    (["run"], "run: the following arguments are required: case"),
    (["run", "case1", "--objective"], "run: --objective: expected one argument"),
    (["run", "case1", "--curvs", "silva2003"], "(did you mean '--curves'?)"),
    (["run", "case1", "--passive", "maybe"], "run: --passive: 'maybe' is not one of on, off"),
    (["run", "case1", "--cos-alpha", "of"], "'of' is not one of on, off (did you mean 'off'?)"),
    (["run", "case1", "--motoin", "x.mot"], "(did you mean '--motion'?)"),
    (["rn", "case1"], "COMMAND: 'rn' is not one of run, batch, bench"),
    (["rn", "case1"], "(did you mean 'run'?)"),
    ([], "the following arguments are required: COMMAND"),
    (["show", "case1", "--bogus"], "show: unrecognized argument: --bogus"),
    (["bench", "report"], "bench report: the following arguments are required: dir"),
    (["bench", "scaling", "--out", "x", "--sizes", "a"], "bench scaling: unrecognized arguments: "
                                                          "--sizes a (did you mean"),
    (["run", "case1", "--out", ""], "--out is empty: give a folder"),
    (["run", "case1", "--out", "  "], "--out is empty: give a folder"),
]


@pytest.mark.parametrize("argv, expected", OPTIONS, ids=[" ".join(a) or "-" for a, _ in OPTIONS])
def test_option_errors_are_one_line(tmp_path, capsys, monkeypatch, argv, expected):
    monkeypatch.chdir(tmp_path)  # nothing may be written, here either
    assert main(argv) == 2
    captured = capsys.readouterr()
    err = captured.err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("mskqp: error: "), err
    assert "usage:" not in err and not captured.out
    assert expected in err, err
    assert list(tmp_path.iterdir()) == []


def test_option_errors_are_one_line_from_the_installed_command(tmp_path):
    done = subprocess.run([*MSKQP, "run", "case1", "--formulaton", "euler", "--out",
                           str(tmp_path / "out")], capture_output=True, text=True, timeout=300)
    assert done.returncode == 2 and done.stdout == ""
    assert done.stderr == "mskqp: error: run: unrecognized arguments: --formulaton euler (did " \
                          "you mean '--formulation'?); see 'mskqp run --help'\n"
    assert not (tmp_path / "out").exists()


def test_help_and_version_still_exit_zero(capsys):
    for argv in (["--help"], ["run", "--help"], ["--version"]):
        with pytest.raises(SystemExit) as stop:
            main(argv)
        assert stop.value.code == 0
    assert "usage: mskqp run" in capsys.readouterr().out


EXTREME = [  # (what, model edits, options, a reason every failed frame gives)
    ("F0 = 1e308", (("F0 = 100.0", "F0 = 1e308"),), (),
     "data: the frame's QP holds non-finite numbers (objective)"),
    ("g = 1e300", (("gravity = [0.0, 0.0, -9.81]", "gravity = [0.0, 0.0, -1e300]"),), (),
     "infeasible: the muscles cannot produce this frame's motion"),
    ("mass = 1e300", (('name = "body2"\nmass = 1.0', 'name = "body2"\nmass = 1e300'),), (),
     "infeasible"),
    ("reserves 1e-320", (), ("--reserves", "1e-320"), ""),
    ("reserves 1e-300", (), ("--reserves", "1e-300"), ""),
    ("reserves 1e300", (), ("--reserves", "1e300"), ""),
]


@pytest.mark.parametrize("what, pairs, options, reason", EXTREME, ids=[e[0] for e in EXTREME])
def test_extreme_but_valid_values_end_as_nan_frames_with_reasons(tmp_path, capsys, what, pairs,
                                                                 options, reason):
    code, err, _ = run_model(tmp_path, edited(FAST, *pairs), capsys, *options)
    assert code in (0, 1), err  # no RuntimeWarning: run_model checks
    folder = tmp_path / "out" / "case1"
    from mskqp.report.reader import read_mtu_file

    a = read_mtu_file(folder / "F.txt")[2][:, 1]
    rows = [ln.split("\t") for ln in (folder / "optimization.txt").read_text().splitlines()
            if not ln.startswith("#")]
    failed = [r for r in rows if r[-2] == "FAILED"]
    assert code == (1 if failed else 0)
    assert len(failed) == int(np.isnan(a).sum())  # exactly the failed frames are nan
    assert all(r[-1] != "-" and reason in r[-1] for r in failed), failed[:1]
    if reason:
        assert failed, "these values are beyond what a frame can be certified with"


def test_the_library_solves_extreme_values_without_a_warning(tmp_path):
    path = tmp_path / "big.toml"
    path.write_text(edited(FAST, ("F0 = 100.0", "F0 = 1e308")))
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a warning would raise here
        result = mskqp.solve(path)
        mskqp.write_report(result, tmp_path / "out")
    assert not result.ok and np.isnan(result.a).all()
    assert all(any(c.startswith("data: ") for c in f.checks) for f in result.failures)


# -- E. library misuse ---------------------------------------------------------------------
MISUSE = [  # (call, exception, what the message says)
    (lambda c: mskqp.solve(c, form="x"), ValueError,
     "form='x' is not a QP form; choose 'full' or 'reduced'"),
    (lambda c: mskqp.solve(c, form=None), TypeError, "form=None (NoneType): must be a str"),
    (lambda c: mskqp.solve(c, formulation="lagrange"), ValueError,
     "formulation='lagrange' is not a multibody formulation; choose 'fcc' or 'euler'"),
    (lambda c: mskqp.solve(c, lambda_star="free"), ValueError,
     "lambda_star='free' is not a λ* mode; choose 'bound' or 'fixed'"),
    (lambda c: mskqp.solve(c, solver=3), TypeError,
     "solver=3 (int): must be a solver specification 'backend[/path][:profile]' (a str) or a "
     "FrameSolver, or None for the default"),
    (lambda c: mskqp.solve(c, solver=["osqp"]), TypeError, "solver=['osqp'] (list): must be"),
    (lambda c: mskqp.solve(c, solver=""), ValueError,
     "solver='': an empty specification; give 'backend[/path][:profile]'"),
    (lambda c: mskqp.solve(c, fallback="proxqp:high"), TypeError,
     "fallback='proxqp:high': must be a list of solvers, not one string; use "
     "fallback=['proxqp:high']"),
    (lambda c: mskqp.solve(c, fallback=3), TypeError, "fallback=3 (int): must be a list"),
    (lambda c: mskqp.solve(c, fallback=["exact", 3]), TypeError, "fallback[1]=3 (int): must be"),
    (lambda c: mskqp.solve(c, reserves="1e-2"), TypeError,
     "reserves='1e-2': must be a number (the reserves' optimal force, N·m) or None"),
    (lambda c: mskqp.solve(c, reserves=True), TypeError, "reserves=True (bool): must be a number"),
    (lambda c: mskqp.solve(c, reserves=-1.0), ValueError,
     "reserves=-1.0: must be a positive finite number"),
    (lambda c: mskqp.solve(c, reserves=float("nan")), ValueError, "reserves=nan: must be a "
                                                                   "positive finite number"),
    (lambda c: mskqp.solve(c, time_limit=0), ValueError,
     "time_limit=0: must be a positive finite number (s per backend call) or None"),
    (lambda c: mskqp.solve(c, time_limit="1 s"), TypeError, "time_limit='1 s': must be a number"),
    (lambda c: mskqp.solve(c, tolerances=1e-8), TypeError,
     "tolerances=1e-08 (float): must be a mskqp.Tolerances or None"),
    (lambda c: mskqp.solve(c, polish="yes"), TypeError, "polish='yes': must be True or False"),
    (lambda c: mskqp.solve(3), TypeError,
     "name_or_path=3 (int): must be a shipped case name, a case file, an OpenSim model, a "
     "generated chain's spec or a Case (a str or a pathlib.Path)"),
    (lambda c: mskqp.solve(""), ValueError, "name_or_path='': an empty path; give a shipped"),
    (lambda c: mskqp.load_case(None), TypeError, "name_or_path=None (NoneType): must be"),
    (lambda c: mskqp.load_case(b"case1"), TypeError, "name_or_path=b'case1' (bytes): must be"),
    (lambda c: mskqp.prepare(c, form="x"), ValueError, "form='x' is not a QP form"),
    (lambda c: mskqp.prepare(c, reserves=0.0), ValueError, "reserves=0.0: must be a positive"),
    (lambda c: mskqp.prepare(c, formulation=2), TypeError, "formulation=2 (int): must be a str"),
    (lambda c: mskqp.write_report(c, "out"), TypeError,
     "result=<mskqp.Case case1 from "),
    (lambda c: mskqp.write_report(solved("case1"), ""), ValueError,
     "directory='': an empty path; give the folder to write the case's folder into"),
    (lambda c: mskqp.write_report(solved("case1"), 3), TypeError,
     "directory=3 (int): must be the folder to write the case's folder into"),
    (lambda c: mskqp.to_frame(c), TypeError, "must be a mskqp.Result (what mskqp.solve returns; "
                                             "to_frame also takes a CaseSeries)"),
    (lambda c: mskqp.to_frame("results/case1"), TypeError, "result='results/case1': must be"),
    (lambda c: mskqp.Tolerances(eom=0.0), ValueError,
     "Tolerances eom=0.0: must be a positive finite number"),
    (lambda c: mskqp.Tolerances(gap="1e-8"), TypeError, "Tolerances gap='1e-8' (str): must be"),
    (lambda c: mskqp.Tolerances.uniform(float("inf")), ValueError, "must be a positive finite"),
    # what to minimise and the muscle model
    (lambda c: mskqp.solve(c, objective=3), TypeError,
     "objective=3 (int): must be a str, one of stress, activation"),
    (lambda c: mskqp.solve(c, objective="maxmin"), ValueError,
     "objective='maxmin': unknown objective 'maxmin'; known: stress, activation"),
    (lambda c: mskqp.solve(c, objective="activation:0.5"), ValueError,
     "objective='activation:0.5': objective 'activation:0.5': the exponent P"),
    (lambda c: mskqp.solve(c, objective="stress:2"), ValueError, "takes no exponent"),
    (lambda c: mskqp.prepare(c, objective=["stress"]), TypeError, "objective=['stress'] (list)"),
    (lambda c: mskqp.solve(c, curves="hill"), ValueError,
     "curves='hill' is not a curve set; choose 'silva2003', 'degroote2016' or 'thelen2003'"),
    (lambda c: mskqp.solve(c, curves=2003), TypeError,
     "curves=2003 (int): must be a str, one of 'silva2003'"),
    (lambda c: mskqp.solve(c, passive="off"), TypeError, "passive='off': must be True or False"),
    (lambda c: mskqp.solve(c, passive=0), TypeError, "passive=0 (int): must be True or False"),
    (lambda c: mskqp.prepare(c, cos_alpha="no"), TypeError,
     "cos_alpha='no': must be True or False (or None for the model's default)"),
    (lambda c: mskqp.solve(c, reserves=0), ValueError,
     "reserves=0: must be a positive finite number (the reserves' optimal force, N·m)"),
    (lambda c: mskqp.solve(c, reserves=float("inf")), ValueError, "reserves=inf: must be a "),
    # recorded data
    (lambda c: mskqp.load_case("case1", motion=3), TypeError,
     "motion=3 (int): must be a motion file (.mot, .sto or .csv) (a str or a pathlib.Path)"),
    (lambda c: mskqp.load_case("case1", motion=""), ValueError,
     "motion='': an empty path; give a motion file"),
    (lambda c: mskqp.load_case(c, loads=1.0), TypeError,
     "loads=1.0 (float): must be an OpenSim ExternalLoads file (.xml)"),
    (lambda c: mskqp.load_case("case1", lowpass="6"), TypeError,
     "lowpass='6': must be a number (the low-pass cut-off, Hz) or None"),
    (lambda c: mskqp.load_case("case1", lowpass=-6.0), ValueError,
     "lowpass=-6.0: must be a positive finite number (the low-pass cut-off, Hz)"),
    (lambda c: mskqp.load_case("case1", start="0"), TypeError,
     "start='0': must be a number (the analysis window's start, s) or None"),
    (lambda c: mskqp.load_case(c, end=True), TypeError, "end=True (bool): must be a number"),
    (lambda c: mskqp.load_case("case1", end=float("inf")), ValueError,
     "end=inf: must be a finite number (the analysis window's end, s)"),
    (lambda c: mskqp.load_case("case1", processing="cubic"), ValueError,
     "processing='cubic' is not a processing of recorded motions; choose 'spline', 'opensim' "
     "or 'smoothing'"),
    (lambda c: mskqp.load_case("case1", angles="degrees"), ValueError,
     "angles='degrees' is not a unit of angles; choose 'deg' or 'rad'"),
    (lambda c: mskqp.load_case("case1", angles=180), TypeError, "angles=180 (int): must be a str"),
    # windows the grid cannot take (the model file's own are checked at their keys)
    (lambda c: mskqp.load_case("case1", end=1.955), mskqp.ModelError,
     "analysis window: 100 Hz does not divide the 1.955 s window into whole steps"),
    (lambda c: mskqp.load_case(c, start=1e15, end=1e15 + 2), mskqp.ModelError,
     "analysis window: at 1e+15 s, frames 0.01 s apart are too close to be told apart"),
]


@pytest.mark.parametrize("call, error, expected", MISUSE, ids=[m[2][:40] for m in MISUSE])
def test_misuse_of_the_library_names_the_argument_and_what_it_takes(tmp_path, monkeypatch,
                                                                    call, error, expected):
    monkeypatch.chdir(tmp_path)
    case = mskqp.load_case("case1")
    with pytest.raises(error) as raised:
        call(case)
    assert isinstance(raised.value, mskqp.MskqpError)  # the command line's one line, too
    assert expected in str(raised.value), str(raised.value)
    assert list(tmp_path.iterdir()) == []


def test_the_form_is_checked_before_the_solver_that_cannot_solve_it():
    with pytest.raises(ValueError, match="form='x' is not a QP form"):
        mskqp.solve("case1", solver="exact", form="x")


def test_a_fallback_iterable_is_read_once(tmp_path):
    case = mskqp.load_case("case1")
    result = mskqp.solve(case, solver="osqp:low", fallback=iter(["exact"]))
    assert result.fallback == ("exact/native:default",) and result.ok


def test_valid_arguments_of_every_kind_are_taken(tmp_path):
    from mskqp.backends import make_solver

    result = mskqp.solve(Path(mskqp.load_case("case1").model.source), solver=make_solver("exact"),
                         fallback=("proxqp:high",), tolerances=mskqp.Tolerances(eom=1e-7),
                         reserves=1, time_limit=60, polish=False)
    assert result.ok and result.tolerances.eom == 1e-7
    folder = mskqp.write_report(result, tmp_path / "out")
    assert (folder / "summary.json").is_file()
    case = mskqp.load_case("case1", start=0, end=1)  # ints are numbers
    assert case.motion.times[0] == 0.0 and case.motion.times[-1] == 1.0
    assert len(case.motion.times) == 101
    for kwargs in ({"objective": "activation:3"},
                   {"objective": "minmax"}, {"curves": "degroote2016", "passive": False,
                                             "cos_alpha": False}, {"reserves": 10.0}):
        assert mskqp.solve(case, **kwargs).ok, kwargs


# -- property tests: names, numbers and nesting drawn at random ----------------------------
from hypothesis import HealthCheck, Phase, event, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

# derandomized and without shrinking, as tests/test_properties.py: bounded CI time, and a
# failure prints its example, which reproduces it
DRAWN = settings(deadline=None, derandomize=True, database=None,
                 phases=(Phase.explicit, Phase.generate),
                 suppress_health_check=[HealthCheck.too_slow,
                                        HealthCheck.function_scoped_fixture])
# where a name goes in case 1: (section of its key, its text in the file)
SLOTS = {"mtus": '"F"', "bodies": '"body2"', "drivers": '"theta_J1"', "joints": '"J1"',
         "name": '"case1"'}
NAME_CHARS = st.characters(codec="utf-8", exclude_categories=("Cs",))  # any character
NAMES_DRAWN = st.one_of(
    st.text(NAME_CHARS, min_size=1, max_size=12),
    # plain names with one character of a kind that is often refused
    st.builds(lambda a, c, b: a + c + b, st.sampled_from(["F", "flexor", "a.b"]),
              st.sampled_from(list(" \t\n\r\x0b\x0c\x00\x1b\x7f\x85\xa0\u2028\u3000/\\*+:?\"<>|"
                                   "-_.,;[](){}#'=~é水")),
              st.sampled_from(["", "1", "medialis"])),
)


def _outcome(tmp_path: Path, text: str, capsys, *options: str) -> tuple[int, str, Path]:
    folder = Path(tempfile.mkdtemp(dir=tmp_path))
    with time_bound(120.0):  # never a hang
        return run_model(folder, text, capsys, *options)


@settings(DRAWN, max_examples=100)
@given(slot=st.sampled_from(sorted(SLOTS)), name=NAMES_DRAWN)
def test_drawn_names_are_refused_in_one_line_or_written_and_read_back(tmp_path, capsys, slot,
                                                                      name):
    text = edited(FAST).replace(SLOTS[slot], toml_string(name))
    code, err, path = _outcome(tmp_path, text, capsys)
    event(f"exit code {code}")  # the share of each (pytest --hypothesis-show-statistics)
    plain = not any(c.isspace() or not c.isprintable() or c in "\\/*+" for c in name)
    if code == 2:
        key = "name" if slot == "name" else f"{slot}.{name}"
        assert err.startswith(f"mskqp: error: {path}: ") and (
            key.translate({ord(c): repr(c)[1:-1] for c in key if not c.isprintable()}) in err
            or "malformed" in err), err
        return
    assert plain, f"{name!r} was accepted"
    assert code == 0, err
    from mskqp.io.storage import read_storage
    from mskqp.report.reader import read_case

    (folder,) = (path.parent / "out").iterdir()
    series = read_case(folder)
    assert series.case == (name if slot == "name" else "case1")
    assert series.mtu_names == [name if slot == "mtus" else "F", "E"]
    activation = read_storage(next(folder.glob("*_activation.sto")))
    assert activation.labels == series.mtu_names
    coordinates = read_storage(next(folder.glob("*.mot")), to_radians=False)
    assert coordinates.labels == [name if slot == "drivers" else "theta_J1"]


CASE1_KEYS = [  # paths into case 1's document (a tree: closed-form kinematics)
    ("gravity", 2), ("specific_tension",), ("bodies", 1, "mass"), ("bodies", 1, "inertia", 0),
    ("bodies", 0, "inertia", 2), ("bodies", 1, "position", 2), ("bodies", 1, "orientation", 1),
    ("bodies", 0, "length"), ("joints", 1, "point1", 2), ("joints", 1, "point2", 0),
    ("joints", 1, "axis1", 1), ("joints", 1, "ref1", 2), ("drivers", 0, "amplitude_deg"),
    ("drivers", 0, "period"), ("drivers", 0, "offset_deg"), ("drivers", 0, "phase_deg"),
    ("mtus", 0, "F0"), ("mtus", 0, "l_ref"), ("mtus", 0, "alpha0_deg"), ("mtus", 1, "v0"),
    ("mtus", 0, "points", 1, "local", 0), ("mtus", 1, "points", 0, "local", 2),
]
LOOP_KEYS = [  # and into a four-bar linkage's (a closed loop: Newton's position analysis)
    ("bodies", 2, "position", 0), ("bodies", 1, "mass"), ("joints", 2, "point2", 0),
    ("joints", 3, "axis2", 0), ("joints", 4, "point1", 0), ("drivers", 0, "amplitude_deg"),
    ("mtus", 0, "F0"), ("mtus", 1, "points", 1, "local", 2),
]
FOUR_BAR = (Path(__file__).parent / "models" / "four_bar.toml").read_text().replace(*FAST)
NUMBER_KEYS = [("case1", k) for k in CASE1_KEYS] + [("four_bar", k) for k in LOOP_KEYS]
NUMBERS = st.one_of(
    st.floats(allow_nan=False, allow_infinity=False),
    st.sampled_from([5e-324, -5e-324, 1e-320, 2.2e-308, 1e-300, 1e300, 1.7976931348623157e308,
                     -1.7976931348623157e308, 0.0, -0.0, 1e154, 1e-154]),
    st.integers(-(10 ** 400), 10 ** 400),
    st.integers(-(2 ** 64), 2 ** 64),
)


RUNS = [(), (), ("--formulation", "euler"), ("--reserves", "1e-2"), ("--reserves", "10"),
        ("--form", "full", "--solver", "proxqp:tight"), ("--solver", "osqp:high", "--fallback",
                                                         "clarabel:tight"),
        ("--objective", "minmax"), ("--objective", "activation:3"),
        ("--curves", "degroote2016", "--passive", "off", "--cos-alpha", "off")]


def _set(doc: dict, path: tuple, value) -> None:
    for step in path[:-1]:
        doc = doc[step]
    doc[path[-1]] = value


@settings(DRAWN, max_examples=150)
@given(where=st.sampled_from(NUMBER_KEYS), value=NUMBERS, options=st.sampled_from(RUNS))
def test_drawn_numbers_give_a_clean_error_or_a_clean_run(tmp_path, capsys, where, value,
                                                         options):
    from mskqp.io.toml import toml_text

    base, path = where
    doc = tomllib.loads(edited(FAST) if base == "case1" else FOUR_BAR)
    _set(doc, path, value)
    code, err, model = _outcome(tmp_path, toml_text(doc), capsys, *options)  # no traceback,
    # no warning
    event(f"exit code {code}")
    if code == 2:  # located at the key, or where its value made the model fail
        assert err.startswith(f"mskqp: error: {model}: "), err
        return
    assert code in (0, 1), err
    from mskqp.report.reader import read_case

    (folder,) = (model.parent / "out").iterdir()
    a = read_case(folder).values["a"]
    failed = [ln for ln in (folder / "optimization.txt").read_text().splitlines()
              if ln.split("\t")[-2:-1] == ["FAILED"]]
    assert len(failed) == int(np.isnan(a).any(axis=1).sum())  # nan exactly where it failed
    assert (code == 1) == bool(failed)
    ok = ~np.isnan(a).any(axis=1)
    assert np.all((a[ok] >= -1e-9) & (a[ok] <= 1 + 1e-9))  # certified frames hold 0 ≤ a ≤ 1


@st.composite
def nested(draw) -> str:
    """An array or inline table nested 2 to 600 levels deep, as TOML text."""
    depth = draw(st.integers(2, 600))
    kinds = draw(st.lists(st.sampled_from("[{"), min_size=depth, max_size=depth))
    leaf = draw(st.sampled_from(["1.0", '"x"', "true", "[]", "{}"]))
    opening = "".join("[" if k == "[" else "{ k = " for k in kinds)
    closing = "".join("]" if k == "[" else " }" for k in reversed(kinds))
    return opening + leaf + closing


SCALAR_LINE = re.compile(r"^(?P<key>[a-z_0-9]+) = (?!\[\n)", re.M)


@settings(DRAWN, max_examples=40)
@given(value=nested(), where=st.integers(0, 10 ** 6), new_key=st.booleans())
def test_drawn_nesting_is_one_line(tmp_path, capsys, value, where, new_key):
    text = edited(FAST)
    lines = text.split("\n")
    spots = [i for i, ln in enumerate(lines) if SCALAR_LINE.match(ln)]
    i = spots[where % len(spots)]
    key = "extra" if new_key else SCALAR_LINE.match(lines[i])["key"]
    lines[i] = f"{key} = {value}" if not new_key else f"{lines[i]}\n{key} = {value}"
    code, err, _ = _outcome(tmp_path, "\n".join(lines), capsys)
    assert code == 2, err  # nothing in a model file nests like this: one line, nothing written


# -- B. a swap never loses both reports, even when the run that settles a kill is stopped ----
@pytest.mark.skipif(sys.platform == "win32", reason="POSIX processes")
def test_an_interrupt_at_every_step_of_the_run_after_a_kill_loses_neither_report(tmp_path,
                                                                                 monkeypatch):
    # a kill between the two renames of a swap (where renameat2 is missing) leaves the
    # earlier report only set aside; the next run puts it back, then writes its own: an
    # interrupt at any step of that run leaves one whole report in place or set aside
    import shutil

    from mskqp.report.folder import recover
    from test_output_interrupts import (NEW, Steps, _interrupt, _mode, _references, hidden,
                                        small_report, snapshot)

    ref, old, new = _references(tmp_path)
    out, dead = tmp_path / "out", tmp_path / "dead"
    _mode(monkeypatch.setattr, "renames")
    for k in range(1, 200):  # the first step at which a kill leaves no report in place
        shutil.rmtree(out, ignore_errors=True)
        shutil.copytree(ref, out, symlinks=True)
        pid = os.fork()
        if pid == 0:
            try:
                Steps(k, "after", lambda: os._exit(137)).install(
                    lambda module, name, value: setattr(module, name, value))
                small_report(out, *NEW)
            finally:
                os._exit(0)
        os.waitpid(pid, 0)
        if snapshot(out / "case1") is None:
            break
    else:
        pytest.fail("no step of the swap leaves the report set aside")
    shutil.copytree(out, dead, symlinks=True)
    counter = Steps()
    with monkeypatch.context() as m:
        counter.install(m.setattr)
        small_report(out, *NEW)
    assert snapshot(out / "case1") == new and hidden(out) == []

    def whole_somewhere() -> list:
        state = snapshot(out / "case1")
        aside = [snapshot(out / h) for h in hidden(out) if ".old-" in h]
        return [s for s in [state, *aside] if s in (old, new)]

    for j in range(1, counter.n + 1):
        for when in ("before", "after"):
            shutil.rmtree(out)
            shutil.copytree(dead, out, symlinks=True)
            with monkeypatch.context() as m:
                Steps(j, when, _interrupt).install(m.setattr)
                with pytest.raises(KeyboardInterrupt):
                    small_report(out, *NEW)
            assert whole_somewhere(), (j, when)  # never both lost
            recover(out, "case1")
            assert snapshot(out / "case1") in (old, new), (j, when)
            small_report(out, *NEW)
            assert snapshot(out / "case1") == new and hidden(out) == [], (j, when)


@pytest.mark.parametrize("options, expected", [
    (("--end", "1.955"), "analysis window: 100 Hz does not divide the 1.955 s window"),
    (("--start", "0.25", "--end", "0.2575"), "does not divide the 0.0075 s window"),
    (("--start", "1e15", "--end", "1000000000000002"), "too close to be told apart"),
    (("--start=-2e9", "--end=-1999999999.99"), "too close to be told apart"),
])
def test_a_window_from_the_command_line_is_checked_as_the_model_files(tmp_path, capsys,
                                                                       options, expected):
    out = tmp_path / "out"
    assert main(["run", "case1", "--out", str(out), "-q", *options]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("mskqp: error: "), err
    assert expected in err, err
    assert not out.exists()


# -- E. drawn arguments: a Result or the argument's one-line error, never another exception --
ANY_VALUE = st.one_of(
    st.none(), st.booleans(), st.integers(-3, 3), st.integers(-(10 ** 30), 10 ** 30),
    st.floats(), st.text(max_size=8), st.binary(max_size=4), st.lists(st.text(max_size=4),
                                                                       max_size=2),
    st.sampled_from(["full", "reduced", "euler", "fixed", "exact", "osqp:high", "stress",
                     "minmax", "activation:3", "thelen2003", "deg", "spline", "case1"]),
    st.sampled_from([0.0, -1.0, 1e-320, 1e308, float("inf"), float("nan"), 10.0]),
)
SOLVE_ARGUMENTS = ("solver", "form", "formulation", "lambda_star", "tolerances", "reserves",
                   "fallback", "time_limit", "polish", "objective", "curves", "passive",
                   "cos_alpha")
PREPARE_ARGUMENTS = ("form", "formulation", "lambda_star", "reserves", "objective", "curves",
                     "passive", "cos_alpha")
CASE_ARGUMENTS = ("motion", "lowpass", "loads", "start", "end", "processing", "angles")


@settings(DRAWN, max_examples=120)
@given(function=st.sampled_from(["solve", "prepare", "load_case"]),
       arguments=st.dictionaries(st.sampled_from(SOLVE_ARGUMENTS + CASE_ARGUMENTS), ANY_VALUE,
                                 min_size=1, max_size=2))
def test_drawn_arguments_give_a_result_or_a_named_error(tmp_path_factory, function, arguments):
    folder = tmp_path_factory.mktemp("args")
    model = folder / "model.toml"
    model.write_text(edited(FAST))
    takes = {"solve": SOLVE_ARGUMENTS, "prepare": PREPARE_ARGUMENTS,
             "load_case": CASE_ARGUMENTS}[function]
    arguments = {k: v for k, v in arguments.items() if k in takes}
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        with time_bound(120.0):
            try:
                getattr(mskqp, function)(model, **arguments)
            except mskqp.MskqpError as exc:
                message = str(exc)
                assert len(message.splitlines()) == 1, message
                if isinstance(exc, (TypeError, ValueError)):  # a misused argument: named
                    assert any(message.startswith(f"{k}=") for k in arguments), message
    assert sorted(p.name for p in folder.iterdir()) == ["model.toml"]  # nothing written


def test_finite_frames_tells_overflowing_sums_from_non_finite_numbers():
    from mskqp.pipeline.certify import _finite_frames

    a = np.ones((5, 2, 3))
    a[1, 0, 0] = a[1, 1, 2] = 1e308  # finite numbers whose sum overflows
    a[2, 1, 1] = np.nan
    a[3, 0, 2] = np.inf
    a[4, 0, 0], a[4, 0, 1] = np.inf, -np.inf  # their sum is nan
    assert _finite_frames(a, np.arange(5)).tolist() == [True, True, False, False, False]
    assert _finite_frames(a, np.array([4, 1])).tolist() == [False, True]
