"""Group sums against the sums of each group's terms added one after another."""

import numpy as np
import pytest

from mskqp.sums import GroupSums


@pytest.mark.parametrize("terms, groups", [(29, 27), (300, 120), (1000, 30), (5, 5), (0, 0)])
@pytest.mark.parametrize("axis", [0, 1])
def test_group_sums_are_each_groups_terms_in_order(terms, groups, axis):
    rng = np.random.default_rng(terms)
    owner = rng.integers(0, max(groups, 1), terms)
    owner[:groups] = np.arange(groups)
    values = rng.standard_normal((terms, 7)) * 10.0 ** rng.integers(-8, 8, (terms, 1))
    sums = GroupSums(owner)
    keys = np.unique(owner)
    assert np.array_equal(sums.keys, keys)
    expected = np.zeros((len(keys), 7))
    for row, key in enumerate(keys):
        members = values[owner == key]
        acc = members[0].copy()
        for term in members[1:]:
            acc = acc + term
        expected[row] = acc
    got = sums(values if axis == 0 else values.T, axis=axis)
    got = got if axis == 0 else got.T
    # sequential sums exactly; reduceat's order for long groups within rounding
    bound = 4 * np.finfo(float).eps * np.bincount(owner, minlength=1).max(initial=1) \
        * np.abs(values).max(initial=0.0)
    assert got.shape == expected.shape
    assert np.allclose(got, expected, rtol=0, atol=bound)
    if sums._by_position:
        assert np.array_equal(got, expected)
