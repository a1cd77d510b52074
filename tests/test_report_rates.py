"""The report's moment arms and net joint moments, taken from length rates and driver forces
(no dense D = ∂q/∂θ on a tree), against the products with the dense path Jacobian L and D."""

import numpy as np
import pytest

import mskqp
from mskqp.muscles.moment_arms import moment_arms

EPS = np.finfo(float).eps


@pytest.mark.parametrize("formulation", ["fcc", "euler"])
@pytest.mark.parametrize("name", ["case3", "case5", "chain:bodies=6,mtus=4,seed=2,universal=2"])
def test_moment_arms_and_joint_moments_equal_the_dense_products(name, formulation):
    result = mskqp.solve(mskqp.load_case(name), formulation=formulation)
    so = result.problem
    _, dense_arms = moment_arms(so.formulation, so.motion, so.paths.L)
    dense_moments = -np.einsum("fn,fnd->fd", so.Q_known, so.motion.driver_jacobian)
    # both are sums of products of quantities of size |P - C| (m) and |f| (N): rounding
    # of a few ulps of the largest product, with up to one term per coordinate
    n = so.formulation.n
    reach = np.abs(so.paths.points).max() + np.abs(so.motion.q).max()
    assert np.allclose(result.moment_arms, dense_arms, rtol=0, atol=8 * n * EPS * reach)
    force = np.abs(so.Q_known).max()
    assert np.allclose(result.joint_moments, dense_moments, rtol=0,
                       atol=8 * n * EPS * reach * force)
