"""Kinematics of both formulations: derivatives against finite differences,
constraint violations along every motion, and the initial conditions of Tables 3
and 4 (FCC-GRB unit vectors; Euler parameters and angular velocities)."""

from __future__ import annotations

from functools import cache

import numpy as np
import pytest

from mskqp import load_case
from mskqp.kinematics.analysis import analyse
from mskqp.kinematics.constraints import VectorTable
from mskqp.geometry.rotations import euler_parameters_from_rotation
from mskqp.muscles import path_kinematics
from mskqp.kinematics.formulations import formulation_for

from support import CASES, FORMULATIONS

rng = np.random.default_rng(20261213)
H = 1e-6
both = pytest.mark.parametrize("form", FORMULATIONS)


@cache
def _motion(name: str, form: str, closed_form: bool = True):
    """The motion of a shipped case, analysed once for the tests that read it."""
    case = load_case(name)
    return analyse(formulation_for(case, form), case.motion.analysis.times, closed_form=closed_form)


def _random_state(f):
    q = f.initial_guess() + 0.3 * rng.standard_normal(f.n)  # need not satisfy Φ = 0
    return q, rng.standard_normal(f.n), float(rng.uniform(0.0, 2.0))


def _fd_jacobian(fun, q):
    """Central differences of fun (on a batch of one frame), one column per coordinate."""
    return np.stack([(fun((q + H * e)[None])[0] - fun((q - H * e)[None])[0]) / (2 * H)
                     for e in np.eye(q.size)], axis=-1)


@both
@pytest.mark.parametrize("name", CASES)
def test_jacobian_and_phi_t_match_finite_differences(name, form):
    f = formulation_for(load_case(name), form)
    for _ in range(3):
        q, _, t = _random_state(f)
        T = np.array([t])
        J = f.phi_q(q[None], T)[0]
        # Rounding ~1e-16/H; truncation H²/6 times Φ's third derivative: zero for
        # FCC's quadratic Φ, ~1e-12 for the quartic Φ in Euler parameters.
        assert np.max(np.abs(J - _fd_jacobian(lambda x: f.phi(x, T), q))) < 1e-8
        phi_t_fd = (f.phi(q[None], T + H) - f.phi(q[None], T - H))[0] / (2 * H)
        assert np.max(np.abs(f.phi_t(q[None], T)[0] - phi_t_fd)) < 1e-8


@both
@pytest.mark.parametrize("name", CASES)
def test_gamma_is_minus_the_second_derivative_along_a_straight_path(name, form):
    # Along q(s) = q + s q̇, t(s) = t + s (so q̈ = 0): d²Φ/ds² = -γ(q, q̇, t).
    f = formulation_for(load_case(name), form)
    h = 1e-4
    for _ in range(3):
        q, qd, t = _random_state(f)
        phi = lambda s: f.phi((q + s * qd)[None], np.array([t + s]))[0]  # noqa: E731
        second = (phi(h) - 2 * phi(0.0) + phi(-h)) / h**2
        gamma = f.gamma(q[None], qd[None], np.array([t]))[0]
        # Truncation error h²/12·Φ'''' (drivers' trigonometric terms, Euler parameters'
        # quartic terms) and rounding 1e-16/h².
        assert np.max(np.abs(gamma + second)) < 1e-6 * (1 + np.max(np.abs(gamma)))


