"""The compiled exact dual Newton solve (mskqp.qp.dual_newton_numba) against the numpy one.

Both run the same algorithm on the same schedule, so they must agree on which frames
converge and, there, on the answer up to rounding: x and μ within a first-order rounding
bound of the exact KKT solution of the answer's active set (each of the two), and each a
KKT point to rounding. The exception is a frame whose rows are rank deficient on its free
variables (a Schur system singular to rounding): whether its LU completes, and what the
residual test makes of the μ it gives, is decided by rounding, which differs between the
hand-written elimination and LAPACK's; there the flags and the answers may differ (either
path may accept a huge μ there whose x misses A x = b: the residual test is relative to
|S| |μ|), and so may their neighbours' (which may start from their multipliers). Such
frames are built on purpose too (duplicated and zero rows), where both must decide alike.

The full form is no dual Newton problem (no curvature on its accelerations and forces:
the exact backend refuses it), so the shipped cases are compared in the reduced form,
in both formulations, with and without reserves (unbounded variables).
"""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st

pytest.importorskip("numba")

import mskqp  # noqa: E402
from mskqp import kernels  # noqa: E402
from mskqp.qp import dual_newton_numba  # noqa: E402
from mskqp.qp.dual_newton import FrameSolutions, solve_frames  # noqa: E402
from mskqp.qp.problem import QPBatch  # noqa: E402
from support import CASES, FORMULATIONS  # noqa: E402

EPS = np.finfo(float).eps
CHAINS = ("chain:bodies=5,mtus=10", "chain:bodies=6,mtus=4,seed=2,universal=2")  # m = 5, 9
FAST = settings(deadline=None, derandomize=True, database=None, max_examples=150,
                phases=(Phase.explicit, Phase.generate),
                suppress_health_check=[HealthCheck.too_slow])


def both(Q: QPBatch, max_iter: int = 50):
    """solve_frames under the numpy kernels, and the compiled kernel's answer (called
    directly: the numba kernels pass batches with sparse rows to numpy)."""
    with kernels.use("numpy"):
        a = solve_frames(Q, max_iter=max_iter)
    return a, FrameSolutions(*dual_newton_numba.solve_frames(Q, max_iter))


def _gamma(Q: QPBatch) -> float:
    """A relative rounding bound for one sum of n + m products and LU's backward error on m
    rows (each ≲ (n + m) ε; doubled, and doubled again for the products' own roundings)."""
    return 8 * (Q.n + Q.A.shape[1] + 1) * EPS


def _active(Q: QPBatch, sol, k: int):
    """Frame k's free variables (z = 0, not pinned), its weights 1/p on them (0 elsewhere)
    and S = A W Aᵀ over them: the Schur system of the answer's active set."""
    free = (sol.z[k] == 0) & ~Q.pinned[k]
    w = np.where(free, Q.inverse_p[k], 0.0)
    return free, w, (Q.A[k] * w) @ Q.A[k].T


def singular_to_rounding(Q: QPBatch, sol, k: int) -> bool:
    """Whether frame k's Schur system is within a factor 100 of the eigenvalue test's
    1e-12 (or of an LU that rounding alone completes): its acceptance is rounding's."""
    m = Q.A.shape[1]
    free, _, S = _active(Q, sol, k)
    if m == 0:
        return False
    if free.sum() < m:
        return True
    eig = np.linalg.eigvalsh(S)
    return not eig[0] > 1e-10 * eig[-1]


def rounding_bounds(Q: QPBatch, sol, k: int) -> tuple[float, float]:
    """First-order bounds on ‖μ - μ*‖₂ and ‖x - x*‖₂ for frame k's answer and the exact
    solution μ*, x* of its active set's KKT conditions.

    The computed S and r are S + δS, r + δr with |δS| ≤ γ |A| W |A|ᵀ and
    |δr| ≤ γ (|A| (|x_held| + W |q|) + |b|), the LU adds a backward error of the size of
    δS, so ‖δμ‖ ≤ ‖S⁻¹‖ γ (‖|A| W |A|ᵀ‖ ‖μ‖ + ‖ρ‖); x = -W (q + Aᵀ μ) moves by W Aᵀ δμ
    and its own roundings, γ W (|q| + |A|ᵀ |μ|)."""
    gamma, m = _gamma(Q), Q.A.shape[1]
    free, w, S = _active(Q, sol, k)
    A, q, mu, x = Q.A[k], Q.q[k], sol.mu[k], sol.x[k]
    own = gamma * np.linalg.norm(w * (np.abs(q) + np.abs(A).T @ np.abs(mu)))
    if m == 0:
        return 0.0, own
    held = np.where(free, 0.0, x)
    rho = np.abs(A) @ (np.abs(held) + w * np.abs(q)) + np.abs(Q.b[k])
    G = (np.abs(A) * w) @ np.abs(A).T
    d_mu = gamma * (np.linalg.norm(G, 2) * np.linalg.norm(mu) + np.linalg.norm(rho))
    d_mu /= np.linalg.eigvalsh(S)[0]
    return d_mu, np.linalg.norm((A * w).T, 2) * d_mu + own


