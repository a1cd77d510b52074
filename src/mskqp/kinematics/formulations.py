"""The multibody formulations, by name."""

from __future__ import annotations

from functools import lru_cache

from ..model.schema import Case
from .base import Formulation
from .euler import EulerFormulation
from .fcc import FCCFormulation

FORMULATIONS: dict[str, type] = {"fcc": FCCFormulation, "euler": EulerFormulation}


@lru_cache(maxsize=32)
def formulation_for(case: Case, name: str = "fcc") -> Formulation:
    """The multibody formulation ``name`` of a case: ``"fcc"`` (FCC-GRB) or ``"euler"``
    (Cartesian coordinates with Euler parameters).

    A formulation holds only what the (immutable) case fixes — constraint terms, mass
    matrix, point matrices — so one is built per case and reused by later solves."""
    if name not in FORMULATIONS:
        raise ValueError(f"unknown formulation '{name}'; choose one of {', '.join(FORMULATIONS)}")
    return FORMULATIONS[name](case)
