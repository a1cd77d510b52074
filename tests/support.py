"""Helpers shared by the tests: each shipped case is solved once per session."""

from __future__ import annotations

import tempfile
from functools import cache
from pathlib import Path

import mskqp

CASES = ("case1", "case2", "case3", "case4", "case5")
FORMULATIONS = ("fcc", "euler")


FULL_FORM_SOLVER = "proxqp:tight"  # the default exact backend solves the reduced form only


def solver_for(form: str) -> str | None:
    """The solver the tests use for a QP form: the default one, or a full-form backend."""
    return FULL_FORM_SOLVER if form == "full" else None


@cache
def solved(case: str, form: str = mskqp.DEFAULT_FORM, formulation: str = "fcc") -> mskqp.Result:
    return mskqp.solve(case, solver=solver_for(form), form=form, formulation=formulation)


@cache
def case_text(name: str) -> str:
    """The text of a shipped case file."""
    return Path(mskqp.load_case(name).model.source).read_text()


def edited(*pairs: tuple[str, str], name: str = "case1") -> str:
    """A shipped case file's text with each ``old`` replaced once by ``new`` (``old``
    must occur: an edit that silently does nothing would test nothing)."""
    text = case_text(name)
    for old, new in pairs:
        assert old in text, old
        text = text.replace(old, new, 1)
    return text


# case 1 with muscles 100 times weaker (F0 = 1 N): it cannot hold its motion
WEAK_EDIT = ("F0 = 100.0", "F0 = 1.0")


@cache
def weak_path() -> Path:
    """The weak case 1 as a file (name ``weak``), written once per session."""
    path = Path(tempfile.mkdtemp()) / "weak.toml"
    path.write_text(case_text("case1").replace(*WEAK_EDIT))
    return path


@cache
def weak(reserves: float | None = None, form: str = "full") -> mskqp.Result:
    return mskqp.solve(weak_path(), reserves=reserves, form=form, solver=solver_for(form))


def opensim_or_skip():
    """The opensim module (the [opensim] extra), quiet and writing no opensim.log; else skip."""
    import pytest

    osim = pytest.importorskip("opensim", reason="OpenSim checks need the [opensim] extra")
    osim.Logger.removeFileSink()
    osim.Logger.setLevelString("warn")
    return osim


def with_model(case: mskqp.Case, **changes) -> mskqp.Case:
    """``case`` with its model's fields replaced (its motion kept)."""
    from dataclasses import replace

    return replace(case, model=replace(case.model, **changes))
