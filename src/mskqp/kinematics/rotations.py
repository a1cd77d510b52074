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
    return euler_G(p) @ np.swapaxes(euler_L(p), -1, -2)


def euler_parameters_from_rotation(A: np.ndarray) -> np.ndarray:
    """Euler parameters (e0 ≥ 0) of a rotation matrix, by Shepperd's method."""
    A = np.asarray(A, dtype=float)
    trace = np.trace(A)
    diag = np.diag(A)
    k = int(np.argmax([trace, *diag]))
    if k == 0:
        e0 = 0.5 * np.sqrt(1.0 + trace)
        e = np.array([e0, (A[2, 1] - A[1, 2]) / (4 * e0), (A[0, 2] - A[2, 0]) / (4 * e0),
                      (A[1, 0] - A[0, 1]) / (4 * e0)])
    else:
        i = k - 1
        j, m = (i + 1) % 3, (i + 2) % 3
        ei = 0.5 * np.sqrt(1.0 + 2 * A[i, i] - trace)
        e = np.empty(4)
        e[1 + i] = ei
        e[0] = (A[m, j] - A[j, m]) / (4 * ei)
        e[1 + j] = (A[j, i] + A[i, j]) / (4 * ei)
        e[1 + m] = (A[m, i] + A[i, m]) / (4 * ei)
    return e if e[0] >= 0 else -e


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
