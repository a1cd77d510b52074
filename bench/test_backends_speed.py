"""pytest-benchmark suite: every case's 201 frames through each backend and path.

Run on purpose, not in CI (``testpaths`` is ``tests``)::

    pytest bench --benchmark-autosave            # save a baseline in .benchmarks/
    pytest bench --benchmark-compare             # compare with the latest saved run

Timed: one pass through the sequence with a fresh solver, so warm starts run as
in one analysis; the QPs are built beforehand (kinematics excluded).
"""

from __future__ import annotations

from functools import cache

import numpy as np
import pytest

from mskqp.backends import available_backends, backend_paths, load_all, make_solver
from mskqp.bench.runner import REFERENCES, CaseData
from mskqp import shipped_cases

load_all()
PROFILE = "high"
SPECS = [f"{b}/{p}:{PROFILE}" for b in available_backends() if b not in REFERENCES
         for p in backend_paths(b)]


@cache
def frames(case: str, form: str) -> CaseData:
    return CaseData(case, form)


def solve_all(spec: str, data: CaseData) -> int:
    solver, x0, found = make_solver(spec), None, 0
    for qp in data.qps:
        sol = solver.solve(qp, x0)
        if sol.x is not None and np.all(np.isfinite(sol.x)):
            x0 = sol.x
        found += sol.found
    return found


@pytest.mark.parametrize("form", ["full", "reduced"])
@pytest.mark.parametrize("spec", SPECS)
@pytest.mark.parametrize("case", shipped_cases())
def test_sequence(benchmark, case, spec, form):
    if spec.startswith("quadprog") and form == "full":
        pytest.skip("quadprog refuses the full form's singular Hessian")
    data = frames(case, form)
    benchmark.group = f"{case} {form}"
    benchmark.extra_info["spec"] = spec
    found = benchmark.pedantic(solve_all, args=(spec, data), rounds=3, iterations=1)
    assert found > 0  # a sanity check only: accuracy is mskqp bench's job
