"""Recorded motions and loads driving mskqp's own models: tables made here from the cases'
own laws reproduce the analytic results, mskqp's coordinates file feeds straight back, a
constant load given as a table gives the constant-force result, time-varying loads agree
with OpenSim 4.6's inverse dynamics, the low-pass agrees with OpenSim's AnalyzeTool, and
every bad input ends as one line naming the file."""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest

import mskqp
from mskqp.cli import main
from mskqp.export.osim import export_loads, export_osim
from mskqp.io.external_loads import ExternalForce, read_external_loads, write_external_loads
from mskqp.io.storage import Storage, number_text, read_storage, write_storage
from mskqp.motion.laws import Constant, HalfSine, Sine
from mskqp.motion.table import TableLaw, TimeStamps
from mskqp.muscles.moment_arms import moment_arms
from support import CASES, case_text, opensim_or_skip, solved
from test_processing import opensim_states

FOUR_BAR = Path(__file__).parent / "models" / "four_bar.toml"
# the bounds for a table-driven run against the analytic one
ACTIVATION, LENGTH, POSITION = 1e-5, 1e-7, 1e-7  # -, m, m
WINDOW = (-0.5, 2.5)  # s: wider than every case's analysis window, 0-2 s
TIP_LOAD = '''point = [0.0, 0.0, -0.5]           # m, end of body 3 farthest from J2
vector = [0.0, 0.0, 20.0]          # N, global frame
'''


def smooth(law):
    """The law as a smooth motion: a half-sine is the sine inside its half period, where
    the cases are analysed; at its ends θ̇ jumps, a kink no recorded motion holds."""
    if isinstance(law, HalfSine):
        return Sine(law.amplitude, law.period, law.offset, law.phase)
    return law


def sampled(case: mskqp.Case, rate: float, window=WINDOW) -> tuple[np.ndarray, np.ndarray]:
    """Time stamps at ``rate`` over ``window`` and every driver's angle there (rad)."""
    t = window[0] + np.arange(round((window[1] - window[0]) * rate) + 1) / rate
    return t, np.column_stack([smooth(law).angles(t)[0] for law in case.motion.laws])


def write_table(path: Path, kind: str, names: list[str], t: np.ndarray,
                theta: np.ndarray) -> Path:
    """A motion table as a user has one: a CSV in degrees with an extra column, a Moco-style
    version 3 .sto in radians with state paths and speeds, or a version 1 .mot in degrees."""
    if kind == "csv":
        head = ",".join(["time", *(f"{n} [deg]" for n in names), "marker [m]"])
        rows = [",".join(number_text(v) for v in (ti, *np.degrees(row), 0.0))
                for ti, row in zip(t, theta)]
        path.write_text("\n".join([head, *rows]) + "\n")
    elif kind == "sto":
        labels = [f"/jointset/J/{n}/{what}" for n in names for what in ("value", "speed")]
        rows = ["\t".join(number_text(v) for v in (ti, *np.repeat(row, 2)))
                for ti, row in zip(t, theta)]
        head = "inDegrees=no\nDataType=double\nversion=3\nOpenSimVersion=4.6\nendheader"
        path.write_text("\n".join([head, "\t".join(["time", *labels]), *rows]) + "\n")
    else:
        write_storage(path, Storage("recorded", names, t, np.degrees(theta), in_degrees=True))
    return path


def assert_reproduces(result: mskqp.Result, reference: mskqp.Result) -> None:
    assert result.ok and np.array_equal(result.t, reference.t)
    assert np.abs(result.a - reference.a).max() <= ACTIVATION
    assert np.abs(result.muscles.l_mt - reference.muscles.l_mt).max() <= LENGTH
    assert np.abs(result.com[0] - reference.com[0]).max() <= POSITION


