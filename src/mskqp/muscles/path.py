"""Musculotendon paths: straight segments through origin, via points and insertion.

l_MT = Σ_k |d_k| (m) with d_k = P_{k+1} - P_k; its Jacobian L = ∂l_MT/∂q =
Σ_k ê_kᵀ (∂P_{k+1}/∂q - ∂P_k/∂q), ê_k = d_k/|d_k|; the lengthening velocity
v_MT = L q̇ (m/s). An MTU of tension F then adds Q = -Lᵀ F to the generalized forces.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..kinematics.base import Formulation
from ..model.schema import MTU, Case


@dataclass(frozen=True)
class PathKinematics:
    """Per frame and MTU: ``l_mt`` (F, nm) m, ``v_mt`` (F, nm) m/s, ``L`` (F, nm, n) m/unit q."""

    l_mt: np.ndarray
    v_mt: np.ndarray
    L: np.ndarray


def path_kinematics(case: Case, f: Formulation, q: np.ndarray, qd: np.ndarray) -> PathKinematics:
    """Lengths, velocities and path Jacobians of every MTU of ``case`` at states q, q̇."""
    F = q.shape[0]
    nm = len(case.mtus)
    l_mt, L = np.zeros((F, nm)), np.zeros((F, nm, f.n))
    for i, mtu in enumerate(case.mtus):
        l_mt[:, i], L[:, i] = _one_path(case, f, mtu, q)
    v_mt = np.einsum("fin,fn->fi", L, qd)
    return PathKinematics(l_mt, v_mt, L)


def _one_path(case: Case, f: Formulation, mtu: MTU, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    bodies = np.array([case.body_index(p.body) for p in mtu.points])
    local = np.array([p.local for p in mtu.points], dtype=float)
    P = f.points(q, bodies, local)  # (F, P, 3)
    C = f.point_jacobians(q, bodies, local)  # (F, P, 3, n)
    d = np.diff(P, axis=1)
    length = np.linalg.norm(d, axis=2)  # (F, P-1)
    e = d / length[..., None]
    L = np.einsum("fsk,fskn->fn", e, np.diff(C, axis=1))
    return length.sum(axis=1), L
