"""What a multibody formulation provides to the layers above it.

The muscle, QP and report layers see a formulation only through this interface:
constraint terms, mass and force terms, and body-fixed point kinematics, each
evaluated on a batch of frames (leading axis F). Two formulations implement it:
fully Cartesian coordinates with a generic rigid body (:mod:`.fcc`) and Cartesian
coordinates with Euler parameters (:mod:`.euler`), on a shared part (:mod:`.rigid`)
that writes their joints and drivers alike.

Shapes: q, q̇, q̈ (F, n); Φ (F, m); Φ_q (F, m, n); M (F, n, n) or (n, n).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol

import numpy as np

if TYPE_CHECKING:
    from .tree import BodyMotion


@dataclass(frozen=True)
class ConstraintInfo:
    """One scalar constraint: its name, its kind and the unit of its multiplier.

    ``kind``: ``"body"`` (a formulation's own normalisation constraints),
    ``"joint"`` or ``"driver"``. ``owner``: the body, joint or driver it belongs to.
    ``unit``: of the Lagrange multiplier (N for joint point constraints, N·m for
    angle constraints written as sin(θ_actual - θ), for perpendicularities and for
    the normalisations of dimensionless coordinates).
    """

    name: str
    kind: str
    owner: str
    unit: str


class VectorMap(Protocol):
    """The body-fixed vectors of a :class:`~.constraints.VectorTable` as functions of q (F, n)."""

    def values(self, q: np.ndarray) -> np.ndarray:
        """x (F, nv, 3)."""

    def jacobians(self, q: np.ndarray) -> np.ndarray:
        """X = ∂x/∂q (F, nv, 3, n)."""

    def velocities(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """ẋ = X q̇ (F, nv, 3)."""

    def velocity_terms(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """h = Ẋ q̇ (F, nv, 3): the part of ẍ that q̈ does not give."""

    def levels(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray | None = None) -> np.ndarray:
        """x, ẋ and (given q̈) ẍ = X q̈ + h along a motion, component-major:
        (nv, 3, levels, F)."""

    @property
    def constant_jacobians(self) -> np.ndarray | None:
        """X (nv, 3, n) when it does not depend on q (FCC-GRB), else None."""


class Formulation(Protocol):
    """A multibody formulation of one case's model (see module docstring)."""

    name: str
    n: int
    constraints: tuple[ConstraintInfo, ...]
    driver_rows: tuple[int, ...]  # the rows of Φ that are drivers, in the case's driver order
    coordinate_names: tuple[str, ...]

    def initial_guess(self) -> np.ndarray:
        """q at t_start from the model file's initial pose (before correction)."""

    def phi(self, q: np.ndarray, t: np.ndarray) -> np.ndarray:
        """Constraint residuals Φ(q, t)."""

    def phi_q(self, q: np.ndarray, t: np.ndarray) -> np.ndarray:
        """Constraint Jacobian ∂Φ/∂q."""

    def phi_t(self, q: np.ndarray, t: np.ndarray) -> np.ndarray:
        """Partial time derivative ∂Φ/∂t."""

    def gamma(self, q: np.ndarray, qd: np.ndarray, t: np.ndarray) -> np.ndarray:
        """Right-hand side γ of Φ_q q̈ = γ."""

    def constraint_derivatives(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray,
                               t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Φ, dΦ/dt = Φ_q q̇ + Φ_t and d²Φ/dt² = Φ_q q̈ - γ along a motion (each (F, m))."""

    def coordinates(self, motion: "BodyMotion") -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """q, q̇, q̈ (F, n) of given body motion (positions, orientations and their rates)."""

    def velocity_coordinates(self, A: np.ndarray, v: np.ndarray, omega: np.ndarray) -> np.ndarray:
        """q̇ (..., n) of bodies with orientations A (..., nb, 3, 3), CoM velocities v and
        angular velocities ω (..., nb, 3); leading axes broadcast."""

    def body_wrenches(self, A: np.ndarray, Q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The force f (N) and moment m (N·m, global axes) on each body, (..., nb, 3) each,
        that generalized forces Q (..., n) amount to for bodies with orientations A
        (..., nb, 3, 3): Q·q̇ = Σ_b f_b·v_b + m_b·ω_b for every q̇ =
        :meth:`velocity_coordinates` (A, v, ω) — its adjoint."""

    def driver_cosines(self, q: np.ndarray, t: np.ndarray) -> np.ndarray:
        """cos(θ_actual - θ(t)) of every driver (F, nd): 1 when assembled on the
        prescribed angle, -1 half a turn away (where the driver equation holds too)."""

    def normalize(self, q: np.ndarray) -> np.ndarray:
        """q made to satisfy the body normalisation constraints (a Newton start)."""

    def known_forces(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray,
                     t: np.ndarray | None = None) -> np.ndarray:
        """Q_ext + gravity - M q̈ - velocity terms: what joints and muscles must balance.
        ``t`` (F,) s: the frames' times, which the case's recorded loads need."""

    def point_map(self, bodies: np.ndarray, local: np.ndarray) -> "VectorMap":
        """The body-fixed points as functions of q: values, Jacobians (constant ones
        exposed as ``constant_jacobians``) and velocity terms."""

    def com(self, q: np.ndarray, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """CoM positions and velocities of every body, (F, nb, 3) each."""

    def frames(self, q: np.ndarray, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Orientation matrices (F, nb, 3, 3) (columns ξ, η, ζ in global axes) and
        angular velocities ω (F, nb, 3) in global axes."""
