"""A case driven by recorded data: a motion table for its drivers, loads over time, and
the report grid they imply.

:func:`drive` applies :class:`Inputs` (what ``mskqp run --motion … --lowpass … --loads …
--start … --end …`` and ``mskqp.load_case(…, motion=…)`` give, over a model file's
``[motion]`` table) to a case:

- drivers whose names a column of the motion file holds follow it (:class:`TableLaw`);
  the others keep their law;
- the window is ``start``/``end`` when given, else the model's ``[analysis]``
  ``t_start``/``t_end`` when the file states them (or the case has no recording), else
  the motion's first and last time stamps; the grid is the ``[analysis]`` rate over the
  window when the model states a rate, else the motion's time stamps inside the window;
- the window must lie inside the motion's data and every load's data.
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace
from pathlib import Path

from ..errors import ModelError
from ..io.external_loads import GROUND
from ..motion.loads import TabulatedLoad, external_loads
from ..motion.table import Recorded, TableLaw, TimeStamps, record
from .schema import Analysis, Case, Model

# the [analysis] keys a model file may state; a case made in code states all three
ANALYSIS_KEYS = frozenset({"t_start", "t_end", "rate"})
MAX_FRAMES = 1_000_000


@dataclass(frozen=True)
class Inputs:
    """Recorded inputs of a case (each None when not given).

    ``motion``: a motion file (``.mot``/``.sto``/``.csv``); ``lowpass``: OpenSim's
    low-pass cut-off for its coordinates (Hz); ``processing``: ``spline``, ``opensim`` or
    ``smoothing`` (:mod:`mskqp.motion.processing`); ``angles``: the unit of CSV columns
    that state none (``deg``/``rad``); ``loads``: an OpenSim ExternalLoads ``.xml``;
    ``start``/``end``: the analysis window (s).
    """

    motion: Path | None = None
    lowpass: float | None = None
    processing: str | None = None
    angles: str | None = None
    loads: Path | None = None
    start: float | None = None
    end: float | None = None

    def over(self, base: Inputs) -> Inputs:
        """These inputs, each not given taken from ``base`` (a model file's)."""
        return Inputs(**{f.name: getattr(self, f.name) if getattr(self, f.name) is not None
                         else getattr(base, f.name) for f in fields(self)})

    @property
    def empty(self) -> bool:
        return all(getattr(self, f.name) is None for f in fields(self))


def drive(case: Case, inputs: Inputs = Inputs(), given: frozenset[str] = ANALYSIS_KEYS,
          table_loads: tuple[TabulatedLoad, ...] = ()) -> Case:
    """``case`` driven by ``inputs`` (module docstring); ``given``: the ``[analysis]`` keys
    its model file states; ``table_loads``: loads its ``[[forces]]`` read from tables.
    Every bad input raises :class:`~mskqp.errors.ModelError` naming its file."""
    if inputs.empty and not table_loads:
        return case
    model, motion = case.model, case.motion
    source = model.source or case.name
    recorded = None
    if inputs.motion is not None:
        recorded = record(inputs.motion, [d.name for d in model.drivers], inputs.lowpass,
                          inputs.processing, inputs.angles)
    else:
        for key in ("lowpass", "processing", "angles"):
            if getattr(inputs, key) is not None:
                raise ModelError(source, key, "applies to a recorded motion, and none is "
                                 "given: give a motion file (--motion FILE, or [motion] file)")
    loads = (*motion.loads, *table_loads,
             *(external_loads(inputs.loads) if inputs.loads is not None else ()))
    _check_loads(model, loads)
    laws = tuple(recorded.laws.get(d.name, law) if recorded else law
                 for d, law in zip(model.drivers, motion.laws))
    grid = _grid(source, motion.analysis, recorded, inputs, given)
    times = grid.times  # the frames: a rate's grid may end past t_end by rounding
    for data in {law.motion for law in laws if isinstance(law, TableLaw)}:
        data.check_window(times[0], times[-1])
    for load in loads:
        load.check_window(times[0], times[-1])
    return Case(model, replace(motion, laws=laws, analysis=grid, loads=loads,
                               recording=recorded.recording if recorded else motion.recording))


def _grid(source: str | Path, analysis: Analysis | TimeStamps, recorded: Recorded | None,
          inputs: Inputs, given: frozenset[str]) -> Analysis | TimeStamps:
    """The report grid (module docstring)."""
    own = recorded is None
    start = (inputs.start if inputs.start is not None else
             analysis.t_start if own or "t_start" in given else recorded.recording.start)
    end = (inputs.end if inputs.end is not None else
           analysis.t_end if own or "t_end" in given else recorded.recording.end)
    if not end > start:
        raise ModelError(source, "analysis window", f"ends at {end:.9g} s, not after its "
                         f"start at {start:.9g} s: give an end after the start")
    if recorded is not None and "rate" not in given:
        return TimeStamps.inside(recorded.stamps, start, end, recorded.recording.source)
    if isinstance(analysis, TimeStamps):  # a recorded grid, narrowed
        return TimeStamps.inside(analysis.times, start, end, source)
    if (start, end) == (analysis.t_start, analysis.t_end):
        return analysis
    frames = (end - start) * analysis.rate
    if not frames <= MAX_FRAMES:
        raise ModelError(source, "analysis window", f"gives {frames:.3g} frames at "
                         f"{analysis.rate:g} Hz; at most {MAX_FRAMES} per run: shorten it")
    grid = Analysis(start, end, analysis.rate)
    # a window a recording bounds may end between frames; one stated at both ends may not
    stated = own or ((inputs.start is not None or "t_start" in given)
                     and (inputs.end is not None or "t_end" in given))
    fault = grid.fault(whole=stated)
    if fault:
        raise ModelError(source, "analysis window", fault[1])
    return grid


def _check_loads(model: Model, loads: tuple[TabulatedLoad, ...]) -> None:
    """Every load acts on a body of the model, in frames of the model, with its own name."""
    bodies = [b.name for b in model.bodies]
    names = {f.name for f in model.forces}
    for load in loads:
        where = load.loads_file or load.source
        for key, frame in (("applied_to_body", load.body),
                           ("force_expressed_in_body", load.force_frame),
                           ("point_expressed_in_body", load.point_frame)):
            if frame in bodies or (frame == GROUND and key != "applied_to_body"):
                continue
            what = ("is the ground: a load on the ground moves nothing" if frame == GROUND
                    else f"is not a body of model {model.name} (bodies: {', '.join(bodies)}"
                    + (", ground" if key != "applied_to_body" else "") + ")")
            raise ModelError(where, f"load '{load.name}': {key}", f"'{frame}' {what}")
        if load.name in names:
            raise ModelError(where, f"load '{load.name}'", "another force of the model has "
                             "this name: rename one")
        names.add(load.name)

