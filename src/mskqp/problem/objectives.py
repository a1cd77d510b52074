"""The objectives of static optimization, as terms of the QP of every frame.

Each objective is a sum over the MTUs, each MTU's term multiplied by its weight w_i (> 0,
1 by default; :attr:`mskqp.model.schema.MTU.weight`). The reserves, when there are any, add
their own term Σ u² (:class:`~.terms.Reserves`) to every objective.

  stress        Σ w (F_M/PCSA)², a QP: ½ aᵀ diag(p) a + qᵀ a (:class:`StressObjective`)
  activation    Σ w a², a QP with p = 2w, q = 0
  activation:1  Σ w a, a linear program: posed as min Σ w a + ε Σ w a², ties broken by Σ w a²
  activation:P  Σ w a^P, P > 1, P ≠ 2: convex, not quadratic; solved as a sequence of QPs
                (:mod:`mskqp.pipeline.sequence`), each the objective's second-order model at
                the current activations, and certified by the KKT conditions of Σ w a^P
  minmax        max_i w_i a_i: an epigraph variable t with rows w_i a_i − t ≤ 0, posed as
                min t + ε Σ w a², ties broken by Σ w a²

Ties (:data:`TIE_BREAK` ε): a linear program can have a whole face of optima. Adding ε·Σ w a²
makes the optimum unique, and for every ε below a threshold it is exactly the optimum of
the linear program that has the least Σ w a² (exact regularization of linear programs:
O.L. Mangasarian, R.R. Meyer, Nonlinear perturbation of linear programs, SIAM J Control
Optim 17(6):745-752, 1979; M.P. Friedlander, P. Tseng, Exact regularization of convex
programs, SIAM J Optim 18(4):1326-1350, 2007): the threshold is 1/μ*, with μ* the
multiplier of "objective ≤ its optimum" in the problem of least Σ w a² among the optima —
how much Σ w a² would fall per unit the criterion were allowed to rise. mskqp poses and
certifies that QP; the test suite checks its largest activation against scipy's linprog.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from ..model.objective import ObjectiveSpec, parse_objective
from ..model.schema import Model
from ..muscles.hill import MuscleState
from .terms import Block

TIE_BREAK = 1e-2  # ε: the weight of the tie-breaking Σ w a² next to a linear criterion
# the activation below which Σ a^P's curvature is taken at that value: for P < 2 it is
# infinite at 0 (taken just short of it), for P > 2 it vanishes there (kept positive)
CURVATURE_FLOOR = {"below 2": 1e-30, "above 2": 1e-6}


class Objective(Protocol):
    """An objective term. ``name``: its canonical name; ``unit``: of :meth:`value`;
    ``quadratic``: the QP the problem poses is the objective itself (else its QPs are the
    second-order models of a sequence, and :meth:`model`, :meth:`gradient` and
    :meth:`curvature` give them); ``inequalities``: it adds rows G x ≤ h."""

    name: str
    unit: str
    quadratic: bool
    inequalities: bool

    def diagonal(self, s: MuscleState) -> tuple[np.ndarray, np.ndarray]:
        """p and q (F, nm) of the QP's activation block (the first QP of a sequence)."""

    def value(self, s: MuscleState, a: np.ndarray) -> np.ndarray:
        """The objective (``unit``) of activations a (F, nm) in every frame (F,)."""

    def epigraph(self, frames: int, equalities: int) -> Block | None:
        """The variables the objective adds after the others (an epigraph variable), with
        their columns in its inequality rows (none in the ``equalities`` rows); None for
        none."""

    def rows(self, frames: int) -> np.ndarray | None:
        """The activations' columns (F, mi, nm) in the rows G x ≤ 0 the objective adds."""


class _Weighted:
    """The MTU weights w (nm,) of an objective, and no epigraph."""

    quadratic = True
    inequalities = False

    def __init__(self, weights: np.ndarray):
        self.w = np.asarray(weights, dtype=float)

    def epigraph(self, frames: int, equalities: int) -> Block | None:
        return None

    def rows(self, frames: int) -> np.ndarray | None:
        return None


class StressObjective(_Weighted):
    """Σ_i w_i (F_M,i / PCSA_i)²: the total squared muscle stress, with the fibre force
    F_M = a f̂_CE + F_PE (N) and PCSA = F0/σ (m²), σ the specific tension (Pa).

    It equals σ² Σ_i w_i ((a_i f̂_i + F_PE,i)/F0_i)²; the QP minimises the dimensionless sum
    Σ w ((a_i f̂_i + F_PE,i)/F0_i)², in which a muscle at its full isometric force costs w
    (the same optimum): ½ aᵀ diag(p) a + qᵀ a + const with p = 2 w f̂²/F0², q = 2 w f̂ F_PE/F0².
    :meth:`value` gives it back in ``unit``.
    """

    name = "stress"
    unit = "Pa^2"

    def __init__(self, specific_tension: float, weights: np.ndarray):
        super().__init__(weights)
        self.sigma = np.float64(specific_tension)  # Pa; numpy's: σ² may overflow to inf

    def diagonal(self, s: MuscleState) -> tuple[np.ndarray, np.ndarray]:
        w = self.w / s.F0**2
        return 2.0 * w * s.f_hat_ce**2, 2.0 * w * s.f_hat_ce * s.F_pe

    def value(self, s: MuscleState, a: np.ndarray) -> np.ndarray:
        return self.sigma**2 * np.sum(self.w * ((a * s.f_hat_ce + s.F_pe) / s.F0) ** 2, axis=1)


