"""An independent check of the physics of both formulations, written from scratch
here in joint space.

The benchmark's motions are planar (xz plane) rotations about y. For every
driven joint, the muscle moment about the joint axis, computed from mskqp's MTU
forces on path points placed by elementary rotations, must equal the moment that
the motion needs: Σ over the distal bodies of I_y·α + ((r_c - p) × m a_c)_y minus
the moments of gravity and external loads about the joint point p.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

import mskqp
from mskqp import load_case
from support import CASES, FORMULATIONS, solved

G = np.array([0.0, 0.0, -9.81])


def rot_y(beta: float) -> np.ndarray:
    c, s = math.cos(beta), math.sin(beta)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def drot_y(beta: float) -> np.ndarray:
    c, s = math.cos(beta), math.sin(beta)
    return np.array([[-s, 0, c], [0, 0, 0], [-c, 0, -s]])


def joint_angles(name: str, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Absolute angles of bodies 1..n about y, with rates and accelerations."""
    if name == "case5":
        w = math.pi / 2
        th, thd, thdd = (math.pi / 6) * math.sin(w * t), (math.pi / 6) * w * math.cos(w * t), \
            -(math.pi / 6) * w * w * math.sin(w * t)
        return (np.array([0, th, th - math.pi / 2]), np.array([0, thd, thd]),
                np.array([0, thdd, thdd]))
    w = math.pi
    th = -(math.pi / 6) * math.sin(w * t)
    thd = -(math.pi / 6) * w * math.cos(w * t)
    thdd = (math.pi / 6) * w * w * math.sin(w * t)
    return np.array([0, th]), np.array([0, thd]), np.array([0, thdd])


def chain(name: str, t: float):
    """Per body: origin-of-frame position, rotation, CoM velocity and acceleration,
    for a chain hinged at body-local (0,0,0.5) of each child to the parent's (0,0,-0.5)
    (case 5: J2 at body-2 (0,0,-0.5) and body-3 (0,0,0.25))."""
    beta, betad, betadd = joint_angles(name, t)
    tops = [0.5, 0.5, 0.25]
    r, v, a, R = [], [], [], []
    joint = np.zeros(3)
    jv, ja = np.zeros(3), np.zeros(3)
    for i in range(len(beta)):
        Ri, dRi = rot_y(beta[i]), drot_y(beta[i])
        top = np.array([0, 0, tops[i]])
        r.append(joint - Ri @ top)
        v.append(jv - betad[i] * dRi @ top)
        # d²(R top)/dt² = β̈ R' top + β̇² R'' top, R'' top = -R top in the xz plane
        a.append(ja - (betadd[i] * dRi @ top - betad[i] ** 2 * Ri @ top))
        R.append(Ri)
        bottom = np.array([0, 0, -0.5])
        joint = r[-1] + Ri @ bottom
        jv = v[-1] + betad[i] * dRi @ bottom
        ja = a[-1] + betadd[i] * dRi @ bottom - betad[i] ** 2 * Ri @ bottom
    return np.array(r), np.array(v), np.array(a), R, betadd


def required_moment(case, name: str, t: float, joint: int) -> float:
    """y-moment the muscles must supply at joint ``joint`` (1 or 2)."""
    r, _, a, R, alpha = chain(name, t)
    p = r[joint - 1] + R[joint - 1] @ np.array([0, 0, -0.5])  # joint centre on the parent
    total = 0.0
    for b in range(joint, len(case.model.bodies)):
        body = case.model.bodies[b]
        inertial = body.inertia[1] * alpha[b] + np.cross(r[b] - p, body.mass * a[b])[1]
        gravity = np.cross(r[b] - p, body.mass * G)[1]
        total += inertial - gravity
    for force in case.model.forces:
        b = [x.name for x in case.model.bodies].index(force.body)
        point = r[b] + R[b] @ np.asarray(force.point)
        total -= np.cross(point - p, np.asarray(force.vector))[1]
    return total


def muscle_moment(case, name: str, t: float, forces: np.ndarray, joint: int) -> np.ndarray:
    """Moment (3-vector) of the MTU tensions on the bodies distal to ``joint``."""
    r, _, _, R, _ = chain(name, t)
    p = r[joint - 1] + R[joint - 1] @ np.array([0, 0, -0.5])
    index = {b.name: i for i, b in enumerate(case.model.bodies)}
    total = np.zeros(3)
    for F, mtu in zip(forces, case.model.mtus):
        pts = [(index[q.body], r[index[q.body]] + R[index[q.body]] @ np.asarray(q.local))
               for q in mtu.points]
        for (b1, p1), (b2, p2) in zip(pts, pts[1:]):
            distal1, distal2 = b1 >= joint, b2 >= joint
            if distal1 == distal2:
                continue  # both ends on one side: no moment across this joint
            end, other = (p1, p2) if distal1 else (p2, p1)
            pull = F * (other - end) / np.linalg.norm(other - end)
            total += np.cross(end - p, pull)
    return total


@pytest.mark.parametrize("form", FORMULATIONS)
@pytest.mark.parametrize("name", CASES)
def test_muscle_moments_balance_the_motion(name, form):
    case = load_case(name)
    result = solved(name, formulation=form)
    joints = (1, 2) if name == "case5" else (1,)
    for k in range(0, len(result.t), 5):
        t = float(result.t[k])
        for j in joints:
            need = required_moment(case, name, t, j)
            have = muscle_moment(case, name, t, result.F_mt[k], j)
            # mskqp's EOM residual is below 1e-8 N; moment arms are below 1 m
            assert have[1] == pytest.approx(need, abs=1e-8), (t, j)
            if name == "case4":
                # the frontal moment (about x, the universal joint's first arm) must vanish:
                # gravity and inertia of a motion in the xz plane have none
                assert abs(have[0]) < 1e-8