@pytest.mark.parametrize("rate, kind", [(100, "csv"), (150, "sto"), (250, "mot")])
@pytest.mark.parametrize("name", CASES)
def test_tables_of_the_cases_own_laws_reproduce_the_analytic_results(name, rate, kind,
                                                                     tmp_path):
    # the tables sample the laws themselves (not mskqp's output), off the analysis grid
    # at 150 Hz, over a window wider than the analysis; tree kinematics stay closed-form
    case = mskqp.load_case(name)
    names = [d.name for d in case.model.drivers]
    path = write_table(tmp_path / f"{name}.{kind}", kind, names, *sampled(case, rate))
    recorded = mskqp.load_case(name, motion=path)
    assert all(isinstance(law, TableLaw) for law in recorded.motion.laws)
    assert recorded.motion.analysis == case.motion.analysis  # the model's [analysis] grid
    ignored = {"csv": ("marker",), "sto": tuple(f"/jointset/J/{n}/speed" for n in names),
               "mot": ()}[kind]
    assert recorded.motion.recording.ignored == ignored
    result = mskqp.solve(recorded)
    assert result.problem.motion.newton_iterations.max() == 0
    assert_reproduces(result, solved(name))


def test_a_closed_loop_follows_its_table_by_newton_raphson(tmp_path):
    case = mskqp.load_case(FOUR_BAR)
    path = write_table(tmp_path / "crank.mot", "mot", ["crank_angle"], *sampled(case, 100))
    # the model file states t_end and rate only: the start would be the motion's, -0.5 s
    result = mskqp.solve(mskqp.load_case(FOUR_BAR, motion=path, start=0.0))
    assert result.problem.motion.bodies is None  # no tree: Newton-Raphson solves the frames
    assert result.problem.motion.newton_iterations.max() > 0
    assert_reproduces(result, mskqp.solve(FOUR_BAR))


def test_drivers_without_a_column_keep_their_law(tmp_path):
    case = mskqp.load_case("case4")
    t, theta = sampled(case, 200)
    path = write_table(tmp_path / "sagittal.mot", "mot", ["theta_J1"], t, theta[:, 1:])
    recorded = mskqp.load_case("case4", motion=path)
    assert recorded.motion.laws[0] == Constant(0.0)
    assert isinstance(recorded.motion.laws[1], TableLaw)
    assert recorded.motion.recording.drivers == ("theta_J1",)
    assert_reproduces(mskqp.solve(recorded), solved("case4"))


def test_equal_tables_make_equal_cases(tmp_path):
    # content-hashed laws: loading the same file twice gives equal cases, so the caches
    # keyed on a case (formulation, tree, evaluated laws) serve both
    case = mskqp.load_case("case1")
    path = write_table(tmp_path / "m.mot", "mot", ["theta_J1"], *sampled(case, 100))
    first, second = (mskqp.load_case("case1", motion=path) for _ in range(2))
    assert first == second and hash(first) == hash(second) and first is not second
    assert first != case


def test_round_trip_through_the_coordinates_file(tmp_path):
    # mskqp run caseN writes caseN_coordinates.mot: the angles on the analysis grid only,
    # in degrees; run again with --motion that file. Inside the data the quintic spline
    # through the grid reproduces the sine to its h⁶ interpolation error; its not-a-knot
    # ends lose about two orders of magnitude at the first and last frames, still far
    # inside the bounds (measured: activations within 1.1e-8, lengths and positions to
    # rounding, since the spline passes through the samples)
    assert main(["run", "all", "--quiet", "--out", str(tmp_path / "analytic")]) == 0
    for name in CASES:
        mot = tmp_path / "analytic" / name / f"{name}_coordinates.mot"
        again = tmp_path / "again"
        assert main(["run", name, "--quiet", "--motion", str(mot), "--out", str(again)]) == 0
        result = mskqp.solve(mskqp.load_case(name, motion=mot))
        assert_reproduces(result, solved(name))
        assert np.abs(result.a - solved(name).a).max() <= 1e-7  # the figure the docs state
        # the second run's coordinates file holds the coordinates it used: the same angles
        first, second = (read_storage(f / name / f"{name}_coordinates.mot")
                         for f in (tmp_path / "analytic", again))
        assert np.abs(first.data - second.data).max() <= 1e-13


