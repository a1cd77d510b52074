"""Certification's compiled kernels (mskqp.qp.certify_numba) against the numpy path.

Every measured quantity — the equality balance, the primal and dual residuals, the duality
gap, the bound violation and the a-posteriori error bound — must be the numpy path's up to
rounding (a few dozen ulps of the summed magnitudes of its terms), at the solvers'
answers and at answers perturbed so that some frames fail and some pass; the same frames
must fail with the same checks, and the bound must be inf in the same frames (its
premises failing: a multiplier of the wrong sign, a variable off its bound with z ≠ 0,
rows rank deficient on the free variables, a non-finite answer).
"""

from __future__ import annotations

from dataclasses import replace
from functools import cache

import numpy as np
import pytest

pytest.importorskip("numba")

import mskqp  # noqa: E402
from mskqp import kernels  # noqa: E402
from mskqp.pipeline import certify as certification  # noqa: E402
from mskqp.pipeline import chain  # noqa: E402
from mskqp.qp.bound import error_bound  # noqa: E402
from mskqp.qp.problem import QPBatch  # noqa: E402
from support import CASES, FULL_FORM_SOLVER  # noqa: E402

EPS = np.finfo(float).eps
ULPS = 64
# (form, reserves, solver): the default exact backend (verified answers: the error bound)
# and a QP backend in the full form (each frame's optimum solved exactly instead)
CONFIGS = [("reduced", None, None), ("reduced", 10.0, None), ("full", None, FULL_FORM_SOLVER),
           ("full", 10.0, FULL_FORM_SOLVER)]
CONFIG_IDS = ["reduced", "reduced-reserves", "full", "full-reserves"]


@cache
def captured(case: str, form: str = "reduced", reserves: float | None = None,
             solver: str | None = None, objective: str | None = None):
    """(problem, form, answers, tol) of the first backend's call to certify in ``mskqp.solve``
    (under the numpy kernels)."""
    calls = []
    original = chain.certify

    def spy(*args):
        calls.append(args)
        return original(*args)

    chain.certify = spy
    try:
        with kernels.use("numpy"):
            mskqp.solve(case, solver=solver, form=form, reserves=reserves, objective=objective)
    finally:
        chain.certify = original
    return calls[0]


def both(f, *args):
    """f(*args) under the numpy kernels and under the numba kernels."""
    with kernels.use("numpy"), np.errstate(all="ignore"):
        a = f(*args)
    with kernels.use("numba"), np.errstate(all="ignore"):
        b = f(*args)
    return a, b


def with_answers(answers, **changes):
    return replace(answers, **{k: np.array(v, dtype=float) for k, v in changes.items()})


def perturbed(answers, Q: QPBatch, seed: int = 0, held: bool = False, duals: bool = True):
    """The answers moved by a relative size from 1e-14 (first frame) to 1e-4 (last), so that
    the residuals go from rounding to far above tolerance: the variables not exactly on a
    bound (``held``: all of them; the error bound's premises then fail where a variable
    leaves its bound), the nonzero bound multipliers and the row multipliers; every fourth
    frame without duals (``duals``; its dual and gap unjudged)."""
    rng = np.random.default_rng(seed)
    F = answers.x.shape[0]
    size = np.logspace(-14, -4, F)[:, None]
    move = np.ones(answers.x.shape, dtype=bool) if held else ~(
        (answers.x == Q.lb) | (answers.x == Q.ub))
    x = answers.x + move * size * rng.uniform(-1, 1, answers.x.shape) * np.maximum(
        np.abs(answers.x), 1)
    y = answers.y * (1 + size * rng.uniform(-1, 1, answers.y.shape))
    z_box = answers.z_box + size * rng.uniform(-1, 1, answers.z_box.shape) * (answers.z_box != 0)
    if duals:
        y[::4] = np.nan
    return with_answers(answers, x=x, y=y, z_box=z_box)


# -- rounding bounds ---------------------------------------------------------------------


