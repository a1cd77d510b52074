"""MTU geometry and the rigid-tendon Hill model (Silva 2003 curve set)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mskqp import load_case
from mskqp.kinematics.analysis import analyse
from mskqp.kinematics.fcc import FCCFormulation
from mskqp.muscles import SILVA_2003, muscle_state, path_kinematics
from mskqp.kinematics.formulations import formulation_for


@pytest.mark.parametrize("form", ["fcc", "euler"])
def test_case1_mtu_lengths_at_t0(form):
    case = load_case("case1")
    f = formulation_for(case, form)
    m = analyse(f, np.array([0.0]))
    paths = path_kinematics(case, f, m.q, m.qd)
    assert paths.l_mt[0] == pytest.approx([1.100, 1.050], abs=1e-12)


def test_curve_values_at_sample_points():
    assert SILVA_2003.f_l(np.array(0.95)) == pytest.approx(1.0, abs=1e-15)
    assert SILVA_2003.f_v(np.array(0.2)) == pytest.approx(1 + math.pi / (4 * math.atan(5)),
                                                          abs=1e-15)
    assert SILVA_2003.f_v(np.array(0.2)) == pytest.approx(1.5719, abs=1e-4)
    assert SILVA_2003.f_pe(np.array(1.63)) == pytest.approx(8 * 0.63**3, abs=1e-14)  # 2.000376
    assert SILVA_2003.f_pe(np.array(1.63)) == pytest.approx(2.0, abs=1e-3)


def test_curves_are_continuous_where_their_pieces_meet():
    eps = 1e-9
    for curve, x in ((SILVA_2003.f_v, -1.0), (SILVA_2003.f_v, 0.2), (SILVA_2003.f_pe, 1.0)):
        assert abs(curve(np.array(x - eps)) - curve(np.array(x + eps))) < 1e-7
    assert SILVA_2003.f_v(np.array(0.0)) == pytest.approx(1.0, abs=1e-15)
    assert SILVA_2003.f_pe(np.array(0.99)) == 0.0
    # the active curve peaks at 0.95 and is symmetric in x = 9/4 (l - 0.95)
    ls = np.linspace(0.5, 1.5, 2001)
    assert ls[np.argmax(SILVA_2003.f_l(ls))] == pytest.approx(0.95, abs=1e-3)


def test_fibre_kinematics_of_a_rigid_tendon():
    case = load_case("case2")
    f = FCCFormulation(case)
    motion = analyse(f, case.motion.analysis.times)
    paths = path_kinematics(case, f, motion.q, motion.qd)
    s = muscle_state(case, paths.l_mt, paths.v_mt, motion.t)
    for i, mtu in enumerate(case.model.mtus):
        h = mtu.l0 * math.sin(mtu.alpha0)
        # fibre, tendon and thickness form a right triangle with angle α at the tendon
        assert np.allclose(s.l_m[:, i] * np.sin(s.alpha[:, i]), h, rtol=0, atol=1e-15)
        assert np.allclose(s.l_m[:, i] * np.cos(s.alpha[:, i]), paths.l_mt[:, i] - mtu.l_s,
                           rtol=0, atol=1e-15)
        assert np.allclose(s.f_hat_ce[:, i], mtu.F0 * s.f_l[:, i] * s.f_v[:, i], rtol=1e-15)
    # l̃ close to 1 through the motion, as the benchmark designs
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


def test_mtu_force_is_linear_in_activation():
    case = load_case("case3")
    f = FCCFormulation(case)
    m = analyse(f, case.motion.analysis.times[:5])
    paths = path_kinematics(case, f, m.q, m.qd)
    s = muscle_state(case, paths.l_mt, paths.v_mt, m.t)
    a1, a2 = np.full((5, 4), 0.2), np.full((5, 4), 0.7)
    F = lambda a: s.forces(a)["F_mt"]  # noqa: E731
    assert np.allclose(F(0.5 * (a1 + a2)), 0.5 * (F(a1) + F(a2)), rtol=1e-14)
    assert np.allclose(F(np.zeros((5, 4))), s.F_pe * np.cos(s.alpha), rtol=1e-15)


@pytest.mark.parametrize("name", ["case4", "case5", "chain:bodies=6,mtus=4,seed=2,universal=2"])
def test_length_rates_of_the_tree_are_the_path_jacobian_times_D(name):
    # R = ∂l_MT/∂θ from axes, centres and segment directions must equal L·∂q/∂θ
    case = load_case(name)
    f = FCCFormulation(case)
    motion = analyse(f, case.motion.analysis.times[::10])
    paths = path_kinematics(case, f, motion.q, motion.qd)
    drivers = list(range(len(case.model.drivers)))
    closed = paths.length_rates(motion.driver_jacobian, motion.bodies, drivers)
    general = paths.length_rates(motion.driver_jacobian, None, drivers)
    assert np.allclose(closed, general, rtol=0, atol=1e-13)
    # and the lengthening velocity is R θ̇

    rates = np.column_stack([law.angles(motion.t)[1] for law in case.motion.laws])
    assert np.allclose(paths.v_mt, np.einsum("fid,fd->fi", closed, rates), rtol=0, atol=1e-13)