def case5_with_table_force(folder: Path) -> Path:
    """Case 5 with its 20 N tip load read from a table: constant columns, force in the
    ground, point in body 3."""
    t = np.arange(0, 211) / 100 - 0.05
    rows = ["time,tip_Fx [N],tip_Fy [N],tip_Fz [N],tip_px [m],tip_py [m],tip_pz [m]"]
    rows += [f"{number_text(x)},0,0,20,0,0,-0.5" for x in t]
    (folder / "tip.csv").write_text("\n".join(rows) + "\n")
    text = case_text("case5").replace(TIP_LOAD, 'file = "tip.csv"\nforce_identifier = '
                                      '"tip_F"\npoint_identifier = "tip_p"\n'
                                      'point_expressed_in = "body3"\n')
    path = folder / "case5_table.toml"
    path.write_text(text.replace('name = "case5"', 'name = "case5_table"', 1))
    return path


@pytest.mark.parametrize("formulation", ["fcc", "euler"])
def test_a_constant_force_given_as_a_table_gives_the_constant_force_result(formulation,
                                                                           tmp_path):
    reference = solved("case5", formulation=formulation)
    from_table = mskqp.load_case(case5_with_table_force(tmp_path))
    assert not from_table.model.forces and len(from_table.motion.loads) == 1
    # the same load as an OpenSim ExternalLoads file, on case 5 without its own force
    xml, _ = write_external_loads(tmp_path / "tip.xml", np.array([0.0, 2.0]), [
        ExternalForce.tabulated("tip", "body3", force=np.array([[0, 0, 20.0]] * 2),
                                point=np.array([[0, 0, -0.5]] * 2), point_frame="body3")])
    bare = tmp_path / "case5_bare.toml"
    bare.write_text(re.sub(r"\[\[forces\]\].*?\n\n", "", case_text("case5"), flags=re.S))
    from_xml = mskqp.load_case(bare, loads=xml)
    assert not from_xml.model.forces and from_xml.motion.loads[0].loads_file == xml
    for case in (from_table, from_xml):
        result = mskqp.solve(case, formulation=formulation)
        assert result.ok
        assert np.abs(result.a - reference.a).max() <= 1e-9
        assert np.abs(result.F_mt - reference.F_mt).max() <= 1e-9 * 100  # N: a·F0, F0 ≤ 100 N


def moving_loads(folder: Path) -> Path:
    """Time-varying loads on body 2 (cases 1 to 4): a force expressed in body 2 at a point
    fixed in the ground (so it moves over the body), a torque expressed in body 2, and a
    force in the ground at a point fixed in body 1 (not the body it pushes); 250 Hz."""
    t = np.arange(-25, 526) / 250
    w = 2 * math.pi * t
    push = np.column_stack([1.5 * np.sin(w), 0.2 * np.cos(w), 2.0 + np.cos(0.5 * w)])
    ground_point = np.column_stack([0.1 * np.cos(w), 0.02 * t, -1.6 + 0.1 * np.sin(w)])
    torque = np.column_stack([0.05 * t, 0.4 * np.sin(0.5 * w), 0.0 * t])
    pull = np.column_stack([0.5 + 0 * t, 0.0 * t, -1.0 + 0.3 * np.sin(w)])
    body1_point = np.column_stack([0.02 + 0 * t, 0.01 * np.sin(w), -0.45 + 0 * t])
    xml, _ = write_external_loads(folder / "loads.xml", t, [
        ExternalForce.tabulated("push", "body2", force=push, point=ground_point,
                                force_frame="body2", point_frame="ground"),
        ExternalForce.tabulated("twist", "body2", torque=torque, force_frame="body2"),
        ExternalForce.tabulated("pull", "body2", force=pull, point=body1_point,
                                point_frame="body1")])
    return xml


