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
    optimum: np.ndarray | None = None  # the verified optimum of the reduced QP, [a; τ]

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
        return FrameCheck(np.inf, np.inf, np.inf, np.inf, np.inf, np.inf, np.inf, sol.found,
                          ["finite: the solver returned no finite solution"]
                          + ([] if sol.found else [f"status: {sol.status}"]))
    force = terms.B @ a + terms.phi_q.T @ lam - terms.c
    if terms.R is not None:
        force = force + terms.R @ tau
    eom = float(np.max(np.abs(force), initial=0.0))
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


def certify_frame(so: StaticOptimization, k: int, qp: QP, sol: QPSolution,
                  tol: Tolerances) -> tuple[np.ndarray | None, np.ndarray | None, FrameCheck]:
    """Unpack and check frame ``k``'s answer ``sol`` to ``qp`` (built by ``so``).

    Returns the activations and multipliers (None when the solver returned no
    usable x) and the frame's check; vectors of the wrong size fail it outright.
    """
    problems = shape_problems(qp, sol)
    if problems:
        return None, None, FrameCheck(*[np.inf] * 7, found=bool(sol.found), failures=problems)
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
