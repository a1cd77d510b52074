"""Musculotendon paths: straight segments through origin, via points and insertion.

l_MT = Σ_k |d_k| (m) with d_k = P_{k+1} - P_k and ê_k = d_k/|d_k|; the lengthening
velocity v_MT = Σ_k ê_k·(Ṗ_{k+1} - Ṗ_k) (m/s); the path Jacobian
L = ∂l_MT/∂q = Σ_k ê_kᵀ (∂P_{k+1}/∂q - ∂P_k/∂q), so that an MTU of tension F adds
Q = -Lᵀ F to the generalized forces. The reduced QP needs only the length rates
R = ∂l_MT/∂θ* per muscle-driven angle (:meth:`PathKinematics.length_rates`), which
a fully driven tree gives without L: L is formed on first use.

Points, segments and directions are computed component-major, (point, component,
frame), so that every product runs along contiguous frames; the frame-major views
(frame, point, component) are properties.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property, lru_cache

import numpy as np

from ..kinematics.analysis import Kinematics
from ..kinematics.base import Formulation
from ..kinematics.constraints import VectorMap
from ..kinematics.tree import TreeKinematics
from ..model.schema import Case, Model


@dataclass
class PathKinematics:
    """Per frame and MTU: ``l_mt`` (F, nm) m, ``v_mt`` (F, nm) m/s; per path segment
    (MTUs in order, origin to insertion) and frame: ``lengths`` (ns, F) m and ``unit``
    ê (ns, 3, F); every path point ``columns`` (np, 3, F) m; ``L`` (F, nm, n) m per
    unit q, on first use."""

    case: Case
    point_map: VectorMap  # every path point as a function of q
    q: np.ndarray
    columns: np.ndarray  # (np, 3, F) every path point, m
    start: np.ndarray  # (ns,) index of each segment's first point
    first: np.ndarray  # (nm,) index of each MTU's first segment (an MTU's segments are contiguous)
    l_mt: np.ndarray
    v_mt: np.ndarray
    lengths: np.ndarray
    unit: np.ndarray

    @property
    def points(self) -> np.ndarray:
        """(F, np, 3) every path point, m."""
        return np.moveaxis(self.columns, -1, 0)

    @property
    def segments(self) -> np.ndarray:
        """(F, ns) segment lengths, m."""
        return self.lengths.T

    @property
    def directions(self) -> np.ndarray:
        """(F, ns, 3) segment directions ê."""
        return np.moveaxis(self.unit, -1, 0)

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

    def length_rates(self, motion: Kinematics, drivers) -> np.ndarray:
        """R = ∂l_MT/∂θ_d (F, nm, nd), m/rad, for the drivers ``drivers`` (indices in the
        case's order) of the motion ``motion``.

        For a fully driven tree, a point P of a body that angle θ_d moves has
        ∂P/∂θ_d = n_d × (P - C_d) (axis n_d through the joint centre C_d), so a segment
        whose end θ_d moves contributes n_d·((P_end - C_d) × ê), one whose start it moves
        -n_d·((P_start - C_d) × ê). A segment whose both ends θ_d moves (or neither)
        contributes exactly nothing, ê·(n_d × d) = 0 with d ∥ ê: only the structural pairs
        (:func:`rate_pairs`) are evaluated. Otherwise R = L D.
        """
        bodies = motion.bodies
        if bodies is None:
            return np.einsum("fin,fnd->fid", self.L, motion.driver_jacobian[:, :, drivers])
        pairs = rate_pairs(self.case, tuple(int(d) for d in drivers))
        F = self.columns.shape[-1]
        out = np.zeros((F, len(self.first) * len(pairs.drivers)))
        if not len(pairs.segment):
            return out.reshape(F, len(self.first), len(pairs.drivers))
        # axes n and centres C of the pairs' drivers, (pairs, 3, F)
        axes = np.moveaxis(bodies.axes, 0, -1)[pairs.case_driver]
        arm = self.columns[pairs.point] - np.moveaxis(bodies.centres, 0, -1)[pairs.case_driver]
        e = self.unit[pairs.segment]
        # n·(arm × ê) per pair, signed by the end θ_d moves
        triple = (axes[:, 0] * (arm[:, 1] * e[:, 2] - arm[:, 2] * e[:, 1])
                  + axes[:, 1] * (arm[:, 2] * e[:, 0] - arm[:, 0] * e[:, 2])
                  + axes[:, 2] * (arm[:, 0] * e[:, 1] - arm[:, 1] * e[:, 0]))
        sums = np.add.reduceat((pairs.sign[:, None] * triple)[pairs.order], pairs.starts, axis=0)
        out[:, pairs.entries] = sums.T
        return out.reshape(F, len(self.first), len(pairs.drivers))


@dataclass(frozen=True)
class RatePairs:
    """The (segment, driver) pairs of a fully driven tree whose driver moves exactly one end
    of the segment, the only ones with a length rate: per pair the segment, the driver
    (index into ``drivers``, the case's indices), the moved end point and the sign (+1 the
    end, -1 the start); ``case_driver`` the driver's index in the case. ``order``/``starts``
    group the pairs by their entry (MTU, driver) of R, ``entries`` the flat index
    MTU·nd + driver of each group."""

    drivers: tuple[int, ...]
    segment: np.ndarray
    driver: np.ndarray
    case_driver: np.ndarray
    point: np.ndarray
    sign: np.ndarray
    order: np.ndarray
    starts: np.ndarray
    entries: np.ndarray


@lru_cache(maxsize=64)
def rate_pairs(case: Case, drivers: tuple[int, ...]) -> RatePairs:
    """The structural (segment, driver) pairs of the length rates of ``case``'s tree for the
    drivers ``drivers``, once per case (see :meth:`PathKinematics.length_rates`)."""
    tree = TreeKinematics.of(case)
    layout = path_layout(case.model)
    body_of_point = _point_table(case.model)[0]
    distal = tree.distal[list(drivers)] if drivers else np.zeros((0, len(case.model.bodies)))
    moved = np.where(body_of_point[:, None] >= 0, distal[:, body_of_point].T, 0.0)  # (np, nd)
    s = layout.start
    change = moved[s + 1] - moved[s]  # (ns, nd): +1 the end moves, -1 the start, 0 both/neither
    segment, driver = np.nonzero(change)
    sign = change[segment, driver]
    point = np.where(sign > 0, s[segment] + 1, s[segment])
    entry = layout.mtu_of_segment[segment] * len(drivers) + driver
    order = np.argsort(entry, kind="stable")
    grouped = entry[order]
    starts = np.flatnonzero(np.r_[True, grouped[1:] != grouped[:-1]]) if len(grouped) \
        else np.zeros(0, dtype=int)
    return RatePairs(drivers, segment, driver, np.array(drivers, dtype=int)[driver], point, sign,
                     order, starts, grouped[starts])


@dataclass(frozen=True)
class PathLayout:
    """Where each MTU's points and segments sit among all of them (MTUs in order):
    ``start`` (ns,) each segment's first point, ``first_segment`` (nm,) each MTU's first
    segment, ``mtu_of_segment`` (ns,)."""

    start: np.ndarray
    first_segment: np.ndarray
    mtu_of_segment: np.ndarray


@lru_cache(maxsize=64)
def path_layout(model: Model) -> PathLayout:
    counts = np.array([len(mtu.points) for mtu in model.mtus], dtype=int)
    first_point = np.cumsum(np.r_[0, counts[:-1]]).astype(int)
    start = np.concatenate([o + np.arange(c - 1) for o, c in zip(first_point, counts)]
                           ).astype(int)
    first_segment = np.cumsum(np.r_[0, counts[:-1] - 1]).astype(int)
    mtu_of_segment = np.repeat(np.arange(len(counts)), counts - 1)
    for a in (start, first_segment, mtu_of_segment):
        a.flags.writeable = False
    return PathLayout(start, first_segment, mtu_of_segment)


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

    All path points of all MTUs are placed in one call, with their velocities X q̇.
    """
    bodies, local = _point_table(case.model)
    layout = path_layout(case.model)
    start = layout.start
    points_of = f.point_map(bodies, local)
    X = points_of.levels(q, qd)  # (np, 3, 2, F): P and Ṗ
    P = X[:, :, 0]
    ends = X[start + 1] - X[start]  # (ns, 3, 2, F): d and ḋ
    d = ends[:, :, 0]
    length = np.sqrt(d[:, 0] ** 2 + d[:, 1] ** 2 + d[:, 2] ** 2)  # (ns, F)
    with np.errstate(invalid="ignore", divide="ignore"):  # zero-length segments: check_paths
        e = d / length[:, None]
    d_dot = ends[:, :, 1]
    v_seg = e[:, 0] * d_dot[:, 0] + e[:, 1] * d_dot[:, 1] + e[:, 2] * d_dot[:, 2]
    first = layout.first_segment
    sums = lambda x: np.ascontiguousarray(np.add.reduceat(x, first, axis=0).T)  # noqa: E731
    return PathKinematics(case, points_of, q, P, start, first, sums(length), sums(v_seg),
                          length, e)
