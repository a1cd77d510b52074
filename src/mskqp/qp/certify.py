"""Every frame's solution checked from the returned vectors, never from the solver's word.

Checks, each against a tolerance of :class:`Tolerances`:
  status       the solver claims success
  finite       the solution has no NaN or inf
  eom          |B a + Φ_qᵀ λ - c|∞, the equations-of-motion residual (N; N·m rows)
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

from .build import FrameTerms, StaticOptimization
from .exact import exact_solve
from .problem import QP, QPSolution, residuals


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

    @property
    def ok(self) -> bool:
        return not self.failures


def certify(qp: QP, sol: QPSolution, terms: FrameTerms, reduced: QP, a: np.ndarray | None,
            lam: np.ndarray | None, star: np.ndarray, tol: Tolerances) -> FrameCheck:
    """Check one frame.

    ``qp``/``sol``: the problem solved and the backend's answer; ``reduced``: the
    frame's reduced QP; ``a``/``lam``: the unpacked activations and multipliers.
    """
    if a is None or lam is None or not (np.all(np.isfinite(a)) and np.all(np.isfinite(lam))):
        return FrameCheck(np.inf, np.inf, np.inf, np.inf, np.inf, np.inf, np.inf, sol.found,
                          ["finite: the solver returned no finite solution"]
                          + ([] if sol.found else [f"status: {sol.status}"]))
    eom = float(np.max(np.abs(terms.B @ a + terms.phi_q.T @ lam - terms.c), initial=0.0))
    bounds = float(max(np.max(-a, initial=0.0), np.max(a - 1.0, initial=0.0), 0.0))
    lstar = float(np.max(np.abs(lam[star]), initial=0.0))
    res = residuals(qp, sol)
    optimum = exact_solve(reduced, guess=a)
    error = float(np.max(np.abs(a - optimum.x))) if optimum.found else np.inf
    check = FrameCheck(eom, bounds, lstar, res["primal"], res["dual"], res["gap"], error,
                       sol.found)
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


def certify_frame(so: StaticOptimization, k: int, qp: QP, sol: QPSolution,
                  tol: Tolerances) -> tuple[np.ndarray | None, np.ndarray | None, FrameCheck]:
    """Unpack and check frame ``k``'s answer ``sol`` to ``qp`` (built by ``so``).

    Returns the activations and multipliers (None when the solver returned no
    usable x) and the frame's check.
    """
    a = lam = None
    if sol.x is not None and sol.x.shape == (qp.n,) and np.all(np.isfinite(sol.x)):
        a, lam = so.unpack(k, sol.x)
    return a, lam, certify(qp, sol, so.terms(k), so.reduced(k), a, lam, so.star, tol)
