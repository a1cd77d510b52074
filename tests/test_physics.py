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

import numpy as np
import pytest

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