def _schur_parts(Q: QPBatch, k: int, x, z):
    """Frame k's free variables, balance, least-norm correction Δ and its sensitivity."""
    free = (z[k] == 0) & ~Q.pinned[k]
    A, b = Q.A[k], Q.b[k]
    balance = A @ x[k] - b
    magnitude = (np.abs(A) @ np.abs(x[k]) + np.abs(b)).max(initial=0.0)
    delta = np.zeros(Q.n)
    sensitivity = 0.0
    if A.shape[0]:
        Af = A[:, free]
        S = Af @ Af.T
        pinv = Af.T @ np.linalg.inv(S)
        delta[free] = -pinv @ balance
        sensitivity = (np.abs(pinv).sum(axis=1).max(initial=0.0) * magnitude
                       + np.abs(delta).max() * np.linalg.cond(S))
    return free, delta, sensitivity


def bound_scale(Q: QPBatch, x, mu, z, bound) -> np.ndarray:
    """(F,) the magnitudes the error bound's rounding scales with, where it is finite: the
    correction's (its sensitivity to the balance, S's conditioning) and ‖r‖/κ's terms."""
    out = np.zeros(Q.frames)
    for k in np.flatnonzero(np.isfinite(bound)):
        free, delta, sensitivity = _schur_parts(Q, k, x, z)
        moved = x[k] + delta
        terms = (np.abs(Q.p[k] * moved) + np.abs(Q.q[k]) + np.abs(Q.A[k]).T @ np.abs(mu[k])
                 + np.abs(z[k]) + Q.p[k] * sensitivity)
        kappa = Q.p[k][~Q.pinned[k]].min(initial=np.inf)
        out[k] = abs(bound[k]) + sensitivity + np.sqrt(Q.n) * terms.max() / kappa
    return out


def value_scales(problem, form: str, answers, values: np.ndarray) -> np.ndarray:
    """(F, 7) the summed magnitudes of the terms of each measured quantity (certify's
    columns), per frame: what their rounding scales with."""
    Q = problem.batch(form)
    if not problem.objective.quadratic:
        Q = certification._linearised(problem, form, Q, answers)
    x, y, zb, z = (np.nan_to_num(a) for a in (answers.x, answers.y, answers.z_box, answers.z))
    A = np.abs(Q.A)
    balance = (A @ np.abs(x)[..., None])[..., 0] + np.abs(Q.b)
    stationarity = (np.abs(Q.p * x) + np.abs(Q.q) + (A * np.abs(y)[..., None]).sum(axis=1)
                    + np.abs(zb))
    up, low = Q.support
    gap = ((np.abs(Q.p * x * x) + np.abs(Q.q * x) + np.abs(up * zb) + np.abs(low * zb)).sum(axis=1)
           + np.abs(Q.b * y).sum(axis=1))
    if Q.G is not None:
        G = np.abs(Q.G)
        balance = np.concatenate([balance, (G @ np.abs(x)[..., None])[..., 0] + np.abs(Q.h)],
                                 axis=1)
        stationarity = stationarity + (G * np.abs(z)[..., None]).sum(axis=1)
        gap = gap + np.abs(Q.h * z).sum(axis=1)
    primal = balance.max(axis=1, initial=0.0) + np.abs(x).max(axis=1, initial=0.0)
    scales = np.empty_like(values)
    scales[:, 0] = balance.max(axis=1, initial=0.0)
    scales[:, 1] = scales[:, 2] = 1.0 + np.abs(x).max(axis=1, initial=0.0)
    scales[:, 3] = primal
    scales[:, 4] = stationarity.max(axis=1, initial=0.0)
    scales[:, 5] = gap
    scales[:, 6] = 1.0 + np.abs(x).max(axis=1, initial=0.0)
    if answers.verified and form == "reduced":
        scales[:, 6] = bound_scale(Q, x, y, zb, values[:, 6])
    return scales


