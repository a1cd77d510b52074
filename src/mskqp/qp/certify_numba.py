"""Certification's per-frame arithmetic as compiled loops (the ``numba`` kernels,
:mod:`mskqp.kernels`).

Certification (:func:`mskqp.pipeline.certify.certify`) recomputes, for every frame, the
residuals of the returned vectors and, for verified answers, the a-posteriori error bound
(:mod:`.bound`). The numpy path takes a few dozen whole-batch steps per case, which for
QPs of a few variables and one or two rows costs more in numpy calls than in arithmetic.
Here each step is one pass over the frames, with the numpy path's formulas in its order:

- :func:`data_faults`: which frames' QP data hold numbers they may not (NaN or inf in the
  objective or the rows, NaN in the bounds), as ``certify._data_faults`` finds them;
- :func:`measure`: per frame the equality balance |A x - b|∞ (the reduced form's moment
  balance), the primal residual max(|A x - b|∞, G x - h, bound violation), the KKT
  stationarity residual |P x + q + Aᵀ y + Gᵀ z + z_box|∞ and the duality gap (NaN where
  duals are missing, inf where a nonzero bound dual meets an infinite bound), how far the
  activations leave their bounds, and for verified answers the error bound, written into
  certification's columns;
- :func:`error_bound`: :func:`.bound.error_bound` — the least-norm correction Δ over the
  free variables through the Schur system A_f A_fᵀ ν = -(A x - b), the regularity test of
  :func:`.dual_newton.regular_psd` (smallest eigenvalue above 1e-12 of the largest; 1×1:
  positive), r, the curvature and the premises.

(Which answers are finite, and judging the measured values against the tolerances, stay
numpy's: a few whole-batch operations there, compiled they saved under 0.5 % of a solve.)

The numbers are the numpy path's up to rounding: the same products and sums, summed in
another order where numpy uses einsum, BLAS or the rows' structural nonzeros
(:mod:`.structure`; here A is read dense, its exact zeros adding exactly nothing). The
kernels divide as IEEE arithmetic does (:data:`mskqp.compiled.kernel`: x/0 is ±inf or
NaN). The small dense linear algebra is the dual Newton kernel's, for any number of rows
(:mod:`mskqp.compiled`): the Schur system is solved by Gaussian elimination with partial
pivoting, scaling by the pivot's reciprocal as LAPACK's LU does, and its eigenvalues are
found by cyclic Jacobi rotations; so pass and fail differ from the numpy path's only where
the smallest eigenvalue sits within rounding of the threshold, and a Schur matrix with a
duplicated row is exactly singular to numpy, to the dual Newton kernel and here alike, or
to none of them (:func:`mskqp.compiled.lu_solve`). One that elimination finds exactly
singular is irregular here (numpy's would raise where its eigenvalue test let it through).
"""

from __future__ import annotations

import numpy as np

from ..compiled import array, kernel, larger, lu_solve, regular_psd, smaller
from .problem import QPBatch

# no rows G x ≤ h: zero-row stand-ins (never indexed)
_NO_G, _NO_H = np.zeros((0, 0, 0)), np.zeros((0, 0))
_NO_BALANCE = np.zeros((0, 0))

# -- helpers ---------------------------------------------------------------------------


@kernel
def _frame(idx, i, F):
    """The frame idx[i], checked to be one of the F (the kernels do not check indices)."""
    k = idx[i]
    if k < 0 or k >= F:
        raise IndexError("frame index out of range")
    return k


# -- the kernels: one pass over the frames -----------------------------------------------
# (Per-frame work stays in the kernel's own loop, its conditions combined with & and |:
# a call per frame that passes arrays costs more than the arithmetic, in reference counts,
# and the free pattern changes from frame to frame.)


