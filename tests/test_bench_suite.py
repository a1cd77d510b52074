"""The pytest-benchmark suite in bench/ (run on purpose, not in the test run) still runs:
its parametrisation is that of mskqp bench, every backend on the forms it takes."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from mskqp.backends import known_backends
from mskqp.bench.runner import expand

ROOT = Path(__file__).resolve().parent.parent
pytest.importorskip("pytest_benchmark", reason="the benchmark suite needs the [bench] extra")


def test_every_benchmark_config_is_a_form_its_backend_takes():
    configs = expand(profiles=["high"])
    assert configs and all(c.form in known_backends()[c.solver].forms for c in configs)
    assert any(c.solver == "exact" and c.form == "reduced" for c in configs)
    assert not any(c.solver in ("exact", "quadprog") and c.form == "full" for c in configs)


def test_the_benchmark_suite_runs(tmp_path):
    # the README's selection on one case, timing disabled: every test passes
    run = subprocess.run(
        [sys.executable, "-m", "pytest", str(ROOT / "bench"), "-q", "-p", "no:cacheprovider",
         "--benchmark-disable", "-k", "case1 and (native or mskqp or slsqp)",
         "--rootdir", str(ROOT)],
        cwd=tmp_path, capture_output=True, text=True, timeout=600)
    tail = run.stdout.strip().splitlines()[-1]
    assert run.returncode == 0, run.stdout[-3000:]
    assert "failed" not in tail and "passed" in tail
