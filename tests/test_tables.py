"""Recorded tables: OpenSim storage files of version 1 (OpenSim's tools, mskqp) and 3
(OpenSim 4's STOFileAdapter, Moco), CSV with stated units; the columns matched to
coordinates, converted to radians where rotational, and every bad input one clear line."""

from __future__ import annotations

import math
import shutil
from pathlib import Path

import numpy as np
import pytest

from mskqp.errors import MskqpError
from mskqp.io.storage import Storage, coordinate_role, read_storage, write_storage
from mskqp.io.tables import check_samples, read_csv, read_table
from support import opensim_or_skip

ARM26 = Path(__file__).parent / "data" / "opensim-models" / "arm26"


def test_opensim_ik_file_version_1_with_free_text(tmp_path):
    # 121 frames 0-1 s in degrees, free text lines between the keys and endheader
    table = read_table(ARM26 / "arm26_InverseKinematics.mot")
    assert table.name == "Coordinates" and table.in_degrees
    assert table.labels == ["r_shoulder_elev", "r_elbow_flex"]
    assert table.time.shape == (121,) and table.time[0] == 0.0 and table.time[-1] == 1.0
    assert table.column("r_elbow_flex")[1] == 0.01417949  # the file's second row, as written
    rad = table.in_radians()
    assert np.array_equal(rad.data, np.radians(table.data)) and not rad.in_degrees
    # OpenSim's own reader gives the same numbers
    osim = opensim_or_skip()
    theirs = osim.TimeSeriesTable(str(ARM26 / "arm26_InverseKinematics.mot"))
    assert np.array_equal(theirs.getMatrix().to_numpy(), table.data)
    assert np.array_equal(np.array(theirs.getIndependentColumn()), table.time)


def test_version_3_as_opensim_writes_it(tmp_path):
    osim = opensim_or_skip()
    labels = ["/jointset/J1/theta_J1/value", "/jointset/J1/theta_J1/speed",
              "/jointset/J2/theta_J2/value", "/forceset/muscle one/activation"]
    t = np.array([0.0, 0.01, 0.02, 0.03])
    values = np.column_stack([np.sin(t), np.cos(t), t / 3.0, 0.1 + t])
    series = osim.TimeSeriesTable()
    series.setColumnLabels(labels)
    for ti, row in zip(t, values):
        series.appendRow(float(ti), osim.RowVector(row.tolist()))
    series.addTableMetaDataString("inDegrees", "no")
    path = tmp_path / "states.sto"
    osim.STOFileAdapter.write(series, str(path))
    assert "version=3" in path.read_text() and "nRows" not in path.read_text()
    table = read_storage(path, to_radians=False)
    assert table.labels == labels and table.name == "states" and not table.in_degrees
    assert table.header["DataType"] == "double" and table.header["version"] == "3"
    # STOFileAdapter writes 16 significant digits (0.1 + 0.01 comes back as 0.11)
    assert np.allclose(table.data, values, rtol=1e-15, atol=0)
    # the coordinate names and which columns are speeds
    assert table.value_columns() == {"theta_J1": 0, "theta_J2": 2,
                                     "/forceset/muscle one/activation": 3}
    assert table.speed_columns() == {"theta_J1": 1}


def test_moco_header(tmp_path):
    path = tmp_path / "moco.sto"
    path.write_text("inDegrees=no\nnum_controls=1\nnum_states=2\nobjective=3.0\nstatus=Solve_"
                    "Succeeded\nsuccess=true\nDataType=double\nversion=3\nOpenSimVersion=4.6\n"
                    "endheader\ntime\t/jointset/s/x/value\t/jointset/s/x/speed\t/forceset/a\n"
                    "0\t0\t0\t3\n0.5\t0.25\t1\t3\n")
    table = read_table(path)
    assert table.header["num_states"] == "2" and table.name == "moco"
    assert table.value_columns() == {"x": 0, "/forceset/a": 2}
    assert table.speed_columns() == {"x": 1}
    assert np.array_equal(table.data, [[0, 0, 3], [0.25, 1, 3]])


