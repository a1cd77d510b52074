"""Musculotendon paths: straight segments through origin, via points and insertion.

l_MT = Σ_k |d_k| (m) with d_k = P_{k+1} - P_k; its Jacobian L = ∂l_MT/∂q =
Σ_k ê_kᵀ (∂P_{k+1}/∂q - ∂P_k/∂q), ê_k = d_k/|d_k|; the lengthening velocity
v_MT = L q̇ (m/s). An MTU of tension F then adds Q = -Lᵀ F to the generalized forces.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..kinematics.base import Formulation
from ..model.schema import Case


@dataclass(frozen=True)
class PathKinematics:
    """Per frame and MTU: ``l_mt`` (F, nm) m, ``v_mt`` (F, nm) m/s, ``L`` (F, nm, n) m/unit q;
    per frame and path segment (MTUs in order, origin to insertion): ``segments`` (F, ns) m."""

    l_mt: np.ndarray
    v_mt: np.ndarray
    L: np.ndarray
    segments: np.ndarray


def path_kinematics(case: Case, f: Formulation, q: np.ndarray, qd: np.ndarray) -> PathKinematics:
    """Lengths, velocities and path Jacobians of every MTU of ``case`` at states q, q̇.

    All path points of all MTUs are placed in one call, and every segment's unit
    vector ê_k projects the difference of its end points' Jacobians.
    """
    points = [p for mtu in case.mtus for p in mtu.points]
    bodies = np.array([case.body_index(p.body) for p in points])
    local = np.array([p.local for p in points], dtype=float).reshape(-1, 3)
    counts = [len(mtu.points) for mtu in case.mtus]
    first = np.cumsum([0, *counts[:-1]])
    start = np.concatenate([o + np.arange(c - 1) for o, c in zip(first, counts)]).astype(int)
    owner = np.repeat(np.arange(len(counts)), [c - 1 for c in counts])
    points_of = f.point_map(bodies, local)
    P = points_of.values(q)  # (F, np, 3)
    d = P[:, start + 1] - P[:, start]
    length = np.linalg.norm(d, axis=2)  # (F, ns)
    with np.errstate(invalid="ignore", divide="ignore"):  # zero-length segments: check_paths
        e = d / length[..., None]
    to_mtu = np.zeros((len(counts), len(start)))
    to_mtu[owner, np.arange(len(start))] = 1.0
    G = points_of.constant_jacobians  # (np, 3, n) in FCC-GRB
    F, n = q.shape
    if G is not None:  # L = Σ over each MTU's segments of ê·(G_end - G_start): one product
        W = np.einsum("is,skn->skin", to_mtu, G[start + 1] - G[start])
        L = (e.reshape(F, -1) @ W.reshape(-1, len(counts) * n)).reshape(F, len(counts), n)
    else:
        C = points_of.jacobians(q)  # (F, np, 3, n)
        L = np.einsum("is,fsn->fin", to_mtu,
                      np.einsum("fsk,fskn->fsn", e, C[:, start + 1] - C[:, start]))
    return PathKinematics(length @ to_mtu.T, np.einsum("fin,fn->fi", L, qd), L, length)
