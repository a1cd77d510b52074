"""The compiled kinematic-violation check (mskqp.kinematics.violation_numba) against the
numpy one: the same max |Φ|, |Φ_q q̇ + Φ_t|, |Φ_q q̈ - γ| per frame up to rounding, at the
analysed motions and far from them, the same frames flagged, and the same solves."""

from __future__ import annotations

import copy
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

pytest.importorskip("numba")

import mskqp  # noqa: E402
from mskqp import kernels, load_case  # noqa: E402
from mskqp.kinematics import violation_numba  # noqa: E402
from mskqp.kinematics.analysis import POSITION_TOL, _violation, analyse  # noqa: E402
from mskqp.kinematics.constraints import VectorConstraints  # noqa: E402
from mskqp.kinematics.euler import EulerVectors, Normalisation  # noqa: E402
from mskqp.kinematics.fcc import LinearVectors  # noqa: E402
from mskqp.kinematics.formulations import formulation_for  # noqa: E402

from support import CASES, FORMULATIONS, solved  # noqa: E402

FOUR_BAR = str(Path(__file__).parent / "models" / "four_bar.toml")  # a closed loop: Newton's
CHAINS = ("chain:bodies=5,mtus=10", "chain:bodies=6,mtus=4,seed=2,universal=2")
MODELS = CASES + CHAINS
# Every monomial of a constraint level goes through at most about 30 roundings in either
# path (the vector map's sums, a dot product, the coefficient, the term and group sums),
# each of at most eps/2 of it: the two paths differ by at most ~30 eps of the summed
# magnitudes of the monomials; 64 eps leaves a factor two.
ULPS = 64
EPS = np.finfo(float).eps
both = pytest.mark.parametrize("form", FORMULATIONS)


def _numpy(f, q, qd, qdd, t):
    with kernels.use("numpy"):
        return _violation(f, q, qd, qdd, t)


def _numba(f, q, qd, qdd, t):
    with kernels.use("numba"):
        return _violation(f, q, qd, qdd, t)


class _Levels:
    """A vector map that gives fixed levels (nv, 3, 3, F)."""

    def __init__(self, levels):
        self._levels = levels

    def levels(self, q, qd, qdd=None):
        return self._levels


def _absolute_coefficients(block: VectorConstraints):
    """|s|·|c|, |s|·|c'|, |s|·|c''| with c' and c'' as sums of their monomials' magnitudes."""
    def coefficients(t):
        nt = len(block.t_s)
        c, c1, c2 = np.ones((nt, len(t))), np.zeros((nt, len(t))), np.zeros((nt, len(t)))
        for d, law in enumerate(block.laws):
            th, th1, th2 = law.angles(t)
            C, S, w1, w2 = np.abs(np.cos(th)), np.abs(np.sin(th)), np.abs(th1), np.abs(th2)
            i = np.flatnonzero((block.t_drv == d) & (block.t_kind == 1))
            j = np.flatnonzero((block.t_drv == d) & (block.t_kind == 2))
            c[i], c1[i], c2[i] = C, S * w1, C * w1**2 + S * w2
            c[j], c1[j], c2[j] = S, C * w1, S * w1**2 + C * w2
        s = np.abs(block.t_s)[:, None]
        return s * c, s * c1, s * c2
    return coefficients


def _absolute_levels(vectors, q, qd, qdd):
    """The vector levels (nv, 3, 3, F) with every product and sum of the map taken in
    magnitude: Σ |G| |q| (+ |g|) in FCC-GRB, ½ Σ |p||T||p| + |r| and so on with Euler
    parameters."""
    q, qd, qdd = np.abs(q), np.abs(qd), np.abs(qdd)
    if isinstance(vectors, LinearVectors):
        G = np.abs(vectors.G)
        X = np.stack([np.einsum("vkn,fn->vkf", G, x) for x in (q, qd, qdd)], axis=2)
        X[:, :, 0] += np.abs(vectors.g)[:, :, None]
        return X
    assert isinstance(vectors, EulerVectors)
    a = copy.copy(vectors)
    a.T, a.TS = np.abs(vectors.T), np.abs(vectors.TS)  # Sp, Sr, p_fixed are already ≥ 0
    return a.levels(q, qd, qdd)