@pytest.mark.parametrize("name", ["case1", "case4"])
def test_recorded_loads_agree_with_opensim_inverse_dynamics(name, tmp_path):
    # OpenSim 4.6 applies the exported ExternalLoads to the exported model; with muscles
    # off, the coordinate forces its inverse dynamics needs must be the moments of the
    # muscle forces mskqp found with the loads (certified to 1e-8 N·m), in both
    # formulations. The loads' own samples go to OpenSim, which splines them as mskqp does.
    # Case 4's universal joint makes the frames of forces and torques matter to the muscles
    # (in case 1 only components along the hinge, the same in every frame, reach them).
    opensim_or_skip()
    from mskqp.osim import OsimModel

    case = mskqp.load_case(name, loads=moving_loads(tmp_path))
    exported = export_loads(case, tmp_path / "exported_loads.xml")
    assert read_external_loads(exported[0]).time.shape == (551,)
    engine = OsimModel(export_osim(case, tmp_path / f"{name}.osim"), loads=exported[0])
    names = [d.name for d in case.model.drivers]
    for formulation in ("fcc", "euler"):
        result = mskqp.solve(case, formulation=formulation)
        assert result.ok
        so = result.problem
        labels, arms = moment_arms(so.formulation, so.motion, so.paths.L)
        levels = [np.column_stack(x) for x in zip(*(law.angles(result.t)
                                                    for law in case.motion.laws))]
        needed = engine.frames(result.t, names, *levels)
        assert list(needed.coordinates) == labels == names
        muscle_moments = np.einsum("fid,fi->fd", arms, result.F_mt)
        assert np.abs(needed.tau - muscle_moments).max() <= 1e-8
    # the loads matter: without them the forces differ by far more than the agreement
    assert np.abs(solved(name).F_mt - result.F_mt).max() > 0.1


def test_lowpass_of_a_case_agrees_with_opensims_analyze_tool(tmp_path):
    # case 1's motion with white noise of 0.05°, low-passed at 6 Hz by mskqp and by OpenSim
    # 4.6's AnalyzeTool on the exported model: the coordinates OpenSim analyses, at its frames
    osim = opensim_or_skip()
    case = mskqp.load_case("case1")
    t, theta = sampled(case, 100)
    noise = math.radians(0.05) * np.random.default_rng(12).standard_normal(theta.shape)
    path = write_table(tmp_path / "noisy.mot", "mot", ["theta_J1"], t, theta + noise)
    recorded = mskqp.load_case("case1", motion=path, lowpass=6.0)
    assert "Butterworth low-pass 6 Hz" in recorded.motion.recording.processing
    states = read_storage(opensim_states(osim, export_osim(case, tmp_path / "case1.osim"),
                                         path, 6.0, tmp_path))
    inside = (states.time >= 0.0) & (states.time <= 2.0)
    theirs = states.data[inside][:, states.value_columns()["theta_J1"]]
    ours = recorded.law(0).angles(states.time[inside])[0]
    assert np.abs(ours - theirs).max() <= 1e-6


