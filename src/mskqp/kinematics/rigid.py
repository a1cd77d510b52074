"""What both multibody formulations share: rigid bodies joined by the same equations.

A formulation (:mod:`.fcc`, :mod:`.euler`) says how its coordinates place
body-fixed vectors (:meth:`RigidBodyFormulation.vector_map`), which conditions
its own coordinates obey (``_body_constraints``) and what its inertia forces are.
Everything else is here, once: the joint and driver rows (:mod:`.joints`), the
stacking of Φ, Φ_q, Φ_t and γ, body-fixed point kinematics, and the generalized
forces of gravity and external point forces, Q = Σ (∂r_P/∂q)ᵀ f, and of the loads
recorded over time (:mod:`mskqp.motion.loads`): each is its force f at the body's centre
of mass r plus a torque, its own n and the moment (P - r) × f of the force at its point P
(the material point at P at that time: a point given in the ground moves on the body).
A torque n on a body with unit vectors e_k (ξ, η, ζ) is Q = Σ_k (∂e_k/∂q)ᵀ (½ n × e_k),
since a virtual rotation δπ moves them by δe_k = δπ × e_k and
Σ_k ½ (n × e_k)·(δπ × e_k) = n·δπ: in FCC-GRB ½ n × u, ½ n × v, ½ n × w on u, v, w; with
Euler parameters the same contraction gives 2 Lᵀ Aᵀ n. Both formulations get it from
their own direction maps.
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np

from ..geometry.rotations import cross
from ..model.schema import GROUND, Case
from .base import ConstraintInfo
from .constraints import ConstraintBlock, ConstraintTerms, VectorConstraints, VectorMap, VectorTable
from .joints import add_joints_and_drivers, driver_cosines


class RigidBodyFormulation(ABC):
    """Shared part of a :class:`~.base.Formulation`; subclasses fill in the coordinates.

    Subclasses define ``name``, ``coordinate_labels`` (per body) and the methods
    ``vector_map``, ``_body_constraints``, ``inertia_forces``, ``initial_guess``,
    ``normalize``, ``com`` and ``frames``.
    """

    name: str
    coordinate_labels: tuple[str, ...]

    def __init__(self, case: Case):
        self.case = case
        self.nb = len(case.model.bodies)
        self.per_body = len(self.coordinate_labels)
        self.n = self.per_body * self.nb
        self.coordinate_names = tuple(f"{b.name}.{c}" for b in case.model.bodies
                                      for c in self.coordinate_labels)
        terms = ConstraintTerms()
        own = self._body_constraints(terms)
        self._driver_terms = add_joints_and_drivers(case, terms)
        self._vectors = self.vector_map(terms.table())
        self._blocks: tuple[ConstraintBlock, ...] = (
            *own, VectorConstraints(terms, case.motion.laws, self._vectors))
        self.constraints: tuple[ConstraintInfo, ...] = tuple(
            info for block in self._blocks for info in block.info)
        self.driver_rows = tuple(i for i, c in enumerate(self.constraints) if c.kind == "driver")
        self._point_maps: dict[tuple[bytes, bytes], VectorMap] = {}
        self._loads = self._applied_loads()
        self._recorded = self._recorded_loads()

    # -- what a formulation supplies ----------------------------------------------
    @abstractmethod
    def vector_map(self, table: VectorTable) -> VectorMap:
        """How this formulation's coordinates place the vectors of ``table``."""

    @abstractmethod
    def _body_constraints(self, terms: ConstraintTerms) -> tuple[ConstraintBlock, ...]:
        """Add the conditions on each body's own coordinates: as terms over body-fixed
        vectors into ``terms``, or as blocks returned (placed first either way)."""

    @abstractmethod
    def inertia_forces(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
        """M q̈ plus the velocity-dependent inertia terms, (F, n)."""

    # -- constraints ----------------------------------------------------------------
    def _stack(self, method: str, *args) -> np.ndarray:
        parts = [getattr(b, method)(*args) for b in self._blocks]
        return parts[0] if len(parts) == 1 else np.concatenate(parts, axis=1)

    def phi(self, q, t):
        return self._stack("phi", q, t)

    def phi_q(self, q, t):
        return self._stack("phi_q", q, t)

    def phi_t(self, q, t):
        return self._stack("phi_t", q, t)

    def gamma(self, q, qd, t):
        return self._stack("gamma", q, qd, t)

    def constraint_derivatives(self, q, qd, qdd, t):
        parts = [b.derivatives(q, qd, qdd, t) for b in self._blocks]
        if len(parts) == 1:
            return parts[0]
        return tuple(np.concatenate(level, axis=1) for level in zip(*parts))

    def driver_cosines(self, q, t):
        return driver_cosines(self.case, self._vectors.values(q), self._driver_terms, t)

    # -- points and forces ------------------------------------------------------------
    def point_map(self, bodies, local) -> VectorMap:
        """The map of these body-fixed points, built once per formulation and table."""
        bodies, local = np.asarray(bodies, dtype=int), np.asarray(local, dtype=float)
        key = (bodies.tobytes(), local.tobytes())
        if key not in self._point_maps:
            self._point_maps[key] = self.vector_map(VectorTable.points(bodies, local))
        return self._point_maps[key]

    def _applied_loads(self) -> tuple[VectorTable, np.ndarray]:
        """Points where loads act (every CoM, then the external force points) and the
        loads (N, global): m g, then the forces' vectors."""
        model = self.case.model
        bodies = [*range(self.nb), *(model.body_index(f.body) for f in model.forces)]
        local = [*([0.0, 0.0, 0.0] for _ in model.bodies), *(f.point for f in model.forces)]
        g = np.asarray(model.gravity)
        loads = [*(b.mass * g for b in model.bodies),
                 *(np.asarray(f.vector) for f in model.forces)]
        return VectorTable.points(bodies, local), np.array(loads, dtype=float).reshape(-1, 3)

    def applied_forces(self, q: np.ndarray) -> np.ndarray:
        """Generalized forces of gravity and the external point forces, (F, n)."""
        table, loads = self._loads
        points = self.point_map(table.body, table.local)
        if points.constant_jacobians is not None:  # the same in every frame
            Q = np.einsum("vkn,vk->n", points.constant_jacobians, loads)
            return np.broadcast_to(Q, (q.shape[0], Q.size))
        return np.einsum("fvkn,vk->fn", points.jacobians(q), loads)

    def _recorded_loads(self) -> tuple[VectorMap, dict[str, int]] | None:
        """The vectors the recorded loads need, and where each body's are: per body that
        carries a load or is a frame of one, its centre of mass then its unit vectors."""
        loads = self.case.motion.loads
        if not loads:
            return None
        names = sorted({name for load in loads for name in
                        (load.body, load.force_frame, load.point_frame) if name != GROUND})
        index = [self.case.model.body_index(name) for name in names]
        table = VectorTable(np.repeat(index, 4), np.tile(np.vstack([np.zeros(3), np.eye(3)]),
                                                         (len(names), 1)),
                            np.tile([True, False, False, False], len(names)))
        return self.vector_map(table), {name: 4 * k for k, name in enumerate(names)}

    def recorded_forces(self, q: np.ndarray, t: np.ndarray) -> np.ndarray:
        """Generalized forces of the recorded loads at times ``t`` (s), (F, n)."""
        vectors, slot = self._recorded
        x = vectors.values(q)  # (F, nv, 3): per body r, then e_ξ, e_η, e_ζ

        def in_ground(frame: str, v: np.ndarray, point: bool = False) -> np.ndarray:
            if frame == GROUND:
                return v
            k = slot[frame]
            turned = np.einsum("fjc,fj->fc", x[:, k + 1:k + 4], v)
            return x[:, k] + turned if point else turned

        pull = np.zeros_like(x)  # the force acting on each vector (F, nv, 3)
        for load in self.case.motion.loads:
            parts = load.at(t)
            k = slot[load.body]
            moment = np.zeros((len(t), 3))
            if "torque" in parts:
                moment += in_ground(load.force_frame, parts["torque"])
            if "force" in parts:
                f = in_ground(load.force_frame, parts["force"])
                pull[:, k] += f
                if "point" in parts:
                    moment += cross(in_ground(load.point_frame, parts["point"], point=True)
                                    - x[:, k], f)
            pull[:, k + 1:k + 4] += 0.5 * cross(moment[:, None], x[:, k + 1:k + 4])
        if vectors.constant_jacobians is not None:
            return np.einsum("vkn,fvk->fn", vectors.constant_jacobians, pull)
        return np.einsum("fvkn,fvk->fn", vectors.jacobians(q), pull)

    def known_forces(self, q, qd, qdd, t=None):
        Q = self.applied_forces(q) - self.inertia_forces(q, qd, qdd)
        if self._recorded is None:
            return Q
        if t is None:
            raise ValueError("a case with recorded loads needs the times of its frames")
        return Q + self.recorded_forces(q, np.asarray(t, dtype=float))
