"""Where a case comes from: a shipped case name, a model file, a generated chain or an
OpenSim model, and the recorded data that drive it (a motion table, loads, the analysis
window; an OpenSim model's actuators file)."""

from __future__ import annotations

from pathlib import Path

from ..errors import ModelError, MskqpError
from ..io.data import data_dir
from ..model import Case, load_case_file
from .arguments import case_options
from .arguments import path as path_argument
from ..model.recorded import Inputs, drive
from ..osim.case import OsimCase, load_osim_case

OSIM_SUFFIX = ".osim"


def shipped_cases() -> list[str]:
    """Names of the case files shipped with mskqp, in order (``case1`` … ``case5``)."""
    return sorted(p.stem for p in data_dir("cases").glob("*.toml"))


def load_case(name_or_path: str | Path | Case | OsimCase, motion: str | Path | None = None,
              lowpass: float | None = None, loads: str | Path | None = None,
              start: float | None = None, end: float | None = None,
              processing: str | None = None, angles: str | None = None,
              actuators: str | Path | None = None) -> Case | OsimCase:
    """A case from a shipped case name (``"case3"``), a path to a case file, a
    generated chain (``"chain:bodies=20,mtus=10,seed=1"``, :mod:`.generate`), or an
    OpenSim model (a ``.osim`` file, :func:`mskqp.osim.case.load_osim_case`: its
    ``motion`` is required, ``actuators`` a force-set file added to its actuators, its
    coordinates processed as OpenSim's AnalyzeTool does unless ``processing`` says
    otherwise; docs/opensim.md).

    Recorded data (docs/model-format.md, "Recorded motions" in the README):
    ``motion``: a motion file (OpenSim ``.mot``/``.sto``, or ``.csv``) whose columns,
    named after drivers, drive them (it replaces a model file's ``[motion]`` file);
    ``lowpass``: OpenSim's low-pass cut-off (Hz) for its coordinates; ``processing``:
    ``spline`` (default), ``opensim`` or ``smoothing``; ``angles``: ``deg``/``rad`` for
    CSV columns that state no unit; ``loads``: an OpenSim ExternalLoads ``.xml``;
    ``start``/``end``: the analysis window (s). Each given value overrides the model
    file's. Columns that drive nothing are listed in ``case.motion.recording.ignored``.
    """
    case_options(motion, lowpass, loads, start, end, processing, angles)
    path_argument("actuators", actuators, "an OpenSim actuators file (.xml)", optional=True)
    if isinstance(name_or_path, OsimCase):
        given = [k for k, v in (("motion", motion), ("lowpass", lowpass), ("loads", loads),
                                ("start", start), ("end", end), ("processing", processing),
                                ("angles", angles), ("actuators", actuators)) if v is not None]
        if given:
            raise MskqpError(f"{given[0]}: an OpenSim model's case is loaded with its "
                             f"inputs: load_case('{name_or_path.source}', {given[0]}=...)")
        return name_or_path
    if not isinstance(name_or_path, Case):
        path_argument("name_or_path", name_or_path, "a shipped case name, a case file, an "
                      "OpenSim model, a generated chain's spec or a Case")
    if not isinstance(name_or_path, Case) and Path(name_or_path).suffix.lower() == OSIM_SUFFIX:
        return load_osim_case(name_or_path, motion, lowpass, loads, actuators, start, end,
                              processing, angles)
    if actuators is not None:
        raise MskqpError(f"actuators: an actuators file applies to OpenSim models (.osim); "
                         f"{name_or_path} is an mskqp model: give its reserves with --reserves")
    inputs = Inputs(Path(motion) if motion is not None else None, lowpass, processing, angles,
                    Path(loads) if loads is not None else None, start, end)
    if isinstance(name_or_path, Case):
        return drive(name_or_path, inputs)
    if isinstance(name_or_path, str) and name_or_path.startswith("chain:"):
        from ..generate.chains import load_spec

        return drive(load_spec(name_or_path), inputs)
    path = Path(name_or_path)
    if path.suffix == "" and not path.exists():
        shipped = data_dir("cases") / f"{name_or_path}.toml"
        if not shipped.exists():
            raise ModelError(str(name_or_path), "",
                             f"no such file and no shipped case of that name; shipped cases: "
                             f"{', '.join(shipped_cases())}")
        path = shipped
    return load_case_file(path, inputs)
