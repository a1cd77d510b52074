"""The analysis script in examples/ runs and says what the library computes."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from support import solved

EXAMPLE = Path(__file__).resolve().parent.parent / "examples" / "one_muscle.py"


def test_one_muscle_example(tmp_path):
    pytest.importorskip("matplotlib", reason="the example plots: needs the [plot] extra")
    out = tmp_path / "e12.png"
    done = subprocess.run([sys.executable, str(EXAMPLE), str(out)], capture_output=True,
                          text=True, timeout=300, cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    r = solved("case5")
    i = r.mtu_names.index("E12")
    k = int(np.argmax(r.a[:, i]))
    assert f"E12: peak activation {r.a[k, i]:.4f} at t = {r.t[k]:.2f} s" in done.stdout
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and out.stat().st_size > 10_000
