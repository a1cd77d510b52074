"""The static optimization of an OpenSim model: the QP of every frame, from what OpenSim
computes (:class:`~.engine.FrameData`).

Variables x = [a; c]: the activations a of the muscles, then the controls c of the other
actuators (the model's and the actuators file's; with ``reserves=TAU_OPT`` one more per
free coordinate, a reserve of optimal force TAU_OPT, N·m or N). One equality row per free
coordinate d, the reduced form of mskqp's own problems (N·m, or N for a translation)::

    Σ_i r_id f̂_i π_i a_i + Σ_k g_kd F_opt,k c_k = τ_d − Σ_i r_id F_PE,i π_i

(r the moment arms, f̂ F0·f_L·f_V the fibre's active force at full activation, F_PE its
passive force, π the factor from fibre force to the force along the path, g the
generalized force of a unit actuation, F_opt the actuator's optimal force, τ the inverse
dynamics), written as mskqp's rows X a + C c = y with X = −r f̂ π, C = −g F_opt, y = −τ + …

Defaults are OpenSim's StaticOptimization (``use_model_force_set``,
``use_muscle_physiology``): f̂ π is the muscle class's own rigid-tendon force
(``calcInextensibleTendonActiveFiberForce``, so π = cos α for the classes of
:data:`~.engine.TENDON_CLASSES` and 1 for the others), no passive force, the objective
Σ a² + Σ c², bounds the min and max controls. mskqp's additions: ``passive`` (the class's
passive force in the balance and the objective), ``cos_alpha`` (π = cos α, or 1, for every
muscle), ``curves`` (mskqp's curve set with the model's muscle parameters in place of the
class's curves), every objective of :mod:`mskqp.problem.objectives` for the muscles (the
other actuators always cost Σ c², as mskqp's reserves; OpenSim's ``activation_exponent``
P gives them |c|^P), reserves.

A muscle whose active force vanishes in a frame (f̂ π ≤ 1e-12·F0) is held at its minimum
control there: it has no say in the balance, and the stress objective none on it.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from ..errors import MskqpError, positive
from ..model.schema import Case, Model, Motion, MTU
from ..muscles.hill import MuscleState, muscle_state
from ..problem.base import Problem, stack_blocks
from ..problem.objectives import Objective, objective_term
from ..problem.reserves import OPTIMAL_FORCE
from ..problem.static_optimization import NO_FORCE
from ..problem.terms import Block
from ..qp.problem import QPBatch
from .case import OsimCase
from .engine import TENDON_CLASSES, FrameData

OPENSIM_OBJECTIVE = "activation"  # Σ a², OpenSim's with activation_exponent 2
RESERVE_PREFIX = "reserve_"


@dataclass(frozen=True)
class ClassMuscleState(MuscleState):
    """The muscle state of an OpenSim model's own muscle classes: as :class:`MuscleState`,
    with ``projection`` (F, nm) the factor π from fibre force to the force along the path,
    per muscle (cos α, or 1 where the class's force is the fibre's)."""

    projection: np.ndarray | None = None

    @property
    def cos_alpha(self) -> np.ndarray:
        return self.projection


def class_muscles(case: OsimCase, data: FrameData, passive: bool,
                  cos_alpha: bool | None) -> ClassMuscleState:
    """The state of every muscle from its class's rigid-tendon forces (module docstring):
    fibre length and pennation of the fixed-width rigid tendon, f̂ = the class's force over
    its own π, f_L and f_PE the class's curves, f_V = f̂/(F0 f_L).

    ``cos_alpha``: None for each class's own π; True for cos α, False for 1, every muscle.
    """
    info = case.model.muscles
    F0, l0, ls, alpha0, vmax = (np.array([getattr(m, key) for m in info]) for key in (
        "max_isometric_force", "optimal_fiber_length", "tendon_slack_length",
        "pennation_angle", "max_contraction_velocity"))
    along = data.l_mt - ls
    l_m = np.hypot(along, l0 * np.sin(alpha0))
    alpha = np.arctan2(l0 * np.sin(alpha0), along)
    cos = along / l_m
    tendon = np.array([m.kind in TENDON_CLASSES for m in info], dtype=bool)
    own = np.where(tendon, cos, 1.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        f_hat = np.where(own > 0.0, data.capacity / own, 0.0)
        f_v = np.where(data.f_l > 0.0, f_hat / (F0 * data.f_l), np.nan)
    f_pe = data.f_pe if passive else np.zeros_like(data.f_pe)
    projection = own if cos_alpha is None else (cos if cos_alpha else np.ones_like(cos))
    v_m = data.v_mt * cos
    return ClassMuscleState(
        l_mt=data.l_mt, v_mt=data.v_mt, l_m=l_m, v_m=v_m, l_tilde=l_m / l0,
        v_tilde=v_m / (vmax * l0), alpha=alpha, f_l=data.f_l, f_v=f_v, f_pe=f_pe,
        f_hat_ce=f_hat, F_pe=F0 * f_pe, F0=np.broadcast_to(F0, data.l_mt.shape),
        projected=cos_alpha is not False, passive=passive, projection=projection)


def mtu_model(case: OsimCase, curves: str | None = None) -> Model:
    """The model's muscles as mskqp MTUs (their parameters; curve set ``curves``), for the
    objectives and curve sets: no bodies or points, OpenSim computes the mechanics."""
    mtus = tuple(MTU(m.name, m.max_isometric_force, m.optimal_fiber_length,
                     m.tendon_slack_length, m.pennation_angle,
                     m.max_contraction_velocity * m.optimal_fiber_length, (),
                     curves=curves or "silva2003") for m in case.model.muscles)
    return Model(case.name, case.description, (), (), (), (), mtus, source=case.source,
                 objective=OPENSIM_OBJECTIVE)


@dataclass(frozen=True)
class FrameKinematics:
    """What the report reads of the frames' kinematics: ``t`` (F,) s; ``violation`` (F, 3)
    the model's constraint errors in the state OpenSim computed each frame in (position,
    velocity, acceleration); ``newton_iterations`` (F,) 0: OpenSim assembled the state."""

    t: np.ndarray
    violation: np.ndarray
    newton_iterations: np.ndarray


@dataclass(frozen=True)
class BalanceTerms:
    """One frame's rows X a + C' F = y, with C' (d, nr) the rows per unit actuator force."""

    X: np.ndarray
    per_force: np.ndarray
    y: np.ndarray

    def eom_residual(self, a: np.ndarray, lam: np.ndarray, forces: np.ndarray) -> float:
        """|X a + C' F − y|∞ (N·m; N on translational rows); ``lam`` is empty."""
        return float(np.max(np.abs(self.X @ a + self.per_force @ forces - self.y), initial=0.0))


