"""Small rotation helpers shared by both formulations."""

from __future__ import annotations

import numpy as np


def rotation_from_euler_parameters(p: np.ndarray) -> np.ndarray:
    """Rotation matrix A(p) of Euler parameters p = (e0, e1, e2, e3) (last axis).

    A maps local components to global ones; its columns are the body's unit
    vectors ξ, η, ζ in global axes.
    """
    p = np.asarray(p, dtype=float)
    e0, e1, e2, e3 = np.moveaxis(p, -1, 0)
    return np.stack(
        [
            np.stack([e0*e0 + e1*e1 - 0.5, e1*e2 - e0*e3, e1*e3 + e0*e2], -1),
            np.stack([e1*e2 + e0*e3, e0*e0 + e2*e2 - 0.5, e2*e3 - e0*e1], -1),
            np.stack([e1*e3 - e0*e2, e2*e3 + e0*e1, e0*e0 + e3*e3 - 0.5], -1),
        ],
        -2,
    ) * 2.0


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
