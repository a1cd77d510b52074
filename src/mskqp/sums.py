"""Sums of groups of terms: each term belongs to one group (a constraint, an MTU, a matrix
entry), and every group's sum is wanted.

``np.add.reduceat`` costs a few µs per group whatever its size, which dominates when the
groups are many and small (most constraints have one or two terms). Groups of about equal
size are instead added position by position over a padded (groups, longest) table of
term indices, the padding pointing to a row of zeros (x + 0 = x): each group's terms one
after another, in their order, as reduceat adds short groups (it may add long ones in
another order, a difference of rounding only).
"""

from __future__ import annotations

import numpy as np

# the padded block is used while it holds at most this many times the terms
PADDING_LIMIT = 2.0


class GroupSums:
    """The sums of the terms of each group, groups in increasing key order (``keys``)."""

    def __init__(self, group_of_term: np.ndarray):
        group_of_term = np.asarray(group_of_term, dtype=int)
        nt = group_of_term.size
        order = np.argsort(group_of_term, kind="stable")
        grouped = group_of_term[order]
        starts = (np.flatnonzero(np.r_[True, grouped[1:] != grouped[:-1]]) if nt
                  else np.zeros(0, dtype=int))
        self.keys = grouped[starts]
        self.terms = nt
        counts = np.diff(np.r_[starts, nt])
        longest = int(counts.max(initial=0))
        self._padded = len(starts) * longest <= PADDING_LIMIT * nt
        if self._padded:  # (groups, longest) term indices; nt: the row of zeros
            index = np.full((len(starts), longest), nt)
            position = np.arange(nt) - np.repeat(starts, counts)
            index[np.repeat(np.arange(len(starts)), counts), position] = order
            self._index = index
        else:
            self._order, self._starts = order, starts

    def __call__(self, values: np.ndarray, axis: int = 0) -> np.ndarray:
        """Per group, the sum of its terms' ``values`` along ``axis``: that axis has one
        entry per term in, one per group out."""
        values = np.asarray(values)
        if not self.terms:
            shape = list(values.shape)
            shape[axis] = 0
            return np.zeros(shape)
        if not self._padded:
            return np.add.reduceat(np.take(values, self._order, axis=axis), self._starts,
                                   axis=axis)
        shape = list(values.shape)
        shape[axis] = 1
        padded = np.concatenate([values, np.zeros(shape)], axis=axis)
        # term by term, as reduceat adds them (a sum along the block could add in pairs)
        out = np.take(padded, self._index[:, 0], axis=axis)
        for j in range(1, self._index.shape[1]):
            out = out + np.take(padded, self._index[:, j], axis=axis)
        return out
