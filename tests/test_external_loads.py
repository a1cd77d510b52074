"""OpenSim ExternalLoads files: mskqp's reader and writer against OpenSim 4.6's own
ExternalLoads and ExternalForce, and the error lines of broken files."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from mskqp.errors import MskqpError
from mskqp.io.external_loads import ExternalForce, read_external_loads, write_external_loads
from support import opensim_or_skip

ARM26 = Path(__file__).parent / "data" / "opensim-models" / "arm26" / "arm26.osim"


def tabulated_forces(t: np.ndarray) -> list[ExternalForce]:
    force = np.column_stack([np.sin(t), 2.0 + t, -t ** 2])
    point = np.column_stack([0.1 * t, 0.2 + 0 * t, 0.3 * t])
    torque = np.column_stack([t, -t, np.cos(t)])
    return [ExternalForce.tabulated("hand", "r_ulna_radius_hand", force=force, point=point,
                                    torque=torque, point_frame="r_ulna_radius_hand"),
            ExternalForce.tabulated("twist", "r_humerus", torque=2.0 * torque,
                                    force_frame="r_humerus")]


def test_written_loads_read_back_and_load_in_opensim(tmp_path):
    t = np.linspace(0.0, 1.0, 11)
    forces = tabulated_forces(t)
    xml, data = write_external_loads(tmp_path / "loads.xml", t, forces)
    assert data == tmp_path / "loads.mot"
    back = read_external_loads(xml)
    assert back.datafile == data and np.array_equal(back.time, t)
    assert back.model_kinematics_file is None and back.lowpass_for_load_kinematics is None
    for ours, written in zip(back.forces, forces):
        assert (ours.name, ours.applied_to_body, ours.force_expressed_in_body,
                ours.point_expressed_in_body) == (written.name, written.applied_to_body,
                                                  written.force_expressed_in_body,
                                                  written.point_expressed_in_body)
        for part in ("force", "point", "torque"):
            mine, theirs = getattr(ours, part), getattr(written, part)
            assert (mine is None) == (theirs is None)
            assert mine is None or np.array_equal(mine, theirs)  # shortest round-trip text
    # OpenSim reads the same file: its ExternalForces, attached to arm26, give the same
    # force, point and torque at the data's time stamps (its cubic GCV splines pass
    # through the samples)
    osim = opensim_or_skip()
    osim.Logger.setLevelString("error")  # arm26 names geometry files that are not shipped
    loads = osim.ExternalLoads(str(xml), True)
    model = osim.Model(str(ARM26))
    model.addModelComponent(loads)
    model.initSystem()
    assert loads.getSize() == 2 and loads.getDataFileName() == "loads.mot"
    for i, ours in enumerate(back.forces):
        theirs = loads.get(i)
        assert (theirs.getName(), theirs.getAppliedToBodyName(),
                theirs.getForceExpressedInBodyName(), theirs.getPointExpressedInBodyName(),
                theirs.getForceIdentifier(), theirs.getPointIdentifier(),
                theirs.getTorqueIdentifier()) == (
            ours.name, ours.applied_to_body, ours.force_expressed_in_body,
            ours.point_expressed_in_body, ours.force_identifier, ours.point_identifier,
            ours.torque_identifier)
        for part, get in (("force", theirs.getForceAtTime), ("point", theirs.getPointAtTime),
                          ("torque", theirs.getTorqueAtTime)):
            want = getattr(ours, part)
            got = np.array([get(float(ti)).to_numpy() for ti in t])
            # parts not given are zero in OpenSim
            want = np.zeros_like(got) if want is None else want
            assert np.abs(got - want).max() <= 1e-12 * max(1.0, np.abs(want).max()), part


GRF_XML = """<?xml version="1.0" encoding="UTF-8" ?>
<OpenSimDocument Version="30000">
  <ExternalLoads name="walk_grf">
    <objects>
      <ExternalForce name="right">
        <applied_to_body> r_ulna_radius_hand </applied_to_body>
        <force_expressed_in_body>ground</force_expressed_in_body>
        <point_expressed_in_body>ground</point_expressed_in_body>
        <force_identifier>ground_force_v</force_identifier>
        <point_identifier>ground_force_p</point_identifier>
        <torque_identifier>ground_torque_</torque_identifier>
        <data_source_name>Unassigned</data_source_name>
      </ExternalForce>
      <ExternalForce name="left">
        <applied_to_body>r_humerus</applied_to_body>
        <force_expressed_in_body>ground</force_expressed_in_body>
        <point_expressed_in_body>ground</point_expressed_in_body>
        <force_identifier>1_ground_force_v</force_identifier>
        <point_identifier>1_ground_force_p</point_identifier>
        <torque_identifier />
        <data_source_name>Unassigned</data_source_name>
      </ExternalForce>
    </objects>
    <groups />
    <datafile>{datafile}</datafile>
    <external_loads_model_kinematics_file>walk_ik.mot</external_loads_model_kinematics_file>
    <lowpass_cutoff_frequency_for_load_kinematics>6</lowpass_cutoff_frequency_for_load_kinematics>
  </ExternalLoads>
