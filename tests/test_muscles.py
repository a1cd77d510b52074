"""MTU geometry and the rigid-tendon Hill model (Silva 2003 curve set)."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from mskqp import load_case
from mskqp.kinematics.analysis import analyse
from mskqp.kinematics.fcc import FCCFormulation
from mskqp.kinematics.tree import TreeKinematics
from mskqp.curves import SILVA_2003
from mskqp.muscles import muscle_state, path_kinematics
from mskqp.kinematics.formulations import formulation_for
from support import CASE1_MTUS, case1_mtu_by_hand


@pytest.mark.parametrize("form", ["fcc", "euler"])
def test_case1_mtu_lengths_at_t0(form):
    case = load_case("case1")
    f = formulation_for(case, form)
    m = analyse(f, np.array([0.0]))
    paths = path_kinematics(case, f, m.q, m.qd)
    assert paths.l_mt[0] == pytest.approx([1.100, 1.050], abs=1e-12)


def test_curve_values_at_sample_points():
    # formulation.md's closed forms, evaluated by hand at points where they are simple.
    # f_l = exp(-x⁴ - x²/4), x = 9/4 (l̃ - 0.95): 1 at x = 0, e^-1.25 = 0.28650479686019
    # at x = ±1 (l̃ = 0.95 ± 4/9), e^-17 = 4.1399377187852e-8 at x = 2 (l̃ = 0.95 + 8/9)
    f_l = SILVA_2003.f_l
    assert f_l(np.array(0.95)) == pytest.approx(1.0, abs=1e-15)
    assert f_l(np.array([0.95 - 4 / 9, 0.95 + 4 / 9])) == pytest.approx(
        [0.2865047968601901] * 2, rel=1e-13)
    assert f_l(np.array(0.95 + 8 / 9)) == pytest.approx(4.139937718785167e-08, rel=1e-12)
    # f_v = 1 - atan(-5ṽ)/atan 5 on [-1, 0.2], with atan 5 = π/2 - atan(1/5) = 1.37340076694502:
    # 0 at ṽ = -1 (and below), 1 at 0, 1 - (π/4)/atan 5 = 0.428136213186714 at -0.2,
    # 1 - atan(2.5)/atan 5 = 0.133326572745255 at -0.5, 1 + (π/4)/atan 5 = 1.57186378681329 at
    # 0.2 and beyond (formulation.md: ≈ 1.5719)
    f_v = SILVA_2003.f_v
    assert f_v(np.array([-1.5, -1.0, 0.0])) == pytest.approx([0.0, 0.0, 1.0], abs=1e-15)
    assert f_v(np.array([-0.5, -0.2, 0.2, 0.7])) == pytest.approx(
        [0.1333265727452554, 0.4281362131867138, 1.571863786813286, 1.571863786813286],
        rel=1e-14)
    # f_PE = 8 (l̃ - 1)³ on [1, 1.63], 0 below, 2 beyond: 8 · 0.25³ = 0.125, 8 · 0.5³ = 1,
    # 8 · 0.63³ = 8 · 0.250047 = 2.000376
    f_pe = SILVA_2003.f_pe
    assert f_pe(np.array([0.5, 0.99, 1.25, 1.5, 1.63, 2.0])) == pytest.approx(
        [0.0, 0.0, 0.125, 1.0, 2.000376, 2.0], rel=1e-13, abs=1e-15)


def test_curves_are_continuous_where_their_pieces_meet():
    eps = 1e-9
    for curve, x in ((SILVA_2003.f_v, -1.0), (SILVA_2003.f_v, 0.2), (SILVA_2003.f_pe, 1.0)):
        assert abs(curve(np.array(x - eps)) - curve(np.array(x + eps))) < 1e-7
    assert SILVA_2003.f_v(np.array(0.0)) == pytest.approx(1.0, abs=1e-15)
    assert SILVA_2003.f_pe(np.array(0.99)) == 0.0
    # the active curve peaks at 0.95 and is symmetric in x = 9/4 (l - 0.95)
    ls = np.linspace(0.5, 1.5, 2001)
    assert ls[np.argmax(SILVA_2003.f_l(ls))] == pytest.approx(0.95, abs=1e-3)


TIMES = np.array([0.0, 0.25, 0.5, 1.2, 1.5])


@pytest.fixture(scope="module")
def case1_state():
    case = load_case("case1")
    f = FCCFormulation(case)
    m = analyse(f, TIMES)
    paths = path_kinematics(case, f, m.q, m.qd)
    return muscle_state(case, paths.l_mt, paths.v_mt, m.t)


def test_hand_values_of_case1_at_t0():
    # formulation.md's check: flexor l_MT = 1.100 m, extensor 1.050 m at t = 0; there
    # l_MT - l_s = l0, so l̃ = √(1 + sin²10°) = 1.01496487111971 and α = atan(sin 10°) =
    # 9.85107611658391°; v_MT = d l_MT/dθ · θ̇(0) with θ̇(0) = -π²/6 rad/s and d l_MT/dθ the
    # insertion's offset across the path: 0.075 m for the flexor, -0.100 m for the extensor
    F, E = case1_mtu_by_hand("F", 0.0), case1_mtu_by_hand("E", 0.0)
    assert (F["l_mt"], E["l_mt"]) == pytest.approx((1.100, 1.050), abs=1e-15)
    for mtu in (F, E):
        assert mtu["l_tilde"] == pytest.approx(1.0149648711197081, rel=1e-14)
        assert math.degrees(mtu["alpha"]) == pytest.approx(9.851076116583906, rel=1e-14)
    assert F["v_mt"] == pytest.approx(-0.075 * math.pi**2 / 6, rel=1e-14)
    assert E["v_mt"] == pytest.approx(0.100 * math.pi**2 / 6, rel=1e-14)


@pytest.mark.parametrize("name", ["F", "E"])
def test_fibre_kinematics_of_a_rigid_tendon(case1_state, name):
    s, i = case1_state, list(CASE1_MTUS).index(name)
    for k, t in enumerate(TIMES):
        hand = case1_mtu_by_hand(name, float(t))
        for key in ("l_mt", "v_mt", "l_m", "alpha", "l_tilde", "v_tilde"):
            assert getattr(s, key)[k, i] == pytest.approx(hand[key], rel=1e-12, abs=1e-13), (key, t)
        # the curves (checked above) at the hand state give the forces: F0 = 100 N
        f_hat = 100.0 * SILVA_2003.f_l(np.array(hand["l_tilde"])) * SILVA_2003.f_v(
            np.array(hand["v_tilde"]))
        assert s.f_hat_ce[k, i] == pytest.approx(float(f_hat), rel=1e-12)
        assert s.F_pe[k, i] == pytest.approx(100.0 * float(SILVA_2003.f_pe(
            np.array(hand["l_tilde"]))), rel=1e-12, abs=1e-13)


def test_l_tilde_stays_near_one_as_the_benchmark_designs():
    case = load_case("case2")
    f = FCCFormulation(case)
    motion = analyse(f, case.motion.analysis.times)
    paths = path_kinematics(case, f, motion.q, motion.qd)
    s = muscle_state(case, paths.l_mt, paths.v_mt, motion.t)
    assert 0.85 < s.l_tilde.min() and s.l_tilde.max() < 1.2


def test_lengthening_velocity_is_the_time_derivative_of_length():
    case = load_case("case5")
    f = FCCFormulation(case)
    h = 1e-5
    for t in (0.3, 1.1, 1.7):
        m = analyse(f, np.array([t - h, t, t + h]))
        paths = path_kinematics(case, f, m.q, m.qd)
        fd = (paths.l_mt[2] - paths.l_mt[0]) / (2 * h)
        # truncation h²/6·l''' plus Newton tolerance 1e-12/h
        assert np.allclose(paths.v_mt[1], fd, rtol=0, atol=1e-6)


@pytest.mark.parametrize("name", ["F", "E"])
def test_mtu_force_of_an_activation(case1_state, name):
    # F_MT = (a f̂_CE + F_PE) cos α (formulation.md §4) with f̂_CE, F_PE and α by hand
    s, i = case1_state, list(CASE1_MTUS).index(name)
    a = np.array([0.0, 0.3, 1.0, 0.55, 0.2])[:, None] * np.ones((1, 2))
    F = s.forces(a)
    for k, t in enumerate(TIMES):
        hand = case1_mtu_by_hand(name, float(t))
        lt, vt = np.array(hand["l_tilde"]), np.array(hand["v_tilde"])
        f_hat = 100.0 * float(SILVA_2003.f_l(lt) * SILVA_2003.f_v(vt))
        F_pe = 100.0 * float(SILVA_2003.f_pe(lt))
        assert F["F_ce"][k, i] == pytest.approx(a[k, i] * f_hat, rel=1e-12, abs=1e-14)
        assert F["F_mt"][k, i] == pytest.approx((a[k, i] * f_hat + F_pe) * math.cos(hand["alpha"]),
                                                rel=1e-12, abs=1e-14)


@pytest.mark.parametrize("name", ["case4", "case5", "chain:bodies=6,mtus=4,seed=2,universal=2"])
def test_length_rates_of_the_tree_are_the_path_jacobian_times_D(name):
    # R = ∂l_MT/∂θ from axes, centres and segment directions must equal L·∂q/∂θ
    case = load_case(name)
    f = FCCFormulation(case)
    motion = analyse(f, case.motion.analysis.times[::10])
    paths = path_kinematics(case, f, motion.q, motion.qd)
    drivers = list(range(len(case.model.drivers)))
    closed = paths.length_rates(motion, drivers)
    general = paths.length_rates(replace(motion, bodies=None), drivers)  # L D
    assert np.allclose(closed, general, rtol=0, atol=1e-13)
    # and the lengthening velocity is R θ̇

    rates = np.column_stack([law.angles(motion.t)[1] for law in case.motion.laws])
    assert np.allclose(paths.v_mt, np.einsum("fid,fd->fi", closed, rates), rtol=0, atol=1e-13)


def _dense_length_rates(paths, bodies, drivers):
    """R of every (segment, driver) pair, as n_d·((P - C_d) × ê) at each end θ_d moves:
    the dense formula the structural pairs stand for; and per (segment, driver) +1 where
    θ_d moves the end only, -1 the start only, 0 both or neither."""
    model = paths.case.model
    body_of_point = np.array([model.body_index(p.body) for m in model.mtus for p in m.points])
    moved = np.array([[b >= 0 and bodies.distal[d, b] for d in drivers] for b in body_of_point],
                     dtype=float)  # (np, nd)
    P, e, s = paths.points, paths.directions, paths.start
    n, C = bodies.axes[:, drivers], bodies.centres[:, drivers]  # (F, nd, 3)
    rate = np.zeros(e.shape[:2] + (len(drivers),))
    for end, sign in ((s + 1, 1.0), (s, -1.0)):
        arm = P[:, end, None, :] - C[:, None]  # (F, ns, nd, 3)
        rate += sign * moved[end] * np.einsum("fdk,fsdk->fsd", n, np.cross(arm, e[:, :, None]))
    return paths.per_mtu(rate), moved[s + 1] - moved[s]


@pytest.mark.parametrize("name", ["case5", "chain:bodies=6,mtus=4,seed=2,universal=2",
                                  "chain:bodies=5,mtus=3,seed=4,biarticular=1"])
def test_length_rates_by_structural_pairs_match_dense_formula_and_finite_differences(name):
    case = load_case(name)
    f = FCCFormulation(case)
    t = case.motion.analysis.times[::20]
    motion = analyse(f, t)
    paths = path_kinematics(case, f, motion.q, motion.qd)
    drivers = list(range(len(case.model.drivers)))[::-1]  # any order of the drivers
    R = paths.length_rates(motion, drivers)
    dense, change = _dense_length_rates(paths, motion.bodies, drivers)
    assert np.allclose(R, dense, rtol=0, atol=1e-15)
    # pairs whose driver moves both ends of a segment, or neither, add exactly nothing: an MTU
    # none of whose segments has one end moved by θ_d has R = 0 exactly, where the dense
    # formula leaves rounding
    per_mtu = np.add.reduceat(np.abs(change), paths.first, axis=0)  # (nm, nd)
    assert np.any(per_mtu == 0) and np.all(R[:, per_mtu == 0] == 0.0)
    assert np.max(np.abs(dense[:, per_mtu == 0])) < 1e-15
    # central differences of l_MT in each driven angle, the other angles held
    tree = TreeKinematics.of(case)
    levels = [law.angles(t) for law in case.motion.laws]
    h = 1e-6
    for j, d in enumerate(drivers):
        lengths = []
        for step in (h, -h):
            moved = [(th + step * (k == d), th1, th2) for k, (th, th1, th2) in enumerate(levels)]
            q, qd, _ = f.coordinates(tree.compose(moved, len(t)))
            lengths.append(path_kinematics(case, f, q, qd).l_mt)
        # truncation h²/6 times the third derivative of l_MT, rounding 1e-16/h
        assert np.allclose(R[:, :, j], (lengths[0] - lengths[1]) / (2 * h), rtol=0, atol=1e-9)
