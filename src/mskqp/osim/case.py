"""An OpenSim model with its recorded motion: what :func:`mskqp.load_case` gives for a
``.osim`` file.

:func:`load_osim_case` loads the model with OpenSim (:class:`~.engine.OsimModel`, with
the actuators and external loads files it is given), reads the motion (an OpenSim
``.mot``/``.sto`` or CSV whose columns are the model's coordinates, by name or state path;
speed columns are ignored: the speeds are the derivative of the coordinates' spline),
checks it against the model before anything is computed, and processes the coordinates
as OpenSim 4.6's AnalyzeTool does (:func:`mskqp.motion.processing.process`, method
``opensim``: padding, the low-pass filter when a cut-off is given, natural quintic
splines, accelerations from the spline of the speeds). The frames are the time stamps
OpenSim's AnalyzeTool analyses in the window (:meth:`~mskqp.motion.processing.
ProcessedMotion.opensim_frames`), so the same inputs give OpenSim's frames.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from ..errors import ModelError, MskqpError
from ..io.storage import coordinate_role
from ..io.tables import AngleUnit, read_table
from ..model.schema import RESERVED_MTU_NAMES
from ..motion.loads import TabulatedLoad, external_loads
from ..motion.processing import MIN_ROWS, Method, ProcessedMotion, process
from ..motion.table import Recording, TimeStamps
from .engine import OsimModel

ACTUATORS_FILE = "actuators"  # the report's table of the actuators that are not muscles
DEFAULT_PROCESSING: Method = "opensim"


@dataclass(frozen=True, eq=False)
class OsimCase:
    """An OpenSim model driven by a recorded motion.

    ``model``: the loaded model (with ``actuators``, a force-set file, and ``loads``, an
    ExternalLoads file, when given); ``motion``: its coordinates as functions of time
    (rad, m), columns ``coordinates`` (coordinate names); ``recording``: where they come
    from; ``times`` (F,) s: the frames; ``external``: the loads as mskqp reads them (for
    the report; OpenSim applies them).
    """

    model: OsimModel
    motion: ProcessedMotion
    coordinates: tuple[str, ...]
    recording: Recording
    times: np.ndarray
    actuators: Path | None = None
    loads: Path | None = None
    external: tuple[TabulatedLoad, ...] = ()

    @property
    def name(self) -> str:
        """The model's name: the report folder's."""
        return self.model.name

    @property
    def source(self) -> Path:
        return self.model.path

    @property
    def description(self) -> str:
        return self.model.description

    @property
    def muscle_names(self) -> list[str]:
        return [m.name for m in self.model.muscles]

    def kinematics(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """q, u, u̇ (F, coordinates) at the frames, in model units (rad, m; per s, per s²)."""
        return self.motion.at(self.times)


def load_osim_case(path: str | Path, motion: str | Path | None = None,
                   lowpass: float | None = None, loads: str | Path | None = None,
                   actuators: str | Path | None = None, start: float | None = None,
                   end: float | None = None, processing: Method | None = None,
                   angles: AngleUnit | None = None) -> OsimCase:
    """The OpenSim model ``path`` driven by the motion file ``motion`` (module docstring).

    ``lowpass``: OpenSim's low-pass cut-off for the coordinates (Hz); ``processing``:
    ``opensim`` (default, as OpenSim's AnalyzeTool), ``spline`` or ``smoothing``;
    ``angles``: the unit of CSV columns that state none; ``loads``: an ExternalLoads
    ``.xml``; ``actuators``: a force-set ``.xml`` of actuators added to the model's (as
    the AnalyzeTool's force set files); ``start``/``end``: the analysis window (s,
    default the motion's time range). Every bad input raises a one-line
    :class:`~mskqp.errors.MskqpError` naming its file, before anything is computed.
    """
    path = Path(path)
    model = OsimModel(path, actuators=actuators, loads=loads)
    _check_names(model)
    if motion is None:
        raise MskqpError(f"{path}: an OpenSim model is driven by its recorded motion: give "
                         "one (mskqp run MODEL.osim --motion IK.mot; load_case(..., motion=...))")
    table = read_table(motion, angles, min_rows=MIN_ROWS)
    speeds = set(table.speed_columns().values())
    keep = [j for j in range(len(table.labels)) if j not in speeds]
    ignored = tuple(table.labels[j] for j in sorted(speeds))
    names = [coordinate_role(table.labels[j])[0] for j in keep]
    table = replace(table, labels=names, data=table.data[:, keep],
                    units=tuple(table.units[j] for j in keep) if table.units else ())
    rotational = {c.name for c in model.coordinates if c.motion == "rotational"}
    table = table.in_radians(rotational=rotational)
    model.check_motion(str(table.source), names, table.data)
    processed = process(table, lowpass, processing or DEFAULT_PROCESSING)
    first, last = float(table.time[0]), float(table.time[-1])
    start = first if start is None else float(start)
    end = last if end is None else float(end)
    if not end > start:
        raise ModelError(table.source, "analysis window", f"ends at {end:.9g} s, not after its "
                         f"start at {start:.9g} s: give an end after the start")
    if processed.method == "opensim":
        times = processed.opensim_frames(start, end)
    else:
        processed.check_window(start, end)
        times = TimeStamps.inside(table.time, start, end, table.source).times
    external = external_loads(loads) if loads is not None else ()
    for load in external:
        load.check_window(float(times[0]), float(times[-1]))
    recording = Recording(Path(table.source), int(table.time.shape[0]), first, last,
                          processed.description, tuple(names), ignored)
    return OsimCase(model, processed, tuple(names), recording, np.asarray(times, dtype=float),
                    Path(actuators) if actuators is not None else None,
                    Path(loads) if loads is not None else None, external)


def _check_names(model: OsimModel) -> None:
    """Every muscle's report file name is its own: not one of the report's tables, no path."""
    reserved = (*RESERVED_MTU_NAMES, ACTUATORS_FILE)
    for muscle in model.muscles:
        if muscle.name in reserved or "/" in muscle.name or muscle.name in (".", ".."):
            raise ModelError(model.path, muscle.name, "a muscle of this name would overwrite "
                             f"a file of the report ({', '.join(reserved)} are the report's "
                             "own, and a name holds no '/'): rename the muscle")
