"""The trials of a plan, each named by its content.

A trial is one model, one motion, one set of parameter values and the solver options.
Its id is the first 16 hex digits of the SHA-256 of a canonical text of all four (the
model driven by its motion as :func:`~.adapter.case_text` writes it, recorded data by
a digest of their content, the parameter settings sorted by MTU
and parameter, numbers written exactly) and of the mskqp version: the same trial gets
the same id in every process on every machine, a changed model file, option or
parameter gets a new one, and a trial is never mistaken for another (2⁶⁴ names; a study
of a million trials collides with probability about 3·10⁻⁸).
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from ..errors import MskqpError
from ..io.version import __version__
from ..model import Case
from . import adapter
from .plan import Plan
from .sampling import dimensions, points

ID_DIGITS = 16


@dataclass(frozen=True)
class Trial:
    """``model`` and ``motion`` as the plan names them (motion ``""``: the model's own);
    ``parameters``: (trials.csv column, sampled number) pairs; ``case``: the model with
    them applied; ``options``: keyword arguments of :func:`mskqp.solve`."""

    id: str
    model: str
    motion: str
    parameters: tuple[tuple[str, float], ...]
    case: Case
    options: dict[str, Any]


def case_digest(case: Case) -> str:
    """The SHA-256 of a case's canonical text (computed once per model and motion)."""
    return hashlib.sha256(adapter.case_text(case).encode("utf-8")).hexdigest()


def trial_id(case: str, settings: Sequence[adapter.Setting], options: dict[str, Any]) -> str:
    """The id of a trial of the case of :func:`case_digest` ``case``."""
    parameters = sorted([s.mtu or "", s.parameter, "scale" if s.scale else "value", s.value]
                        for s in settings)
    document = {"mskqp": __version__, "case": case, "parameters": parameters,
                "options": {k: list(v) if isinstance(v, tuple) else v
                            for k, v in sorted(options.items())}}
    text = json.dumps(document, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode("utf-8")).hexdigest()[:ID_DIGITS]


def expand(plan: Plan) -> list[Trial]:
    """Every trial of the plan in plan order (models, then motions, then samples); a trial
    identical in content to an earlier one (a repeated value, a model listed twice) is
    listed once. Loads every model with every motion, so a model, motion or sample the
    plan cannot use fails here."""
    trials: list[Trial] = []
    seen: set[str] = set()
    for i, spec in enumerate(plan.models):
        for j, motion in enumerate(plan.motions or ("",)):
            try:
                base = adapter.load_model(spec, plan.folder, motion or None, plan.inputs)
            except MskqpError as exc:
                raise plan.error(item_of(i, j, motion), str(exc)) from None
            trials.extend(_samples(plan, spec, motion, base, seen, item_of(i, j, motion)))
    return trials


def item_of(i: int, j: int, motion: str) -> str:
    return f"models[{i}]" + (f" with motions[{j}]" if motion else "")


def _samples(plan: Plan, spec: str, motion: str, base: Case, seen: set[str],
             item: str) -> list[Trial]:
    """The trials of one model and motion not in ``seen`` (which gains their ids)."""
    trials = []
    reloaded: dict[tuple[tuple[str, float], ...], tuple[Case, str]] = {}

    def loaded(settings: list[adapter.Setting]) -> tuple[Case, str]:
        """The case and its digest, the motion processed as the settings say."""
        given = tuple((s.parameter, s.value) for s in settings
                      if s.parameter in adapter.MOTION_PARAMETERS)
        if given not in reloaded:
            case = base
            if given:
                try:
                    case = adapter.load_model(spec, plan.folder, motion or None,
                                              {**plan.inputs, **dict(given)})
                except MskqpError as exc:
                    raise plan.error(item, str(exc)) from None
            case = adapter.settled(case, plan.options)[0]
            reloaded[given] = case, case_digest(case)
        return reloaded[given]

    options = adapter.settled(base, plan.options)[1]
    if plan.sample is None:
        samples: list[tuple[tuple[tuple[str, float], ...], list[adapter.Setting]]] = \
            [((), [])]
    else:
        dims = dimensions(plan, spec, adapter.mtu_names(base))
        drawn = points(plan.sample, dims, spec, plan)
        samples = [(tuple((d.column, float(x)) for d, x in zip(dims, row)),
                    [s for d, x in zip(dims, row) for s in d.settings(float(x))])
                   for row in drawn]
    for parameters, settings in samples:
        case, digest = loaded(settings)
        tid = trial_id(digest, settings, options)
        if tid not in seen:
            seen.add(tid)
            trials.append(Trial(tid, spec, motion, parameters,
                                adapter.apply_parameters(case, settings), options))
    return trials
