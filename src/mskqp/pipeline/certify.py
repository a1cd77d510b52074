"""Every frame's answer checked from the returned vectors, never from the solver's word.

One certification for every backend, on a batch of answers (:func:`certify`), with a
per-frame view (:meth:`Checks.frame`). Checks, each against a tolerance of
:class:`Tolerances`:
  status       the solver claims success
  finite       the answer has no NaN or inf (and vectors of the right sizes)
  eom          the equations of motion: full form |B a + Φ_qᵀ λ + R τ - c|∞ (N; N·m
               rows); reduced form the moment balance of every muscle-driven coordinate,
               |X* a - τ_opt u - y*|∞ (N·m), the equations of motion along the driven
               angles (the reduced form holds λ* at 0)
  primal       the QP's own primal residual: max(|A x - b|∞, G x - h, bound violation)
  bounds       how far a leaves its bounds (-): [0, 1], an OpenSim muscle's [min, max] control
  lambda_star  max |λ*|, the moment drivers supply where only muscles may (N·m)
  dual, gap    KKT stationarity residual and duality gap of the QP, recomputed from the
               returned duals (skipped, and said so, when a backend gives none); for an
               objective that is not quadratic (solved as a sequence of QPs), those of
               the true problem: its gradient ∇f(x) in place of P x + q, and x·∇f(x) in
               place of xᵀP x + qᵀx in the gap (the gap of the problem linearised at x)
  activation   the distance to the exact optimum of the frame's reduced problem, the one
               posed (:meth:`~mskqp.problem.base.Problem.exact_optimum`): for answers that
               come verified (the exact backend) to a QP with equalities and bounds only,
               a rigorous a-posteriori bound (:mod:`mskqp.qp.bound`); for every other
               answer max |a - a_opt|, with a_opt the optimum solved exactly on the active
               set the answer suggests and verified by its KKT conditions (:mod:`mskqp.qp.exact`,
               :mod:`mskqp.qp.separable`). Residuals alone cannot bound the activation
               error near a bound whose multiplier is small; this can.
The verified optimum of each frame ([a; u; t] of the reduced problem) is kept: it is what
mskqp reports for a certified frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields

import numpy as np

from .. import kernels
from ..backends.base import Answers
from ..errors import ArgumentTypeError, ArgumentValueError
from ..problem.base import Problem
from ..qp.bound import error_bound
from ..qp.problem import QPBatch

# the measured quantities of a frame, in column order
MEASURES = ("eom_residual", "bound_violation", "lambda_star_max", "primal_residual",
            "dual_residual", "duality_gap", "activation_error")
# the checks in the order their failures are listed, with the column of MEASURES each one
# reads (dual and gap fifth and sixth: they go unjudged where a backend gives no duals)
CHECKS = (("eom", 0), ("primal", 3), ("bounds", 1), ("lambda_star", 2), ("dual", 4),
          ("gap", 5), ("activation", 6))
# the parts of a frame's QP whose non-finite numbers _data_faults names
_FAULT_PARTS = ("objective", "equality rows", "inequality rows", "bounds")
_DATA_FAULT = ("data: the frame's QP holds non-finite numbers ({where}): the model's "
               "magnitudes overflow float64 (forces, masses, gravity or muscle strengths far "
               "beyond SI sizes)")


@dataclass(frozen=True)
class Tolerances:
    eom: float = 1e-8
    primal: float = 1e-8
    bounds: float = 1e-9
    lambda_star: float = 1e-9
    dual: float = 1e-8
    gap: float = 1e-8
    activation: float = 1e-9

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ArgumentTypeError(f"Tolerances {f.name}={value!r} "
                                        f"({type(value).__name__}): must be a number")
            if not (math.isfinite(value) and value > 0):
                raise ArgumentValueError(f"Tolerances {f.name}={value!r}: must be a positive "
                                         "finite number")

    @classmethod
    def uniform(cls, tolerance: float) -> "Tolerances":
        """Every check at one tolerance: how a solver is judged at an accuracy profile."""
        return cls(**{f.name: tolerance for f in fields(cls)})


@dataclass
class FrameCheck:
    """The measured quantities of one frame and the checks that failed."""

    eom_residual: float
    bound_violation: float
    lambda_star_max: float
    primal_residual: float
    dual_residual: float
    duality_gap: float
    activation_error: float
    found: bool
    failures: list[str] = field(default_factory=list)
    optimum: np.ndarray | None = None  # the verified optimum of the reduced QP, [a; u]

    @property
    def ok(self) -> bool:
        return not self.failures


@dataclass
class Checks:
    """The checks of the frames of a batch as columns: ``values`` (F, 7) in
    :data:`MEASURES` order (inf where a frame has no answer to measure), ``found`` (F,),
    ``failures`` {frame: reasons} of failed frames only, ``optimum`` (F, n) the verified
    optimum of each frame's reduced QP (NaN where there is none)."""

    values: np.ndarray
    found: np.ndarray
    failures: dict[int, list[str]]
    optimum: np.ndarray

    @property
    def ok(self) -> np.ndarray:
        ok = np.ones(len(self.found), dtype=bool)
        ok[list(self.failures)] = False
        return ok

    def frame(self, k: int) -> FrameCheck:
        optimum = self.optimum[k] if np.isfinite(self.optimum[k]).all() else None
        return FrameCheck(*self.values[k].tolist(), found=bool(self.found[k]),
                          failures=self.failures.get(k, []), optimum=optimum)

    def take(self, frames: np.ndarray, other: "Checks") -> None:
        """Replace the checks of ``frames`` by those of ``other`` (of the same batch)."""
        self.values[frames], self.found[frames] = other.values[frames], other.found[frames]
        self.optimum[frames] = other.optimum[frames]
        for k in map(int, frames):
            self.failures.pop(k, None)
            if k in other.failures:
                self.failures[k] = other.failures[k]


