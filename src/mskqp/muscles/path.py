"""Musculotendon paths: straight segments through origin, via points and insertion.

l_MT = Σ_k |d_k| (m) with d_k = P_{k+1} - P_k and ê_k = d_k/|d_k|; the lengthening
velocity v_MT = Σ_k ê_k·(Ṗ_{k+1} - Ṗ_k) (m/s); the path Jacobian
L = ∂l_MT/∂q = Σ_k ê_kᵀ (∂P_{k+1}/∂q - ∂P_k/∂q), so that an MTU of tension F adds
Q = -Lᵀ F to the generalized forces. The reduced QP needs only the length rates
R = ∂l_MT/∂θ* per muscle-driven angle (:meth:`PathKinematics.length_rates`), which
a fully driven tree gives without L: L is formed on first use.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property, lru_cache

import numpy as np

from ..kinematics.base import Formulation
from ..kinematics.constraints import VectorMap
from ..geometry.rotations import cross
from ..kinematics.tree import BodyMotion
from ..model.schema import Case, Model


@dataclass
class PathKinematics:
    """Per frame and MTU: ``l_mt`` (F, nm) m, ``v_mt`` (F, nm) m/s; per frame and path
    segment (MTUs in order, origin to insertion): ``segments`` (F, ns) m and
    ``directions`` ê (F, ns, 3); ``L`` (F, nm, n) m per unit q, on first use."""

    case: Case
    point_map: VectorMap  # every path point as a function of q
    q: np.ndarray
    points: np.ndarray  # (F, np, 3) every path point, m
    start: np.ndarray  # (ns,) index of each segment's first point
    first: np.ndarray  # (nm,) index of each MTU's first segment (an MTU's segments are contiguous)
    l_mt: np.ndarray
    v_mt: np.ndarray
    segments: np.ndarray
    directions: np.ndarray

    @cached_property
    def L(self) -> np.ndarray:
        points_of = self.point_map
        G = points_of.constant_jacobians  # (np, 3, n) in FCC-GRB
        e, s = self.directions, self.start
        if G is not None:  # ê·(G_end - G_start) of every segment
            per_segment = np.einsum("fsk,skn->fsn", e, G[s + 1] - G[s])
        else:
            C = points_of.jacobians(self.q)  # (F, np, 3, n)
            per_segment = np.einsum("fsk,fskn->fsn", e, C[:, s + 1] - C[:, s])
        return self.per_mtu(per_segment)

    def per_mtu(self, per_segment: np.ndarray) -> np.ndarray:
        """Sums over each MTU's segments (axis 1 of ``per_segment``)."""
        return np.add.reduceat(per_segment, self.first, axis=1)

    def length_rates(self, D: np.ndarray, bodies: BodyMotion | None,
                     drivers: np.ndarray) -> np.ndarray:
        """R = ∂l_MT/∂θ_d (F, nm, nd), m/rad, for the drivers ``drivers`` (indices in
        the case's order); D = ∂q/∂θ (F, n, all drivers).

        For a fully driven tree, a point P of a body that angle θ_d moves has
        ∂P/∂θ_d = n_d × (P - C_d) (axis n_d through the joint centre C_d), so each
        segment contributes n_d·((P_end - C_d) × ê) - n_d·((P_start - C_d) × ê) for
        the ends θ_d moves: no path Jacobian needed. Otherwise R = L D.
        """
        if bodies is None:
            return np.einsum("fin,fnd->fid", self.L, D[:, :, drivers])
        axes, centres = bodies.axes[:, drivers], bodies.centres[:, drivers]  # (F, nd, 3)
        body_of_point = _point_table(self.case.model)[0]
        moved = np.where(body_of_point[:, None] >= 0,
                         bodies.distal[drivers][:, body_of_point].T, 0.0)  # (np, nd)
        s, e = self.start, self.directions
        e_about_centres = e @ np.swapaxes(cross(axes, centres), 1, 2)  # ê·(n_d × C_d), (F, ns, nd)
        axes_t = np.swapaxes(axes, 1, 2)
        rate = 0.0
        for end, sign in ((s + 1, 1.0), (s, -1.0)):
            # n_d·((P - C_d) × ê) = n_d·(P × ê) - ê·(n_d × C_d) at each end of each segment
            about = cross(self.points[:, end], e) @ axes_t - e_about_centres
            rate = rate + sign * moved[end][None] * about
        return self.per_mtu(rate)


@lru_cache(maxsize=64)
def _point_table(model: Model) -> tuple[np.ndarray, np.ndarray]:
    """Body index (-1: ground) and local coordinates of every path point, MTUs in order;
    read-only, once per model."""
    points = [p for mtu in model.mtus for p in mtu.points]
    bodies = np.array([model.body_index(p.body) for p in points], dtype=int)
    local = np.array([p.local for p in points], dtype=float).reshape(-1, 3)
    bodies.flags.writeable = local.flags.writeable = False
    return bodies, local


def path_kinematics(case: Case, f: Formulation, q: np.ndarray, qd: np.ndarray) -> PathKinematics:
    """Lengths, velocities and segment directions of every MTU of ``case`` at states q, q̇.

    All path points of all MTUs are placed in one call; their velocities are X q̇.
    """
    bodies, local = _point_table(case.model)
    counts = [len(mtu.points) for mtu in case.model.mtus]
    first = np.cumsum([0, *counts[:-1]])
    start = np.concatenate([o + np.arange(c - 1) for o, c in zip(first, counts)]).astype(int)
    first_segment = np.cumsum([0, *(c - 1 for c in counts[:-1])])
    points_of = f.point_map(bodies, local)
    P = points_of.values(q)  # (F, np, 3)
    P_dot = points_of.velocities(q, qd)
    d = P[:, start + 1] - P[:, start]
    length = np.linalg.norm(d, axis=2)  # (F, ns)
    with np.errstate(invalid="ignore", divide="ignore"):  # zero-length segments: check_paths
        e = d / length[..., None]
    v_seg = np.einsum("fsk,fsk->fs", e, P_dot[:, start + 1] - P_dot[:, start])
    sums = lambda x: np.add.reduceat(x, first_segment, axis=1)  # noqa: E731 - per MTU
    return PathKinematics(case, points_of, q, P, start, first_segment, sums(length),
                          sums(v_seg), length, e)