def test_report_names_the_recorded_data(tmp_path, capsys):
    case = mskqp.load_case("case1")
    t, theta = sampled(case, 100)
    path = write_table(tmp_path / "m.csv", "csv", ["theta_J1"], t, theta)
    xml = moving_loads(tmp_path)
    out = tmp_path / "out"
    assert main(["run", "case1", "--motion", str(path), "--loads", str(xml), "--start", "0.5",
                 "--end", "1.5", "--out", str(out)]) == 0
    err = capsys.readouterr().err.splitlines()
    assert err == [f"mskqp: {path}: 1 column(s) drive no driver and are ignored: marker (speeds "
                   "are the derivative of the angles' spline)"]
    header = [ln for ln in (out / "case1" / "F.txt").read_text().splitlines()
              if ln.startswith("#")]
    assert f"# motion: {path}, 301 rows, t = -0.5 to 2.5 s; drives theta_J1; processing: " \
           "quintic interpolating splines (not-a-knot ends) through the 301 samples" in header
    assert "# analysis grid: 101 frames, t = 0.5 to 1.5 s" in header
    assert any(ln.startswith(f"# load push on body2: {xml} (data {xml.with_suffix('.mot')}), "
                             "551 rows, t = -0.1 to 2.1 s; force in body2, point in ground")
               for ln in header)
    summary = (out / "case1" / "summary.json").read_text()
    assert '"ignored_columns": [\n      "marker"\n    ]' in summary
    # the coordinates file holds the processed angles the analysis used
    mot = read_storage(out / "case1" / "case1_coordinates.mot")
    used = mskqp.load_case("case1", motion=path).law(0).angles(mot.time)[0]
    assert np.array_equal(mot.time, 0.5 + np.arange(101) / 100)
    assert np.abs(mot.data[:, 0] - used).max() <= 1e-15


def test_model_file_motion_table_and_the_grid_it_implies(tmp_path):
    case = mskqp.load_case("case1")
    stamps = 0.1 + 0.012 * np.arange(151)  # 0.1-1.9 s, jittered inside
    stamps[1:-1] += np.random.default_rng(1).uniform(-0.003, 0.003, 149)
    angles = smooth(case.law(0)).angles(stamps)[0][:, None]
    write_table(tmp_path / "walk.mot", "mot", ["theta_J1"], stamps, angles)
    text = case_text("case1")
    no_analysis = re.sub(r"\[analysis\].*?\n\n", '[motion]\nfile = "walk.mot"\n\n', text,
                         flags=re.S)
    model = tmp_path / "walk.toml"
    model.write_text(no_analysis)
    # no [analysis]: the motion's own time stamps, over all its data
    recorded = mskqp.load_case(model)
    assert isinstance(recorded.motion.analysis, TimeStamps)
    assert np.array_equal(recorded.motion.times, stamps)
    # --start/--end: the stamps inside the window
    narrowed = mskqp.load_case(model, start=0.5, end=1.0)
    assert np.array_equal(narrowed.motion.times, stamps[(stamps >= 0.5) & (stamps <= 1.0)])
    # a window without a rate keeps the stamps; with a rate, the model's grid
    model.write_text(no_analysis.replace("[motion]", "[analysis]\nt_start = 0.25\n\n[motion]"))
    assert mskqp.load_case(model).motion.times[0] == stamps[stamps >= 0.25][0]
    model.write_text(no_analysis.replace("[motion]", "[analysis]\nrate = 50.0\n\n[motion]"))
    graded = mskqp.load_case(model)
    assert np.allclose(graded.motion.times, stamps[0] + np.arange(91) / 50.0, atol=1e-12, rtol=0)
    # the analytic case with --start/--end keeps its rate over the new window
    window = mskqp.load_case("case1", start=0.5, end=1.0).motion.analysis
    assert (window.t_start, window.t_end, window.rate, window.times.size) == (0.5, 1.0, 100.0, 51)
    # a motion given to load_case replaces the file's; the file's lowpass still applies
    model.write_text(no_analysis.replace('file = "walk.mot"', 'file = "walk.mot"\nlowpass = 8.0'))
    other = write_table(tmp_path / "other.mot", "mot", ["theta_J1"], *sampled(case, 100))
    replaced = mskqp.load_case(model, motion=other)
    assert replaced.motion.recording.source == other
    assert "low-pass 8 Hz" in replaced.motion.recording.processing
    assert main(["show", str(model)]) == 0


