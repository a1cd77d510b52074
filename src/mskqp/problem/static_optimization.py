"""Static optimization of one frame as a QP, in full or reduced form.

With the motion prescribed, the equations of motion are linear in the
activations a and the Lagrange multipliers λ:

    B a + Φ_qᵀ λ = c,   B = Lᵀ diag(f̂_CE cos α),   c = Q_known - Lᵀ (F_PE cos α)

(Q_known: gravity and external forces minus inertia, from the formulation).
λ* are the multipliers of drivers of muscle-spanned joints: they may supply no
moment. Objective: Σ_i (F_M,i/PCSA_i)² = σ² Σ_i ((a_i f̂_i + F_PE,i)/F0_i)²; the
QP minimises the dimensionless Σ ((a_i f̂_i + F_PE,i)/F0_i)², which has the same
optimum; reported objective values are multiplied back by σ² (Pa²).

Full form: x = [a; λ], with 0 ≤ a ≤ 1, |λ*| ≤ ``LAMBDA_STAR_BOUND`` (1e-15, the
benchmark's bound) or λ* removed and fixed at 0 (``lambda_star="fixed"``), the
other λ free. Reduced form: x = a; with Φ_q square, λ(a) = Φ_q⁻ᵀ (c - B a), and
the equalities are λ*(a) = 0: one moment balance (N·m) per muscle-driven
coordinate. Its rows are D*ᵀ(B a - c) with D* = ∂q/∂θ* the coordinate rates per
unit rate of each muscle-driven angle (Φ_q D* = the λ* columns of the identity,
:attr:`Kinematics.driver_jacobian`), so that X* = Rᵀ diag(f̂_CE cos α) and
y* = D*ᵀ c with R = L D* = ∂l_MT/∂θ* (m/rad, minus the moment arms): built for
all frames at once without Φ_q, which, with B, is only formed when a full-form
QP or the multipliers ask for it.

An MTU whose maximum active force vanishes in a frame (f̂_CE ≤ 1e-12·F0, e.g.
shortening faster than v0) has no say in the objective or the equations there:
its activation would be arbitrary, so it is held at 0 (upper bound 0) in that frame.

Reserves (``reserves=WEIGHT``, :mod:`.reserves`): one reserve moment τ (N·m) per
muscle-driven coordinate, penalised by WEIGHT·Σ τ² in the objective, appended to x
in both forms as u = τ/τ_opt (τ_opt = 1/√WEIGHT), scaled like the activations. The
full form then holds λ* at 0 (as ``lambda_star="fixed"``): the reserve is the driven
row's moment, and a ±1e-15 box on a column collinear with it only costs the solvers
accuracy (ProxQP then reports feasible frames primal infeasible).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property, lru_cache

import numpy as np

from ..kinematics.analysis import Kinematics
from ..kinematics.base import Formulation
from ..model.schema import Case
from ..muscles.hill import MuscleState
from ..muscles.path import PathKinematics
from ..qp.batch import FrameQPs
from ..qp.problem import QP
from .reserves import check_weight, with_reserves

LAMBDA_STAR_BOUND = 1e-15
NO_FORCE = 1e-12  # f̂_CE/F0 at or below which an MTU is held inactive
FORMS = ("full", "reduced")
LAMBDA_STAR_MODES = ("bound", "fixed")


@dataclass(frozen=True)
class FrameTerms:
    """The linear pieces of one frame's equations of motion (see module docstring)."""

    B: np.ndarray  # (n, nm)
    c: np.ndarray  # (n,)
    phi_q: np.ndarray  # (m, n)
    f_hat: np.ndarray  # (nm,) N
    F_pe: np.ndarray  # (nm,) N
    F0: np.ndarray  # (nm,) N
    R: np.ndarray | None = None  # (n, nr): generalized force of unit reserve moments

    def eom_residual(self, a: np.ndarray, lam: np.ndarray, tau: np.ndarray) -> float:
        """|B a + Φ_qᵀ λ + R τ - c|∞ (N; N·m on rotational rows)."""
        force = self.B @ a + self.phi_q.T @ lam - self.c
        if self.R is not None:
            force = force + self.R @ tau
        return float(np.max(np.abs(force), initial=0.0))