class OsimProblem(Problem):
    """The static optimization of every frame of an OpenSim model (module docstring), in
    the reduced form; ``seconds``: wall time of OpenSim's stages (:data:`~.engine.STAGES`)."""

    forms = ("reduced",)
    form = "reduced"
    lambda_star = "none"
    star = np.zeros(0, dtype=int)
    ne = 0

    def __init__(self, case: OsimCase, data: FrameData, muscles: MuscleState,
                 objective: Objective, reserves: float | None = None):
        self.case, self.data, self.muscles, self.objective = case, data, muscles, objective
        self.settings: dict[str, str] = {}  # the run's muscle and objective settings, as text
        if objective.inequalities:  # an epigraph variable after the actuators
            self.ne = objective.epigraph(1, 0).size
        self.nm = len(case.model.muscles)
        model = case.model
        names = [a.name for a in model.actuators]
        arms = data.actuator_arm  # (F, k, d)
        scale = list(data.optimal_force)
        lower, upper = [a.min_control for a in model.actuators], \
            [a.max_control for a in model.actuators]
        self.reserve_optimal_force = positive("reserves", reserves, OPTIMAL_FORCE)
        self.added_reserves = 0  # reserves mskqp adds, after the model's actuators
        if self.reserve_optimal_force is not None:
            self.added_reserves = len(model.free)
            added = [f"{RESERVE_PREFIX}{c}" for c in model.free]
            clash = sorted(set(added) & set(names) | set(added) & set(self.mtu_names))
            if clash:
                raise MskqpError(f"{case.source}: reserves: an actuator or muscle is already "
                                 f"named {clash[0]}; drop --reserves (the model's actuators "
                                 "serve as its reserves) or rename it")
            names += added
            d = len(model.free)
            unit = np.broadcast_to(np.eye(d), (len(data.time), d, d))
            arms = np.concatenate([arms, unit], axis=1)
            scale += [self.reserve_optimal_force] * len(model.free)
            lower += [-math.inf] * len(model.free)
            upper += [math.inf] * len(model.free)
        self.reserve_names = tuple(names)
        self.scale = np.array(scale, dtype=float)  # N or N·m per unit control
        self.control_bounds = (np.array(lower, dtype=float), np.array(upper, dtype=float))
        s = muscles
        self.X_star = -np.einsum("fid,fi->fdi", data.moment_arm, s.f_hat_ce * s.cos_alpha)
        self.per_force = -np.swapaxes(arms, 1, 2)  # (F, d, nr)
        self.y_star = -data.tau + np.einsum("fid,fi->fd", data.moment_arm, s.F_pe * s.cos_alpha)
        lb = np.array([m.min_control for m in model.muscles])
        ub = np.array([m.max_control for m in model.muscles])
        self.activation_bounds = (lb, ub)
        active = s.f_hat_ce * s.cos_alpha > NO_FORCE * s.F0
        self._lower = np.broadcast_to(lb, active.shape)
        self._upper = np.where(active, ub, lb)
        self._batch: QPBatch | None = None
        self.motion = FrameKinematics(data.time, data.constraint_errors,
                                      np.zeros(len(data.time), dtype=int))

    @property
    def nr(self) -> int:
        return len(self.reserve_names)

    @property
    def frames(self) -> int:
        return self.data.time.shape[0]

    @property
    def t(self) -> np.ndarray:
        return self.data.time

    @property
    def mtu_names(self) -> list[str]:
        return self.case.muscle_names

    @property
    def seconds(self) -> dict[str, float]:
        return self.data.seconds

    @property
    def balance_rows(self) -> list[tuple[str, str]]:
        """(coordinate, joint) of each row: the free coordinates."""
        joints = {c.name: c.joint for c in self.case.model.coordinates}
        return [(c, joints[c]) for c in self.case.model.free]

    @property
    def net_moments(self) -> np.ndarray:
        """(F, d) τ: what the actuators must supply about each free coordinate (N·m, N)."""
        return self.data.tau

    def blocks(self) -> list[Block]:
        """The activations, the actuator controls, an objective's epigraph variable."""
        p, q = self.objective.diagonal(self.muscles)
        F = self.frames
        blocks = [Block("activations", p, q, self._lower, self._upper, self.X_star,
                        self.objective.rows(F))]
        if self.nr:
            lower, upper = (np.broadcast_to(b, (F, self.nr)) for b in self.control_bounds)
            blocks.append(Block("actuators", np.full((F, self.nr), 2.0), np.zeros((F, self.nr)),
                                lower, upper, self.per_force * self.scale))
        epigraph = self.objective.epigraph(F, len(self.case.model.free))
        return blocks + ([] if epigraph is None else [epigraph])

    def batch(self, form: str | None = None) -> QPBatch:
        if form not in (None, "reduced"):
            raise ValueError(f"an OpenSim model's problem has the reduced form only, not {form!r}")
        if self._batch is None:
            self._batch = stack_blocks(self.blocks(), self.y_star)
        return self._batch

    def controls(self, x: np.ndarray) -> np.ndarray:
        """c (..., nr) of the actuators that are not muscles, of answers x (..., n)."""
        return x[..., self.nm:self.nm + self.nr]

    def reserve_moments(self, x: np.ndarray) -> np.ndarray:
        """The actuators' forces F_opt c (..., nr), N or N·m, of answers x (..., n)."""
        return self.controls(x) * self.scale

    def unpack(self, x: np.ndarray, form: str | None = None
               ) -> tuple[np.ndarray, None, np.ndarray]:
        """Activations (F, nm), no multipliers, actuator forces (F, nr)."""
        return x[:, :self.nm], None, self.reserve_moments(x)

    def multipliers_of(self, a: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """None to report: (F, 0)."""
        return np.zeros((a.shape[0], 0))

    def terms(self, k: int) -> BalanceTerms:
        return BalanceTerms(self.X_star[k], self.per_force[k], self.y_star[k])


def osim_problem(case: OsimCase, objective: str | None = None, curves: str | None = None,
                 passive: bool | None = None, cos_alpha: bool | None = None,
                 reserves: float | None = None) -> OsimProblem:
    """The problem of every frame of ``case`` (module docstring): OpenSim evaluates every
    frame, then the QPs are built. ``passive`` None: off, as OpenSim; ``cos_alpha`` None:
    each class's own (with ``curves``: on, as mskqp's muscles)."""
    passive = bool(passive)
    q, u, udot = case.kinematics()
    clock = time.perf_counter()
    data = case.model.frames(case.times, case.coordinates, q, u, udot,
                             source=str(case.recording.source))
    data.seconds["total"] = time.perf_counter() - clock
    model = mtu_model(case, curves)
    if curves is None:
        muscles = class_muscles(case, data, passive, cos_alpha)
    else:
        muscles = muscle_state(Case(model, Motion(())), data.l_mt, data.v_mt, data.time,
                               passive=passive, cos_alpha=cos_alpha is not False)
    term = objective_term(objective or OPENSIM_OBJECTIVE, model)
    problem = OsimProblem(case, data, muscles, term, reserves)
    own = "each class's own (cos α for " + ", ".join(TENDON_CLASSES) + "; 1 for the others)"
    problem.settings = {
        "objective": term.name,
        "muscle curves": curves or "each muscle class's own",
        "passive force": "on" if passive else "off (as OpenSim's StaticOptimization)",
        "cos alpha": own if cos_alpha is None and curves is None
        else "on" if cos_alpha is not False else "off (fibre force along the path)",
    }
    return problem