def test_export_writes_the_external_loads(tmp_path, capsys):
    model = case5_with_table_force(tmp_path)
    assert main(["export-osim", str(model), "--out", str(tmp_path / "c5.osim")]) == 0
    assert f"wrote {tmp_path / 'c5_loads.xml'} and {tmp_path / 'c5_loads.mot'}" in \
        capsys.readouterr().out
    loads = read_external_loads(tmp_path / "c5_loads.xml")
    (force,) = loads.forces
    assert (force.applied_to_body, force.force_expressed_in_body,
            force.point_expressed_in_body) == ("body3", "ground", "body3")
    assert np.array_equal(force.force, np.tile([0.0, 0.0, 20.0], (211, 1)))
    assert np.array_equal(force.point, np.tile([0.0, 0.0, -0.5], (211, 1)))
    opensim_or_skip()
    from mskqp.osim import OsimModel

    assert OsimModel(tmp_path / "c5.osim", loads=tmp_path / "c5_loads.xml").name == "case5_table"


# -- bad input: one line naming the file, exit code 2, nothing written ------------------------

def _csv(path: Path, header: str, rows: list[str]) -> Path:
    path.write_text("\n".join([header, *rows]) + "\n")
    return path


def _sine_rows(n: int = 21, step: float = 0.1) -> list[str]:
    """Rows of time (s) and 30°·sin(t) (degrees)."""
    return [f"{k * step!r},{30 * math.sin(k * step)!r}" for k in range(n)]


def _bad_inputs(folder: Path) -> list[tuple[str, list[str], Path, str]]:
    """(label, extra arguments of ``mskqp run case1``, the file the message names, what it
    says)."""
    good = _csv(folder / "good.csv", "time,theta_J1 [deg]", _sine_rows())
    faults = []

    def add(label, rows, what, header="time,theta_J1 [deg]", extra=(), suffix=".csv"):
        path = _csv(folder / f"{label.replace(' ', '_')}{suffix}", header, rows)
        faults.append((label, ["--motion", str(path), *extra], path, what))

    add("blank column", [f"{k / 10!r}," for k in range(21)],
        "column 'theta_J1': every value is blank")
    add("nan value", _sine_rows()[:5] + ["0.5,nan"] + _sine_rows()[6:],
        "data row 6 (t = 0.5 s), column 'theta_J1': the value is nan")
    add("time not increasing", _sine_rows()[:4] + ["0.2,1.0"] + _sine_rows()[5:],
        "data row 5 (t = 0.2 s): time does not increase")
    add("duplicate columns", [r + ",1.0" for r in _sine_rows()],
        "column labels: the column label 'theta_J1' appears twice",
        header="time,theta_J1 [deg],theta_J1 [deg]")
    add("window outside the data", _sine_rows(11),
        "analysis window: 0–2 s reaches outside the motion's data, 0–1 s")
    add("units not stated", _sine_rows(), "column 'theta_J1': degrees or radians not stated",
        header="time,theta_J1")
    add("cut-off above nyquist", _sine_rows(), "lowpass: the cut-off 6 Hz is at or above the "
        "Nyquist frequency 5 Hz", extra=["--lowpass", "6"])
    add("too few rows", _sine_rows(5, step=0.5),
        "rows: 5 data rows, but the quintic spline needs at least 6")
    add("wrapped angle", _sine_rows()[:7] + [f"{k / 10!r},{170 + 10 * k}" for k in range(7, 21)],
        "data row 8 (t = 0.7 s), column 'theta_J1': the angle jumps by")
    add("no driver column", _sine_rows(), "columns: no column names a driver of the model",
        header="time,phi [deg]")
    add("column not an angle", _sine_rows(), "column 'theta_J1': drives an angle but is in 'm'",
        header="time,theta_J1 [m]")
    # loads: a body the model lacks, a frame it lacks, a window outside the loads' data
    t = np.array([0.0, 2.0])
    for label, body, frame, times, what in (
            ("unknown body", "body9", "ground", t, "load 'f': applied_to_body: 'body9' is not "
             "a body of model case1 (bodies: body1, body2)"),
            ("unknown frame", "body2", "shank", t, "load 'f': force_expressed_in_body: 'shank' "
             "is not a body of model case1"),
            ("loads too short", "body2", "ground", t / 2, "load 'f': the analysis window 0–2 s "
             "reaches outside its data, 0–1 s")):
        xml, _ = write_external_loads(folder / f"{label.replace(' ', '_')}.xml", times, [
            ExternalForce.tabulated("f", body, force=np.ones((2, 3)), force_frame=frame)])
        faults.append((label, ["--loads", str(xml)], xml, what))
    faults.append(("lowpass without a motion", ["--lowpass", "6"], Path(mskqp.load_case(
        "case1").model.source), "lowpass: applies to a recorded motion, and none is given"))
    faults.append(("end before start", ["--motion", str(good), "--start", "1", "--end", "0.5"],
                   Path(mskqp.load_case("case1").model.source),
                   "analysis window: ends at 0.5 s, not after its start at 1 s"))
    return faults


