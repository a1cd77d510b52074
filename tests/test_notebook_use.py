"""Using mskqp from a notebook: what the objects show of themselves, and where to look."""

from __future__ import annotations

import sys

import numpy as np
import pytest

import mskqp
from mskqp.pipeline.result import Result, Table
from support import solved, weak


def test_result_repr_names_case_frames_solver_and_peaks():
    r = solved("case5")
    text = repr(r)
    assert text.startswith("<mskqp.Result case5: 201 frames, all certified; solver exact")
    assert "reduced form, fcc" in text and "object at 0x" not in text
    for i, name in enumerate(r.mtu_names):  # each MTU's peak, as the arrays give it
        assert f"{name} {np.nanmax(r.a[:, i]):.4g}" in text


def test_result_repr_of_failed_frames_counts_them():
    r = weak()
    assert f"{len(r.failures)} FAILED" in repr(r) and "all certified" not in repr(r)


def test_peak_activation_is_a_property_like_its_neighbours():
    assert isinstance(Result.__dict__["peak_activation"], property)
    peaks = solved("case5").peak_activation
    assert peaks["E12"] == pytest.approx(np.max(solved("case5").a[:, 4]), abs=0)


@pytest.mark.parametrize("name", ["F_ce", "F_mt", "F_pe", "t", "ok", "failures", "muscles",
                                  "mtu_names", "peak_activation", "summary"])
def test_result_attributes_have_docstrings(name):
    doc = getattr(Result, name).__doc__
    assert doc and len(doc.split()) >= 4, name


def test_dir_of_the_package_is_its_public_names():
    names = dir(mskqp)
    assert names == sorted(mskqp.__all__)
    assert not {"annotations", "PackageNotFoundError", "version"} & set(names)
    for name in mskqp.__all__:
        assert getattr(mskqp, name) is not None


def test_muscle_state_repr_is_short():
    s = solved("case5").muscles
    text = repr(s)
    assert len(text) < 300 and "201 frames x 5 MTUs" in text
    assert "l_mt" in text and "f_hat_ce" in text and "[" not in text  # names, no values


def test_summary_is_a_dataframe_of_the_peaks():
    r = solved("case5")
    table = r.summary()
    pytest.importorskip("pandas")
    assert list(table.index) == r.mtu_names
    for i, name in enumerate(r.mtu_names):
        row = table.loc[name]
        k = int(np.argmax(r.a[:, i]))
        assert row["peak_a"] == r.a[k, i] and row["t_peak_a_s"] == r.t[k]
        s = r.muscles  # forces from the state and activations, independently of Result
        F_ce = r.a[:, i] * s.f_hat_ce[:, i]
        assert row["peak_F_CE_N"] == pytest.approx(F_ce.max(), rel=1e-15)
        assert row["peak_F_MT_N"] == pytest.approx(
            ((F_ce + s.F_pe[:, i]) * np.cos(s.alpha[:, i])).max(), rel=1e-14)
        assert row["peak_F_PE_N"] == pytest.approx(s.F_pe[:, i].max(), rel=1e-15)


def test_summary_without_pandas_is_a_text_table(monkeypatch):
    monkeypatch.setitem(sys.modules, "pandas", None)  # as if pandas were not installed
    r = solved("case1")
    table = r.summary()
    assert isinstance(table, Table)
    lines = str(table).splitlines()
    assert lines[0].split() == ["mtu", "peak_a", "t_peak_a_s", "peak_F_MT_N", "peak_F_CE_N",
                                "peak_F_PE_N"]
    assert [ln.split()[0] for ln in lines[1:]] == r.mtu_names
    assert float(lines[1].split()[1]) == pytest.approx(np.max(r.a[:, 0]), rel=1e-5)


def test_case_repr_names_bodies_joints_drivers_and_mtus():
    case = mskqp.load_case("case5")
    text = repr(case)
    assert text.startswith("<mskqp.Case case5 from ") and len(text) < 600
    assert "3 bodies (body1, body2, body3)" in text
    assert "J1 revolute body1-body2" in text and "theta_J2 on J2" in text
    assert "5 MTUs (F1, E1, F2, E2, E12)" in text and "201 frames" in text


def test_the_readme_library_example_runs(tmp_path, monkeypatch, capsys):
    import re
    from pathlib import Path

    pytest.importorskip("matplotlib", reason="the example draws a figure ([plot] extra)")
    readme = (Path(__file__).resolve().parent.parent / "README.md").read_text()
    block = re.search(r"Library \(no printing.*?\n```python\n(.*?)```", readme, re.S).group(1)
    monkeypatch.chdir(tmp_path)
    scope: dict = {}
    exec(compile(block, "README.md", "exec"), scope)
    assert scope["result"].ok and (tmp_path / "case5.png").stat().st_size > 20_000
    assert capsys.readouterr().out.startswith("<mskqp.Result case5: 201 frames, all certified")


def test_summary_of_failed_frames_counts_only_the_certified():
    r = weak()  # many frames infeasible: their F_PE is known, but they are not certified
    table = r.summary()
    pytest.importorskip("pandas")
    for i, name in enumerate(r.mtu_names):
        assert table.loc[name, "peak_F_PE_N"] == np.max(r.F_pe[r.certified, i])
        assert table.loc[name, "peak_a"] == np.max(r.a[r.certified, i])