def assert_close(a: np.ndarray, b: np.ndarray, scale: np.ndarray, what: str) -> None:
    """a and b equal to ULPS ulps of ``scale``, inf and NaN in the same places."""
    assert np.array_equal(np.isnan(a), np.isnan(b)), f"{what}: NaN in other places"
    assert np.array_equal(np.isinf(a), np.isinf(b)), f"{what}: inf in other places"
    finite = np.isfinite(a)
    assert np.array_equal(a[~finite], b[~finite], equal_nan=True), f"{what}: inf of another sign"
    err = np.abs(a[finite] - b[finite])
    limit = ULPS * EPS * np.broadcast_to(scale, a.shape)[finite]
    assert np.all(err <= limit), (what, float(np.max(err - limit)))


def failed_checks(checks) -> dict[int, list[str]]:
    """Each failed frame's failed checks, by name (the numbers' last digits aside)."""
    return {k: [reason.split(":")[0] for reason in reasons]
            for k, reasons in checks.failures.items()}


def assert_same_checks(problem, form, answers, tol=None):
    tol = tol or certification.Tolerances()
    a, b = both(certification.certify, problem, form, answers, tol)
    scales = value_scales(problem, form, answers, a.values)
    for column, name in enumerate(certification.MEASURES):
        assert_close(b.values[:, column], a.values[:, column], scales[:, column], name)
    assert failed_checks(a) == failed_checks(b)
    assert np.array_equal(a.found, b.found)
    np.testing.assert_array_equal(a.optimum, b.optimum)
    return a, b


# -- the tests ---------------------------------------------------------------------------


@pytest.mark.parametrize("config", CONFIGS, ids=CONFIG_IDS)
@pytest.mark.parametrize("name", CASES)
def test_checks_of_the_answers_are_the_numpy_ones(name, config):
    problem, form, answers, tol = captured(name, *config)
    a, b = assert_same_checks(problem, form, answers, tol)
    assert not b.failures  # every frame certified, the same way
    if form == "reduced":  # verified answers: the error bound is measured
        assert np.all(np.isfinite(b.values[:, 6])) and np.all(b.values[:, 6] <= 1e-9)


