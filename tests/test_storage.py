"""OpenSim storage files: written with every data report, read back exactly by mskqp's
reader and (where the ``[opensim]`` extra is installed) by OpenSim's TimeSeriesTable."""

from __future__ import annotations

import mskqp

import math

import numpy as np
import pytest

from mskqp.errors import MskqpError
from mskqp.report.storage import storage_names
from mskqp.io.storage import Storage, read_storage, storage_text, write_storage
from support import opensim_or_skip, solved


@pytest.fixture(scope="module")
def case5_folder(tmp_path_factory):
    return mskqp.write_report(solved("case5"), tmp_path_factory.mktemp("report"))


def test_round_trip_is_exact(tmp_path):
    rng = np.random.default_rng(5)
    data = rng.standard_normal((7, 3)) * 10.0 ** rng.integers(-12, 12, (7, 3))
    data[2, 1] = np.nan
    table = Storage("trial", ["a", "b", "c"], np.linspace(0, 0.06, 7), data)
    back = read_storage(write_storage(tmp_path / "x.sto", table, ["a comment line"]))
    assert back.name == "trial" and back.labels == ["a", "b", "c"] and not back.in_degrees
    assert np.array_equal(back.time, table.time)
    assert np.array_equal(back.data, data, equal_nan=True)  # 17 digits: the same doubles
    assert back.header["nRows"] == "7" and back.header["nColumns"] == "4"


def test_old_style_header_lines(case5_folder):
    lines = (case5_folder / storage_names("case5")["activation"]).read_text().splitlines()
    end = lines.index("endheader")
    assert lines[:5] == ["Static Optimization", "version=1", "nRows=201", "nColumns=6",
                         "inDegrees=no"]
    assert lines[end + 1].split("\t") == ["time", "F1", "E1", "F2", "E2", "E12"]
    assert len(lines) == end + 2 + 201


def test_results_storage_holds_the_result(case5_folder):
    r = solved("case5")
    names = storage_names("case5")
    act = read_storage(case5_folder / names["activation"])
    force = read_storage(case5_folder / names["force"])
    assert act.labels == r.mtu_names == force.labels
    assert np.array_equal(act.time, r.t)
    assert np.array_equal(act.data, r.a) and np.array_equal(force.data, r.F_mt)


def test_mot_is_in_degrees_and_read_in_radians(case5_folder):
    path = case5_folder / storage_names("case5")["coordinates"]
    raw = read_storage(path, to_radians=False)
    assert raw.in_degrees and raw.labels == ["theta_J1", "theta_J2"]
    t = raw.time
    # case 5: θ1 = 30° sin(2π t / 4 s), θ2 = -90° (formulation.md §1)
    assert np.allclose(raw.column("theta_J1"), 30.0 * np.sin(np.pi * t / 2), rtol=0, atol=1e-12)
    assert np.allclose(raw.column("theta_J2"), -90.0, rtol=0, atol=1e-12)
    rad = read_storage(path)
    assert not rad.in_degrees
    assert np.allclose(rad.column("theta_J1"), math.pi / 6 * np.sin(np.pi * t / 2), atol=1e-15)


def test_reader_accepts_newer_headers_and_rejects_broken_files(tmp_path):
    good = tmp_path / "new.mot"
    good.write_text("version=1\nOpenSimVersion=4.6\nDataType=double\nnRows=2\nnColumns=2\n"
                    "inDegrees=yes\nendheader\ntime\tknee\n0\t90\n0.01\t45\n")
    table = read_storage(good)
    assert table.name == "new" and np.allclose(table.column("knee"), [math.pi / 2, math.pi / 4])
    for text, message in [("a\nversion=1\n", "no 'endheader'"),
                          ("a\nnRows=3\nendheader\ntime\tx\n0\t1\n", "nRows=3 but the file has 1"),
                          ("a\nendheader\nt\tx\n0\t1\n", "first column must be 'time'"),
                          ("a\nendheader\ntime\tx\n0\tone\n", "not a number")]:
        bad = tmp_path / "bad.sto"
        bad.write_text(text)
        with pytest.raises(MskqpError, match=message):
            read_storage(bad)
    with pytest.raises(ValueError, match="blanks"):
        storage_text(Storage("x", ["a b"], np.zeros(1), np.zeros((1, 1))))


def test_opensim_reads_the_files(case5_folder):
    osim = opensim_or_skip()
    r = solved("case5")
    names = storage_names("case5")
    table = osim.TimeSeriesTable(str(case5_folder / names["activation"]))
    assert list(table.getColumnLabels()) == r.mtu_names
    assert table.getNumRows() == 201
    assert np.array_equal(np.array(table.getIndependentColumn()), r.t)
    assert np.array_equal(table.getMatrix().to_numpy(), r.a)
    motion = osim.TimeSeriesTable(str(case5_folder / names["coordinates"]))
    assert motion.getTableMetaDataAsString("inDegrees") == "yes"
    ours = read_storage(case5_folder / names["coordinates"], to_radians=False)
    assert np.array_equal(motion.getMatrix().to_numpy(), ours.data)