def _residuals(Q: QPBatch, ans: Answers, idx: np.ndarray,
               balance: np.ndarray) -> tuple[np.ndarray, ...]:
    """Primal residual, dual residual and duality gap (as :func:`~mskqp.qp.problem.residuals`)
    of the answers to frames ``idx`` (a slice or indices), whose equality residuals A x - b
    are ``balance``; NaN dual and gap where duals are missing."""
    x, y, z_box = ans.x[idx], ans.y[idx], ans.z_box[idx]
    p, q, b, lb, ub = Q.p[idx], Q.q[idx], Q.b[idx], Q.lb[idx], Q.ub[idx]
    with np.errstate(invalid="ignore", over="ignore"):
        primal = np.abs(balance).max(axis=1, initial=0.0)
        stationarity = p * x + q + Q.rows.tdot(idx, y) + z_box
        gap = (p * x * x + q * x).sum(axis=1) + (b * y).sum(axis=1)
        has_duals = np.isfinite(y).all(axis=1) & np.isfinite(z_box).all(axis=1)
        if Q.G is not None:
            G, h, z = Q.G[idx], Q.h[idx], ans.z[idx]
            primal = np.maximum(primal, (np.einsum("fin,fn->fi", G, x) - h).max(axis=1,
                                                                                initial=0.0))
            stationarity = stationarity + np.einsum("fin,fi->fn", G, z)
            gap = gap + (h * z).sum(axis=1)
            has_duals &= np.isfinite(z).all(axis=1)
        outside = np.maximum((lb - x).max(axis=1, initial=0.0), (x - ub).max(axis=1, initial=0.0))
        primal = np.maximum(primal, np.maximum(outside, 0.0))
        dual = np.abs(stationarity).max(axis=1, initial=0.0)
        z_up, z_low = np.maximum(z_box, 0.0), np.minimum(z_box, 0.0)
        support_up, support_low = (s[idx] for s in Q.support)
        support = (support_up * z_up + support_low * z_low).sum(axis=1)
        # an infinite bound with a nonzero dual has no finite support: the gap is infinite
        unbounded = ((z_up > 0) & (ub == np.inf)).any(axis=1) | \
            ((z_low < 0) & (lb == -np.inf)).any(axis=1)
        gap = np.where(unbounded, np.inf, np.abs(gap + support))
    return primal, np.where(has_duals, dual, np.nan), np.where(has_duals, gap, np.nan)


