"""The classical baseline: each frame as the benchmark's authors solved it, a nonlinear
program given to a general SQP solver (scipy's SLSQP standing in for MATLAB's fmincon).

Per frame: unknowns x = [a; λ] (activations, every Lagrange multiplier); equality
constraints the equations of motion B a + Φ_qᵀ λ = c; bounds 0 ≤ a ≤ 1, |λ*| ≤ 1e-15,
other λ free; objective Σ (F_M/PCSA)², F_M = a f̂_CE + F_PE the fibre force, PCSA = F0/σ.
Analytic gradients of objective and constraints are given; each frame starts from the
previous frame's answer, the first from a = 0.5, λ* = 0, other λ = 1; tolerances 1e-6
(fmincon's defaults). Nothing of mskqp's QP machinery is used: only the frame data
(:meth:`StaticOptimization.terms`) that any implementation of the benchmark computes.

Stresses are expressed in N/cm² (``STRESS_UNIT``). SLSQP's tests are absolute (the
change of f and its predicted decrease below ``FTOL``), so the objective's unit sets how
close to the optimum it stops: in Pa² (f ~ 1e11) it finds no compatible step on almost
every frame, in MPa² (f ~ 0.1) it claims success up to 0.1 off in a; in (N/cm²)² it
converges on every frame of the five cases (docs/performance.md). What it reaches is
bounded from its tolerance: the objective is strongly convex in a with modulus
μ = 2 min_i (σ f̂_i / (F0_i u))², so stopping within its precision goal for f,
f(a) − f(a*) ≤ FTOL, gives ‖a − a*‖∞ ≤ ‖a − a*‖₂ ≤ √(2 FTOL/μ) (:func:`activation_bound`,
about 2e-5 here). SLSQP does not guarantee the premise; the bound is checked on every frame
against mskqp's certified activations (:func:`accuracy`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize

from ..errors import MskqpError
from ..problem.static_optimization import LAMBDA_STAR_BOUND, StaticOptimization

STRESS_UNIT = 1e4  # Pa: stresses in N/cm²
FTOL = 1e-6  # fmincon's default constraint and optimality tolerances
MAXITER = 100  # SLSQP's default


class BaselineFailure(MskqpError):
    """SLSQP did not converge on a frame, or stopped away from the optimum."""


@dataclass(frozen=True)
class NLPFrame:
    """One frame's data as the nonlinear program sees it (SI units)."""

    A: np.ndarray  # (n, nm + m) [B, Φ_qᵀ]: the equations of motion A x = c
    c: np.ndarray  # (n,)
    f_hat: np.ndarray  # (nm,) N, maximum contractile force in this state
    F_pe: np.ndarray  # (nm,) N, passive force
    scale: np.ndarray  # (nm,) 1/N: σ/(F0·u), so that F_M·scale is F_M/PCSA in N/cm²

    def objective(self, x: np.ndarray) -> float:
        s = (x[: self.scale.size] * self.f_hat + self.F_pe) * self.scale
        return float(s @ s)

    def gradient(self, x: np.ndarray) -> np.ndarray:
        nm = self.scale.size
        g = np.zeros_like(x)
        g[:nm] = 2.0 * (x[:nm] * self.f_hat + self.F_pe) * self.scale**2 * self.f_hat
        return g

    def residual(self, x: np.ndarray) -> np.ndarray:
        return self.A @ x - self.c

    def jacobian(self, x: np.ndarray) -> np.ndarray:
        return self.A


def nlp_frames(so: StaticOptimization) -> list[NLPFrame]:
    """Every frame of a prepared case as a nonlinear program."""
    sigma = so.case.model.specific_tension
    out = []
    for k in range(so.frames):
        t = so.terms(k)
        out.append(NLPFrame(np.hstack([t.B, t.phi_q.T]), t.c.copy(), t.f_hat.copy(),
                            t.F_pe.copy(), sigma / (t.F0 * STRESS_UNIT)))
    return out


def activation_bound(frame: NLPFrame) -> float:
    """√(2 FTOL/μ): how far from the optimum f(a) − f(a*) ≤ FTOL lets a lie (module doc)."""
    mu = 2.0 * float(np.min((frame.scale * frame.f_hat) ** 2))
    return float(np.sqrt(2.0 * FTOL / mu)) if mu > 0 else np.inf


@dataclass
class NLPRun:
    """SLSQP over a case's frames: solutions (F, nm + m) and iterations (F,)."""

    x: np.ndarray
    iterations: np.ndarray


def first_guess(nm: int, m: int, star: np.ndarray) -> np.ndarray:
    """The description's start: a = 0.5, λ* = 0, every other λ = 1."""
    x = np.concatenate([np.full(nm, 0.5), np.ones(m)])
    x[nm + star] = 0.0
    return x


def solve_sequence(frames: list[NLPFrame], nm: int, star: np.ndarray, label: str = "") -> NLPRun:
    """Every frame by SLSQP, warm-started from the previous one; raises
    :class:`BaselineFailure` naming the frame when SLSQP reports no convergence."""
    m = frames[0].A.shape[1] - nm
    bounds = [(0.0, 1.0)] * nm + [(None, None)] * m
    for i in star:
        bounds[nm + i] = (-LAMBDA_STAR_BOUND, LAMBDA_STAR_BOUND)
    x = first_guess(nm, m, star)
    F = len(frames)
    xs, iterations = np.zeros((F, nm + m)), np.zeros(F, dtype=int)
    for k, fr in enumerate(frames):
        res = minimize(fr.objective, x, jac=fr.gradient, method="SLSQP", bounds=bounds,
                       constraints=[{"type": "eq", "fun": fr.residual, "jac": fr.jacobian}],
                       options={"ftol": FTOL, "maxiter": MAXITER})
        if not res.success:
            where = f"frame {k}" + (f" of {label}" if label else "")
            raise BaselineFailure(f"SLSQP did not converge on {where}: {res.message} "
                                  f"(status {res.status}, {res.nit} iterations)")
        x = xs[k] = res.x
        iterations[k] = res.nit
    return NLPRun(xs, iterations)


@dataclass(frozen=True)
class NLPAccuracy:
    """SLSQP's activations against a certified optimum a*, per frame."""

    activation_error: np.ndarray  # max_i |a - a*|
    bound: np.ndarray  # activation_bound of the frame
    objective_excess: np.ndarray  # f(a, SLSQP) − f(a*), in (N/cm²)²
    eom_residual: np.ndarray  # |A x − c|∞ of SLSQP's x, N and N·m

    @property
    def beyond_bound(self) -> np.ndarray:
        return np.flatnonzero(self.activation_error > self.bound)


def accuracy(frames: list[NLPFrame], run: NLPRun, a_opt: np.ndarray) -> NLPAccuracy:
    nm = a_opt.shape[1]
    err = np.max(np.abs(run.x[:, :nm] - a_opt), axis=1)
    bound = np.array([activation_bound(fr) for fr in frames])
    excess = np.array([fr.objective(x) - fr.objective(a) for fr, x, a in zip(frames, run.x, a_opt)])
    eom = np.array([float(np.max(np.abs(fr.residual(x)))) for fr, x in zip(frames, run.x)])
    return NLPAccuracy(err, bound, excess, eom)