def _magnitudes(f, q, qd, qdd, t):
    """Per frame and level, the largest over the constraint rows of the summed magnitudes
    of the monomials that make up the row (the scale of its rounding), (F, 3)."""
    out = np.zeros((q.shape[0], 3))
    for block in f._blocks:
        if isinstance(block, VectorConstraints):
            a = copy.copy(block)
            a.t_s, a.l_s, a.const = np.abs(block.t_s), np.abs(block.l_s), np.abs(block.const)
            a._coefficients = _absolute_coefficients(block)
            a.map = _Levels(_absolute_levels(block.map, q, qd, qdd))
            levels = a.derivatives(q, qd, qdd, t)
        else:
            assert isinstance(block, Normalisation)
            p, pd, pdd = block.derivatives(np.abs(q), np.abs(qd), np.abs(qdd), t)
            levels = (p + 2.0, pd, pdd)  # pᵀp - 1 in magnitude: pᵀp + 1
        out = np.maximum(out, np.stack([x.max(axis=1) for x in levels], axis=1))
    return out


def _assert_close(f, q, qd, qdd, t, compiled=None, reference=None):
    compiled = _numba(f, q, qd, qdd, t) if compiled is None else compiled
    reference = _numpy(f, q, qd, qdd, t) if reference is None else reference
    bound = ULPS * EPS * _magnitudes(f, q, qd, qdd, t)
    assert compiled.shape == reference.shape == (q.shape[0], 3)
    worst = np.abs(compiled - reference) / bound
    assert np.all(np.abs(compiled - reference) <= bound), float(np.max(worst))
    return compiled, reference


def _analysed(name, form):
    case = load_case(name)
    f = formulation_for(case, form)
    with kernels.use("numpy"):
        return f, analyse(f, case.motion.times)


def _perturbed(k, seed, scale=1e-2):
    rng = np.random.default_rng(seed)
    return (k.q + scale * rng.standard_normal(k.q.shape),
            k.qd + rng.standard_normal(k.q.shape), k.qdd + 10.0 * rng.standard_normal(k.q.shape))


@both
@pytest.mark.parametrize("name", MODELS)
def test_compiled_violation_equals_numpy_at_the_analysed_motion(name, form):
    # assembled frames: both paths at rounding level, and equal to each other within it
    f, k = _analysed(name, form)
    compiled, reference = _assert_close(f, k.q, k.qd, k.qdd, k.t)
    assert np.all(compiled <= POSITION_TOL) and np.all(reference <= POSITION_TOL)
    assert np.array_equal(reference, k.violation)  # what analyse kept is the numpy check


@both
@pytest.mark.parametrize("name", MODELS)
def test_compiled_violation_equals_numpy_far_from_the_motion(name, form):
    # random q, q̇, q̈ around the motion: every level violated far above rounding
    f, k = _analysed(name, form)
    for seed in range(3):
        q, qd, qdd = _perturbed(k, seed)
        compiled, reference = _assert_close(f, q, qd, qdd, k.t)
        assert np.all(reference.min(axis=0) > 1e-4)
        assert np.all(compiled.min(axis=0) > 1e-4)


@both
@pytest.mark.parametrize("name", CASES + CHAINS[:1])
def test_compiled_violation_flags_the_frames_numpy_flags(name, form):
    # a few frames moved by 1e-8: above POSITION_TOL in both checks, and only those
    f, k = _analysed(name, form)
    moved = [0, 57, len(k.t) - 1]
    q = k.q.copy()
    q[moved] += 1e-8 * np.random.default_rng(3).standard_normal((len(moved), f.n))
    compiled, reference = _assert_close(f, q, k.qd, k.qdd, k.t)
    for v in (compiled, reference):
        assert np.flatnonzero(v.max(axis=1) > POSITION_TOL).tolist() == moved
        assert np.all(v[moved].max(axis=1) > 1e-10)


@both
def test_compiled_violation_propagates_nan_as_numpy(form):
    # a non-finite coordinate makes its frame's check NaN in both (numpy's max propagates
    # it), so that frame is not taken for assembled. Per level, the numpy path with Euler
    # parameters spreads a NaN further (its dense picks of p and r multiply every coordinate
    # of the frame, 0·NaN = NaN): the compiled levels are NaN where the coordinate enters
    f, k = _analysed("case5", form)
    q, qd, qdd = k.q.copy(), k.qd.copy(), k.qdd.copy()
    bad = [4, 9, 13]
    q[4, 0], qd[9, 1], qdd[13, f.n - 1] = np.nan, np.nan, np.nan
    compiled, reference = _numba(f, q, qd, qdd, k.t), _numpy(f, q, qd, qdd, k.t)
    assert np.flatnonzero(np.isnan(compiled).any(axis=1)).tolist() == bad
    assert np.flatnonzero(np.isnan(reference).any(axis=1)).tolist() == bad
    assert np.isnan(compiled[bad, [0, 1, 2]]).all()  # the level the coordinate first enters
    assert np.all(np.isnan(reference)[np.isnan(compiled)])
    if form == "fcc":  # x = G q + g everywhere in both
        assert np.array_equal(np.isnan(compiled), np.isnan(reference))
    finite = ~np.isnan(reference).any(axis=1)
    assert np.all(np.abs(compiled[finite] - reference[finite])
                  <= ULPS * EPS * _magnitudes(f, q, qd, qdd, k.t)[finite])


