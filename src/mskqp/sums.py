"""Sums of groups of terms: each term belongs to one group (a constraint, an MTU, a matrix
entry), and every group's sum is wanted.

``np.add.reduceat`` costs a few µs per group whatever its size, which dominates when the
groups are many and small (most constraints have one or two terms). Groups of at most
:data:`LONGEST` terms are instead added position by position: the first term of every
group taken at once, then the second term of the groups that have one, and so on. That is
each group's terms one after another, in their order, as reduceat adds short groups (it
may add long ones in another order, a difference of rounding only).
"""

from __future__ import annotations

import numpy as np

# groups up to this many terms are added position by position, longer ones by reduceat
LONGEST = 16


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
        self._by_position = int(counts.max(initial=0)) <= LONGEST
        if self._by_position:
            # per position j ≥ 1: the groups that have a j-th term, and that term
            self._first = order[starts]
            self._later = [(np.flatnonzero(counts > j), order[starts[counts > j] + j])
                           for j in range(1, int(counts.max(initial=0)))]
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
        if not self._by_position:
            return np.add.reduceat(np.take(values, self._order, axis=axis), self._starts,
                                   axis=axis)
        out = np.take(values, self._first, axis=axis)
        lead = (slice(None),) * axis
        for groups, terms in self._later:  # gather, add, scatter (faster than += at indices)
            at = lead + (groups,)
            out[at] = out[at] + np.take(values, terms, axis=axis)
        return out
