"""What static optimization minimises, as a model file or a run names it.

Objective names (the problem layer builds the term, :mod:`mskqp.problem.objectives`):

  stress        Σ w_i (F_M,i/PCSA_i)², the total squared muscle stress (the default)
  activation    Σ w_i a_i², OpenSim's default criterion
  activation:P  Σ w_i a_i^P for a real P ≥ 1 (``activation:2`` is ``activation``)
  minmax        the largest activation, ties broken by the least Σ w_i a_i²

w_i are the MTUs' weights (1 unless a model file gives them).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

KINDS = ("stress", "activation", "minmax")
DEFAULT_OBJECTIVE = "stress"
NAMES = "stress, activation, activation:P (a real P ≥ 1), minmax"


@dataclass(frozen=True)
class ObjectiveSpec:
    """A parsed objective name: ``kind`` (one of :data:`KINDS`) and, for ``activation``,
    its exponent P (2 for plain ``activation``)."""

    kind: str
    exponent: float | None = None

    @property
    def name(self) -> str:
        """The canonical name: ``activation`` for P = 2, ``activation:P`` otherwise."""
        if self.kind != "activation" or self.exponent == 2.0:
            return self.kind
        return f"activation:{self.exponent:g}"


def parse_objective(text: object) -> ObjectiveSpec:
    """The objective a name gives; ValueError (one line, naming the known ones) otherwise."""
    if not isinstance(text, str):
        raise ValueError(f"an objective is a name ({NAMES}), got {text!r}")
    kind, colon, exponent = text.strip().partition(":")
    if kind not in KINDS:
        raise ValueError(f"unknown objective '{text}'; known: {NAMES}")
    if kind != "activation":
        if colon:
            raise ValueError(f"objective '{kind}' takes no exponent; known: {NAMES}")
        return ObjectiveSpec(kind)
    if not colon:
        return ObjectiveSpec(kind, 2.0)
    try:
        p = float(exponent)
    except ValueError:
        p = math.nan
    if not (math.isfinite(p) and p >= 1.0):
        raise ValueError(f"objective '{text}': the exponent P of activation:P must be a finite "
                         "number of at least 1, e.g. activation:3")
    return ObjectiveSpec(kind, p)