def test_every_bad_recorded_input_is_one_line_and_writes_nothing(tmp_path, capsys):
    for label, extra, named, what in _bad_inputs(tmp_path):
        out = tmp_path / f"out-{label.replace(' ', '_')}"
        code = main(["run", "case1", "--out", str(out), *extra])
        err = capsys.readouterr().err
        assert code == 2, label
        assert err.count("\n") == 1 and "Traceback" not in err, (label, err)
        assert err.startswith(f"mskqp: error: {named}: {what}"), (label, err)
        assert not out.exists(), label


def test_bad_motion_and_force_tables_in_a_model_file(tmp_path, capsys):
    write_table(tmp_path / "m.mot", "mot", ["theta_J1", "theta_J2"],
                *sampled(mskqp.load_case("case5"), 100))
    (tmp_path / "tip.csv").write_text("time,F_x,F_y,F_z\n0,0,0,20\n2,0,0,20\n")
    motion = "[motion]\nfile = {}\n\n[[bodies]]"
    table = 'file = "tip.csv"\n'
    faults = [  # (what the model file has instead, what the message says)
        (("[[bodies]]", motion.format('"missing.mot"')), "motion.file: 'missing.mot' not found"),
        (("[[bodies]]", motion.format('"m.mot"\nlowpass = -2.0')),
         "motion.lowpass: the cut-off must be a frequency above 0 Hz"),
        (("[[bodies]]", motion.format('"m.mot"\nprocessing = "cubic"')),
         "motion.processing: unknown processing 'cubic'"),
        (("[[bodies]]", motion.format('"m.mot"\nangle = "deg"')), "motion.angle: unknown key"),
        ((TIP_LOAD, table + 'point_identifier = "F"\n'),
         "forces.tip_load.force_identifier: give force_identifier, torque_identifier"),
        ((TIP_LOAD, table + 'torque_identifier = "F"\npoint_identifier = "F"\n'),
         "forces.tip_load.point_identifier: a point is given for no force"),
        ((TIP_LOAD, table + 'force_identifier = "G"\n'),
         "load 'tip_load': force_identifier 'G': 0 columns of tip.csv start with it"),
        ((TIP_LOAD, table + 'force_identifier = "F"\nforce_expressed_in = "body9"\n'),
         "forces.tip_load.force_expressed_in: no body named 'body9'"),
        ((TIP_LOAD, 'file = "none.csv"\nforce_identifier = "F"\n'),
         "forces.tip_load.file: 'none.csv' not found"),
    ]
    for k, ((old, new), what) in enumerate(faults):
        model = tmp_path / f"bad{k}.toml"
        model.write_text(case_text("case5").replace(old, new, 1))
        out = tmp_path / f"out{k}"
        assert main(["run", str(model), "--out", str(out)]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and what in err, err
        assert not out.exists()
