"""Products with the equality rows A (F, me, n) of a batch, over their structural nonzeros.

The rows of mskqp's QPs are mostly structural zeros: an MTU's column of the reduced form
has entries only for the few angles it spans, and the full form's columns only for the
coordinates of the bodies on its path. The entries that are non-zero in some frame are
found once per batch (exact zeros elsewhere contribute exactly nothing), and A x, Aᵀ μ
and the Schur matrices A W Aᵀ are then sums over those entries alone (:class:`SparseRows`).
Small or dense rows keep the batched dense products (:class:`DenseRows`); both give the
same numbers up to the order of summation.

Every method takes ``idx``, the frames (indices or a slice) the operands belong to.
"""

from __future__ import annotations

import numpy as np

# below this share of structural nonzeros (and with at least MIN_ROWS rows) the sums over
# the nonzeros beat the dense batched products
SPARSE_BELOW = 0.35
MIN_ROWS = 3


class DenseRows:
    """A as the dense array it is."""

    def __init__(self, A: np.ndarray):
        self.A = A

    def dot(self, idx, x: np.ndarray) -> np.ndarray:
        """A x, (F', me)."""
        return np.einsum("fen,fn->fe", self.A[idx], x)

    def tdot(self, idx, mu: np.ndarray) -> np.ndarray:
        """Aᵀ μ, (F', n)."""
        return np.einsum("fen,fe->fn", self.A[idx], mu)

    def schur(self, idx, w: np.ndarray) -> np.ndarray:
        """A diag(w) Aᵀ, (F', me, me)."""
        A = self.A[idx]
        return (A * w[:, None, :]) @ A.swapaxes(1, 2)


def _groups(keys: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Start of each run of equal ``keys`` (sorted) and the key of each run."""
    if not keys.size:
        return np.zeros(0, dtype=int), np.zeros(0, dtype=int)
    starts = np.flatnonzero(np.r_[True, keys[1:] != keys[:-1]])
    return starts, keys[starts]


def _run_sums(values: np.ndarray, starts: np.ndarray, keys: np.ndarray, size: int) -> np.ndarray:
    """(F', size): the sums of the runs of columns of ``values`` at their keys, 0 elsewhere."""
    out = np.zeros((values.shape[0], size))
    if len(starts):
        out[:, keys] = np.add.reduceat(values, starts, axis=1)
    return out


class SparseRows:
    """A by its structural nonzeros: their values, gathered once, column by column."""

    def __init__(self, A: np.ndarray, pattern: np.ndarray):
        self.me, self.n = pattern.shape
        cols, rows = np.nonzero(pattern.T)  # column-major: each column's rows together
        self.rows, self.cols = rows, cols
        self.values = A[:, rows, cols]  # (F, nnz)
        self._col_starts, self._col_keys = _groups(cols)
        by_row = np.argsort(rows, kind="stable")
        self._by_row = by_row
        self._row_starts, self._row_keys = _groups(rows[by_row])
        # Schur terms: the pairs of nonzeros of one column with row(a) ≤ row(b), by entry
        a, b = self._column_pairs()
        entry = rows[a] * self.me + rows[b]
        order = np.argsort(entry, kind="stable")
        self._pair_a, self._pair_b, self._pair_col = a[order], b[order], cols[a[order]]
        self._pair_starts, self._pair_keys = _groups(entry[order])
        upper = self._pair_keys
        self._mirror_from = upper[upper // self.me != upper % self.me]
        self._mirror_to = (self._mirror_from % self.me) * self.me + self._mirror_from // self.me

    def _column_pairs(self) -> tuple[np.ndarray, np.ndarray]:
        """Indices (into the nonzeros) of every pair a ≤ b sharing a column."""
        count = np.diff(np.r_[self._col_starts, len(self.cols)])
        first = np.repeat(self._col_starts, count)  # the column's first nonzero, per nonzero
        position = np.arange(len(self.cols)) - first
        # nonzero a pairs with the nonzeros a, a+1, … up to its column's last
        length = np.repeat(count, count) - position
        a = np.repeat(np.arange(len(self.cols)), length)
        offsets = np.arange(len(a)) - np.repeat(np.cumsum(np.r_[0, length[:-1]]), length)
        return a, a + offsets

    def dot(self, idx, x: np.ndarray) -> np.ndarray:
        terms = self.values[idx] * x[:, self.cols]
        return _run_sums(terms[:, self._by_row], self._row_starts, self._row_keys, self.me)

    def tdot(self, idx, mu: np.ndarray) -> np.ndarray:
        terms = self.values[idx] * mu[:, self.rows]
        return _run_sums(terms, self._col_starts, self._col_keys, self.n)

    def schur(self, idx, w: np.ndarray) -> np.ndarray:
        V = self.values[idx]
        terms = V[:, self._pair_a] * V[:, self._pair_b] * w[:, self._pair_col]
        S = _run_sums(terms, self._pair_starts, self._pair_keys, self.me * self.me)
        S[:, self._mirror_to] = S[:, self._mirror_from]
        return S.reshape(-1, self.me, self.me)


def equality_rows(A: np.ndarray) -> DenseRows | SparseRows:
    """The products of the rows A (F, me, n): over the structural nonzeros where they are
    few, else dense."""
    me, n = A.shape[1:]
    if me < MIN_ROWS or not A.size:
        return DenseRows(A)
    pattern = np.any(A != 0.0, axis=0)
    if pattern.sum() >= SPARSE_BELOW * me * n:
        return DenseRows(A)
    return SparseRows(A, pattern)