@kernel
def _bound_frames(idx, x, mu, z, balance, has_balance, p, q, A, b, lb, ub, out, col):
    """:func:`.bound.error_bound` of the frames ``idx`` into out[k, col]; their balance
    A x - b is ``balance`` if ``has_balance``, else computed."""
    n, me = x.shape[1], A.shape[1]
    bal, w = np.empty(me), np.empty(n)
    S, W = np.empty((me, me)), np.empty((me, me))
    rhs, nu = np.empty(me), np.empty(me)
    for i in range(idx.size):
        k = _frame(idx, i, x.shape[0])
        finite, premises = True, True
        curvature = np.inf  # the smallest curvature of the variables that can move
        for j in range(n):
            xj, zj, lj, uj = x[k, j], z[k, j], lb[k, j], ub[k, j]
            pinned = lj == uj
            finite &= np.isfinite(xj)
            # a bound multiplier only on its bound, of its sign
            premises &= ((not zj < 0.0) | (xj == lj)) & ((not zj > 0.0) | (xj == uj))
            w[j] = 1.0 if (zj == 0.0) & (not pinned) else 0.0  # free: can move
            curvature = curvature if pinned else smaller(curvature, p[k, j])
        for e in range(me):
            finite &= np.isfinite(mu[k, e])
            if has_balance:
                bal[e] = balance[k, e]
            else:
                s = 0.0
                for j in range(n):
                    s += A[k, e, j] * x[k, j]
                bal[e] = s - b[k, e]
        # the Schur matrix A_f A_fᵀ over the free variables (as DenseRows.schur, w = free)
        for e in range(me):
            for g in range(e, me):
                s = 0.0
                for j in range(n):
                    s += A[k, e, j] * w[j] * A[k, g, j]
                S[e, g] = S[g, e] = s
        # its regularity, and the multipliers ν of the least-norm correction:
        # A_f A_fᵀ ν = -(A x - b) (spd_solve's: 1×1 a division; ν unused where S is not
        # regular)
        for e in range(me):
            rhs[e] = -bal[e]
        regular = regular_psd(S, W)
        regular &= lu_solve(S, rhs, nu)  # (S overwritten by its LU: its last use)
        # Δ = w Aᵀν, x̃ = x + Δ, r = P x̃ + q + Aᵀμ + z
        largest, inside, rr = 0.0, True, 0.0
        for j in range(n):
            d = 0.0
            if me:
                t = 0.0
                for e in range(me):
                    t += A[k, e, j] * nu[e]
                d = w[j] * t
            largest = larger(largest, abs(d))
            moved = x[k, j] + d
            inside &= (w[j] == 0.0) | ((moved >= lb[k, j]) & (moved <= ub[k, j]))
            t = 0.0
            for e in range(me):
                t += A[k, e, j] * mu[k, e]
            r = p[k, j] * moved + q[k, j] + t + z[k, j]
            rr += r * r
        if premises & regular & inside & finite:
            out[k, col] = largest + np.sqrt(rr) / curvature
        else:
            out[k, col] = np.inf