@pytest.mark.parametrize("config", CONFIGS, ids=CONFIG_IDS)
@pytest.mark.parametrize("name", CASES)
def test_perturbed_answers_fail_and_pass_in_the_same_frames(name, config):
    problem, form, answers, tol = captured(name, *config)
    Q = problem.batch(form)
    a, b = assert_same_checks(problem, form, perturbed(answers, Q), tol)
    # the perturbations span rounding to far beyond the tolerances: both outcomes occur
    F = len(a.found)
    assert 0 < len(b.failures) < F
    assert set(range(F // 4)) - set(b.failures)  # the smallest perturbations pass
    assert set(range(F - F // 10, F)) <= set(b.failures)  # the largest fail
    assert np.isnan(b.values[::4, 4]).all() and np.isfinite(b.values[1::4, 4]).all()
    # every variable moved, those held on a bound too: bound violations, and in the
    # reduced form an infinite error bound wherever a held variable leaves its bound
    a, b = assert_same_checks(problem, form, perturbed(answers, Q, seed=3, held=True), tol)
    assert set(range(F - F // 10, F)) <= set(b.failures)
    assert (b.values[:, 1] > 1e-9).any()
    if form == "reduced":
        assert np.isinf(b.values[:, 6]).any()


def _free_moves(answers, Q: QPBatch, seed: int = 1):
    """The answers with only their free variables (z = 0, not pinned) moved, by a relative
    size from 1e-14 to 1e-5: the premises of the error bound still hold, its correction Δ
    grows from rounding to 1e-5."""
    rng = np.random.default_rng(seed)
    free = (answers.z_box == 0) & ~Q.pinned
    size = np.logspace(-14, -5, Q.frames)[:, None]
    x = answers.x + free * size * rng.uniform(-1, 1, answers.x.shape)
    return with_answers(answers, x=np.clip(x, Q.lb, Q.ub))


@pytest.mark.parametrize("reserves", [None, 10.0], ids=["plain", "reserves"])
@pytest.mark.parametrize("name", CASES)
def test_error_bound_of_moved_free_variables_is_the_numpy_one(name, reserves):
    problem, form, answers, tol = captured(name, "reduced", reserves)
    Q = problem.batch("reduced")
    moved = _free_moves(answers, Q)
    a, b = both(error_bound, Q, moved.x, moved.y, moved.z_box)
    assert np.isfinite(a).all()
    assert_close(b, a, bound_scale(Q, moved.x, moved.y, moved.z_box, a), "error bound")
    assert (a > 1e-9).any() and (a < 1e-9).any()  # some frames fail the activation check
    given = Q.rows.dot(slice(None), moved.x) - Q.b  # the balance as the caller has it
    c, d = both(error_bound, Q, moved.x, moved.y, moved.z_box, given)
    np.testing.assert_array_equal(c, a)
    assert_close(d, a, bound_scale(Q, moved.x, moved.y, moved.z_box, a), "error bound")
    # and through certification, which passes its balance on
    assert_same_checks(problem, form, moved, tol)


def _premise_failures(Q: QPBatch, answers, rng):
    """Variants of the answers (and batch) whose bound is inf in the frames they return:
    [(name, Q, x, mu, z, frames)]."""
    x, mu, z = answers.x, answers.y, answers.z_box
    F = Q.frames
    lower = np.flatnonzero(((z < 0) & ~Q.pinned).any(axis=1))  # a variable held on lb
    assert len(lower) > 10
    pick = rng.choice(lower, 10, replace=False)
    j = np.array([np.flatnonzero((z[k] < 0) & ~Q.pinned[k])[0] for k in pick])
    variants = []
    # a multiplier of the wrong sign (z > 0 on a variable at its lower bound)
    z1 = z.copy()
    z1[pick, j] = -z1[pick, j]
    variants.append(("wrong sign", Q, x, mu, z1, pick))
    # a variable off its bound with z ≠ 0
    x2 = x.copy()
    x2[pick, j] += 1e-12
    variants.append(("off its bound", Q, x2, mu, z, pick))
    # non-finite answers: x NaN, μ inf
    x3, mu3 = x.copy(), mu.copy()
    x3[pick[:5], 0] = np.nan
    mu3[pick[5:], 0] = np.inf
    variants.append(("non-finite", Q, x3, mu3, z, pick))
    # rows rank deficient on the free variables: the last row a multiple of the first
    # (one row: the row zero on the free variables)
    A = Q.A.copy()
    frames = rng.choice(F, 10, replace=False)
    for k in frames:
        if A.shape[1] > 1:
            A[k, -1] = 2.0 * A[k, 0]
        else:
            A[k, 0, z[k] == 0] = 0.0
    deficient = QPBatch(Q.p, Q.q, A, Q.b, Q.lb, Q.ub)
    variants.append(("rank deficient", deficient, x, mu, z, frames))
    return variants


@pytest.mark.parametrize("name", CASES)
def test_premise_failures_give_inf_in_the_same_frames(name):
    problem, form, answers, tol = captured(name)
    Q = problem.batch("reduced")
    rng = np.random.default_rng(2)
    for what, batch, x, mu, z, frames in _premise_failures(Q, answers, rng):
        a, b = both(error_bound, batch, x, mu, z)
        inf = np.zeros(Q.frames, dtype=bool)
        inf[frames] = True
        assert np.isinf(a[inf]).all() and np.isfinite(a[~inf]).all(), what
        assert_close(b, a, bound_scale(batch, x, mu, z, a), what)
    # through certification: the same frames fail, for the same reasons
    z1 = _premise_failures(Q, answers, np.random.default_rng(2))[0][4]
    wrong = with_answers(answers, z_box=z1)
    a, b = assert_same_checks(problem, form, wrong, tol)
    assert len(b.failures) == 10
    nan = with_answers(answers, x=np.where(np.arange(Q.frames)[:, None] % 7 == 3, np.nan,
                                           answers.x))
    a, b = assert_same_checks(problem, form, nan, tol)
    assert sorted(b.failures) == list(range(3, Q.frames, 7))
    assert all(reasons[0].startswith("finite") for reasons in b.failures.values())


def _random_batch(F: int, m: int, n: int, seed: int) -> tuple:
    """A batch of F frames of m rows over n variables and answers on it with a random
    bound pattern; the rows of every third frame nearly dependent on the free variables
    (smallest eigenvalue of the Schur matrix 1e-11 of the largest: regular), of every
    fifth a little more (1e-13: not; the threshold is 1e-12)."""
    rng = np.random.default_rng(seed)
    p = rng.uniform(0.5, 3.0, (F, n))
    lb, ub = np.zeros((F, n)), np.ones((F, n))
    ub[:, -1] = 0.0  # one pinned variable
    x = rng.uniform(0.1, 0.9, (F, n))
    held = rng.random((F, n)) < 0.3
    held[:, : m + 1] = False  # enough free variables for m rows
    x = np.where(held, lb, x)
    x[:, -1] = 0.0
    z = np.where(held, -rng.uniform(0.1, 1.0, (F, n)), 0.0)
    A = rng.standard_normal((F, m, n))
    for k in range(F):
        for gap, every in ((1e-11, 3), (1e-13, 5)):
            if k % every == 0:
                free = np.flatnonzero((z[k] == 0) & (ub[k] > lb[k]))
                U, s, Vt = np.linalg.svd(A[k][:, free], full_matrices=False)
                s[-1] = s[0] * np.sqrt(gap)
                A[k][:, free] = (U * s) @ Vt
    mu = rng.standard_normal((F, m))
    q = -(p * x + np.einsum("fen,fe->fn", A, mu) + z) + 1e-9 * rng.standard_normal((F, n))
    b = np.einsum("fen,fn->fe", A, x) + 1e-9 * rng.standard_normal((F, m))
    return QPBatch(p, q, A, b, lb, ub), x, mu, z


@pytest.mark.parametrize("m", [1, 2, 3, 4, 6])
def test_error_bound_with_many_rows_and_nearly_dependent_ones(m):
    Q, x, mu, z = _random_batch(60, m, 10, seed=m)
    a, b = both(error_bound, Q, x, mu, z)
    assert_close(b, a, bound_scale(Q, x, mu, z, a), f"{m} rows")
    if m > 1:
        assert np.isinf(a[5::15]).all() and np.isinf(a[10::15]).all()  # every fifth frame
        assert np.isfinite(a[3::15]).all()  # every third: nearly dependent, still regular


@pytest.mark.parametrize("spec", ["chain:bodies=3,mtus=4,universal=2,frames=41",
                                  "chain:bodies=4,mtus=6,universal=3,biarticular=0.5,seed=7,"
                                  "frames=41"])
def test_generated_chains_with_several_driven_angles(spec):
    # four and five reduced rows (the general eigenvalue and elimination path; the second
    # chain's rows are sparse, summed by SparseRows in the numpy path)
    problem, form, answers, tol = captured(spec)
    assert problem.batch(form).A.shape[1] >= 4
    assert_same_checks(problem, form, answers, tol)
    Q = problem.batch("reduced")
    assert_same_checks(problem, form, perturbed(answers, Q), tol)
    moved = _free_moves(answers, Q)
    a, b = both(error_bound, Q, moved.x, moved.y, moved.z_box)
    assert np.isfinite(a).all()
    assert_close(b, a, bound_scale(Q, moved.x, moved.y, moved.z_box, a), "error bound")


@pytest.mark.parametrize("objective", ["minmax", "activation:3"])
def test_inequality_rows_and_a_linearised_objective(objective):
    # minmax: rows G x ≤ h (clarabel's answers, z of the rows); activation:3: the objective
    # is not quadratic, its residuals those of the true problem linearised at the answer
    problem, form, answers, tol = captured("case5", objective=objective)
    assert (problem.batch(form).G is not None) == (objective == "minmax")
    assert_same_checks(problem, form, answers, tol)
    assert_same_checks(problem, form, perturbed(answers, problem.batch(form), duals=False), tol)


def test_data_faults_are_the_numpy_ones():
    problem, form, answers, tol = captured("case5", objective="minmax")
    Q = problem.batch(form)
    p, q, A, b = Q.p.copy(), Q.q.copy(), Q.A.copy(), Q.b.copy()
    lb, ub, G, h = Q.lb.copy(), Q.ub.copy(), Q.G.copy(), Q.h.copy()
    p[3, 1], A[5, 0, 2], b[7, 0], lb[9, 0], G[11, 0, 0] = np.inf, np.nan, -np.inf, np.nan, np.inf
    A[13, 0, 0], lb[13, 1] = np.inf, np.nan
    q[17, 0], h[19, 0], ub[21, 2] = np.nan, np.inf, np.nan
    lb[15, 0] = -np.inf  # an infinite bound is no fault
    faulty = QPBatch(p, q, A, b, lb, ub, G, h)
    idx = np.arange(0, Q.frames, 1)
    a, b_ = both(certification._data_faults, faulty, idx)
    assert a == b_ and sorted(a) == [3, 5, 7, 9, 11, 13, 17, 19, 21]
    assert "equality rows, bounds" in a[13]
    some = idx[idx % 3 != 0]
    a, b_ = both(certification._data_faults, faulty, some)
    assert a == b_ and sorted(a) == [5, 7, 11, 13, 17, 19]
    plain = QPBatch(Q.p, Q.q, Q.A, Q.b, Q.lb, Q.ub)
    a, b_ = both(certification._data_faults, plain, idx)
    assert a == b_ == {}


def test_certifying_some_frames_only():
    # a fallback's answers cover the frames the primary failed: the others keep inf
    problem, form, answers, tol = captured("case4")
    Q = problem.batch(form)
    frames = np.arange(3, Q.frames, 5)
    some = replace(answers, frames=frames)
    a, b = assert_same_checks(problem, form, perturbed(some, Q), tol)
    others = np.setdiff1d(np.arange(Q.frames), frames)
    assert np.isinf(b.values[others]).all() and not set(b.failures) - set(frames)


@pytest.mark.parametrize("name", CASES)
def test_solve_with_the_numba_kernels_certifies_every_frame_alike(name):
    a, b = both(mskqp.solve, name)
    assert a.ok and b.ok
    assert np.array_equal(a.certified, b.certified)
    problem = a.problem
    form = problem.form
    answers = captured(name)[2]
    scales = value_scales(problem, form, answers, a.run.checks.values)
    # the answers themselves may differ by rounding (the compiled Newton solve), so the
    # checks are held to rounding of their magnitudes
    for column, measure in enumerate(certification.MEASURES):
        assert_close(b.run.checks.values[:, column], a.run.checks.values[:, column],
                     scales[:, column], measure)
    assert a.run.checks.failures == b.run.checks.failures == {}
    np.testing.assert_allclose(b.a, a.a, rtol=0, atol=1e-12)


def test_arrays_of_other_shapes_are_refused():
    # the kernels read arrays unchecked: their wrappers refuse other shapes (where numpy's
    # broadcasting may accept some: μ of one column for two rows)
    problem, form, answers, tol = captured("case5")
    Q = problem.batch(form)
    assert Q.A.shape[1] == 2
    for args in ((Q, answers.x[:, :-1], answers.y, answers.z_box),
                 (Q, answers.x, answers.y[:, :1], answers.z_box),
                 (Q, answers.x, answers.y, answers.z_box, np.zeros((Q.frames, 3)))):
        with kernels.use("numba"), pytest.raises(ValueError, match="has shape"):
            error_bound(*args)