def assert_kkt(Q: QPBatch, sol, k: int) -> None:
    """diag(p) x + q + Aᵀ μ + z = 0 and A x = b to rounding of their terms' magnitudes,
    x within its bounds, z of the right sign on a variable exactly on its bound."""
    gamma = _gamma(Q)
    A, x, mu, z = Q.A[k], sol.x[k], sol.mu[k], sol.z[k]
    px = Q.p[k] * x
    stationarity = px + Q.q[k] + A.T @ mu + z
    size = np.abs(px) + np.abs(Q.q[k]) + np.abs(A).T @ np.abs(mu) + np.abs(z)
    assert np.all(np.abs(stationarity) <= gamma * size), (k, stationarity, size)
    # A x - b is the residual of the Schur solve: terms up to |A| W |A|ᵀ |μ|
    w = np.where(z == 0, Q.inverse_p[k], 0.0)
    terms = np.abs(A) @ (np.abs(x) + w * (np.abs(Q.q[k]) + np.abs(A).T @ np.abs(mu)))
    assert np.all(np.abs(A @ x - Q.b[k]) <= gamma * (terms + np.abs(Q.b[k]))), k
    assert np.all((x >= Q.lb[k]) & (x <= Q.ub[k])), k
    assert np.all((z >= 0) | (x == Q.lb[k])) and np.all((z <= 0) | (x == Q.ub[k])), k


def assert_same_answer(Q: QPBatch, a, b, k: int) -> None:
    """Frame k's two answers: each a KKT point, both within rounding of the exact one."""
    assert_kkt(Q, a, k)
    assert_kkt(Q, b, k)
    (mu_a, x_a), (mu_b, x_b) = rounding_bounds(Q, a, k), rounding_bounds(Q, b, k)
    assert np.linalg.norm(a.mu[k] - b.mu[k]) <= mu_a + mu_b, k
    assert np.linalg.norm(a.x[k] - b.x[k]) <= x_a + x_b, k


def rounding_decides(Q: QPBatch, a, b, k: int) -> bool:
    """Whether an answer of frame k, or of a neighbour whose multipliers it may start from,
    is singular to rounding (either path's)."""
    return any(s.converged[j] and singular_to_rounding(Q, s, j)
               for j in range(max(k - 1, 0), min(k + 2, Q.frames)) for s in (a, b))


def assert_equal_outcomes(Q: QPBatch, a, b) -> None:
    """The same frames solved, the same answers there, except where rounding decides
    (module docstring)."""
    assert_unsolved_alike(a, b)
    for k in range(Q.frames):
        if a.converged[k] != b.converged[k]:
            assert rounding_decides(Q, a, b, k), k
        elif a.converged[k] and not (singular_to_rounding(Q, a, k)
                                     or singular_to_rounding(Q, b, k)):
            assert_same_answer(Q, a, b, k)  # the unique optimum, whatever the path


def assert_unsolved_alike(a, b) -> None:
    """The frames neither solved: NaN answers in both."""
    for s in (a, b):
        lost = ~s.converged
        assert np.isnan(s.x[lost]).all() and np.isnan(s.mu[lost]).all()
        assert np.isnan(s.z[lost]).all()


# -- the shipped cases -----------------------------------------------------------------

@pytest.mark.parametrize("reserves", [None, 10.0], ids=["muscles", "reserves"])
@pytest.mark.parametrize("formulation", FORMULATIONS)
@pytest.mark.parametrize("name", CASES)
def test_shipped_cases_equal_numpy(name, formulation, reserves):
    Q = mskqp.prepare(name, formulation=formulation, reserves=reserves).batch("reduced")
    a, b = both(Q)
    assert a.converged.all() and b.converged.all()
    assert np.array_equal(a.iterations, b.iterations)  # the same path, frame by frame
    assert np.all(np.abs(a.x - b.x) <= 1e-12 * (1 + np.abs(a.x)))
    for k in range(Q.frames):
        assert_same_answer(Q, a, b, k)


@pytest.mark.parametrize("name", CHAINS)
def test_chains_with_many_rows_equal_numpy(name):
    Q = mskqp.prepare(name).batch("reduced")
    a, b = both(Q)
    assert a.converged.all() and np.array_equal(a.converged, b.converged)
    assert np.array_equal(a.iterations, b.iterations)
    for k in range(Q.frames):
        assert_same_answer(Q, a, b, k)


