"""Every frame's solution checked from the returned vectors, never from the solver's word.

Checks, each against a tolerance of :class:`Tolerances`:
  status       the solver claims success
  finite       the solution has no NaN or inf
  eom          |B a + Φ_qᵀ λ + R τ - c|∞, the equations-of-motion residual (N; N·m
               rows), R τ the reserve moments' generalized force when there are reserves
  primal       the QP's own primal residual: max(|A x - b|∞, bound violation)
  bounds       how far a leaves [0, 1] (-)
  lambda_star  max |λ*|, the moment drivers supply where only muscles may (N·m)
  dual, gap    KKT stationarity residual and duality gap of the QP, recomputed
               from the returned duals (skipped, and said so, when a backend gives none)
  activation   max |a - a_opt|, with a_opt the optimum of the reduced QP solved
               exactly on the active set the returned a suggests and verified by
               its KKT conditions (:mod:`.exact`). Residuals alone cannot bound the
               activation error near a bound whose multiplier is small; this can.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields

import numpy as np

from ..qp.batch import FrameQPs, FrameSolutions, regular_psd, spd_solve
from ..problem.static_optimization import FrameTerms, StaticOptimization
from ..qp.exact import exact_solve
from ..qp.problem import QP, QPSolution, residuals


@dataclass(frozen=True)
class Tolerances:
    eom: float = 1e-8
    primal: float = 1e-8
    bounds: float = 1e-9
    lambda_star: float = 1e-9
    dual: float = 1e-8
    gap: float = 1e-8
    activation: float = 1e-9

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
    optimum: np.ndarray | None = None  # the verified optimum of the reduced QP, [a; τ]

    @classmethod
    def failed(cls, found: bool, failures: list[str]) -> "FrameCheck":
        """A frame with no answer to measure: every quantity infinite."""
        return cls(*[np.inf] * 7, found=found, failures=failures)

    @property
    def ok(self) -> bool:
        return not self.failures


def certify(qp: QP, sol: QPSolution, terms: FrameTerms, reduced: QP, a: np.ndarray | None,
            lam: np.ndarray | None, star: np.ndarray, tol: Tolerances,
            tau: np.ndarray | None = None) -> FrameCheck:
    """Check one frame.

    ``qp``/``sol``: the problem solved and the backend's answer; ``reduced``: the
    frame's reduced QP; ``a``/``lam``: the unpacked activations and multipliers;
    ``tau``: the reserve moments (N·m) when the problem has reserves.
    """
    tau = np.zeros(0) if tau is None else tau
    if a is None or lam is None or not (np.all(np.isfinite(a)) and np.all(np.isfinite(lam))
                                        and np.all(np.isfinite(tau))):
        return FrameCheck.failed(sol.found, ["finite: the solver returned no finite solution"]
                                 + ([] if sol.found else [f"status: {sol.status}"]))
    eom = terms.eom_residual(a, lam, tau)
    bounds = float(max(np.max(-a, initial=0.0), np.max(a - 1.0, initial=0.0), 0.0))
    lstar = float(np.max(np.abs(lam[star]), initial=0.0))
    res = residuals(qp, sol)
    optimum = exact_solve(reduced, guess=np.concatenate([a, np.zeros(reduced.n - len(a))]))
    error = float(np.max(np.abs(a - optimum.x[:len(a)]), initial=0.0)) if optimum.found else np.inf
    check = FrameCheck(eom, bounds, lstar, res["primal"], res["dual"], res["gap"], error,
                       sol.found, optimum=optimum.x if optimum.found else None)
    if not sol.found:
        check.failures.append(f"status: solver reports '{sol.status}'")
    for label, value, limit, unit in (
        ("eom", eom, tol.eom, "N"),
        ("primal", res["primal"], tol.primal, ""),
        ("bounds", bounds, tol.bounds, ""),
        ("lambda_star", lstar, tol.lambda_star, "N·m"),
        ("dual", res["dual"], tol.dual, ""),
        ("gap", res["gap"], tol.gap, ""),
        ("activation", error, tol.activation, ""),
    ):
        if not value <= limit and not (np.isnan(value) and label in ("dual", "gap")):
            check.failures.append(f"{label}: {value:.3g}{' ' + unit if unit else ''} > {limit:.1g}")
    if not optimum.found:
        check.failures[-1] = f"activation: optimum not verified ({optimum.status})"
    return check


@dataclass
class FrameChecks:
    """The checks of many frames as columns: ``values`` (F, 7) in :class:`FrameCheck`'s
    field order, ``found`` (F,), ``failures`` {frame: reasons} of failed frames only,
    ``optimum`` (F, n) the answers; :meth:`frame` gives one frame's :class:`FrameCheck`."""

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
        failures = self.failures.get(k, [])
        return FrameCheck(*self.values[k].tolist(), found=bool(self.found[k]),
                          failures=failures, optimum=None if failures and not
                          np.all(np.isfinite(self.optimum[k])) else self.optimum[k])


