"""The kinematic-violation check as compiled loops (the ``numba`` kernels, :mod:`mskqp.kernels`).

:func:`~.analysis._violation` wants, per frame, max |Φ|, max |Φ_q q̇ + Φ_t| and
max |Φ_q q̈ - γ| over all constraint rows. The numpy path
(:meth:`~.constraints.VectorConstraints.derivatives`) gathers the vectors of every term
into (terms, 3, 3, F) arrays and takes a few dozen whole-array steps per block, which for
the small benchmark models costs more in numpy calls than in arithmetic. Here each block is
one pass over the frames: per frame the levels x, ẋ, ẍ of the block's body-fixed vectors
(FCC-GRB: x = G q + g with G's per-vector weights over the body's r, u, v, w; Euler
parameters: x = r + ½ D(p) p, ẋ = ṙ + D(p) ṗ, ẍ = r̈ + D(p) p̈ + D(ṗ) ṗ with
D(p) = Σ_j p_j T_j), then each constraint's three levels from its own dot and linear terms,
in the numpy path's formulas and order, and their largest magnitudes. The Euler
parameters' normalisation rows are a loop of their own.

The numbers are the numpy path's up to rounding: the same products and sums, except that
the vector map's sums and cos/sin may round differently (numpy uses BLAS and its own
cos/sin). A block of a kind not known here is evaluated by its own ``derivatives``.
The kernels' tables are built once per formulation and kept while it lives.
"""

from __future__ import annotations

import weakref

import numpy as np

from ..compiled import array, kernel, larger
from .constraints import VectorConstraints
from .euler import COORDS_PER_BODY as EULER_COORDS
from .euler import EulerVectors, Normalisation
from .fcc import COORDS_PER_BODY as FCC_COORDS
from .fcc import LinearVectors

# -- compiled parts --------------------------------------------------------------------


@kernel
def _coefficients(angles, f, coef):
    """Driver d's c, c', c'' at frame f into coef[d, kind - 1]: kind 1 cos θ_d, kind 2 sin θ_d
    (as :meth:`~.constraints.VectorConstraints._coefficients` writes them)."""
    for d in range(angles.shape[0]):
        th, th1, th2 = angles[d, 0, f], angles[d, 1, f], angles[d, 2, f]
        cos_t, sin_t = np.cos(th), np.sin(th)
        coef[d, 0, 0] = cos_t
        coef[d, 0, 1] = -sin_t * th1
        coef[d, 0, 2] = -cos_t * (th1 * th1) - sin_t * th2
        coef[d, 1, 0] = sin_t
        coef[d, 1, 1] = cos_t * th1
        coef[d, 1, 2] = -sin_t * (th1 * th1) + cos_t * th2


@kernel
def _terms(X, coef, d_ptr, d_a, d_b, d_s, d_kind, d_drv, l_ptr, l_vec, l_comp, l_s, const,
           out, f):
    """Each constraint's Φ, Φ̇, Φ̈ at frame f from the vector levels X (nv, level, component),
    their magnitudes folded into out[f]. Constraint c's dot terms are d_ptr[c]:d_ptr[c + 1]
    (in their order), its linear terms l_ptr[c]:l_ptr[c + 1]."""
    m0, m1, m2 = out[f, 0], out[f, 1], out[f, 2]
    for c in range(const.shape[0]):
        a0 = a1 = a2 = 0.0
        for i in range(d_ptr[c], d_ptr[c + 1]):
            s, kind = d_s[i], d_kind[i]
            if kind == 0:
                k0, k1, k2 = s, s * 0.0, s * 0.0
            else:
                d = d_drv[i]
                k0 = s * coef[d, kind - 1, 0]
                k1 = s * coef[d, kind - 1, 1]
                k2 = s * coef[d, kind - 1, 2]
            a, b = d_a[i], d_b[i]
            xx = X[a, 0, 0] * X[b, 0, 0] + X[a, 0, 1] * X[b, 0, 1] + X[a, 0, 2] * X[b, 0, 2]
            vx = ((X[a, 1, 0] * X[b, 0, 0] + X[a, 1, 1] * X[b, 0, 1] + X[a, 1, 2] * X[b, 0, 2])
                  + (X[a, 0, 0] * X[b, 1, 0] + X[a, 0, 1] * X[b, 1, 1] + X[a, 0, 2] * X[b, 1, 2]))
            ax = (((X[a, 2, 0] * X[b, 0, 0] + X[a, 2, 1] * X[b, 0, 1] + X[a, 2, 2] * X[b, 0, 2])
                   + (X[a, 0, 0] * X[b, 2, 0] + X[a, 0, 1] * X[b, 2, 1]
                      + X[a, 0, 2] * X[b, 2, 2]))
                  + 2.0 * (X[a, 1, 0] * X[b, 1, 0] + X[a, 1, 1] * X[b, 1, 1]
                           + X[a, 1, 2] * X[b, 1, 2]))
            a0 += k0 * xx
            a1 += k1 * xx + k0 * vx
            a2 += k2 * xx + 2.0 * k1 * vx + k0 * ax
        b0 = b1 = b2 = 0.0
        for i in range(l_ptr[c], l_ptr[c + 1]):
            s, v, k = l_s[i], l_vec[i], l_comp[i]
            b0 += s * X[v, 0, k]
            b1 += s * X[v, 1, k]
            b2 += s * X[v, 2, k]
        m0 = larger(m0, abs(a0 + b0 + const[c]))
        m1 = larger(m1, abs(a1 + b1))
        m2 = larger(m2, abs(a2 + b2))
    out[f, 0], out[f, 1], out[f, 2] = m0, m1, m2