@both
@pytest.mark.parametrize("name", CASES)
def test_point_jacobians_and_velocity_terms_match_finite_differences(name, form):
    # Every MTU path point and external force point of the case, and body directions.
    case = load_case(name)
    f = formulation_for(case, form)
    pts = [(p.body, p.local) for m in case.model.mtus for p in m.points]
    pts += [(x.body, x.point) for x in case.model.forces]
    bodies = np.array([case.model.body_index(b) for b, _ in pts])
    local = np.array([x for _, x in pts], dtype=float)
    q, qd, _ = _random_state(f)
    points = f.point_map(bodies, local)
    C = points.jacobians(q[None])[0]
    assert np.max(np.abs(C - _fd_jacobian(points.values, q))) < 1e-8
    # ẋ = X q̇, however the formulation evaluates it
    assert np.max(np.abs(points.velocities(q[None], qd[None])[0] - C @ qd)) < 1e-12
    # Along q + s q̇ (q̈ = 0) a vector's second derivative is its velocity term Ẋ q̇.
    table = VectorTable(bodies, local, rng.uniform(size=len(bodies)) < 0.5)
    vectors = f.vector_map(table)
    x = lambda s: vectors.values((q + s * qd)[None])[0]  # noqa: E731
    h = 1e-4
    second = (x(h) - 2 * x(0.0) + x(-h)) / h**2
    assert np.max(np.abs(vectors.velocity_terms(q[None], qd[None])[0] - second)) < 1e-6


@both
@pytest.mark.parametrize("name", CASES)
def test_path_jacobian_matches_finite_differences(name, form):
    case = load_case(name)
    f = formulation_for(case, form)
    q, qd, _ = _random_state(f)
    paths = path_kinematics(case, f, q[None], qd[None])
    for j, e in enumerate(np.eye(f.n)):
        up = path_kinematics(case, f, (q + H * e)[None], qd[None]).l_mt[0]
        down = path_kinematics(case, f, (q - H * e)[None], qd[None]).l_mt[0]
        assert np.allclose(paths.L[0, :, j], (up - down) / (2 * H), rtol=0, atol=1e-8)
    assert np.allclose(paths.v_mt[0], paths.L[0] @ qd, rtol=0, atol=1e-14)


@both
@pytest.mark.parametrize("name", CASES)
@pytest.mark.parametrize("closed_form", [True, False], ids=["tree", "newton"])
def test_constraints_hold_at_every_frame(name, form, closed_form):
    motion = _motion(name, form, closed_form)
    assert motion.t.shape == (201,)
    assert np.all(motion.violation <= 1e-10), motion.violation.max(axis=0)
    # the violations are what the constraint equations give, recomputed with Φ_q
    f, t = motion.formulation, motion.t
    J = f.phi_q(motion.q, t)
    acc = np.einsum("fmn,fn->fm", J, motion.qdd) - f.gamma(motion.q, motion.qd, t)
    assert np.allclose(np.abs(acc).max(axis=1), motion.violation[:, 2], rtol=0, atol=1e-14)
    assert (motion.newton_iterations.sum() == 0) == closed_form


@both
@pytest.mark.parametrize("name", CASES)
def test_closed_form_tree_motion_is_the_newton_solution(name, form):
    # Two independent routes to the same motion: joint composition, and Newton with
    # linear solves from the file's initial pose; they agree to the Newton tolerance.
    tree, newton = _motion(name, form), _motion(name, form, closed_form=False)
    if form == "euler":  # p and -p are the same rotation
        sign = np.sign(np.einsum("fbj,fbj->fb", *(m.q.reshape(201, -1, 7)[..., 3:]
                                                  for m in (tree, newton))))
        newton_q = newton.q.reshape(201, -1, 7).copy()
        newton_q[..., 3:] *= sign[..., None]
        assert np.allclose(tree.q, newton_q.reshape(201, -1), rtol=0, atol=1e-11)
    else:
        assert np.allclose(tree.q, newton.q, rtol=0, atol=1e-11)
        assert np.allclose(tree.qd, newton.qd, rtol=0, atol=1e-10)
        assert np.allclose(tree.qdd, newton.qdd, rtol=0, atol=1e-9)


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
TABLES = [(c, TABLE_3) for c in CASES[:4]] + [("case5", TABLE_4)]