class StaticOptimization:
    """Builds each frame's QP of one case; ``form`` is ``"full"`` or ``"reduced"``."""

    def __init__(self, case: Case, formulation: Formulation, motion: Kinematics,
                 paths: PathKinematics, muscles: MuscleState, lambda_star_rows: np.ndarray,
                 form: str = "full", lambda_star: str = "bound",
                 reserves: float | None = None):
        if form not in FORMS:
            raise ValueError(f"form must be one of {FORMS}, got {form!r}")
        if lambda_star not in LAMBDA_STAR_MODES:
            raise ValueError(f"lambda_star must be one of {LAMBDA_STAR_MODES}, got {lambda_star!r}")
        self.case, self.form, self.lambda_star = case, form, lambda_star
        self.formulation = formulation
        self.motion, self.muscles = motion, muscles
        self.star = np.asarray(lambda_star_rows, dtype=int)
        self.nm, self.m = len(case.model.mtus), len(formulation.constraints)
        is_star = np.zeros(self.m, dtype=bool)
        is_star[self.star] = True
        self.free = np.flatnonzero(~is_star)
        self.reserve_weight = check_weight(reserves)
        self.nr = len(self.star) if reserves is not None else 0
        self.tau_opt = 1.0 / np.sqrt(self.reserve_weight) if self.nr else 1.0  # N·m per u
        self.bounded_star = lambda_star == "bound" and not self.nr  # λ* are variables
        self.reserve_names = tuple(formulation.constraints[i].name for i in self.star[:self.nr])
        self.paths = paths
        self.Q_known = formulation.known_forces(motion.q, motion.qd, motion.qdd)  # (F, n)
        self.a_max = np.where(muscles.f_hat_ce > NO_FORCE * muscles.F0, 1.0, 0.0)  # (F, nm)
        star_drivers = [formulation.driver_rows.index(i) for i in self.star]
        D = motion.driver_jacobian
        self.R = paths.length_rates(D, motion.bodies, star_drivers)  # ∂l_MT/∂θ*, m/rad
        self.X_star = (self.R * (muscles.f_hat_ce * muscles.cos_alpha)[..., None]).swapaxes(1, 2)
        # y* = D*ᵀ c with c = Q_known - Lᵀ(F_PE cos α): Rᵀ takes the place of D*ᵀLᵀ
        self.y_star = (np.einsum("fn,fnd->fd", self.Q_known, D[:, :, star_drivers])
                       - np.einsum("fid,fi->fd", self.R, muscles.F_pe * muscles.cos_alpha))

    @cached_property
    def c(self) -> np.ndarray:
        """(F, n): Q_known - Lᵀ (F_PE cos α), the right-hand side of the equations of motion."""
        s = self.muscles
        return self.Q_known - np.einsum("fin,fi->fn", self.paths.L, s.F_pe * s.cos_alpha)

    @cached_property
    def B(self) -> np.ndarray:
        """(F, n, nm): generalized force per unit activation, Lᵀ diag(f̂_CE cos α)."""
        s = self.muscles
        return np.einsum("fin,fi->fni", self.paths.L, s.f_hat_ce * s.cos_alpha)

    @property
    def frames(self) -> int:
        return self.motion.t.shape[0]

    def terms(self, k: int) -> FrameTerms:
        s = self.muscles
        return FrameTerms(self.B[k], self.c[k], self.motion.phi_q[k], s.f_hat_ce[k],
                          s.F_pe[k], s.F0[k], self._reserve_columns(k) if self.nr else None)

    def _reserve_columns(self, k: int) -> np.ndarray:
        """-Φ_q*ᵀ: a reserve moment τ about a driven angle θ adds τ ∂θ/∂q = τ Φ_q*ᵀ
        to the generalized forces (∂Φ*/∂θ = 1 on the assembled branch)."""
        return -self.motion.phi_q[k][self.star].T

    def objective(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        """P_a and q_a of Σ ((a f̂ + F_PE)/F0)² = ½aᵀP_a a + q_aᵀa + a constant."""
        s = self.muscles
        w = 1.0 / s.F0[k] ** 2
        f_hat, F_pe = s.f_hat_ce[k], s.F_pe[k]
        return np.diag(2.0 * w * f_hat**2), 2.0 * w * f_hat * F_pe

    def stress_objective(self, a: np.ndarray) -> np.ndarray:
        """Σ ((a f̂ + F_PE)/F0)² of activations a (F, nm) in every frame (F,)."""
        s = self.muscles
        return np.sum(((a * s.f_hat_ce + s.F_pe) / s.F0) ** 2, axis=1)

    def _lambda_columns(self) -> np.ndarray:
        """The multipliers that are variables of the full form."""
        return np.arange(self.m) if self.bounded_star else self.free

    def reduced(self, k: int) -> QP:
        """The reduced QP of frame k (activations, and reserves if any), whatever ``form`` is.

        With reserves λ*(a, τ) = y* - X* a + τ, so the rows read X* a - τ_opt u = y*.
        """
        P_a, q_a = self.objective(k)
        qp = QP(P_a, q_a, self.X_star[k], self.y_star[k], np.zeros(self.nm), self.a_max[k].copy())
        return with_reserves(qp, -self.tau_opt * np.eye(self.nr)) if self.nr else qp

    def reduced_frames(self) -> FrameQPs:
        """The reduced QPs of all frames at once (the same problems as :meth:`reduced`)."""
        s, F, nr = self.muscles, self.frames, self.nr
        w = 1.0 / s.F0**2
        p = np.concatenate([2.0 * w * s.f_hat_ce**2, np.full((F, nr), 2.0)], axis=1)
        q = np.concatenate([2.0 * w * s.f_hat_ce * s.F_pe, np.zeros((F, nr))], axis=1)
        reserve_columns = np.zeros((F, len(self.star), nr))
        reserve_columns[:, np.arange(nr), np.arange(nr)] = -self.tau_opt  # as reduced(k)
        X = np.concatenate([self.X_star, reserve_columns], axis=2)
        lb = np.concatenate([np.zeros((F, self.nm)), np.full((F, nr), -np.inf)], axis=1)
        ub = np.concatenate([self.a_max, np.full((F, nr), np.inf)], axis=1)
        return FrameQPs(p, q, X, self.y_star, lb, ub)

    def build(self, k: int) -> QP:
        """The QP of frame k in this builder's form."""
        if self.form == "reduced":
            return self.reduced(k)
        P_a, q_a = self.objective(k)
        nm = self.nm
        cols = self._lambda_columns()
        nx = nm + len(cols)
        P = np.zeros((nx, nx))
        P[:nm, :nm] = P_a
        q = np.concatenate([q_a, np.zeros(len(cols))])
        A = np.hstack([self.B[k], self.motion.phi_q[k][cols].T])
        lb = np.concatenate([np.zeros(nm), np.full(len(cols), -np.inf)])
        ub = np.concatenate([self.a_max[k], np.full(len(cols), np.inf)])
        if self.bounded_star:
            lb[nm + self.star], ub[nm + self.star] = -LAMBDA_STAR_BOUND, LAMBDA_STAR_BOUND
        qp = QP(P, q, A, self.c[k].copy(), lb, ub)
        return with_reserves(qp, self.tau_opt * self._reserve_columns(k)) if self.nr else qp

    def unpack(self, k: int, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Activations a and all multipliers λ (λ* included) from a solution x of frame k.

        In the reduced form and with fixed λ*, the multipliers follow from the
        activations through the equations of motion with λ* = 0 wherever the
        problem fixes them: λ_free by least squares, so any imbalance stays in the
        residual that certification measures.
        """
        a = x[: self.nm]
        lam = np.zeros(self.m)
        multipliers = x[self.nm:len(x) - self.nr]
        if self.form == "full" and self.bounded_star:
            lam[:] = multipliers
        elif self.form == "full":
            lam[self.free] = multipliers
        else:
            lam = self._multipliers(k, a, self.reserve_moments(x))
        return a, lam

    def _multipliers(self, k: int, a: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """λ with λ* = 0 and λ_free from the equations of motion by least squares."""
        lam = np.zeros(self.m)
        rhs = self.c[k] - self.B[k] @ a
        if self.nr:
            rhs = rhs - self._reserve_columns(k) @ tau
        lam[self.free] = np.linalg.lstsq(self.motion.phi_q[k][self.free].T, rhs, rcond=None)[0]
        return lam

    def multipliers_of(self, a: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """λ (F, m) of every frame from activations (F, nm) and reserves (F, nr): the
        equations of motion solved with Φ_q square, then λ* held at 0 as the problem
        holds it (what it was is the moment imbalance, left to the EOM residual)."""
        rhs = self.c - np.einsum("fni,fi->fn", self.B, a)
        if self.nr:
            # -R τ
            rhs = rhs + np.einsum("fdn,fd->fn", self.motion.phi_q[:, self.star[:self.nr]], tau)
        good = np.all(np.isfinite(rhs), axis=1)
        lam = np.full((self.frames, self.m), np.nan)
        JT = np.swapaxes(self.motion.phi_q[good], 1, 2)
        lam[good] = np.linalg.solve(JT, rhs[good][..., None])[..., 0]
        lam[:, self.star] = np.where(good[:, None], 0.0, np.nan)
        return lam

    def reserve_moments(self, x: np.ndarray) -> np.ndarray:
        """Reserve moments τ = τ_opt u (N·m, positive along each driven angle) of a solution x."""
        return self.tau_opt * x[len(x) - self.nr:]

@lru_cache(maxsize=64)
def lambda_star_rows(case: Case, formulation: Formulation) -> np.ndarray:
    """Constraint rows whose multipliers are λ*: drivers of joints that MTUs span.

    Fixed by the case's structure, so found once per case and formulation (read-only)."""
    from ..kinematics.topology import muscle_driven

    drivers = {d.name: d for d in case.model.drivers}
    rows = np.array([i for i, c in enumerate(formulation.constraints)
                     if c.kind == "driver" and muscle_driven(case.model, drivers[c.owner])],
                    dtype=int)
    rows.flags.writeable = False
    return rows