@pytest.mark.parametrize("max_iter", [1, 2])
def test_frames_cut_short_are_the_same_frames(max_iter):
    # case 4 needs two iterations on half its frames and four on one: one or two leave
    # 101 frames or that one unsolved
    Q = mskqp.prepare("case4").batch("reduced")
    a, b = both(Q, max_iter=max_iter)
    assert np.array_equal(a.converged, b.converged) and np.array_equal(a.iterations,
                                                                       b.iterations)
    assert (~a.converged).sum() == {1: 101, 2: 1}[max_iter]
    assert_unsolved_alike(a, b)
    for k in np.flatnonzero(a.converged):
        assert_same_answer(Q, a, b, k)


# -- constructed problems --------------------------------------------------------------

def _random_batch(rng, F: int, n: int, m: int, pinned: float = 0.0, unbounded: float = 0.0,
                  infeasible: float = 0.0, rows: str = "random") -> QPBatch:
    """Random frames with bounds [0, 1], some variables pinned (lb = ub) or unbounded, b
    reachable from a point inside the bounds except on ``infeasible`` frames (pushed far
    out); ``rows``: "random", or on frames with m ≥ 2 "duplicate" (row 1 = row 0, a
    deficiency rounding decides) or "zero" (row 1 = 0 and b = 0 there)."""
    p = rng.uniform(0.1, 10.0, (F, n))
    q = rng.normal(0, 3, (F, n))
    A = rng.normal(size=(F, m, n))
    lb, ub = np.zeros((F, n)), np.ones((F, n))
    loose = rng.random((F, n)) < unbounded
    lb[loose], ub[loose] = -np.inf, np.inf
    pin = (rng.random((F, n)) < pinned) & ~loose
    lb[pin] = ub[pin] = rng.choice([0.0, 1.0], pin.sum())
    if m >= 2 and rows != "random":
        A[:, 1] = A[:, 0] if rows == "duplicate" else 0.0
    inside = np.clip(rng.uniform(0.1, 0.9, (F, n)), lb, ub)
    b = np.einsum("fen,fn->fe", A, inside)
    far = rng.random(F) < infeasible
    b[far] += rng.choice([-1.0, 1.0], (far.sum(), m)) * (10 + np.abs(A[far]).sum(axis=2))
    if rows == "zero" and m >= 2:
        b[:, 1] = 0.0
    return QPBatch(p, q, A, b, lb, ub)


@st.composite
def random_batches(draw):
    m = draw(st.integers(0, 3))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    return _random_batch(rng, F=draw(st.integers(1, 12)), n=draw(st.integers(1, 6)), m=m,
                         pinned=draw(st.sampled_from([0.0, 0.25])),
                         unbounded=draw(st.sampled_from([0.0, 0.2])),
                         infeasible=draw(st.sampled_from([0.0, 0.3])),
                         rows=draw(st.sampled_from(["random", "duplicate", "zero"])))


@FAST
@given(Q=random_batches())
def test_random_problems_equal_numpy(Q):
    assert_equal_outcomes(Q, *both(Q))


def test_bounds_only_frames_are_numpys_bit_for_bit():
    # m = 0: x(μ) is the clipped -q/p, elementwise arithmetic that both do alike
    rng = np.random.default_rng(3)
    Q = _random_batch(rng, F=40, n=5, m=0, pinned=0.2, unbounded=0.2)
    a, b = both(Q)
    assert a.converged.all() and a.mu.shape == b.mu.shape == (40, 0)
    for field in ("x", "z", "converged", "iterations"):
        assert np.array_equal(getattr(a, field), getattr(b, field)), field


@pytest.mark.parametrize("m", [1, 2, 3])
def test_infeasible_frames_are_given_up_alike(m):
    # b out of reach on every other frame: the dual rises forever along its Newton step
    rng = np.random.default_rng(m)
    Q = _random_batch(rng, F=30, n=5, m=m, pinned=0.2, unbounded=0.0)
    far = np.arange(30) % 2 == 1
    Q.b[far] = 10 + np.abs(Q.A[far]).sum(axis=2)  # more than any x in [0, 1] reaches
    a, b = both(Q)
    assert not a.converged[far].any() and not b.converged[far].any()
    # given up, not run to max_iter (when: rounding's, the Newton systems being singular)
    assert (a.iterations[far] < 50).all() and (b.iterations[far] < 50).all()
    assert_equal_outcomes(Q, a, b)  # (with 3 rows, pinned variables can leave too few)


def test_a_zero_row_is_never_solved_by_either():
    # its Schur systems all have a zero row: exactly singular, whatever the rounding
    rng = np.random.default_rng(5)
    Q = _random_batch(rng, F=20, n=4, m=2, rows="zero")
    a, b = both(Q, max_iter=8)
    assert not a.converged.any() and not b.converged.any()
    assert (a.iterations == 8).all() and (b.iterations == 8).all()
    assert_unsolved_alike(a, b)