class ActivationObjective(_Weighted):
    """Σ_i w_i a_i^P (dimensionless), P ≥ 1.

    P = 2 is a QP (p = 2w, q = 0); P = 1 a linear program, posed with the tie-break ε Σ w a²
    (p = 2εw, q = w; module docstring). Any other P is convex and not quadratic
    (``quadratic`` False): its QPs are the second-order models of :meth:`model`, the first
    one Σ w a² (:meth:`diagonal`), and its KKT conditions use :meth:`gradient`.
    """

    unit = "-"

    def __init__(self, weights: np.ndarray, exponent: float = 2.0):
        super().__init__(weights)
        self.P = float(exponent)
        self.quadratic = self.P in (1.0, 2.0)
        self.name = ObjectiveSpec("activation", self.P).name

    def diagonal(self, s: MuscleState) -> tuple[np.ndarray, np.ndarray]:
        ones = np.ones_like(s.F0)
        if self.P == 1.0:
            return 2.0 * TIE_BREAK * self.w * ones, self.w * ones
        return 2.0 * self.w * ones, np.zeros_like(s.F0)

    def value(self, s: MuscleState, a: np.ndarray) -> np.ndarray:
        return np.sum(self.w * np.maximum(a, 0.0) ** self.P, axis=1)

    def gradient(self, a: np.ndarray) -> np.ndarray:
        """∂/∂a of Σ w a^P (…, nm), at a ≥ 0 (a below 0 counts as 0)."""
        return self.P * self.w * np.maximum(a, 0.0) ** (self.P - 1.0)

    def curvature(self, a: np.ndarray) -> np.ndarray:
        """∂²/∂a² of Σ w a^P (…, nm), with a taken at least :data:`CURVATURE_FLOOR` (the
        curvature of P < 2 is infinite at 0 and that of P > 2 vanishes there)."""
        floor = CURVATURE_FLOOR["below 2" if self.P < 2.0 else "above 2"]
        return self.P * (self.P - 1.0) * self.w * np.maximum(a, floor) ** (self.P - 2.0)

    def model(self, a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """p, q of the second-order model of Σ w a^P at a: ½ p (x − a)² + g (x − a) up to a
        constant, that is p = h, q = g − h a."""
        h = self.curvature(a)
        return h, self.gradient(a) - h * a


class MinMaxObjective(_Weighted):
    """max_i w_i a_i, the largest (weighted) activation, with ties broken by the least
    Σ w a²: min t + ε Σ w a² subject to w_i a_i − t ≤ 0 (module docstring). The epigraph
    variable t (≥ 0) comes after every other variable; its rows are G x ≤ 0."""

    name = "minmax"
    unit = "-"
    inequalities = True

    def diagonal(self, s: MuscleState) -> tuple[np.ndarray, np.ndarray]:
        return 2.0 * TIE_BREAK * self.w * np.ones_like(s.F0), np.zeros_like(s.F0)

    def value(self, s: MuscleState, a: np.ndarray) -> np.ndarray:
        return np.max(self.w * a, axis=1, initial=-np.inf)

    def epigraph(self, frames: int, equalities: int) -> Block:
        nm = len(self.w)
        return Block("epigraph", np.zeros((frames, 1)), np.ones((frames, 1)),
                     np.zeros((frames, 1)), np.full((frames, 1), np.inf),
                     np.zeros((frames, equalities, 1)), np.full((frames, nm, 1), -1.0))

    def rows(self, frames: int) -> np.ndarray:
        return np.broadcast_to(np.diag(self.w), (frames, len(self.w), len(self.w)))


def mtu_weights(model: Model) -> np.ndarray:
    """The weights w (nm,) of a model's MTUs."""
    return np.array([m.weight for m in model.mtus], dtype=float)


TERMS = {"stress": StressObjective, "activation": ActivationObjective,
         "minmax": MinMaxObjective}


def adds_inequalities(name: str) -> bool:
    """Whether the objective a name gives adds rows G x ≤ h (which a backend must take)."""
    return TERMS[parse_objective(name).kind].inequalities


def objective_term(name: str, model: Model) -> Objective:
    """The objective term a name gives (:func:`mskqp.model.objective.parse_objective`) for
    ``model``'s MTUs (their weights; its specific tension σ for ``stress``)."""
    spec, weights = parse_objective(name), mtu_weights(model)
    if spec.kind == "stress":
        return StressObjective(model.specific_tension, weights)
    if spec.kind == "minmax":
        return MinMaxObjective(weights)
    return ActivationObjective(weights, spec.exponent)