@both
@pytest.mark.parametrize("name, table", TABLES)
def test_initial_conditions_reproduce_tables_3_and_4(name, table, form):
    case = load_case(name)
    f = formulation_for(case, form)
    m = analyse(f, case.motion.analysis.times[:1])
    r, v = f.com(m.q, m.qd)
    A, omega = f.frames(m.q, m.qd)
    tol = 3e-4
    assert np.allclose(r[0], table["com"], atol=tol)
    assert np.allclose(v[0], table["v_com"], atol=tol)
    assert np.allclose(omega[0], table["omega"], atol=tol)
    for b in range(len(case.model.bodies)):
        assert np.allclose(euler_parameters_from_rotation(A[0, b]), table["euler"][b], atol=tol)
        if form == "fcc":
            uvw = m.q[0, 12 * b + 3:12 * b + 12].reshape(3, 3)  # rows u, v, w
            uvw_dot = m.qd[0, 12 * b + 3:12 * b + 12].reshape(3, 3)
            assert np.allclose(uvw, table["uvw"][b], atol=tol)
            assert np.allclose(uvw_dot, table["uvw_dot"][b], atol=tol)
        else:  # the coordinates themselves: r, e0…e3; ω' = 2Lṗ is along η here, ω' = ω
            assert np.allclose(m.q[0, 7 * b + 3:7 * b + 7], table["euler"][b], atol=tol)
            assert np.allclose(m.q[0, 7 * b:7 * b + 3], table["com"][b], atol=tol)
            w_body = f.body_angular_velocity(m.q, m.qd)[0, b]
            assert np.allclose(w_body, table["omega"][b], atol=tol)


@both
def test_initial_velocities_are_exactly_those_of_the_drivers(form):
    # Cases 1-4: θ = -(π/6)·sin(πt), so θ'(0) = -π²/6; body 2's CoM is 0.5 m from J1.
    w = np.pi**2 / 6
    for name, omega2, v2 in (("case1", -w, 0.5 * w), ("case5", w / 2, -0.25 * w)):
        f = formulation_for(load_case(name), form)
        m = analyse(f, np.array([0.0]))
        _, v = f.com(m.q, m.qd)
        _, omega = f.frames(m.q, m.qd)
        assert omega[0, 1, 1] == pytest.approx(omega2, abs=1e-12)
        assert v[0, 1, 0] == pytest.approx(v2, abs=1e-12)


@both
@pytest.mark.parametrize("name", CASES)
def test_driver_jacobian_solves_the_constraint_jacobian(name, form):
    # D = ∂q/∂θ from the closed-form tree: Φ_q D must be the driver rows of the identity,
    # and it must equal the solve the general path uses.
    tree, newton = _motion(name, form), _motion(name, form, closed_form=False)
    f = tree.formulation
    assert tree.bodies is not None and newton.bodies is None
    D = tree.driver_jacobian
    rows = [i for i, c in enumerate(f.constraints) if c.kind == "driver"]
    E = np.zeros((len(f.constraints), len(rows)))
    E[rows, np.arange(len(rows))] = 1.0
    assert np.allclose(np.einsum("fmn,fnd->fmd", tree.phi_q, D), E, rtol=0, atol=1e-13)
    if form == "fcc":
        assert np.allclose(D, newton.driver_jacobian, rtol=0, atol=1e-11)


def test_rotation_of_euler_parameters_is_G_Lt_and_a_rotation():
    from mskqp.geometry.rotations import euler_G, euler_L, rotation_from_euler_parameters

    p = rng.standard_normal((50, 4))
    A = rotation_from_euler_parameters(p)
    assert np.allclose(A, euler_G(p) @ np.swapaxes(euler_L(p), -1, -2), rtol=0, atol=1e-14)
    unit = p / np.linalg.norm(p, axis=1, keepdims=True)
    R = rotation_from_euler_parameters(unit)
    assert np.allclose(R @ np.swapaxes(R, 1, 2), np.eye(3), rtol=0, atol=1e-14)
    assert np.allclose(np.linalg.det(R), 1.0, rtol=0, atol=1e-14)
    # and back: Shepperd's method recovers ±p
    back = euler_parameters_from_rotation(R)
    assert np.allclose(np.abs(np.einsum("fj,fj->f", back, unit)), 1.0, rtol=0, atol=1e-14)


