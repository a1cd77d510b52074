"""Helpers shared by the tests: each shipped case is solved once per session."""

from __future__ import annotations

from functools import cache

import mskqp

CASES = ("case1", "case2", "case3", "case4", "case5")
FORMULATIONS = ("fcc", "euler")


FULL_FORM_SOLVER = "proxqp:tight"  # the default exact backend solves the reduced form only


@cache
def solved(case: str, form: str = mskqp.DEFAULT_FORM, formulation: str = "fcc") -> mskqp.Result:
    solver = FULL_FORM_SOLVER if form == "full" else None
    return mskqp.solve(case, solver=solver, form=form, formulation=formulation)


def opensim_or_skip():
    """The opensim module (the [opensim] extra), quiet and writing no opensim.log; else skip."""
    import pytest

    osim = pytest.importorskip("opensim", reason="OpenSim checks need the [opensim] extra")
    osim.Logger.removeFileSink()
    osim.Logger.setLevelString("warn")
    return osim