@kernel
def _fcc_block(q, qd, qdd, angles, body, weights, g, d_ptr, d_a, d_b, d_s, d_kind, d_drv,
               l_ptr, l_vec, l_comp, l_s, const, out):
    """A block over FCC-GRB vectors: x = Σ_j w_j (r, u, v, w)_j + g, ẋ and ẍ the same sums
    over q̇ and q̈ (:meth:`~.fcc.LinearVectors.levels`, h = 0)."""
    nv = body.shape[0]
    X = np.empty((nv, 3, 3))
    coef = np.empty((angles.shape[0], 2, 3))
    for f in range(q.shape[0]):
        for v in range(nv):
            o = FCC_COORDS * body[v]
            w0, w1, w2, w3 = weights[v, 0], weights[v, 1], weights[v, 2], weights[v, 3]
            for k in range(3):
                X[v, 0, k] = (w0 * q[f, o + k] + w1 * q[f, o + 3 + k] + w2 * q[f, o + 6 + k]
                              + w3 * q[f, o + 9 + k]) + g[v, k]
                X[v, 1, k] = (w0 * qd[f, o + k] + w1 * qd[f, o + 3 + k] + w2 * qd[f, o + 6 + k]
                              + w3 * qd[f, o + 9 + k])
                X[v, 2, k] = (w0 * qdd[f, o + k] + w1 * qdd[f, o + 3 + k]
                              + w2 * qdd[f, o + 6 + k] + w3 * qdd[f, o + 9 + k])
        _coefficients(angles, f, coef)
        _terms(X, coef, d_ptr, d_a, d_b, d_s, d_kind, d_drv, l_ptr, l_vec, l_comp, l_s, const,
               out, f)


@kernel
def _euler_block(q, qd, qdd, angles, p_at, r_at, p_fixed, T, d_ptr, d_a, d_b, d_s, d_kind,
                 d_drv, l_ptr, l_vec, l_comp, l_s, const, out):
    """A block over Euler-parameter vectors (:meth:`~.euler.EulerVectors.levels`): with
    D(p) = Σ_j p_j T_j (3×4), x = ½ D(p) p + r, ẋ = D(p) ṗ + ṙ, ẍ = D(p) p̈ + r̈ + D(ṗ) ṗ
    (r only for points; a ground vector has p fixed and ṗ = p̈ = 0)."""
    nv = p_at.shape[0]
    X = np.empty((nv, 3, 3))
    coef = np.empty((angles.shape[0], 2, 3))
    p, pd, pdd = np.empty(4), np.empty(4), np.empty(4)
    for f in range(q.shape[0]):
        for v in range(nv):
            o = p_at[v]
            for j in range(4):
                if o >= 0:
                    p[j], pd[j], pdd[j] = q[f, o + j], qd[f, o + j], qdd[f, o + j]
                else:
                    p[j], pd[j], pdd[j] = p_fixed[v, j], 0.0, 0.0
            r = r_at[v]
            for k in range(3):
                x = xd = xdd = h = 0.0
                for l in range(4):
                    D = Dd = 0.0
                    for j in range(4):
                        D += p[j] * T[v, j, k, l]
                        Dd += pd[j] * T[v, j, k, l]
                    x += D * p[l]
                    xd += D * pd[l]
                    xdd += D * pdd[l]
                    h += Dd * pd[l]
                x = 0.5 * x
                if r >= 0:
                    x += q[f, r + k]
                    xd += qd[f, r + k]
                    xdd += qdd[f, r + k]
                X[v, 0, k], X[v, 1, k], X[v, 2, k] = x, xd, xdd + h
        _coefficients(angles, f, coef)
        _terms(X, coef, d_ptr, d_a, d_b, d_s, d_kind, d_drv, l_ptr, l_vec, l_comp, l_s, const,
               out, f)


@kernel
def _normalisation_block(q, qd, qdd, p_at, out):
    """pᵀp - 1, 2 pᵀṗ and 2 (ṗᵀṗ + pᵀp̈) of every body (:class:`~.euler.Normalisation`)."""
    for f in range(q.shape[0]):
        m0, m1, m2 = out[f, 0], out[f, 1], out[f, 2]
        for b in range(p_at.shape[0]):
            o = p_at[b]
            pp = pv = vv = pa = 0.0
            for j in range(4):
                pp += q[f, o + j] * q[f, o + j]
                pv += q[f, o + j] * qd[f, o + j]
                vv += qd[f, o + j] * qd[f, o + j]
                pa += q[f, o + j] * qdd[f, o + j]
            m0 = larger(m0, abs(pp - 1.0))
            m1 = larger(m1, abs(2.0 * pv))
            m2 = larger(m2, abs(2.0 * (vv + pa)))
        out[f, 0], out[f, 1], out[f, 2] = m0, m1, m2