@kernel
def _measure_frames(idx, x, y, z_box, z, p, q, A, b, lb, ub, G, h, mi, nm, lo, hi,
                    reduced, values):
    """Certification's measured columns of the frames ``idx`` into ``values`` (F, 7):
    1 bound violation of the activations, 3 primal, 4 dual, 5 gap; in the reduced form
    also 0 the moment balance and 2 λ* (0)."""
    n, me = x.shape[1], A.shape[1]
    for i in range(idx.size):
        k = _frame(idx, i, x.shape[0])
        # |A x - b|∞
        eom = 0.0
        for e in range(me):
            s = 0.0
            for j in range(n):
                s += A[k, e, j] * x[k, j]
            eom = larger(eom, abs(s - b[k, e]))
        primal = eom
        has_duals = True
        for e in range(me):
            has_duals &= np.isfinite(y[k, e])
        for j in range(n):
            has_duals &= np.isfinite(z_box[k, j])
        if mi:
            inequality = 0.0
            for r in range(mi):
                s = 0.0
                for j in range(n):
                    s += G[k, r, j] * x[k, j]
                inequality = larger(inequality, s - h[k, r])
                has_duals &= np.isfinite(z[k, r])
            primal = larger(primal, inequality)
        below, above = 0.0, 0.0
        for j in range(n):
            below = larger(below, lb[k, j] - x[k, j])
            above = larger(above, x[k, j] - ub[k, j])
        primal = larger(primal, larger(larger(below, above), 0.0))
        dual, gap = np.nan, np.nan
        if has_duals:
            dual, objective, unbounded = 0.0, 0.0, False
            for j in range(n):
                xj = x[k, j]
                s = 0.0
                for e in range(me):
                    s += A[k, e, j] * y[k, e]
                stationarity = p[k, j] * xj + q[k, j] + s + z_box[k, j]
                if mi:
                    s = 0.0
                    for r in range(mi):
                        s += G[k, r, j] * z[k, r]
                    stationarity = stationarity + s
                dual = larger(dual, abs(stationarity))
                objective += p[k, j] * xj * xj + q[k, j] * xj
            rows = 0.0
            for e in range(me):
                rows += b[k, e] * y[k, e]
            gap = objective + rows
            if mi:
                s = 0.0
                for r in range(mi):
                    s += h[k, r] * z[k, r]
                gap = gap + s
            support = 0.0
            for j in range(n):
                zj, uj, lj = z_box[k, j], ub[k, j], lb[k, j]
                up, low = larger(zj, 0.0), smaller(zj, 0.0)
                support += ((uj if np.isfinite(uj) else 0.0) * up
                            + (lj if np.isfinite(lj) else 0.0) * low)
                # an infinite bound with a nonzero dual has no finite support
                unbounded |= ((up > 0.0) & (uj == np.inf)) | ((low < 0.0) & (lj == -np.inf))
            gap = np.inf if unbounded else abs(gap + support)
        below, above = 0.0, 0.0
        for j in range(nm):
            below = larger(below, lo[j] - x[k, j])
            above = larger(above, x[k, j] - hi[j])
        values[k, 1] = larger(larger(below, above), 0.0)
        values[k, 3], values[k, 4], values[k, 5] = primal, dual, gap
        if reduced:
            values[k, 0], values[k, 2] = eom, 0.0


@kernel
def _faults_frames(idx, p, q, A, b, lb, ub, G, h, mi, out):
    """Per frame of ``idx``: [objective, equality rows, inequality rows, bounds] hold numbers
    they may not (NaN or inf; NaN in the bounds) into ``out`` (len(idx), 4)."""
    n, me = p.shape[1], A.shape[1]
    for i in range(idx.size):
        k = _frame(idx, i, p.shape[0])
        objective, rows, inequality, nan = True, True, True, False
        for j in range(n):
            objective &= np.isfinite(p[k, j]) & np.isfinite(q[k, j])
            nan |= np.isnan(lb[k, j]) | np.isnan(ub[k, j])
            for e in range(me):
                rows &= np.isfinite(A[k, e, j])
            for r in range(mi):
                inequality &= np.isfinite(G[k, r, j])
        for e in range(me):
            rows &= np.isfinite(b[k, e])
        for r in range(mi):
            inequality &= np.isfinite(h[k, r])
        out[i, 0], out[i, 1], out[i, 2], out[i, 3] = not objective, not rows, \
            not inequality, nan


# -- what the numpy path calls -----------------------------------------------------------


def _shapes(*named: tuple[str, np.ndarray, tuple[int, ...]]) -> None:
    """Refuse arrays of other shapes than the kernels read (they do not check)."""
    for name, a, shape in named:
        if np.shape(a) != shape:
            raise ValueError(f"{name} has shape {np.shape(a)}, expected {shape}")


