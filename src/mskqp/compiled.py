"""The building blocks the compiled (numba) kernels share: their option sets, the
NaN-propagating maximum and minimum, and the small dense linear algebra of a Schur system.

The ``numba`` kernels (:mod:`mskqp.kernels`) — the exact dual Newton solve
(:mod:`.qp.dual_newton_numba`), certification's residuals and error bound
(:mod:`.qp.certify_numba`) and the kinematic-violation check
(:mod:`.kinematics.violation_numba`) — need the same few pieces; each is written once here.
Only those ``*_numba.py`` modules import this one: it imports numba, which the default
numpy kernels never load (importing it costs about half a second).

- :data:`kernel`: the options of every compiled function: machine code cached on disk
  (``cache=True``), and IEEE division (``error_model="numpy"``: x/0 is ±inf or NaN, as in
  numpy, not an exception).
- :data:`helper`: the same, inlined into its caller (``inline="always"``). A call that
  passes a dozen arrays costs as much as the arithmetic on a frame's few variables: the
  dual Newton solve took twice as long with its helpers called instead of inlined.
- :func:`array`: an array as the kernels take it, C-ordered, aligned and writable, of one
  dtype: a view, a broadcast or a read-only array would otherwise compile the kernel anew
  for its layout.
- :func:`larger`, :func:`smaller`: max and min of two numbers, NaN once either is (as
  numpy's maximum, max, minimum and min propagate it); :func:`abs_max`: max |v| of an
  array, the same way.
- :func:`lu_solve`: S x = r for a small S (m × m) by Gaussian elimination with partial
  pivoting, the pivot's reciprocal scaling its column as LAPACK's LU (``getrf``, under
  numpy's ``solve``) does: a Schur matrix with a duplicated row is then exactly singular
  to numpy and here alike, or (49 · (1/49) ≠ 1) to neither (always with two rows; with
  more, numpy's LAPACK may round the later elimination steps otherwise).
- :func:`regular_psd`: :func:`.qp.dual_newton.regular_psd` of one positive semidefinite
  S — its smallest eigenvalue above 1e-12 of the largest (1×1: positive) — by cyclic
  Jacobi rotations.

numba's on-disk cache keys a compiled function on its own source file only: after a
change here, delete the ``*.nbi`` and ``*.nbc`` files of the ``*_numba`` modules (in the
``__pycache__`` folders beside them), or their kernels keep the old code.
"""

from __future__ import annotations

import numba
import numpy as np

kernel = numba.njit(cache=True, error_model="numpy")
helper = numba.njit(cache=True, error_model="numpy", inline="always")

_TINY = np.finfo(np.float64).tiny
_EPS = np.finfo(np.float64).eps


def array(a, dtype=np.float64) -> np.ndarray:
    """``a`` as the kernels take it (C-ordered, aligned, writable, of ``dtype``), copied
    only where it is not."""
    return np.require(a, dtype, ("C", "A", "W"))


@helper
def larger(m, v):
    """max(m, v), NaN once either is."""
    return v if (v > m or v != v) else m


@helper
def smaller(m, v):
    """min(m, v), NaN once either is."""
    return v if (v < m or v != v) else m


@helper
def abs_max(v):
    """max |v| over an array, NaN if any is, 0 if empty."""
    top = 0.0
    for a in v.flat:
        if a != a:
            return a
        top = max(top, abs(a))
    return top


@helper
def lu_solve(M, r, out):
    """out = M⁻¹ r for M (m, m), which is overwritten; False on an exactly zero pivot.

    For a positive semidefinite M an exact zero pivot after partial pivoting means a
    smallest eigenvalue of the order of m²·ε·max|M| (LU's backward error), far below
    :func:`regular_psd`'s 1e-12 of the largest: its verdict, singular, without computing
    eigenvalues."""
    m = r.shape[0]
    for k in range(m):
        out[k] = r[k]
    for k in range(m):
        pivot = k
        for i in range(k + 1, m):
            if abs(M[i, k]) > abs(M[pivot, k]):
                pivot = i
        if M[pivot, k] == 0.0:
            return False
        if pivot != k:
            for j in range(m):
                M[k, j], M[pivot, j] = M[pivot, j], M[k, j]
            out[k], out[pivot] = out[pivot], out[k]
        inverse = 1.0 / M[k, k]
        for i in range(k + 1, m):
            factor = M[i, k] * inverse
            for j in range(k + 1, m):
                M[i, j] = M[i, j] - factor * M[k, j]
            out[i] = out[i] - factor * out[k]
    for i in range(m - 1, -1, -1):
        total = out[i]
        for j in range(i + 1, m):
            total = total - M[i, j] * out[j]
        out[i] = total / M[i, i]
    return True


@helper
def regular_psd(S, work):
    """Whether the positive semidefinite S (m, m) is regular: smallest eigenvalue above
    1e-12 of the largest (0×0: yes; 1×1: positive). Read from its lower triangle, as
    numpy's eigvalsh reads it; a non-finite S is not regular (numpy's eigenvalues of it
    are NaN). The eigenvalues are the diagonal of ``work`` (m, m) after cyclic Jacobi
    rotations, once the off-diagonal part is below rounding of the diagonal."""
    m = S.shape[0]
    if m < 2:
        return m == 0 or S[0, 0] > 0.0
    for i in range(m):
        for j in range(i + 1):
            if not np.isfinite(S[i, j]):
                return False
            work[i, j] = work[j, i] = S[i, j]
    for _ in range(100):  # sweeps: a few suffice (quadratic convergence); 100 bound the odd S
        off, diag = 0.0, 0.0
        for i in range(m):
            diag += work[i, i] * work[i, i]
            for j in range(i + 1, m):
                off += work[i, j] * work[i, j]
        if off <= (_EPS * _EPS) * diag:  # |off-diagonal| ≤ ε |diagonal|: below rounding
            break
        for a in range(m - 1):
            for c in range(a + 1, m):
                w_ac = work[a, c]
                if w_ac == 0.0:
                    continue
                # the rotation in the plane (a, c) that zeroes work[a, c]
                theta = (work[c, c] - work[a, a]) / (w_ac + w_ac)
                if abs(theta) > 1e150:  # θ² would overflow
                    t = 0.5 / theta
                else:
                    t = 1.0 / (abs(theta) + np.sqrt(theta * theta + 1.0))
                    if theta < 0.0:
                        t = -t
                cos = 1.0 / np.sqrt(t * t + 1.0)
                sin = t * cos
                work[a, a] -= t * w_ac
                work[c, c] += t * w_ac
                work[a, c] = work[c, a] = 0.0
                for k in range(m):
                    if k != a and k != c:
                        w_ka, w_kc = work[k, a], work[k, c]
                        work[k, a] = work[a, k] = cos * w_ka - sin * w_kc
                        work[k, c] = work[c, k] = sin * w_ka + cos * w_kc
    low, high = work[0, 0], work[0, 0]
    for i in range(1, m):
        low, high = min(low, work[i, i]), max(high, work[i, i])
    return low > 1e-12 * max(high, _TINY)
