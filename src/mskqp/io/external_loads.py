"""OpenSim ExternalLoads: point forces and torques on bodies, read from and written as
an ``.xml`` file with its data file (a storage file or CSV of the load components).

An ``ExternalForce`` names the body it acts on (``applied_to_body``), the frame its
force and torque are expressed in (``force_expressed_in_body``), the frame its point of
application is expressed in (``point_expressed_in_body``), and identifiers: the common
prefix of the three data columns (x, y, z in file order) of its force (N), point (m) and
torque (N·m). An empty identifier: no such part (no point: the body's origin). As in
OpenSim, a force needs a force or a torque, a point needs a force, and each identifier
must match exactly three columns.

``external_loads_model_kinematics_file`` and ``lowpass_cutoff_frequency_for_load_kinematics``
are read and returned, but OpenSim 4 ignores both (it warns that the first is no longer
supported): points are not re-expressed from the recorded kinematics.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from ..errors import ModelError
from .files import atomic_write
from .storage import Storage, write_storage
from .tables import check_samples, read_table

GROUND = "ground"
UNASSIGNED = "Unassigned"  # what OpenSim writes for a file name not given
OPENSIM_DOCUMENT_VERSION = "40600"
PARTS = ("force", "point", "torque")


@dataclass(frozen=True)
class ExternalForce:
    """One force and/or torque applied to a body, with its values over the data's time.

    ``force`` (rows, 3) N and ``torque`` (rows, 3) N·m are expressed in
    ``force_expressed_in_body``; ``point`` (rows, 3) m, where the force acts, in
    ``point_expressed_in_body`` (``None``: not given). Frames are body names or
    ``ground``. The identifiers are the prefixes of the data columns of each part.
    """

    name: str
    applied_to_body: str
    force_expressed_in_body: str = GROUND
    point_expressed_in_body: str = GROUND
    force_identifier: str = ""
    point_identifier: str = ""
    torque_identifier: str = ""
    data_source_name: str = ""
    force: np.ndarray | None = None
    point: np.ndarray | None = None
    torque: np.ndarray | None = None

    @classmethod
    def tabulated(cls, name: str, body: str, force: np.ndarray | None = None,
                  point: np.ndarray | None = None, torque: np.ndarray | None = None,
                  force_frame: str = GROUND, point_frame: str = GROUND) -> ExternalForce:
        """A force mskqp tabulates, its columns named ``<name>_force_vx``…,
        ``<name>_force_px``…, ``<name>_torque_x``… for :func:`write_external_loads`."""
        return cls(name, body, force_frame, point_frame,
                   f"{name}_force_v" if force is not None else "",
                   f"{name}_force_p" if point is not None else "",
                   f"{name}_torque_" if torque is not None else "",
                   force=force, point=point, torque=torque)

    def identifier(self, part: str) -> str:
        return getattr(self, f"{part}_identifier")


@dataclass(frozen=True)
class ExternalLoads:
    """An ExternalLoads file: its forces, the data file's time (rows,) s, and the two
    settings OpenSim 4 ignores (``None`` when not given or, for the cut-off, negative)."""

    source: Path
    name: str
    datafile: Path
    time: np.ndarray
    forces: tuple[ExternalForce, ...]
    model_kinematics_file: Path | None = None
    lowpass_for_load_kinematics: float | None = None


def read_external_loads(path: str | Path) -> ExternalLoads:
    """Read an ExternalLoads ``.xml`` and its ``datafile`` (relative to the ``.xml``).

    Raises :class:`~mskqp.errors.ModelError` (one line: the file, the item, what is
    wrong) for XML that cannot be read, a force without a body or without a force and a
    torque, a missing data file, or an identifier that does not match three columns.
    Body names are not checked here: the model does that.
    """
    path = Path(path)
    try:
        root = ET.parse(path).getroot()
    except OSError as exc:
        raise ModelError(path, "", f"cannot read the file ({exc.strerror})") from None
    except ET.ParseError as exc:
        raise ModelError(path, "", f"not readable as XML ({exc})") from None
    loads = root if root.tag == "ExternalLoads" else root.find("ExternalLoads")
    if loads is None:
        raise ModelError(path, "", "no <ExternalLoads> element: not an OpenSim external "
                         "loads file")
    objects = loads.find("objects")
    entries = list(objects) if objects is not None else []
    if not entries:
        raise ModelError(path, "objects", "the file names no ExternalForce")
    for entry in entries:
        if entry.tag != "ExternalForce":
            raise ModelError(path, f"<{entry.tag}>", "only ExternalForce entries can be "
                             "read (open and save the file with OpenSim 4 to convert it)")
    datafile = _file(path, loads, "datafile")
    if datafile is None:
        raise ModelError(path, "datafile", "missing: name the file that holds the force, "
                         "point and torque columns")
    if not datafile.is_file():
        raise ModelError(path, "datafile", f"'{datafile.name}' not found in "
                         f"{datafile.parent}")
    data = read_table(datafile, min_rows=1)
    forces = tuple(_force(path, entry, data) for entry in entries)
    cutoff_text = _text(loads, "lowpass_cutoff_frequency_for_load_kinematics")
    try:
        cutoff = float(cutoff_text) if cutoff_text else -1.0
    except ValueError:
        raise ModelError(path, "lowpass_cutoff_frequency_for_load_kinematics",
                         f"'{cutoff_text}' is not a number") from None
    return ExternalLoads(path, loads.get("name", path.stem), datafile, data.time, forces,
                         _file(path, loads, "external_loads_model_kinematics_file"),
                         cutoff if cutoff >= 0 and math.isfinite(cutoff) else None)


def _text(element: ET.Element, tag: str) -> str:
    return (element.findtext(tag) or "").strip()


def _file(path: Path, element: ET.Element, tag: str) -> Path | None:
    name = _text(element, tag)
    return None if name in ("", UNASSIGNED) else path.parent / name


def _force(path: Path, entry: ET.Element, data: Storage) -> ExternalForce:
    name = entry.get("name", "")
    where = f"ExternalForce '{name}'"
    body = _text(entry, "applied_to_body")
    if not body:
        raise ModelError(path, f"{where}: applied_to_body", "missing: name the body the "
                         "force acts on")
    ids = {part: _text(entry, f"{part}_identifier") for part in PARTS}
    if not ids["force"] and not ids["torque"]:
        raise ModelError(path, where, "neither force_identifier nor torque_identifier is "
                         "given: it applies nothing")
    if ids["point"] and not ids["force"]:
        raise ModelError(path, f"{where}: point_identifier", "a point is given for no force")
    values = {part: identified_columns(path, where, part, prefix, data) if prefix else None
              for part, prefix in ids.items()}
    return ExternalForce(name, body, _text(entry, "force_expressed_in_body") or GROUND,
                         _text(entry, "point_expressed_in_body") or GROUND,
                         ids["force"], ids["point"], ids["torque"],
                         _text(entry, "data_source_name"), **values)


def identified_columns(path: Path, where: str, part: str, prefix: str,
                       data: Storage) -> np.ndarray:
    """The (rows, 3) values of the three columns of ``data`` whose labels start with
    ``prefix`` (x, y, z in file order): the ``part`` (force, point or torque) of the load
    ``where`` names; a :class:`~mskqp.errors.ModelError` unless exactly three match."""
    found = [j for j, label in enumerate(data.labels) if label.startswith(prefix)]
    if len(found) != 3:
        listed = ", ".join(data.labels[j] for j in found) or "none"
        raise ModelError(path, f"{where}: {part}_identifier '{prefix}'",
                         f"{len(found)} columns of {data.source.name} start with it "
                         f"({listed}); it must name exactly 3 (x, y, z)")
    columns = replace(data, labels=[data.labels[j] for j in found], data=data.data[:, found],
                      units=())
    check_samples(columns, min_rows=1)
    return columns.data


def write_external_loads(path: str | Path, time: np.ndarray,
                         forces: Sequence[ExternalForce]) -> tuple[Path, Path]:
    """Write ``forces`` (values over ``time``, s) as an ExternalLoads ``.xml`` at ``path``
    and its data file beside it (``<stem>.mot``); returns both paths.

    Each force's columns are its identifiers followed by ``x``, ``y``, ``z``
    (:meth:`ExternalForce.tabulated` names them); its ``data_source_name`` becomes the
    data file's table name, as OpenSim sets it when it loads the data.
    """
    path = Path(path)
    datafile = path.with_suffix(".mot")
    time = np.asarray(time, dtype=float)
    labels: list[str] = []
    columns: list[np.ndarray] = []
    for f in forces:
        if f.force is None and (f.torque is None or f.point is not None):
            raise ValueError(f"external force {f.name}: give a force (with or without a "
                             "point) or a torque")
        for part in PARTS:
            values, prefix = getattr(f, part), f.identifier(part)
            if values is None:
                continue
            if not prefix or np.shape(values) != (time.shape[0], 3):
                raise ValueError(f"external force {f.name}: the {part} needs an identifier "
                                 f"and (rows, 3) values over the {time.shape[0]} times")
            labels += [f"{prefix}{axis}" for axis in "xyz"]
            columns.append(np.asarray(values, dtype=float))
    for f in forces:
        for part in PARTS:
            prefix = f.identifier(part)
            if getattr(f, part) is not None and sum(lb.startswith(prefix) for lb in labels) != 3:
                raise ValueError(f"external force {f.name}: the {part} identifier '{prefix}' "
                                 "is the prefix of another force's columns")
    table = Storage(path.stem, labels, time, np.column_stack(columns))
    write_storage(datafile, table)
    document = ET.Element("OpenSimDocument", Version=OPENSIM_DOCUMENT_VERSION)
    loads = ET.SubElement(document, "ExternalLoads", name=path.stem)
    objects = ET.SubElement(loads, "objects")
    for f in forces:
        entry = ET.SubElement(objects, "ExternalForce", name=f.name)
        for tag, text in (("applied_to_body", f.applied_to_body),
                          ("force_expressed_in_body", f.force_expressed_in_body),
                          ("point_expressed_in_body", f.point_expressed_in_body),
                          *((f"{part}_identifier", f.identifier(part)) for part in PARTS),
                          ("data_source_name", table.name)):
            ET.SubElement(entry, tag).text = text
    ET.SubElement(loads, "groups")
    ET.SubElement(loads, "datafile").text = datafile.name
    ET.indent(document, space="\t")
    atomic_write(path, '<?xml version="1.0" encoding="UTF-8" ?>\n'
                 + ET.tostring(document, encoding="unicode") + "\n")
    return path, datafile