@pytest.mark.parametrize("label, role", [
    ("theta_J1", ("theta_J1", "value")), ("theta_J1_u", ("theta_J1", "speed")),
    ("/jointset/J1/theta_J1/value", ("theta_J1", "value")),
    ("/jointset/J1/theta_J1/speed", ("theta_J1", "speed")),
    ("/forceset/TRIlong/activation", ("/forceset/TRIlong/activation", "value"))])
def test_coordinate_roles(label, role):
    assert coordinate_role(label) == role


def test_translations_stay_in_metres():
    # an inverse-kinematics table in degrees holds pelvis_tx in m
    table = Storage("ik", ["pelvis_tilt", "pelvis_tx"], np.array([0.0, 0.01]),
                    np.array([[90.0, 1.5], [45.0, 1.6]]), in_degrees=True)
    rad = table.in_radians(rotational={"pelvis_tilt"})
    assert np.allclose(rad.column("pelvis_tilt"), [math.pi / 2, math.pi / 4], atol=1e-16)
    assert np.array_equal(rad.column("pelvis_tx"), [1.5, 1.6])
    # coordinate names match state paths too
    paths = Storage("s", ["/jointset/p/pelvis_tilt/value"], np.zeros(1), np.array([[90.0]]),
                    in_degrees=True)
    assert paths.in_radians(rotational={"pelvis_tilt"}).data[0, 0] == math.pi / 2


def test_csv_units_per_column_and_by_argument(tmp_path):
    path = tmp_path / "motion.csv"
    path.write_text("theta_J1 [deg],time [s],pelvis_tx [m],theta_J2 [rad]\n"
                    "90,0.0,1.5,0.5\n45,0.01,1.6,0.25\n")
    table = read_csv(path)
    assert table.labels == ["theta_J1", "pelvis_tx", "theta_J2"]  # time moved first
    assert np.array_equal(table.time, [0.0, 0.01]) and table.units == ("deg", "m", "rad")
    rad = table.in_radians()
    assert np.allclose(rad.data, [[math.pi / 2, 1.5, 0.5], [math.pi / 4, 1.6, 0.25]],
                       rtol=0, atol=1e-16)
    bare = tmp_path / "bare.csv"
    bare.write_text("time,knee\n0,1\n1,2\n")
    assert read_csv(bare, angles="deg").in_radians().data[1, 0] == math.radians(2)
    assert read_csv(bare, angles="rad").in_radians().data[1, 0] == 2.0


def test_writer_round_trip_keeps_source_and_reads_back(tmp_path):
    table = Storage("m", ["theta_J1"], np.array([0.0, 0.5]), np.array([[10.0], [20.0]]),
                    in_degrees=True)
    back = read_storage(write_storage(tmp_path / "m.mot", table))
    assert back.source == tmp_path / "m.mot"
    assert np.array_equal(back.data, np.radians([[10.0], [20.0]]))


HEAD = "x\nversion=1\nnRows={rows}\nnColumns={cols}\ninDegrees=yes\nendheader\n"


@pytest.mark.parametrize("text, message", [
    ("", "the file is empty"),
    ("x\nversion=1\n", "no 'endheader'"),
    ("x\nendheader\n", "column labels after 'endheader' are missing"),
    (HEAD.format(rows=2, cols=3) + "time\tq\tq\n0\t1\t2\n0.1\t1\t2\n",
     "column labels: the column label 'q' appears twice"),
    (HEAD.format(rows=2, cols=3) + "time\tq\t/jointset/j/q/value\n0\t1\t2\n0.1\t1\t2\n",
     "columns 'q' and '/jointset/j/q/value' both hold the values of 'q'"),
    (HEAD.format(rows=3, cols=2) + "time\tq\n0\t1\n0.1\t2\n", "nRows=3 but the file has 2"),
    (HEAD.format(rows=2, cols=3) + "time\tq\n0\t1\n0.1\t2\n",
     "nColumns=3 but the file has 2 columns"),
    (HEAD.format(rows=2, cols=2) + "time\tq\n0\t1\n0.1\tabc\n",
     "line 9, column 'q': 'abc' is not a number"),
    (HEAD.format(rows=2, cols=3) + "time\tq\tr\n0\t1\t\n0.1\t2\t\n",
     "column 'r': every value is blank"),
    (HEAD.format(rows=2, cols=2) + "time\tq\n0\t1\n0.1\t2\t3\n",
     "line 9: 3 values, but the header names 2 columns"),
    ("x\ninDegrees=maybe\nendheader\ntime\tq\n0\t1\n", "inDegrees=maybe: say yes or no"),
    ("DataType=Vec3\nversion=3\nendheader\ntime\tp\n0\t1,2,3\n", "DataType=double"),
])
def test_broken_storage_files_get_one_line(tmp_path, text, message):
    path = tmp_path / "bad.sto"
    path.write_text(text)
    with pytest.raises(MskqpError, match=message) as err:
        read_storage(path)
    assert str(err.value).startswith(str(path)) and "\n" not in str(err.value)