def certify_frames(Q: FrameQPs, sol: FrameSolutions, nm: int, tol: Tolerances) -> FrameChecks:
    """Check the answers to every frame's reduced QP at once (the exact backend's answers).

    The checks are those of :func:`certify` for the reduced form, from the returned
    x, μ and z: ``eom`` is the moment balance of every muscle-driven coordinate,
    |X x - y|∞ (N·m), the equations of motion along the driven angles (the reduced
    form holds λ* at 0, so ``lambda_star`` is 0); ``dual`` and ``gap`` as
    :func:`~.problem.residuals`. ``activation`` bounds the distance to the true
    optimum a posteriori, as :func:`~.exact.error_bound` does: moving the free
    variables by the least-norm Δ that makes X x = y exact leaves the exact optimum of
    the QP with q shifted by r = P(x + Δ) + q + Xᵀμ + z, which the true one differs
    from by at most ‖r‖₂/min p; so |x - x*| ≤ |Δ|∞ + ‖r‖₂/min p (inf when the
    premises fail: a bound multiplier off its bound or of the wrong sign).
    """
    # (array methods rather than numpy's functions: this runs once per case, on every frame)
    x, mu, z = sol.x, sol.mu, sol.z
    finite = np.isfinite(x).all(axis=1) & np.isfinite(mu).all(axis=1)
    F = len(x)
    with np.errstate(invalid="ignore"):
        balance = np.einsum("fen,fn->fe", Q.X, x) - Q.y
        eom = np.abs(balance).max(axis=1, initial=0.0)
        a = x[:, :nm]
        bounds = np.maximum((-a).max(axis=1, initial=0.0), (a - 1.0).max(axis=1, initial=0.0))
        outside = np.maximum((Q.lb - x).max(axis=1, initial=0.0),
                             (x - Q.ub).max(axis=1, initial=0.0))
        primal = np.maximum(eom, outside)
        grad = Q.p * x + Q.q + np.einsum("fen,fe->fn", Q.X, mu)
        dual = np.abs(grad + z).max(axis=1, initial=0.0)
        support = (np.where(np.isfinite(Q.ub), Q.ub, 0.0) * np.maximum(z, 0.0)
                   + np.where(np.isfinite(Q.lb), Q.lb, 0.0) * np.minimum(z, 0.0)).sum(axis=1)
        gap = np.abs((Q.p * x * x + Q.q * x).sum(axis=1) + (Q.y * mu).sum(axis=1) + support)
        free = (z == 0) & ~Q.pinned  # pinned variables (lb = ub) cannot move
        premises = ((~(z < 0) | (x == Q.lb)) & (~(z > 0) | (x == Q.ub))).all(axis=1)
        Xf = Q.X * free[:, None, :]
        S = Xf @ Xf.swapaxes(1, 2)
        m = Q.X.shape[1]
        regular = regular_psd(S)  # the bound's premise: X full row rank on the free variables
        delta = (np.einsum("fen,fe->fn", Xf, spd_solve(S, -balance)[0]) if m
                 else np.zeros_like(x))
        moved = x + delta
        inside = (~free | ((moved >= Q.lb) & (moved <= Q.ub))).all(axis=1)
        r = Q.p * moved + Q.q + np.einsum("fen,fe->fn", Q.X, mu) + z
        # strong convexity over the variables that can move (pinned ones, lb = ub, cannot)
        curvature = np.where(Q.pinned, np.inf, Q.p).min(axis=1, initial=np.inf)
        bound = np.abs(delta).max(axis=1, initial=0.0) + np.sqrt((r * r).sum(axis=1)) / curvature
        activation = np.where(premises & regular & inside & finite, bound, np.inf)
    measured = {"eom": eom, "primal": primal, "bounds": bounds, "dual": dual, "gap": gap,
                "activation": activation}
    limits = {"eom": (tol.eom, " N·m"), "primal": (tol.primal, ""), "bounds": (tol.bounds, ""),
              "dual": (tol.dual, ""), "gap": (tol.gap, ""), "activation": (tol.activation, "")}
    failing = {name: ~(values <= limits[name][0]) for name, values in measured.items()}
    values = np.stack([eom, bounds, np.zeros(F), primal, dual, gap, activation], axis=1)
    values[~finite] = np.inf
    failures: dict[int, list[str]] = {}
    any_failing = ~finite
    for mask in failing.values():
        any_failing |= mask
    for k in np.flatnonzero(any_failing):
        failures[int(k)] = (["status: the active set was not found"] if not finite[k] else [
            f"{name}: {measured[name][k]:.3g}{limits[name][1]} > {limits[name][0]:.1g}"
            for name in measured if failing[name][k]])
    return FrameChecks(values, sol.converged.copy(), failures, x)


def certify_frame(so: StaticOptimization, k: int, qp: QP, sol: QPSolution,
                  tol: Tolerances) -> tuple[np.ndarray | None, np.ndarray | None, FrameCheck]:
    """Unpack and check frame ``k``'s answer ``sol`` to ``qp`` (built by ``so``).

    Returns the activations and multipliers (None when the solver returned no
    usable x) and the frame's check; vectors of the wrong size fail it outright.
    """
    problems = shape_problems(qp, sol)
    if problems:
        return None, None, FrameCheck.failed(bool(sol.found), problems)
    a = lam = tau = None
    if sol.x is not None and np.all(np.isfinite(sol.x)):
        a, lam = so.unpack(k, sol.x)
        tau = so.reserve_moments(sol.x) if so.nr else None
    return a, lam, certify(qp, sol, so.terms(k), so.reduced(k), a, lam, so.star, tol, tau)


def shape_problems(qp: QP, sol: QPSolution) -> list[str]:
    """What is wrong with the sizes of a backend's x, y and z_box."""
    out = []
    for name, vec, size in (("x", sol.x, qp.n), ("y", sol.y, qp.A.shape[0]),
                            ("z_box", sol.z_box, qp.n)):
        if vec is not None and np.shape(vec) != (size,):
            out.append(f"shape: {name} has shape {np.shape(vec)}, expected ({size},)")
    return out
