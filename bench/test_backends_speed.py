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

from mskqp.bench.runner import CaseData, Config, expand, sequence

PROFILE = "high"
# every installed backend and path that takes the form (the runs mskqp bench makes)
CONFIGS = expand(profiles=[PROFILE])


@cache
def frames(case: str, form: str) -> CaseData:
    return CaseData(case, form)


def solve_all(config: Config, data: CaseData) -> int:
    answers, _ = sequence(config, data)
    return int(np.sum(answers.found))


@pytest.mark.parametrize("config", CONFIGS, ids=lambda c: f"{c.case}-{c.spec}-{c.form}")
def test_sequence(benchmark, config):
    data = frames(config.case, config.form)
    benchmark.group = f"{config.case} {config.form}"
    benchmark.extra_info["spec"] = config.spec
    found = benchmark.pedantic(solve_all, args=(config, data), rounds=3, iterations=1)
    assert found > 0  # a sanity check only: accuracy is mskqp bench's job