# -- the tables, once per formulation ------------------------------------------------------


def _pointers(group: np.ndarray, count: int) -> tuple[np.ndarray, np.ndarray]:
    """The terms in constraint order (stable: each constraint's own in their order) and
    where each constraint's start, (count + 1,)."""
    order = np.argsort(group, kind="stable").astype(np.int64)
    ptr = np.zeros(count + 1, dtype=np.int64)
    np.cumsum(np.bincount(group, minlength=count), out=ptr[1:])
    return order, ptr


class _TermBlock:
    """A :class:`~.constraints.VectorConstraints`' terms, grouped by constraint."""

    def __init__(self, block: VectorConstraints):
        m = len(block.info)
        d, d_ptr = _pointers(block.t_c, m)
        lin, l_ptr = _pointers(block.l_c, m)
        self.laws = block.laws
        i64 = np.int64
        self.tables = (d_ptr, array(block.t_a[d], i64), array(block.t_b[d], i64),
                       array(block.t_s[d]), array(block.t_kind[d], i64),
                       array(block.t_drv[d], i64), l_ptr, array(block.l_vector[lin], i64),
                       array(block.l_component[lin], i64), array(block.l_s[lin]),
                       array(block.const))

    def angles(self, t: np.ndarray) -> np.ndarray:
        """θ, θ̇, θ̈ of every driver, (nd, 3, F)."""
        out = np.empty((len(self.laws), 3, len(t)))
        for d, law in enumerate(self.laws):
            out[d] = law.angles(t)
        return out


class _FCCBlock(_TermBlock):
    def __init__(self, block: VectorConstraints, vectors: LinearVectors):
        super().__init__(block)
        self.map = (array(vectors.body, np.int64), array(vectors.weights), array(vectors.g))

    def __call__(self, q, qd, qdd, t, out):
        _fcc_block(q, qd, qdd, self.angles(t), *self.map, *self.tables, out)


class _EulerBlock(_TermBlock):
    def __init__(self, block: VectorConstraints, vectors: EulerVectors):
        super().__init__(block)
        # each vector's p and r columns: the picks Sp, Sr are identities at those columns
        on_p, on_r = vectors.Sp.any(axis=(1, 2)), vectors.Sr.any(axis=(1, 2))
        p_at = np.where(on_p, np.argmax(vectors.Sp[:, 0], axis=1), -1)
        r_at = np.where(on_r, np.argmax(vectors.Sr[:, 0], axis=1), -1)
        self.map = (array(p_at, np.int64), array(r_at, np.int64), array(vectors.p_fixed),
                    array(vectors.T))

    def __call__(self, q, qd, qdd, t, out):
        _euler_block(q, qd, qdd, self.angles(t), *self.map, *self.tables, out)


class _NormalisationBlock:
    def __init__(self, block: Normalisation):
        self.p_at = array(EULER_COORDS * np.arange(block.nb) + 3, np.int64)

    def __call__(self, q, qd, qdd, t, out):
        _normalisation_block(q, qd, qdd, self.p_at, out)


class _OwnBlock:
    """A block of a kind not compiled here: its own derivatives, their magnitudes."""

    def __init__(self, block):
        self.block = block

    def __call__(self, q, qd, qdd, t, out):
        levels = self.block.derivatives(q, qd, qdd, t)
        if levels[0].shape[1]:
            np.maximum(out, np.stack([np.abs(x).max(axis=1) for x in levels], axis=1), out=out)


def _compiled(block):
    if isinstance(block, VectorConstraints):
        if type(block.map) is LinearVectors:
            return _FCCBlock(block, block.map)
        if type(block.map) is EulerVectors:
            return _EulerBlock(block, block.map)
    elif type(block) is Normalisation:
        return _NormalisationBlock(block)
    return _OwnBlock(block)


_plans: "weakref.WeakKeyDictionary[object, tuple]" = weakref.WeakKeyDictionary()


def _plan(f) -> tuple | None:
    """The compiled steps of formulation ``f``'s blocks (None: it has none), built once per
    formulation (each time for one that cannot be weakly referenced or hashed)."""
    try:
        return _plans[f]
    except KeyError:
        kept = True
    except TypeError:
        kept = False
    blocks = getattr(f, "_blocks", None)
    plan = None if blocks is None else tuple(_compiled(b) for b in blocks)
    if kept:
        _plans[f] = plan
    return plan


def violation(f, q, qd, qdd, t) -> np.ndarray | None:
    """max |Φ|, |Φ_q q̇ + Φ_t|, |Φ_q q̈ - γ| per frame (F, 3) of formulation ``f`` along
    (q, q̇, q̈) at times ``t``; None for a formulation not made of constraint blocks."""
    plan = _plan(f)
    if plan is None:
        return None
    q, qd, qdd = array(q), array(qd), array(qdd)
    t = np.asarray(t, dtype=float)
    out = np.zeros((q.shape[0], 3))
    for block in plan:
        block(q, qd, qdd, t, out)
    return out
