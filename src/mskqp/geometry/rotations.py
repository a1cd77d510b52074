"""Small rotation helpers shared by both formulations."""

from __future__ import annotations

import numpy as np


def euler_G(p: np.ndarray) -> np.ndarray:
    """G(p) = [-e, ẽ + e0 I] (3×4, last axes) of Euler parameters p = (e0, e) (Nikravesh 1988).

    With unit p: the global angular velocity is ω = 2 G ṗ, and A = G Lᵀ.
    """
    return _euler_matrix(p, 1.0)


def euler_L(p: np.ndarray) -> np.ndarray:
    """L(p) = [-e, -ẽ + e0 I] (3×4): the body-frame angular velocity is ω' = 2 L ṗ."""
    return _euler_matrix(p, -1.0)


def _euler_matrix(p: np.ndarray, sign: float) -> np.ndarray:
    p = np.asarray(p, dtype=float)
    e0, e = p[..., 0], p[..., 1:]
    block = sign * skew(e) + e0[..., None, None] * np.eye(3)
    return np.concatenate([-e[..., :, None], block], axis=-1)


def rotation_from_euler_parameters(p: np.ndarray) -> np.ndarray:
    """Rotation matrix A(p) = G(p) L(p)ᵀ of Euler parameters p = (e0, e1, e2, e3) (last axis).

    A maps local components to global ones; its columns are the body's unit
    vectors ξ, η, ζ in global axes. Written out, A = (e0² - eᵀe) I + 2 e eᵀ + 2 e0 ẽ:
    a homogeneous quadratic in p, which for p not of unit norm is |p|² times the
    rotation of p/|p|. The Euler-parameter formulation differentiates this form.
    """
    p = np.asarray(p, dtype=float)
    e0, e = p[..., 0], p[..., 1:]
    A = 2.0 * e[..., :, None] * e[..., None, :] + 2.0 * e0[..., None, None] * skew(e)
    diagonal = e0 * e0 - np.einsum("...k,...k->...", e, e)
    A[..., [0, 1, 2], [0, 1, 2]] += diagonal[..., None]
    return A


def euler_parameters_from_rotation(A: np.ndarray) -> np.ndarray:
    """Euler parameters (e0 ≥ 0) of rotation matrices (last two axes), by Shepperd's method.

    Of the four products 4·e_k·p, the one with the largest |e_k| is computed: that
    keeps the division well conditioned for every rotation.
    """
    A = np.asarray(A, dtype=float)
    tr = np.trace(A, axis1=-2, axis2=-1)
    d = np.diagonal(A, axis1=-2, axis2=-1)
    w = A[..., 2, 1] - A[..., 1, 2], A[..., 0, 2] - A[..., 2, 0], A[..., 1, 0] - A[..., 0, 1]
    s = A[..., 0, 1] + A[..., 1, 0], A[..., 0, 2] + A[..., 2, 0], A[..., 1, 2] + A[..., 2, 1]
    # candidates[k] = 4 e_k p, from the pivot e_k (k = 0: e0; 1..3: e1..e3)
    candidates = np.stack([
        np.stack([1 + tr, w[0], w[1], w[2]], -1),
        np.stack([w[0], 1 + 2 * d[..., 0] - tr, s[0], s[1]], -1),
        np.stack([w[1], s[0], 1 + 2 * d[..., 1] - tr, s[2]], -1),
        np.stack([w[2], s[1], s[2], 1 + 2 * d[..., 2] - tr], -1),
    ], -2)
    k = np.argmax(np.stack([1 + tr, *(1 + 2 * d[..., i] - tr for i in range(3))], -1), axis=-1)
    best = np.take_along_axis(candidates, k[..., None, None], axis=-2)[..., 0, :]
    p = best / np.linalg.norm(best, axis=-1, keepdims=True)
    return np.where(p[..., :1] < 0, -p, p)


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a × b over the last axis, broadcast; numpy's own cross costs more per call than the
    arithmetic on these small batches."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    first = a1 * b2 - a2 * b1
    out = np.empty(first.shape + (3,))
    out[..., 0] = first
    out[..., 1] = a2 * b0 - a0 * b2
    out[..., 2] = a0 * b1 - a1 * b0
    return out


def skew(v: np.ndarray) -> np.ndarray:
    """The matrix ṽ with ṽ x = v × x (last axis of v)."""
    v = np.asarray(v, dtype=float)
    x, y, z = np.moveaxis(v, -1, 0)
    zero = np.zeros_like(x)
    return np.stack([np.stack([zero, -z, y], -1), np.stack([z, zero, -x], -1),
                     np.stack([-y, x, zero], -1)], -2)


def rotated_vector_jacobian(p: np.ndarray, s: np.ndarray) -> np.ndarray:
    """∂(A(p) s)/∂p (3×4, last axes) for the quadratic A(p) above and a fixed s (both batched).

    2 [e0 s + ẽ s,  e sᵀ - s eᵀ + (eᵀs) I - e0 s̃]. It is linear in p, and since
    A(p) s is quadratic, A(p) s = ½ (∂(A s)/∂p) p.
    """
    p, s = np.asarray(p, dtype=float), np.asarray(s, dtype=float)
    e0, e = p[..., 0], p[..., 1:]
    first = e0[..., None] * s + np.cross(e, s)
    rest = (e[..., :, None] * s[..., None, :] - s[..., :, None] * e[..., None, :]
            + np.einsum("...k,...k->...", e, s)[..., None, None] * np.eye(3)
            - e0[..., None, None] * skew(s))
    return 2.0 * np.concatenate([first[..., :, None], rest], axis=-1)
