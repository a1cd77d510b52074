"""Static optimization of every frame as a QP, in full or reduced form, built from terms.

With the motion prescribed, the equations of motion are linear in the
activations a and the Lagrange multipliers λ:

    B a + Φ_qᵀ λ = c,   B = Lᵀ diag(f̂_CE cos α),   c = Q_known - Lᵀ (F_PE cos α)

(Q_known: gravity and external forces minus inertia, from the formulation).
λ* are the multipliers of drivers of muscle-spanned joints: they may supply no
moment. Objective: by default Σ_i (F_M,i/PCSA_i)² = σ² Σ_i ((a_i f̂_i + F_PE,i)/F0_i)²;
the QP minimises the dimensionless Σ ((a_i f̂_i + F_PE,i)/F0_i)², which has the same
optimum; reported objective values are multiplied back by σ² (Pa²). The other
objectives (Σ w a^P, the largest activation) are terms of :mod:`.objectives`; one that
is not quadratic poses, as its QP, the first of the sequence of QPs that solves it.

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

Reserves (``reserves=TAU_OPT``, :class:`~.terms.Reserves`): one reserve moment τ (N·m)
per muscle-driven coordinate of optimal force τ_opt (N·m), penalised by Σ (τ/τ_opt)² in
the objective, appended to x in both forms as u = τ/τ_opt, scaled like the activations. The
full form then holds λ* at 0 (as ``lambda_star="fixed"``): the reserve is the driven
row's moment, and a ±1e-15 box on a column collinear with it only costs the solvers
accuracy (ProxQP then reports feasible frames primal infeasible).

The QP of every frame is assembled from terms (:mod:`.terms`): the activations with
their bounds and the objective's curvature, the multipliers (full form) with the λ*
rule, the reserves, and an objective's epigraph variable with its rows G x ≤ 0 (the
largest activation); :meth:`StaticOptimization.batch` stacks them into one
:class:`~mskqp.qp.problem.QPBatch` per form, and :meth:`~StaticOptimization.unpack`
reads answers back. Certification asks the problem for the gradient of the objective
it poses (:meth:`~StaticOptimization.gradient`) and for the exact optimum of a frame
(:meth:`~StaticOptimization.exact_optimum`).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property, lru_cache

import numpy as np

from ..kinematics.analysis import Kinematics
from ..kinematics.base import Formulation
from ..kinematics.topology import muscle_driven
from ..model.schema import Case
from ..muscles.hill import MuscleState
from ..muscles.path import PathKinematics
from ..qp.problem import QPBatch
from .base import Problem, stack_blocks
from .objectives import Objective, objective_term
from .terms import Block, Reserves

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


class StaticOptimization(Problem):
    """The static-optimization problem of every frame of one case; ``form`` (``"full"`` or
    ``"reduced"``) is the form it is solved in, and :meth:`batch` gives either;
    ``objective``: the objective's name (default: the model's, :mod:`.objectives`)."""

    forms = FORMS
    activation_bounds = (0.0, 1.0)

    def __init__(self, case: Case, formulation: Formulation, motion: Kinematics,
                 paths: PathKinematics, muscles: MuscleState, lambda_star_rows: np.ndarray,
                 form: str = "full", lambda_star: str = "bound",
                 reserves: float | None = None, objective: str | None = None):
        if form not in FORMS:
            raise ValueError(f"form must be one of {FORMS}, got {form!r}")
        if lambda_star not in LAMBDA_STAR_MODES:
            raise ValueError(f"lambda_star must be one of {LAMBDA_STAR_MODES}, got {lambda_star!r}")
        self.case, self.form, self.lambda_star = case, form, lambda_star
        self.formulation = formulation
        self.motion, self.muscles, self.paths = motion, muscles, paths
        self.star = np.asarray(lambda_star_rows, dtype=int)
        self.nm, self.m = len(case.model.mtus), len(formulation.constraints)
        is_star = np.zeros(self.m, dtype=bool)
        is_star[self.star] = True
        self.free = np.flatnonzero(~is_star)
        self.objective: Objective = objective_term(objective or case.model.objective,
                                                   case.model)
        epigraph = self.objective.epigraph(1, 0)
        self.ne = 0 if epigraph is None else epigraph.size  # epigraph variables, last in x
        self.reserves = None if reserves is None else Reserves(
            reserves, tuple(formulation.constraints[i].name for i in self.star))
        self.bounded_star = lambda_star == "bound" and self.reserves is None  # λ* are variables
        self.Q_known = formulation.known_forces(motion.q, motion.qd, motion.qdd, motion.t)
        self.a_max = np.where(muscles.f_hat_ce > NO_FORCE * muscles.F0, 1.0, 0.0)  # (F, nm)
        star_drivers = [formulation.driver_rows.index(i) for i in self.star]
        self.R = paths.length_rates(motion, star_drivers)  # ∂l_MT/∂θ*, m/rad
        # C order, as the QP's rows are read: the transposition made once, here
        self.X_star = np.multiply(self.R.swapaxes(1, 2),
                                  (muscles.f_hat_ce * muscles.cos_alpha)[:, None], order="C")
        # y* = D*ᵀ c with c = Q_known - Lᵀ(F_PE cos α): Rᵀ takes the place of D*ᵀLᵀ
        self.y_star = (motion.driver_forces(self.Q_known, star_drivers)
                       - np.matmul((muscles.F_pe * muscles.cos_alpha)[:, None], self.R)[:, 0])
        self._batches: dict[str, QPBatch] = {}

    @property
    def nr(self) -> int:
        """The number of reserve variables."""
        return 0 if self.reserves is None else self.reserves.size

    @property
    def reserve_names(self) -> tuple[str, ...]:
        return () if self.reserves is None else self.reserves.names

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

    @property
    def t(self) -> np.ndarray:
        """(F,) the frames' times, s."""
        return self.motion.t

    @property
    def mtu_names(self) -> list[str]:
        return [m.name for m in self.case.model.mtus]

    @property
    def balance_rows(self) -> list[tuple[str, str]]:
        """(driver, joint) of each reduced row: the muscle-driven angles."""
        constraints = self.formulation.constraints
        drivers = {d.name: d for d in self.case.model.drivers}
        return [(constraints[row].name, drivers[constraints[row].owner].joint)
                for row in self.star]

    @cached_property
    def net_moments(self) -> np.ndarray:
        """(F, nd): the net moment (N·m, along each driven angle, in driver order) the motion
        needs from muscles, reserves and drivers together — the inverse dynamics of the
        coordinate, −Dᵀ Q_known (D = ∂q/∂θ)."""
        drivers = np.arange(len(self.formulation.driver_rows))
        return -self.motion.driver_forces(self.Q_known, drivers)

    def terms(self, k: int) -> FrameTerms:
        s = self.muscles
        return FrameTerms(self.B[k], self.c[k], self.motion.phi_q[k], s.f_hat_ce[k],
                          s.F_pe[k], s.F0[k], self._reserve_forces()[k] if self.nr else None)

    def eom_residuals(self, frames: np.ndarray, a: np.ndarray, lam: np.ndarray,
                      tau: np.ndarray) -> np.ndarray:
        """(len(frames),) |B a + Φ_qᵀ λ + R τ - c|∞ of those frames (N; N·m on rotational
        rows), all at once: the products and sums of :meth:`FrameTerms.eom_residual`, in
        its order, as stacked products."""
        k = np.asarray(frames, dtype=int)
        force = ((self.B[k] @ a[..., None])[..., 0]
                 + (np.swapaxes(self.motion.phi_q[k], 1, 2) @ lam[..., None])[..., 0]
                 - self.c[k])
        if self.nr:
            force = force + (self._reserve_forces()[k] @ tau[..., None])[..., 0]
        return np.max(np.abs(force), axis=1, initial=0.0)

    def _reserve_forces(self) -> np.ndarray:
        """(F, n, nr) -Φ_q*ᵀ: a reserve moment τ about a driven angle θ adds τ ∂θ/∂q = τ Φ_q*ᵀ
        to the generalized forces (∂Φ*/∂θ = 1 on the assembled branch)."""
        return -np.swapaxes(self.motion.phi_q[:, self.star], 1, 2)

    # -- the QP of every frame, from its terms -------------------------------------------
    def _activations(self, columns: np.ndarray) -> Block:
        p, q = self.objective.diagonal(self.muscles)
        return Block("activations", p, q, np.zeros_like(self.a_max), self.a_max, columns,
                     self.objective.rows(self.frames))

    def _multiplier_block(self) -> Block:
        """The multipliers that are variables of the full form: all of them with
        |λ*| ≤ ``LAMBDA_STAR_BOUND``, or the free ones with λ* fixed at 0."""
        cols = np.arange(self.m) if self.bounded_star else self.free
        F, k = self.frames, len(cols)
        lb, ub = np.full((F, k), -np.inf), np.full((F, k), np.inf)
        if self.bounded_star:
            lb[:, self.star], ub[:, self.star] = -LAMBDA_STAR_BOUND, LAMBDA_STAR_BOUND
        return Block("multipliers", np.zeros((F, k)), np.zeros((F, k)), lb, ub,
                     np.swapaxes(self.motion.phi_q[:, cols], 1, 2))

    def blocks(self, form: str) -> list[Block]:
        """The variable blocks of the QP in ``form``, in order.

        Reduced form: the rows X* a - τ_opt u = y* (λ*(a, τ) = y* - X* a + τ = 0); full form:
        B a + Φ_qᵀ λ + R τ_opt u = c. An epigraph variable of the objective comes last."""
        if form == "reduced":
            blocks = [self._activations(self.X_star)]
            if self.reserves is not None:
                unit = np.zeros((self.frames, len(self.star), self.nr))
                unit[:, np.arange(self.nr), np.arange(self.nr)] = -1.0
                blocks.append(self.reserves.block(unit))
        else:
            blocks = [self._activations(self.B), self._multiplier_block()]
            if self.reserves is not None:
                blocks.append(self.reserves.block(self._reserve_forces()))
        epigraph = self.objective.epigraph(self.frames, blocks[0].columns.shape[1])
        return blocks + ([] if epigraph is None else [epigraph])

    def batch(self, form: str | None = None) -> QPBatch:
        """The QPs of every frame in ``form`` (default: this problem's own form), built once."""
        form = form or self.form
        if form not in FORMS:
            raise ValueError(f"form must be one of {FORMS}, got {form!r}")
        if form not in self._batches:
            self._batches[form] = stack_blocks(self.blocks(form),
                                               self.y_star if form == "reduced" else self.c)
        return self._batches[form]

    def unpack(self, x: np.ndarray, form: str | None = None
               ) -> tuple[np.ndarray, np.ndarray | None, np.ndarray]:
        """Activations a (F, nm), multipliers λ (F, m) (None in the reduced form: they
        follow from a, :meth:`multipliers_of`) and reserve moments τ (F, nr, N·m) of the
        answers x (F, n) to :meth:`batch` in ``form``."""
        form = form or self.form
        a = x[:, :self.nm]
        tau = self.reserve_moments(x)
        if form == "reduced":
            return a, None, tau
        multipliers = x[:, self.nm:x.shape[1] - self.nr - self.ne]
        if self.bounded_star:
            return a, multipliers, tau
        lam = np.zeros((x.shape[0], self.m))
        lam[:, self.free] = multipliers
        return a, lam, tau

    def reserve_moments(self, x: np.ndarray) -> np.ndarray:
        """τ (..., nr), N·m along each driven angle, of answers x (..., n) (the reserves
        after the other variables, before an epigraph variable)."""
        if self.reserves is None:
            return x[..., :0]
        end = x.shape[-1] - self.ne
        return self.reserves.moments(x[..., end - self.nr:end])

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


@lru_cache(maxsize=64)
def lambda_star_rows(case: Case, formulation: Formulation) -> np.ndarray:
    """Constraint rows whose multipliers are λ*: drivers of joints that MTUs span.

    Fixed by the case's structure, so found once per case and formulation (read-only)."""
    drivers = {d.name: d for d in case.model.drivers}
    rows = np.array([i for i, c in enumerate(formulation.constraints)
                     if c.kind == "driver" and muscle_driven(case.model, drivers[c.owner])],
                    dtype=int)
    rows.flags.writeable = False
    return rows