# -- a closed loop: the four-bar of tests/models/four_bar.toml, by planar geometry -------------
# In the xz plane, points as (x, z): the crank turns about A, the rocker about D; the coupler
# joins B (crank end) and C (rocker end). Every body is 1 kg with I_yy = 0.1 kg·m².

FOUR_BAR = Path(__file__).parent / "models" / "four_bar.toml"
A, D, C0 = np.array([0.0, -1.0]), np.array([1.0, -1.0]), np.array([1.0, -2.0])
CRANK, COUPLER, ROCKER = 1.2, math.hypot(1.0, 0.2), 1.0
MTUS = {"F": 0.075, "E": -0.075}  # x of the origin (frame, z = -0.5) and insertion (crank)


def _turn(v, theta: float) -> np.ndarray:
    """(x, z) turned by theta about +y."""
    return np.array([v[0] * math.cos(theta) + v[1] * math.sin(theta),
                     -v[0] * math.sin(theta) + v[1] * math.cos(theta)])


def _turned_by(v0, v) -> float:
    """The angle about +y that turns direction v0 into v (both in the xz plane), in (-π, π]."""
    return math.atan2(v[0] * v0[1] - v[1] * v0[0], v[0] * v0[0] + v[1] * v0[1])


def four_bar_pose(theta: float) -> tuple[np.ndarray, np.ndarray]:
    """CoMs (x, z) of crank, coupler and rocker, and their angles about +y from the start,
    at crank angle theta: C where the circles about B and D meet, on the start's branch."""
    B = A + _turn((0.0, -CRANK), theta)
    d = np.linalg.norm(B - D)
    along = (d**2 + ROCKER**2 - COUPLER**2) / (2 * d)
    e = (B - D) / d
    n = np.array([-e[1], e[0]])
    C = min((D + along * e + s * math.sqrt(ROCKER**2 - along**2) * n for s in (1, -1)),
            key=lambda c: np.linalg.norm(c - C0))
    coms = np.array([A + _turn((0.0, -0.6), theta), (B + C) / 2, (C + D) / 2])
    angles = np.array([theta, _turned_by((1.0, 0.2), C - B), _turned_by((0.0, -1.0), C - D)])
    return coms, angles


def _mtu_length(x: float, theta: float) -> float:
    # origin on the frame at (x, -0.5); insertion on the crank 0.1 m below A at θ = 0
    return float(np.linalg.norm(A + _turn((x, -0.1), theta) - np.array([x, -0.5])))


def _derivative(f, x: float, h: float) -> np.ndarray:
    return (np.asarray(f(x + h)) - np.asarray(f(x - h))) / (2 * h)


def _generalized_mass(theta: float) -> float:
    """M(θ) of T = ½ M(θ) θ̇²: Σ m |dr/dθ|² + I_yy (dφ/dθ)², kg·m²."""
    dr = _derivative(lambda x: four_bar_pose(x)[0], theta, 1e-5)
    dphi = _derivative(lambda x: four_bar_pose(x)[1], theta, 1e-5)
    return float(np.sum(dr**2) + 0.1 * np.sum(dphi**2))


@pytest.mark.parametrize("form", FORMULATIONS)
def test_a_closed_loop_is_solved_and_its_muscles_drive_it(form):
    r = mskqp.solve(FOUR_BAR, formulation=form)
    assert r.ok and r.certified.all()  # every frame certified
    assert r.problem.motion.newton_iterations.sum() > 0  # a loop: no closed-form tree
    assert np.max(r.kinematic_violation) < 1e-10
    assert np.nanmax(r.a[:, 0]) > 0.005 and np.nanmax(r.a[:, 1]) > 0.005  # both at work
    amplitude = math.radians(30.0)
    for k in range(0, 201, 10):
        t = float(r.t[k])
        theta = amplitude * math.sin(math.pi * t)
        theta_dot = amplitude * math.pi * math.cos(math.pi * t)
        theta_ddot = -amplitude * math.pi**2 * math.sin(math.pi * t)
        # Newton's loop closure is the geometry's: crank, coupler, rocker CoMs
        coms, _ = four_bar_pose(theta)
        assert np.allclose(r.com[0][k, 1:][:, [0, 2]], coms, rtol=0, atol=1e-9), t
        # Lagrange for the one degree of freedom: the moment the crank needs is
        # M θ̈ + ½ M' θ̇² + V' (V = Σ m g z), and the MTUs give Σ -F_MT dl_MT/dθ
        need = (_generalized_mass(theta) * theta_ddot
                + 0.5 * _derivative(_generalized_mass, theta, 1e-4) * theta_dot**2
                + _derivative(lambda x: 9.81 * np.sum(four_bar_pose(x)[0][:, 1]), theta, 1e-6))
        have = sum(-r.F_mt[k, i] * _derivative(lambda th: _mtu_length(x, th), theta, 1e-6)
                   for i, x in enumerate(MTUS.values()))
        # M' by central differences (h = 1e-4) of M, itself by differences (h = 1e-5): their
        # rounding reaches about 1e-6 N·m, on terms of up to 15 N·m
        assert have == pytest.approx(need, abs=1e-5), t