def certify(problem: Problem, form: str, answers: Answers,
            tol: Tolerances) -> Checks:
    """Check the answers to the frames ``answers.frames`` of ``problem.batch(form)``.

    Frames not in ``answers.frames`` keep inf values and no failures: merge the checks of
    several backends with :meth:`Checks.take`.
    """
    Q, reduced = problem.batch(form), problem.batch("reduced")
    if not problem.objective.quadratic:
        Q = _linearised(problem, form, Q, answers)
    F = Q.frames
    values = np.full((F, len(MEASURES)), np.inf)
    optimum = np.full((F, reduced.n), np.nan)
    failures: dict[int, list[str]] = {}
    idx = answers.frames
    usable = np.isfinite(answers.x[idx]).all(axis=1)
    if answers.problems:
        usable[np.isin(idx, list(answers.problems))] = False
    for k in map(int, idx[~usable]):
        reasons = answers.problems.get(k) or ["finite: the solver returned no finite solution"]
        if k not in answers.problems and not answers.found[k]:
            reasons = reasons + [f"status: {answers.status[k]}"]
        failures[k] = list(reasons)
    faults = _data_faults(Q, idx)
    for k, reason in faults.items():  # the cause first, whatever follows
        failures.setdefault(k, []).insert(0, reason)
    if faults:
        usable &= ~np.isin(idx, list(faults))
    good = idx[usable]
    unverified = _measure(problem, form, Q, reduced, answers, good, values, optimum) \
        if len(good) else {}
    units = {"eom": " N·m" if form == "reduced" else " N", "lambda_star": " N·m"}
    names, columns = zip(*CHECKS)
    limits = np.array([getattr(tol, name) for name in names])
    measured = values[good][:, list(columns)]
    with np.errstate(invalid="ignore"):
        failing = ~(measured <= limits)
    failing[:, 4:6] &= ~np.isnan(measured[:, 4:6])  # no duals: dual and gap are not judged
    bad = failing.any(axis=1) | ~answers.found[good]
    if unverified:
        bad |= np.isin(good, list(unverified))
    for i in np.flatnonzero(bad):
        k = int(good[i])
        reasons = [] if answers.found[k] else [f"status: solver reports '{answers.status[k]}'"]
        reasons += [f"{name}: {measured[i, c]:.3g}{units.get(name, '')} > {limits[c]:.1g}"
                    for c, name in enumerate(names) if failing[i, c]]
        if k in unverified:
            reasons[-1:] = [f"activation: optimum not verified ({unverified[k]})"]
        failures[k] = reasons
    return Checks(values, answers.found.copy(), failures, optimum)


def _finite_frames(a: np.ndarray, idx: np.ndarray) -> np.ndarray:
    """Whether every number of the frames ``idx`` of ``a`` (F, ...) is finite: a frame whose
    sum is finite holds no inf or NaN (they propagate), so only the others are looked at
    number by number (a finite sum can overflow)."""
    rows = a.reshape(a.shape[0], -1)
    with np.errstate(invalid="ignore", over="ignore"):  # the frames of idx only, unless all
        ok = np.isfinite(rows.sum(axis=1)[idx] if len(idx) == len(rows) else
                         rows[idx].sum(axis=1))
    doubt = np.flatnonzero(~ok)
    if doubt.size:
        ok[doubt] = np.isfinite(a[idx[doubt]]).reshape(doubt.size, -1).all(axis=1)
    return ok


def _data_faults(Q: QPBatch, idx: np.ndarray) -> dict[int, str]:
    """The frames of ``idx`` whose QP holds NaN or inf coefficients (bounds may be infinite,
    not NaN), with the reason: the model's numbers overflow float64 there, so no answer to
    the frame can be trusted."""
    if kernels.compiled():
        from ..qp.certify_numba import data_faults
        found = data_faults(Q, idx)  # (len(idx), 4): the parts of _FAULT_PARTS
    else:
        found = np.zeros((len(idx), len(_FAULT_PARTS)), dtype=bool)
        for j, arrays in enumerate(((Q.p, Q.q), (Q.A, Q.b), (Q.G, Q.h))):
            if arrays[0] is not None:
                found[:, j] = ~np.logical_and.reduce([_finite_frames(a, idx) for a in arrays])
        found[:, 3] = (np.isnan(Q.lb[idx]) | np.isnan(Q.ub[idx])).any(axis=1)
    return {int(idx[i]): _DATA_FAULT.format(where=", ".join(
                name for name, bad in zip(_FAULT_PARTS, found[i].tolist()) if bad))
            for i in np.flatnonzero(found.any(axis=1))}