@both
@pytest.mark.parametrize("name", CASES + (FOUR_BAR, CHAINS[1]))
@pytest.mark.parametrize("closed_form", [True, False])
def test_analysis_with_compiled_kernels_equals_numpy(name, form, closed_form):
    # the check decides which frames Newton solves: the same frames, the same coordinates
    # (the four-bar is a closed loop, solved by Newton on every frame either way)
    case = load_case(name)
    f = formulation_for(case, form)
    with kernels.use("numpy"):
        a = analyse(f, case.motion.times, closed_form=closed_form)
    with kernels.use("numba"):
        b = analyse(f, case.motion.times, closed_form=closed_form)
    for x, y in ((a.q, b.q), (a.qd, b.qd), (a.qdd, b.qdd),
                 (a.newton_iterations, b.newton_iterations)):
        assert np.array_equal(x, y)
    assert (a.bodies is None) == (b.bodies is None)
    _assert_close(f, a.q, a.qd, a.qdd, a.t, compiled=b.violation, reference=a.violation)


class Blocks:
    def __init__(self, blocks):
        self._blocks = blocks


def test_a_block_of_another_kind_is_checked_by_its_own_derivatives():
    # a block the kernels do not know (here a Normalisation subclass) is evaluated by its own
    # derivatives and joins the maxima; a formulation without blocks is left to numpy
    f, k = _analysed("case4", "euler")
    own = type("OwnNormalisation", (Normalisation,), {})
    norm = copy.copy(f._blocks[0])
    norm.__class__ = own
    other = Blocks((norm, f._blocks[1]))
    q, qd, qdd = _perturbed(k, 7)
    plan = violation_numba._plan(other)
    assert [type(b).__name__ for b in plan] == ["_OwnBlock", "_EulerBlock"]
    assert violation_numba._plan(other) is plan  # built once per formulation
    unkept = SimpleNamespace(_blocks=other._blocks)  # no weak reference: built each time
    assert np.array_equal(violation_numba.violation(unkept, q, qd, qdd, k.t),
                          violation_numba.violation(other, q, qd, qdd, k.t))
    _assert_close(f, q, qd, qdd, k.t, compiled=violation_numba.violation(other, q, qd, qdd, k.t))

    class Opaque:  # a formulation with constraint derivatives but no blocks
        constraint_derivatives = staticmethod(f.constraint_derivatives)

    assert violation_numba.violation(Opaque(), q, qd, qdd, k.t) is None
    assert np.array_equal(_numba(Opaque(), q, qd, qdd, k.t), _numpy(f, q, qd, qdd, k.t))


def test_compiled_violation_takes_any_layout():
    # non-contiguous and read-only coordinates give the same numbers as contiguous ones
    f, k = _analysed("case3", "fcc")
    q, qd, qdd = _perturbed(k, 11)
    wide = np.zeros((q.shape[0], 2 * q.shape[1]))
    wide[:, ::2] = q
    fixed = qdd.copy()
    fixed.flags.writeable = False
    expected = _numba(f, q, qd, qdd, k.t)
    assert np.array_equal(_numba(f, wide[:, ::2], np.asfortranarray(qd), fixed, k.t), expected)


@both
@pytest.mark.parametrize("name", CASES)
def test_solve_with_compiled_kernels_equals_numpy(name, form):
    # end to end: every frame certified, the same activations and kinematic violations
    reference = solved(name, mskqp.DEFAULT_FORM, form)
    with kernels.use("numba"):
        result = mskqp.solve(name, formulation=form)
    assert result.ok and np.all(result.certified)
    assert np.max(np.abs(result.a - reference.a)) <= 1e-12
    motion = result.problem.motion
    _assert_close(motion.formulation, motion.q, motion.qd, motion.qdd, motion.t,
                  compiled=result.kinematic_violation, reference=reference.kinematic_violation)