def _per_activation(bound, nm: int) -> np.ndarray:
    """A bound of the activations (a scalar or (nm,)) as (nm,)."""
    bound = np.asarray(bound, dtype=float)
    return np.full(nm, float(bound)) if bound.ndim == 0 else array(
        np.broadcast_to(bound, (nm,)))


def _rows(Q: QPBatch) -> tuple[np.ndarray, np.ndarray, int]:
    """G, h and their row count (zero-row stand-ins for none)."""
    if Q.G is None:
        return _NO_G, _NO_H, 0
    return array(Q.G), array(Q.h), Q.G.shape[1]


def data_faults(Q: QPBatch, idx: np.ndarray) -> np.ndarray:
    """(len(idx), 4) bool: the frames ``idx`` whose objective (p, q), equality rows (A, b),
    inequality rows (G, h) hold a NaN or an inf, and whose bounds hold a NaN."""
    G, h, mi = _rows(Q)
    out = np.empty((len(idx), 4), dtype=bool)
    _faults_frames(array(idx, np.int64), array(Q.p), array(Q.q),
                   array(Q.A), array(Q.b), array(Q.lb), array(Q.ub), G, h, mi, out)
    return out


def measure(Q: QPBatch, x: np.ndarray, y: np.ndarray, z_box: np.ndarray, z: np.ndarray,
            idx: np.ndarray, nm: int, lo, hi, reduced: bool, bound: bool,
            values: np.ndarray) -> None:
    """Fill the columns of ``values`` (F, 7, certification's order) of the frames ``idx``
    of the answers x (F, n), y, z_box, z to ``Q`` (see the module docstring): 1, 3, 4, 5;
    ``reduced`` (the answers are to the reduced form, whose rows are the moment balance):
    0 and 2; ``bound`` (verified answers to a QP of equality rows only): 6. The
    activations are x[:, :nm], held to [lo, hi] (scalars or (nm,))."""
    if not (values.flags.c_contiguous and values.dtype == float):
        raise ValueError("values must be a C-ordered float array")
    G, h, mi = _rows(Q)
    F, n, me = Q.frames, Q.n, Q.A.shape[1]
    _shapes(("x", x, (F, n)), ("y", y, (F, me)), ("z_box", z_box, (F, n)),
            ("z", z, (F, mi)), ("values", values, (F, 7)), ("x[:, :nm]", x[:, :nm], (F, nm)))
    lo, hi = _per_activation(lo, nm), _per_activation(hi, nm)
    idx = array(idx, np.int64)
    x, y, z_box = array(x), array(y), array(z_box)
    p, q, A, b, lb, ub = array(Q.p), array(Q.q), array(Q.A), array(Q.b), array(Q.lb), array(Q.ub)
    _measure_frames(idx, x, y, z_box, array(z), p, q, A, b, lb, ub, G, h, mi, nm, lo, hi,
                    reduced, values)
    if bound:
        _bound_frames(idx, x, y, z_box, _NO_BALANCE, False, p, q, A, b, lb, ub, values, 6)


def error_bound(Q: QPBatch, x: np.ndarray, mu: np.ndarray, z: np.ndarray,
                balance: np.ndarray | None = None) -> np.ndarray:
    """:func:`.bound.error_bound` (same arguments), compiled."""
    F, n = Q.frames, Q.n
    me = Q.A.shape[1]
    x, mu, z = array(x), array(mu), array(z)
    has_balance = balance is not None
    balance = array(balance) if has_balance else _NO_BALANCE
    _shapes(("x", x, (F, n)), ("mu", mu, (F, me)), ("z", z, (F, n)),
            *((("balance", balance, (F, me)),) if has_balance else ()))
    out = np.empty((F, 1))
    _bound_frames(np.arange(F), x, mu, z, balance, has_balance, array(Q.p), array(Q.q), array(Q.A),
                  array(Q.b), array(Q.lb), array(Q.ub), out, 0)
    return out[:, 0]

