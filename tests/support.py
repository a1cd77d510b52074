"""Helpers shared by the tests: each shipped case is solved once per session."""

from __future__ import annotations

from functools import cache

import mskqp

CASES = ("case1", "case2", "case3", "case4", "case5")
FORMULATIONS = ("fcc", "euler")


@cache
def solved(case: str, form: str = "full", formulation: str = "fcc") -> mskqp.Result:
    return mskqp.solve(case, form=form, formulation=formulation)


def opensim_or_skip():
    """The opensim module (the [opensim] extra), quiet and writing no opensim.log; else skip."""
    import pytest

    osim = pytest.importorskip("opensim", reason="OpenSim checks need the [opensim] extra")
    osim.Logger.removeFileSink()
    osim.Logger.setLevelString("warn")
    return osim