@both
@pytest.mark.parametrize("name", ["case4", "case5", "chain:bodies=6,mtus=4,seed=2,universal=2"])
def test_constraint_derivatives_by_gathered_vectors_equal_the_jacobian_products(name, form):
    # At arbitrary states (not assembled): dΦ/dt = Φ_q q̇ + Φ_t and d²Φ/dt² = Φ_q q̈ - γ
    # (Φ_q with the dense point Jacobians, checked against finite differences above),
    # while the derivatives evaluate the vectors body by body
    f = formulation_for(load_case(name), form)
    states = [_random_state(f) for _ in range(4)]
    q, qd = (np.array([s[i] for s in states]) for i in (0, 1))
    qdd, t = rng.standard_normal(q.shape), np.array([s[2] for s in states])
    phi, first, second = f.constraint_derivatives(q, qd, qdd, t)
    J = f.phi_q(q, t)
    scale = 1.0 + np.abs(J).max()
    assert np.allclose(phi, f.phi(q, t), rtol=0, atol=1e-14 * scale)
    assert np.allclose(first, np.einsum("fmn,fn->fm", J, qd) + f.phi_t(q, t),
                       rtol=0, atol=1e-13 * scale)
    assert np.allclose(second, np.einsum("fmn,fn->fm", J, qdd) - f.gamma(q, qd, t),
                       rtol=0, atol=1e-12 * scale ** 2)


@both
@pytest.mark.parametrize("name", ["case4", "case5", "chain:bodies=6,mtus=4,seed=2,universal=2"])
def test_point_values_by_body_equal_the_dense_point_jacobian(name, form):
    # ẋ = X q̇ with the dense point Jacobians X; in FCC-GRB also x = G q + g
    case = load_case(name)
    f = formulation_for(case, form)
    bodies = np.array([case.model.body_index(p.body) for m in case.model.mtus for p in m.points])
    local = np.array([p.local for m in case.model.mtus for p in m.points])
    points = f.point_map(bodies, local)
    q, qd, _ = _random_state(f)
    X = points.jacobians(q[None])[0]
    levels = points.levels(q[None], qd[None])[..., 0]  # (np, 3, 2)
    # x = Σ_j w_j (its body's r, u, v, w)_j: 4 products and 3 sums, each rounded
    rounding = 8 * np.finfo(float).eps * np.abs(q).max() * (1 + np.abs(local).sum(axis=1).max())
    assert np.allclose(levels[:, :, 0], points.values(q[None])[0], rtol=0, atol=rounding)
    assert np.allclose(levels[:, :, 1], X @ qd, rtol=0, atol=1e-13)
    if form == "fcc":
        g = np.where(bodies[:, None] >= 0, 0.0, local)
        assert np.allclose(levels[:, :, 0], X @ q + g, rtol=0, atol=1e-14)


@both
@pytest.mark.parametrize("name", ["case4", "case5", "chain:bodies=6,mtus=4,seed=2,universal=2"])
def test_driver_forces_of_a_tree_are_the_driver_jacobian_transposed(name, form):
    # Dᵀ Q from the bodies' wrenches (no D) against the product with D, for random Q
    # and a subset of the drivers in another order; and the wrenches are the adjoint of
    # the velocity coordinates, Q·q̇(v, ω) = Σ f·v + m·ω
    case = load_case(name)
    f = formulation_for(case, form)
    motion = analyse(f, case.motion.analysis.times[::25])
    Q = rng.standard_normal(motion.q.shape)
    drivers = list(range(len(case.model.drivers)))[::-1][:max(1, len(case.model.drivers) - 1)]
    D = motion.driver_jacobian[:, :, drivers]
    assert motion.bodies is not None
    assert np.allclose(motion.driver_forces(Q, drivers), np.einsum("fn,fnd->fd", Q, D),
                       rtol=0, atol=1e-13 * (1 + np.abs(D).max()))
    A = motion.bodies.A
    v, omega = rng.standard_normal((2,) + A.shape[:-1])
    force, moment = f.body_wrenches(A, Q)
    power = np.einsum("fn,fn->f", Q, f.velocity_coordinates(A, v, omega))
    assert np.allclose(power, np.einsum("fbk,fbk->f", force, v)
                       + np.einsum("fbk,fbk->f", moment, omega), rtol=0, atol=1e-12)
