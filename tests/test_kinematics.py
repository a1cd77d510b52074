"""FCC-GRB kinematics: derivatives against finite differences, constraint
violations along every motion, and the initial conditions of Tables 3 and 4."""

from __future__ import annotations

import numpy as np
import pytest

from mskqp import load_case
from mskqp.kinematics.analysis import analyse
from mskqp.kinematics.fcc import FCCFormulation
from mskqp.kinematics.rotations import euler_parameters_from_rotation
from mskqp.muscles import path_kinematics

from support import CASES

rng = np.random.default_rng(20261213)
H = 1e-6


def _random_state(f):
    q = f.initial_guess() + 0.3 * rng.standard_normal(f.n)  # need not satisfy Φ = 0
    return q, rng.standard_normal(f.n), float(rng.uniform(0.0, 2.0))


@pytest.mark.parametrize("name", CASES)
def test_jacobian_and_phi_t_match_finite_differences(name):
    f = FCCFormulation(load_case(name))
    for _ in range(3):
        q, _, t = _random_state(f)
        T = np.array([t])
        J = f.phi_q(q[None], T)[0]
        J_fd = np.column_stack([
            (f.phi((q + H * e)[None], T)[0] - f.phi((q - H * e)[None], T)[0]) / (2 * H)
            for e in np.eye(f.n)])
        # Central differences of a quadratic Φ are exact up to rounding (~1e-16/H).
        assert np.max(np.abs(J - J_fd)) < 1e-8
        phi_t_fd = (f.phi(q[None], T + H) - f.phi(q[None], T - H))[0] / (2 * H)
        assert np.max(np.abs(f.phi_t(q[None], T)[0] - phi_t_fd)) < 1e-8


@pytest.mark.parametrize("name", CASES)
def test_gamma_is_minus_the_second_derivative_along_a_straight_path(name):
    # Along q(s) = q + s q̇, t(s) = t + s (so q̈ = 0): d²Φ/ds² = -γ(q, q̇, t).
    f = FCCFormulation(load_case(name))
    h = 1e-4
    for _ in range(3):
        q, qd, t = _random_state(f)
        phi = lambda s: f.phi((q + s * qd)[None], np.array([t + s]))[0]  # noqa: E731
        second = (phi(h) - 2 * phi(0.0) + phi(-h)) / h**2
        gamma = f.gamma(q[None], qd[None], np.array([t]))[0]
        # Truncation error h²/12·Φ'''' (drivers' trigonometric terms) and rounding 1e-16/h².
        assert np.max(np.abs(gamma + second)) < 1e-6 * (1 + np.max(np.abs(gamma)))


@pytest.mark.parametrize("name", CASES)
def test_path_jacobian_matches_finite_differences(name):
    case = load_case(name)
    f = FCCFormulation(case)
    q, qd, _ = _random_state(f)
    paths = path_kinematics(case, f, q[None], qd[None])
    for j, e in enumerate(np.eye(f.n)):
        up = path_kinematics(case, f, (q + H * e)[None], qd[None]).l_mt[0]
        down = path_kinematics(case, f, (q - H * e)[None], qd[None]).l_mt[0]
        assert np.allclose(paths.L[0, :, j], (up - down) / (2 * H), rtol=0, atol=1e-8)
    assert np.allclose(paths.v_mt[0], paths.L[0] @ qd, rtol=0, atol=1e-14)


@pytest.mark.parametrize("name", CASES)
def test_constraints_hold_at_every_frame(name):
    case = load_case(name)
    motion = analyse(FCCFormulation(case), case.analysis.times)
    assert motion.t.shape == (201,)
    assert np.all(motion.violation <= 1e-10), motion.violation.max(axis=0)


# Tables 3 and 4 of the benchmark description, FCC-GRB velocities read column-wise.
# Printed with 4 decimals and a little off in the last digit: the exact values are
# 0.5·π²/6 = 0.82247 (printed 0.8224) and π²/6 = 1.64493 (printed 1.6447), so the
# tables are matched to 3e-4 and the exact values separately to 1e-12.
TABLE_3 = {
    "com": [[0, 0, -0.5], [0, 0, -1.5]],
    "v_com": [[0, 0, 0], [0.8224, 0, 0]],
    "euler": [[1, 0, 0, 0], [1, 0, 0, 0]],
    "omega": [[0, 0, 0], [0, -1.6447, 0]],
    "uvw": [np.eye(3), np.eye(3)],
    "uvw_dot": [np.zeros((3, 3)), [[0, 0, 1.6447], [0, 0, 0], [-1.6447, 0, 0]]],
}
TABLE_4 = {
    "com": [[0, 0, -0.5], [0, 0, -1.5], [0.25, 0, -2.0]],
    "v_com": [[0, 0, 0], [-0.4112, 0, 0], [-0.8224, 0, -0.2056]],
    "euler": [[1, 0, 0, 0], [1, 0, 0, 0], [0.7071, 0, -0.7071, 0]],
    "omega": [[0, 0, 0], [0, 0.8224, 0], [0, 0.8224, 0]],
    "uvw": [np.eye(3), np.eye(3), [[0, 0, 1], [0, 1, 0], [-1, 0, 0]]],
    "uvw_dot": [np.zeros((3, 3)), [[0, 0, -0.8224], [0, 0, 0], [0.8224, 0, 0]],
                [[0.8224, 0, 0], [0, 0, 0], [0, 0, 0.8224]]],
}


@pytest.mark.parametrize("name, table", [(c, TABLE_3) for c in CASES[:4]] + [("case5", TABLE_4)])
def test_initial_conditions_reproduce_tables_3_and_4(name, table):
    case = load_case(name)
    f = FCCFormulation(case)
    m = analyse(f, case.analysis.times[:1])
    r, v = f.com(m.q, m.qd)
    A, omega = f.frames(m.q, m.qd)
    tol = 3e-4
    assert np.allclose(r[0], table["com"], atol=tol)
    assert np.allclose(v[0], table["v_com"], atol=tol)
    assert np.allclose(omega[0], table["omega"], atol=tol)
    for b in range(len(case.bodies)):
        assert np.allclose(euler_parameters_from_rotation(A[0, b]), table["euler"][b], atol=tol)
        uvw = m.q[0, 12 * b + 3:12 * b + 12].reshape(3, 3)  # rows u, v, w
        uvw_dot = m.qd[0, 12 * b + 3:12 * b + 12].reshape(3, 3)
        assert np.allclose(uvw, table["uvw"][b], atol=tol)
        assert np.allclose(uvw_dot, table["uvw_dot"][b], atol=tol)


def test_initial_velocities_are_exactly_those_of_the_drivers():
    # Cases 1-4: θ = -(π/6)·sin(πt), so θ'(0) = -π²/6; body 2's CoM is 0.5 m from J1.
    w = np.pi**2 / 6
    for name, omega2, v2 in (("case1", -w, 0.5 * w), ("case5", w / 2, -0.25 * w)):
        f = FCCFormulation(load_case(name))
        m = analyse(f, np.array([0.0]))
        _, v = f.com(m.q, m.qd)
        _, omega = f.frames(m.q, m.qd)
        assert omega[0, 1, 1] == pytest.approx(omega2, abs=1e-12)
        assert v[0, 1, 0] == pytest.approx(v2, abs=1e-12)
