"""docs/opensim.md's table of how far OpenSim's static optimization is from mskqp's default
answer, measured again on OpenSim 4.6 itself: the documented magnitudes stay true."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from mskqp.bench import opensim_peer
from mskqp.io.storage import read_storage
from support import opensim_or_skip, solved

DOC = Path(__file__).resolve().parent.parent / "docs" / "opensim.md"
ROW = re.compile(r"^\| (case\d) \| ([\d.]+) \| (\S+), t = ([\d.]+) s \| ([\d.]+), ([\d.]+) \|$",
                 re.M)


def _opensim(name: str, tmp_path: Path) -> tuple[np.ndarray, np.ndarray]:
    """OpenSim's activations and MTU forces (F, nm) on the exported case, in mskqp's order."""
    osim = opensim_or_skip()
    r = solved(name)
    files = opensim_peer.export(r.case, tmp_path / "model")
    run = opensim_peer.static_optimization(osim, r.case, files, tmp_path / "so")
    assert run.ok and run.frames == len(r.t)
    out = []
    for kind in ("activation", "force"):
        table = read_storage(tmp_path / "so" / f"{name}_StaticOptimization_{kind}.sto")
        assert np.allclose(table.time, r.t, atol=1e-8)
        out.append(np.column_stack([table.column(m) for m in r.mtu_names]))
    return out[0], out[1]


ROWS = ROW.findall(DOC.read_text())


def test_the_documented_table_covers_every_shipped_case():
    assert [row[0] for row in ROWS] == ["case1", "case2", "case3", "case4", "case5"]


@pytest.mark.parametrize("row", ROWS, ids=[row[0] for row in ROWS])
def test_documented_difference_to_opensim(row, tmp_path):
    name, largest, mtu, t, ours, theirs = row
    r = solved(name)
    a_osim, F_osim = _opensim(name, tmp_path)
    diff = np.abs(a_osim - r.a)
    k, i = np.unravel_index(np.argmax(diff), diff.shape)
    # the table's three decimals (half a unit of the last one, and as much again for OpenSim
    # builds that differ in their last digits)
    assert diff[k, i] == pytest.approx(float(largest), abs=1e-3)
    assert (r.mtu_names[i], round(float(r.t[k]), 2)) == (mtu, float(t))
    assert r.a[k, i] == pytest.approx(float(ours), abs=1e-3)
    assert a_osim[k, i] == pytest.approx(float(theirs), abs=1e-3)
    if name == "case5":  # F1: inactive in both, passive MTU force 3.89 N against 0.14 N
        j = r.mtu_names.index("F1")
        peak = int(np.argmax(r.F_mt[:, j]))
        assert r.F_mt[peak, j] == pytest.approx(3.89, abs=5e-3) and r.t[peak] == 1.0
        assert r.muscles.l_tilde[peak, j] == pytest.approx(1.17, abs=5e-3)
        assert np.max(r.a[:, j]) == 0.0 and np.max(a_osim[:, j]) < 0.01
        assert np.max(F_osim[:, j]) == pytest.approx(0.14, abs=5e-3)