def _duplicated(a0: float) -> QPBatch:
    """One frame, two copies of the row (a0, 0, 0) with b = a0/2: S = a0² [[1, 1], [1, 1]]
    on the start's pattern, exactly."""
    A = np.array([[[a0, 0.0, 0.0], [a0, 0.0, 0.0]]])
    return QPBatch(np.ones((1, 3)), np.array([[-0.2, 0.3, -0.4]]), A, A[:, :, 0] * 0.5,
                   np.zeros((1, 3)), np.ones((1, 3)))


def _stacked(*batches: QPBatch) -> QPBatch:
    return QPBatch(*(np.concatenate([getattr(B, f) for B in batches])
                     for f in ("p", "q", "A", "b", "lb", "ub")))


def test_duplicated_rows_are_decided_alike():
    # S's LU scales by the pivot's reciprocal: 49 · (1/49) ≠ 1 leaves a pivot of rounding's
    # size (the LU completes, the residual test accepts: μ not unique, Aᵀ μ and x are),
    # 25 · (1/25) = 1 an exact zero (no frame of the batch passes the residual test then:
    # the eigenvalue test judges them all)
    completes, singular = _duplicated(7.0), _duplicated(5.0)
    a, b = both(completes)
    assert a.converged[0] and b.converged[0]
    assert np.all(np.abs(a.x - b.x) <= 1e-12 * (1 + np.abs(a.x)))
    A = completes.A[0]
    assert np.allclose(A.T @ a.mu[0], A.T @ b.mu[0], rtol=1e-12, atol=0)
    a, b = both(singular)
    assert not a.converged[0] and not b.converged[0]
    regular = _random_batch(np.random.default_rng(2), F=1, n=3, m=2)
    a, b = both(_stacked(completes, regular, singular))
    assert np.array_equal(a.converged, [False, True, False])
    assert np.array_equal(b.converged, a.converged)
    assert_same_answer(_stacked(completes, regular, singular), a, b, 1)


# -- the dispatch and the numpy path ---------------------------------------------------

def test_the_kernels_choose_the_implementation(monkeypatch):
    calls = []
    original = dual_newton_numba.solve_frames

    def spy(Q, max_iter):
        calls.append(max_iter)
        return original(Q, max_iter)

    monkeypatch.setattr(dual_newton_numba, "solve_frames", spy)
    Q = mskqp.prepare("case1").batch("reduced")
    with kernels.use("numpy"):
        a = solve_frames(Q, max_iter=7)
    assert calls == []
    with kernels.use("numba"):
        b = solve_frames(Q, max_iter=7)
    assert calls == [7] and type(a) is type(b)  # the numba kernels only, on dense rows
    # rows stored sparse (a long chain): numpy's products over the nonzeros, even so
    chain = mskqp.prepare("chain:bodies=20,mtus=10").batch("reduced")
    assert Q.dense_rows and not chain.dense_rows
    with kernels.use("numpy"):
        a = solve_frames(chain)
    with kernels.use("numba"):
        b = solve_frames(chain)
    assert calls == [7] and a.x.tobytes() == b.x.tobytes()


NUMPY_UNTOUCHED = """
import sys
import mskqp
from mskqp import kernels
from mskqp.qp.dual_newton import solve_frames

batches = [mskqp.prepare(c).batch("reduced") for c in mskqp.shipped_cases()]
def answers():
    out = []
    for Q in batches:
        s = solve_frames(Q)
        out += [s.x.tobytes(), s.mu.tobytes(), s.z.tobytes(), s.converged.tobytes(),
                s.iterations.tobytes()]
    return out
assert kernels.active() == "numpy"
before = answers()
assert "mskqp.qp.dual_newton_numba" not in sys.modules and "numba" not in sys.modules
with kernels.use("numba"):
    answers()
assert "mskqp.qp.dual_newton_numba" in sys.modules
assert answers() == before
"""


def test_the_numpy_path_is_untouched_by_the_compiled_one():
    env = {k: v for k, v in os.environ.items() if k != kernels.ENVIRONMENT}
    subprocess.run([sys.executable, "-c", NUMPY_UNTOUCHED], check=True, env=env)


@pytest.mark.parametrize("name", CASES)
def test_solve_with_compiled_kernels_equals_numpy(name):
    with kernels.use("numpy"):
        a = mskqp.solve(name)
    with kernels.use("numba"):
        b = mskqp.solve(name)
    assert a.ok and b.ok  # every frame certified
    assert np.all(np.abs(a.a - b.a) <= 1e-12)