</OpenSimDocument>
"""
GRF_COLUMNS = ["ground_force_vx", "ground_force_vy", "ground_force_vz", "ground_force_px",
               "ground_force_py", "ground_force_pz", "1_ground_force_vx", "1_ground_force_vy",
               "1_ground_force_vz", "1_ground_force_px", "1_ground_force_py",
               "1_ground_force_pz", "ground_torque_x", "ground_torque_y", "ground_torque_z"]


def grf_files(folder: Path, columns: list[str] = GRF_COLUMNS, xml: str = GRF_XML,
              datafile: str = "walk_grf.mot", cell: str | None = None) -> Path:
    rows = [[0.01 * i] + [100.0 * i + j for j in range(len(columns))] for i in range(5)]
    lines = ["walk_grf", "version=1", f"nRows={len(rows)}", f"nColumns={len(columns) + 1}",
             "inDegrees=no", "endheader", "\t".join(["time", *columns])]
    lines += ["\t".join(str(v) for v in row) for row in rows]
    if cell is not None:
        lines[-1] = lines[-1].rsplit("\t", 1)[0] + "\t" + cell
    (folder / "walk_grf.mot").write_text("\n".join(lines) + "\n")
    path = folder / "walk_grf.xml"
    path.write_text(xml.format(datafile=datafile))
    return path


def test_reads_a_ground_reaction_file_and_its_old_settings(tmp_path):
    loads = read_external_loads(grf_files(tmp_path))
    assert loads.name == "walk_grf" and loads.datafile == tmp_path / "walk_grf.mot"
    assert loads.model_kinematics_file == tmp_path / "walk_ik.mot"
    assert loads.lowpass_for_load_kinematics == 6.0
    right, left = loads.forces
    assert right.applied_to_body == "r_ulna_radius_hand"  # blanks around names dropped
    # identifiers are column prefixes: 'ground_force_v' does not take '1_ground_force_vx'
    assert np.array_equal(right.force[1], [100.0, 101.0, 102.0])
    assert np.array_equal(right.point[1], [103.0, 104.0, 105.0])
    assert np.array_equal(right.torque[1], [112.0, 113.0, 114.0])
    assert np.array_equal(left.force[2], [206.0, 207.0, 208.0]) and left.torque is None
    assert right.data_source_name == "Unassigned"
    # OpenSim 4.6 reads the same forces from it
    osim = opensim_or_skip()
    theirs = osim.ExternalLoads(str(tmp_path / "walk_grf.xml"), True)
    assert [theirs.get(i).getForceIdentifier() for i in range(theirs.getSize())] == [
        "ground_force_v", "1_ground_force_v"]
    assert theirs.get(0).getAppliedToBodyName().strip() == right.applied_to_body


@pytest.mark.parametrize("edit, message", [
    (("<force_identifier>ground_force_v</force_identifier>",
      "<force_identifier>ground_force</force_identifier>"),
     r"ExternalForce 'right': force_identifier 'ground_force': 6 columns of walk_grf.mot "
     r"start with it \(ground_force_vx, .*\); it must name exactly 3"),
    (("<torque_identifier>ground_torque_</torque_identifier>",
      "<torque_identifier>moment_</torque_identifier>"),
     "torque_identifier 'moment_': 0 columns of walk_grf.mot start with it \\(none\\)"),
    (("<applied_to_body>r_humerus</applied_to_body>", "<applied_to_body/>"),
     "ExternalForce 'left': applied_to_body: missing: name the body"),
    (("<force_identifier>ground_force_v</force_identifier>", "<force_identifier/>"),
     "ExternalForce 'right': point_identifier: a point is given for no force"),
    (("<datafile>{datafile}</datafile>", "<datafile>Unassigned</datafile>"),
     "datafile: missing: name the file"),
    (("<datafile>{datafile}</datafile>", "<datafile>other.mot</datafile>"),
     "datafile: 'other.mot' not found in"),
    (("</ExternalForce>\n    </objects>", "</ExternalForce>\n    </object>"),
     "not readable as XML \\(mismatched tag: line"),
    (("ExternalLoads", "ExternalLoadz"), "no <ExternalLoads> element"),
    (("<lowpass_cutoff_frequency_for_load_kinematics>6<",
      "<lowpass_cutoff_frequency_for_load_kinematics>six<"),
     "lowpass_cutoff_frequency_for_load_kinematics: 'six' is not a number"),
])
def test_broken_loads_files_get_one_line(tmp_path, edit, message):
    old, new = edit
    assert old in GRF_XML
    path = grf_files(tmp_path, xml=GRF_XML.replace(old, new))
    with pytest.raises(MskqpError, match=message) as err:
        read_external_loads(path)
    assert str(err.value).startswith(str(path)) and "\n" not in str(err.value)


def test_no_force_nor_torque_and_bad_data(tmp_path):
    xml = GRF_XML.replace("<force_identifier>1_ground_force_v</force_identifier>",
                          "<force_identifier/>").replace(
        "<point_identifier>1_ground_force_p</point_identifier>", "<point_identifier/>")
    with pytest.raises(MskqpError, match="ExternalForce 'left': neither force_identifier nor "
                       "torque_identifier is given"):
        read_external_loads(grf_files(tmp_path, xml=xml))
    with pytest.raises(MskqpError, match=r"walk_grf.mot: data row 5 \(t = 0.04 s\), column "
                       "'ground_torque_z': the value is nan"):
        read_external_loads(grf_files(tmp_path, cell="nan"))
    with pytest.raises(MskqpError, match="cannot read the file"):
        read_external_loads(tmp_path / "missing.xml")


def test_writer_refuses_what_opensim_could_not_read(tmp_path):
    t = np.linspace(0.0, 1.0, 3)
    clash = [ExternalForce.tabulated("a", "b", force=np.zeros((3, 3))),
             ExternalForce("a2", "b", force_identifier="a_force", force=np.zeros((3, 3)))]
    with pytest.raises(ValueError, match="identifier 'a_force' is the prefix"):
        write_external_loads(tmp_path / "x.xml", t, clash)
    with pytest.raises(ValueError, match=r"needs an identifier and \(rows, 3\) values"):
        write_external_loads(tmp_path / "x.xml", t,
                             [ExternalForce.tabulated("a", "b", force=np.zeros((2, 3)))])
    with pytest.raises(ValueError, match="give a force"):
        write_external_loads(tmp_path / "x.xml", t, [ExternalForce("a", "b")])
