"""An independent oracle for generated chains: forward kinematics by elementary rotations
and inverse dynamics by central differences of the poses, sharing no code with mskqp's
kinematics (which the tests check against it)."""

from __future__ import annotations

from typing import Any

import numpy as np

from mskqp.model.schema import GROUND, Case

_FD_STEP = 1e-4  # s, time step of the finite-difference accelerations


def _rot(axis: int, angle: np.ndarray) -> np.ndarray:
    """Right-hand rotations by ``angle`` (T,) about base axis ``axis``: (T, 3, 3)."""
    c, s = np.cos(angle), np.sin(angle)
    R = np.zeros(angle.shape + (3, 3))
    i, j = (axis + 1) % 3, (axis + 2) % 3
    R[..., axis, axis] = 1.0
    R[..., i, i], R[..., j, j] = c, c
    R[..., j, i], R[..., i, j] = s, -s
    return R


class ChainKinematics:
    """Closed-form poses of a generated chain from its driver laws, written independently
    of mskqp's kinematics.

    Body i's frame is its parent's times Rot_y(θ) (revolute about η) or Rot_x(φ)·Rot_y(θ)
    (universal: parent arm ξ, then child arm η), the conventions of mskqp's joints and
    drivers; the tests check these poses against mskqp's position analysis.
    """

    def __init__(self, case: Case):
        self.case, self.ell = case, float(case.model.bodies[0].length)
        self.laws = {(d.joint, d.coordinate): d for d in case.model.drivers}

    def angles(self, t: np.ndarray) -> dict[str, np.ndarray]:
        return {d.name: self.case.law(k).angles(t)[0]
                for k, d in enumerate(self.case.model.drivers)}

    def pose(self, t: np.ndarray, angles: dict[str, np.ndarray] | None = None
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Orientations (T, N, 3, 3), CoMs (T, N, 3) and joint centres (T, N, 3) at ``t``."""
        angles = self.angles(t) if angles is None else angles
        T, N = len(t), len(self.case.model.bodies)
        R, p, c = np.zeros((T, N, 3, 3)), np.zeros((T, N, 3)), np.zeros((T, N, 3))
        half = np.array([0.0, 0.0, self.ell / 2])
        parent_R, tip = np.broadcast_to(np.eye(3), (T, 3, 3)), np.zeros((T, 3))
        for i, joint in enumerate(self.case.model.joints):
            turn = _rot(1, angles[self.laws[(joint.name, "axis2" if joint.type == "universal"
                                              else "axis1")].name])
            if joint.type == "universal":
                turn = _rot(0, angles[self.laws[(joint.name, "axis1")].name]) @ turn
            R[:, i] = parent_R @ turn
            c[:, i] = tip
            p[:, i] = tip - R[:, i] @ half
            parent_R, tip = R[:, i], p[:, i] - R[:, i] @ half
        return R, p, c

    def lengths(self, mtus: list[dict[str, Any]], R: np.ndarray, p: np.ndarray) -> np.ndarray:
        """l_MT (T, nm) of MTUs given as documents, at poses R, p."""
        index = {b.name: i for i, b in enumerate(self.case.model.bodies)}
        out = np.zeros((R.shape[0], len(mtus)))
        for m, mtu in enumerate(mtus):
            P = [np.broadcast_to(pt["local"], (R.shape[0], 3)) if pt["body"] == GROUND
                 else p[:, index[pt["body"]]] + R[:, index[pt["body"]]] @ pt["local"]
                 for pt in mtu["points"]]
            out[:, m] = sum(np.linalg.norm(b - a, axis=1) for a, b in zip(P, P[1:]))
        return out

    def joint_moments(self, t: np.ndarray) -> dict[str, np.ndarray]:
        """Per driver, the generalized force (N·m) its coordinate needs at times ``t``:
        gravity and inertia of the bodies beyond the joint, by central differences."""
        h = _FD_STEP
        steps = np.arange(-2, 3)
        R, p, c = (x.reshape((len(t), 5) + x.shape[1:])
                   for x in self.pose((t[:, None] + h * steps).ravel()))
        acc = (p[:, 3] - 2 * p[:, 2] + p[:, 1]) / h**2
        inertia = np.array([np.diag(b.inertia) for b in self.case.model.bodies])

        def spin(k: int) -> np.ndarray:  # angular momentum about the CoMs at step k
            Rd = (R[:, k + 1] - R[:, k - 1]) / (2 * h)
            W = Rd @ np.swapaxes(R[:, k], -1, -2)
            omega = np.stack([W[..., 2, 1], W[..., 0, 2], W[..., 1, 0]], axis=-1)
            return np.einsum("tnij,njk,tnlk,tnl->tni", R[:, k], inertia, R[:, k], omega)

        dspin = (spin(3) - spin(1)) / (2 * h)
        mass = np.array([b.mass for b in self.case.model.bodies])
        g = np.asarray(self.case.model.gravity)
        out = {}
        for i, joint in enumerate(self.case.model.joints):
            lever = p[:, 2, i:] - c[:, 2, i][:, None]
            M = (np.cross(lever, mass[i:, None] * (acc[:, i:] - g)) + dspin[:, i:]).sum(axis=1)
            parent = np.broadcast_to(np.eye(3), (len(t), 3, 3)) if i == 0 else R[:, 2, i - 1]
            if joint.type == "universal":
                axes = {"axis1": parent @ np.array([1.0, 0, 0]),
                        "axis2": R[:, 2, i] @ np.array([0, 1.0, 0])}
            else:
                axes = {"axis1": parent @ np.array([0, 1.0, 0])}
            for coordinate, e in axes.items():
                out[self.laws[(joint.name, coordinate)].name] = np.einsum("tk,tk->t", M, e)
        return out