@pytest.mark.parametrize("rows, message", [
    ("0\t1\n0.1\tnan\n0.2\t3\n", r"data row 2 \(t = 0.1 s\), column 'q': the value is nan"),
    ("0\tnan\n0.1\tnan\n0.2\tnan\n", "column 'q': no row holds a number"),
    ("0\t1\n0.1\t2\n0.1\t3\n", r"data row 3 \(t = 0.1 s\): time does not increase"),
    ("0\t1\n", "1 data rows; a recorded table needs at least 2"),
    ("0\t1\n0.1\t90\n0.2\t275\n", r"data row 3 \(t = 0.2 s\), column 'q': the angle jumps "
     r"by 185.0° from the row before, past ±180°"),
])
def test_recorded_samples_are_checked(tmp_path, rows, message):
    path = tmp_path / "bad.mot"
    path.write_text("x\ninDegrees=yes\nendheader\ntime\tq\n" + rows)
    with pytest.raises(MskqpError, match=message):
        read_table(path).in_radians()


def test_wrapped_radians_are_caught_too():
    wrapped = Storage("x", ["q"], np.array([0.0, 0.01]), np.array([[3.1], [-3.1]]))
    with pytest.raises(MskqpError, match="column 'q': the angle jumps by 355.2°"):
        wrapped.in_radians()
    # only the rotational columns are checked: a force may jump
    table = Storage("x", ["q", "F"], np.array([0.0, 0.01]), np.array([[0.1, 0.0], [0.2, 50.0]]))
    assert table.in_radians(rotational={"q"}).data[1, 1] == 50.0
    with pytest.raises(MskqpError, match="column 'F': the angle jumps"):
        table.in_radians()


@pytest.mark.parametrize("text, message", [
    ("time,knee\n0,1\n", "column 'knee': degrees or radians not stated: write 'knee \\[deg\\]'"),
    ("t,knee [deg]\n0,1\n", "header: one column must be named 'time'"),
    ("time [ms],knee [deg]\n0,1\n", "time must be in seconds"),
    ("time,knee [deg],knee [rad]\n0,1,2\n", "the column label 'knee' appears twice"),
    ("time,knee [deg]\n0,1\n0.1,\n", "line 3, column 'knee': the value is blank"),
    ("time,knee [deg]\n0,1\n0.1,x\n", "line 3, column 'knee': 'x' is not a number"),
    ("time,knee [deg]\n0,1,3\n", "line 2: 3 values, but the header names 2 columns"),
    ("\n\n", "the file is empty"),
])
def test_broken_csv_files_get_one_line(tmp_path, text, message):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(MskqpError, match=message):
        read_csv(path)


def test_unreadable_file(tmp_path):
    with pytest.raises(MskqpError, match="cannot read the storage file"):
        read_storage(tmp_path / "missing.mot")
    copy = tmp_path / "arm.mot"
    shutil.copy(ARM26 / "arm26_InverseKinematics.mot", copy)
    check_samples(read_storage(copy), min_rows=121)
    with pytest.raises(MskqpError, match="121 data rows; a recorded table needs at least 122"):
        check_samples(read_storage(copy), min_rows=122)
