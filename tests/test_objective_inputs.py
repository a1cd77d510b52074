"""Objectives, curve sets and weights as model files, the command line and the export name
them; every bad value is one line naming it, exit 2, nothing written."""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET

import numpy as np
import pytest

import mskqp
from mskqp.cli import main
from mskqp.errors import ModelError
from mskqp.export.osim import osim_document
from mskqp.curves import CURVE_SETS
from support import edited

TOP = 'specific_tension = 0.6e6           # Pa; PCSA = F0 / specific_tension'


def _file(tmp_path, text: str, name: str = "m.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_model_file_names_objective_curves_and_weights(tmp_path):
    top = TOP + '\nobjective = "activation:3"\ncurves = "thelen2003"'
    mtu = 'name = "E"\nweight = 2.5\ncurves = "degroote2016"'
    path = _file(tmp_path, edited((TOP, top), ('name = "E"', mtu)))
    case = mskqp.load_case(path)
    assert case.model.objective == "activation:3"
    assert [(m.name, m.curves, m.weight) for m in case.model.mtus] == [
        ("F", "thelen2003", 1.0), ("E", "degroote2016", 2.5)]
    r = mskqp.solve(path)
    assert r.ok and r.problem.objective.name == "activation:3"
    assert np.array_equal(r.problem.objective.w, [1.0, 2.5])
    # the run's own choice wins over the file's
    assert mskqp.solve(path, objective="stress", curves="silva2003").problem.objective.name \
        == "stress"


@pytest.mark.parametrize("pairs, expected", [
    (((TOP, TOP + '\nobjective = "least_effort"'),),
     "objective: unknown objective 'least_effort'; known: stress, activation"),
    (((TOP, TOP + '\nobjective = "activation:0.9"'),), "objective: objective 'activation:0.9'"),
    (((TOP, TOP + '\ncurves = "hill1938"'),),
     "curves: unknown curve set 'hill1938'; available: silva2003, degroote2016, thelen2003"),
    (((TOP, TOP + '\nweights = "mass"'),), "weights: unknown weights 'mass'; available: volume"),
    ((('name = "E"', 'name = "E"\nweight = 0.0'),), "mtus.E.weight: must be positive, got 0.0"),
    ((('name = "E"', 'name = "E"\nweight = -1.0'),), "mtus.E.weight: must be positive"),
    (((TOP, TOP + '\nweights = "volume"'), ('name = "E"', 'name = "E"\nweight = 2.0')),
     "mtus.E.weight: the model gives weights = \"volume\" for every MTU"),
])
def test_bad_model_file_values_are_one_line(tmp_path, pairs, expected):
    path = _file(tmp_path, edited(*pairs))
    with pytest.raises(ModelError) as exc:
        mskqp.load_case(path)
    message = str(exc.value)
    assert message.startswith(f"{path}: ") and expected in message and "\n" not in message


def test_names_of_the_report_files_are_reserved(tmp_path):
    path = _file(tmp_path, edited(('name = "E"', 'name = "reactions"')))
    with pytest.raises(ModelError, match="'reactions' is reserved"):
        mskqp.load_case(path)


@pytest.mark.parametrize("args, message", [
    (["--objective", "minmax", "--solver", "exact"],
     "solver 'exact/native:default' cannot take the inequality rows objective 'minmax' needs"),
    (["--objective", "activation:0.5"], "must be a finite number of at least 1"),
    (["--objective", "activation:nan"], "must be a finite number of at least 1"),
    (["--objective", "fatigue"], "unknown objective 'fatigue'; known: stress, activation, "
                                 "activation:P (a real P ≥ 1), minmax"),
    (["--curves", "hill1938"], "unknown curve set 'hill1938'; known: silva2003, degroote2016, "
                               "thelen2003"),
])
def test_cli_refuses_bad_requests_before_writing(tmp_path, capsys, args, message):
    out = tmp_path / "out"
    assert main(["run", "all", "--out", str(out), *args]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err
    assert not out.exists()


def test_cli_objective_curves_and_muscle_switches(tmp_path):
    out = tmp_path / "out"
    assert main(["run", "case5", "--quiet", "--out", str(out), "--objective", "minmax",
                 "--curves", "degroote2016", "--passive", "off", "--cos-alpha", "off"]) == 0
    folder = out / "case5"
    header = (folder / "E12.txt").read_text().splitlines()[4]
    assert header.endswith("; objective: minmax; curves: F1 degroote2016, E1 degroote2016, "
                           "F2 degroote2016, E2 degroote2016, E12 degroote2016; passive force: "
                           "off; cos alpha: off (fibre force along the path)")
    summary = json.loads((folder / "summary.json").read_text())
    assert summary["settings"]["objective"] == "minmax"
    assert summary["solver"]["spec"] == "clarabel/native:tight"
    rows = np.loadtxt(folder / "E12.txt")
    assert np.all(rows[:, 4] == 0.0)  # F_PE
    opt = (folder / "optimization.txt").read_text().splitlines()
    assert "objective [-]" in opt[len([ln for ln in opt if ln.startswith("#")]) - 1]
    r = mskqp.solve("case5", objective="minmax", curves="degroote2016", passive=False,
                    cos_alpha=False)
    assert np.max(np.abs(rows[:, 1] - r.a[:, 4])) <= 1e-14
    # the default run names none of it
    assert main(["run", "case1", "--quiet", "--out", str(tmp_path / "d")]) == 0
    assert "objective:" not in (tmp_path / "d" / "case1" / "F.txt").read_text()
    assert "settings" not in json.loads((tmp_path / "d" / "case1" / "summary.json").read_text())


def test_export_writes_the_curve_sets_muscles(tmp_path):
    case = mskqp.load_case(_file(tmp_path, edited(
        ('name = "F"', 'name = "F"\ncurves = "degroote2016"'),
        ('name = "E"', 'name = "E"\ncurves = "thelen2003"'))))
    root = ET.fromstring(osim_document(case))
    forces = root.find("Model/ForceSet/objects")
    f, e = forces.find("DeGrooteFregly2016Muscle"), forces.find("Thelen2003Muscle")
    assert f.get("name") == "F" and e.get("name") == "E"
    for muscle, mtu in ((f, case.model.mtus[0]), (e, case.model.mtus[1])):
        spec = CURVE_SETS[mtu.curves].opensim(mtu)
        for key, value in spec.properties.items():
            text = muscle.findtext(key)
            assert text == (str(value).lower() if isinstance(value, bool) else repr(float(value)))
        assert len(muscle.findall("GeometryPath/PathPointSet/objects/PathPoint")) == 2
    assert f.findtext("ignore_tendon_compliance") == "true"
    assert e.findtext("ignore_tendon_compliance") is None  # Thelen2003Muscle refuses it
    parser = ET.XMLParser(target=ET.TreeBuilder(insert_comments=True))
    comments = [c.text for c in ET.fromstring(osim_document(case), parser).iter(ET.Comment)]
    text = "".join(comments)
    assert "De Groote 2016" in text and "Thelen 2003" in text and "Silva 2003" not in text
