"""pytest-benchmark suite of the peers comparison: mskqp's default path against its peers,
per case, and points of the scaling study. Run on purpose, not in CI (``testpaths`` is ``tests``)::

    pytest bench/test_peers_speed.py --benchmark-autosave    # a baseline in .benchmarks/
    pytest bench/test_peers_speed.py --benchmark-compare     # against the latest saved run

Groups: ``peers <case>`` (``mskqp.solve`` on the loaded case in a warm process, with the
numpy kernels and, where numba is installed, the compiled ones; SLSQP over
the case's frames from prepared data; OpenSim's StaticOptimization with loading, setup
and ``tool.run()``, if installed) and ``scaling`` (``mskqp.solve`` on generated chains).
BLAS is held to one thread, as in ``mskqp bench peers``.
"""

from __future__ import annotations

import pytest

from mskqp import kernels, load_case, prepare, shipped_cases, solve
from mskqp.bench import nlp, opensim_peer
from mskqp.bench.machine import blas_limits

SCALING = ("chain:bodies=20,mtus=10,seed=1",  # the target: 200 MTUs, ≤ 1 ms per frame
           "chain:bodies=2,mtus=4,frames=10001")  # 10⁴ frames of a small model


@pytest.fixture(scope="module", autouse=True)
def one_blas_thread():
    with blas_limits(1):
        yield


@pytest.mark.parametrize("case", shipped_cases())
def test_mskqp_default_path(benchmark, case):
    c = load_case(case)
    solve(c)  # warm: imports and first-call costs stay out of the timing
    benchmark.group = f"peers {case}"
    result = benchmark.pedantic(solve, args=(c,), rounds=5, iterations=1)
    assert result.ok


@pytest.mark.parametrize("case", shipped_cases())
def test_mskqp_numba_kernels(benchmark, case):
    pytest.importorskip("numba")
    c = load_case(case)
    with kernels.use("numba"):
        solve(c)  # warm: numba's import and machine code (compiled or cached) stay out
        benchmark.group = f"peers {case}"
        result = benchmark.pedantic(solve, args=(c,), rounds=5, iterations=1)
    assert result.ok


@pytest.mark.parametrize("case", shipped_cases())
def test_slsqp_baseline(benchmark, case):
    so = prepare(case)
    frames = nlp.nlp_frames(so)
    benchmark.group = f"peers {case}"
    run = benchmark.pedantic(nlp.solve_sequence, args=(frames, so.nm, so.star, case),
                             rounds=3, iterations=1)
    assert run.x.shape[0] == so.frames


@pytest.mark.parametrize("case", shipped_cases())
def test_opensim_static_optimization(benchmark, case, tmp_path):
    osim = opensim_peer.opensim_module()
    if osim is None:
        pytest.skip("OpenSim's timings need the [opensim] extra")
    c = load_case(case)
    files = opensim_peer.export(c, tmp_path / "models")
    benchmark.group = f"peers {case}"
    rounds = iter(range(100))
    run = benchmark.pedantic(lambda: opensim_peer.static_optimization(
        osim, c, files, tmp_path / f"run{next(rounds)}"), rounds=3, iterations=1)
    assert run.ok and run.frames == c.motion.times.size


@pytest.mark.parametrize("spec", SCALING)
def test_scaling_point(benchmark, spec):
    case = load_case(spec)
    solve(load_case("chain:bodies=2,mtus=2,frames=11"))  # warm
    benchmark.group = "scaling"
    benchmark.extra_info["mtus"] = len(case.model.mtus)
    benchmark.extra_info["frames"] = int(case.motion.analysis.times.size)
    result = benchmark.pedantic(solve, args=(case,), rounds=2, iterations=1)
    assert result.certified.sum() > 0  # a sanity check: certification is the tests' job