def _linearised(problem: Problem, form: str, Q: QPBatch,
                answers: Answers) -> QPBatch:
    """The batch with the objective linearised at the answers (p = 0, q = ∇f(x) of the
    objective posed): its residuals are those of the true problem's KKT conditions."""
    idx = answers.frames
    q = np.zeros_like(Q.q)
    with np.errstate(invalid="ignore", over="ignore"):
        q[idx] = problem.gradient(answers.x[idx], form, idx)
    return QPBatch(np.zeros_like(Q.p), q, Q.A, Q.b, Q.lb, Q.ub, Q.G, Q.h)


def _measure(problem: Problem, form: str, Q: QPBatch, reduced: QPBatch,
             answers: Answers, idx: np.ndarray, values: np.ndarray,
             optimum: np.ndarray) -> dict[int, str]:
    """Fill ``values`` and ``optimum`` of the frames ``idx`` (whose answers are finite);
    returns the frames whose optimum could not be verified, with the exact solve's status.
    With the compiled kernels and dense rows, the per-frame residuals (and the reduced
    form's bound) come from :mod:`mskqp.qp.certify_numba`: the same quantities up to
    rounding."""
    every = len(idx) == Q.frames  # (idx is sorted) every frame: views, not copies
    rows = slice(None) if every else idx
    x = answers.x[rows]
    a, lam, tau = problem.unpack(x, form)
    # the answer is the exact optimum of its active set: it is bounded, not solved again
    verified = answers.verified and problem.objective.quadratic and reduced.G is None
    lo, hi = problem.activation_bounds
    compiled = kernels.compiled() and Q.dense_rows
    balance = None
    if compiled:
        from ..qp.certify_numba import measure
        measure(Q, answers.x, answers.y, answers.z_box, answers.z, idx, problem.nm, lo, hi,
                form == "reduced", verified and form == "reduced", values)
    else:
        balance = Q.rows.dot(rows, x) - Q.b[rows]
        bounds = np.maximum(np.maximum((lo - a).max(axis=1, initial=0.0),
                                       (a - hi).max(axis=1, initial=0.0)), 0.0)
        primal, dual, gap = _residuals(Q, answers, rows, balance)
        for column, measured in ((1, bounds), (3, primal), (4, dual), (5, gap)):
            values[rows, column] = measured
        if form == "reduced":
            values[rows, 0] = np.abs(balance).max(axis=1, initial=0.0)
            values[rows, 2] = 0.0
    if form != "reduced":
        values[rows, 0] = problem.eom_residuals(idx, a, lam, tau)
        values[rows, 2] = np.abs(lam[:, problem.star]).max(axis=1, initial=0.0)
    if verified:
        if not (compiled and form == "reduced"):  # (there, measured with the residuals)
            sub = reduced if every else reduced.take(idx)
            values[rows, 6] = error_bound(sub, x, answers.y[rows], answers.z_box[rows],
                                          balance if form == "reduced" else None)
        optimum[idx] = x
        return {}
    values[rows, 6], unverified = _exact_distance(problem, form, idx, x, a, optimum)
    return unverified


def _exact_distance(problem: Problem, form: str, idx: np.ndarray, x: np.ndarray,
                    a: np.ndarray, optimum: np.ndarray) -> tuple[np.ndarray, dict[int, str]]:
    """max |a - a*| per frame of ``idx``, each frame solved exactly on the active set its
    answer x suggests (a* into ``optimum``); and the frames with no exact optimum found,
    with the exact solve's status."""
    activation, unverified = np.full(len(idx), np.inf), {}
    guesses = problem.reduced_answer(x, form)
    for i, k in enumerate(map(int, idx)):
        best = problem.exact_optimum(k, guesses[i])
        if best.found:
            optimum[k] = best.x
            activation[i] = float(np.max(np.abs(a[i] - best.x[:problem.nm]), initial=0.0))
        else:
            unverified[k] = best.status
    return activation, unverified
