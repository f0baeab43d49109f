"""The inverse-dynamics partition of the two-link arm (eqs. 7, 30–33; docs/paper_notes.md, items 1, 3, 4)."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import random_states
from rlc import SlidingSurface, TwoLinkArm, TwoLinkParameters, TwoLinkPartition
from rlc.errors import InvalidParameterError, ShapeError
from rlc.partitions.two_link import mass_derivative_bounds


@pytest.mark.parametrize("friction", ["paper", "stribeck"])
def test_partition_identity_on_random_states(rng, friction):
    """A(x̄) γ + d = M(q)(κ + π) + h(x̄) + d, with h = C q̇ + G + structured friction (1e-10 relative)."""
    params = TwoLinkParameters(friction=friction, m2=3.7, lc2=0.21)  # not the defaults: no lucky constants
    plant = TwoLinkArm(params)
    partition = TwoLinkPartition.from_model(params, c1=2.5)
    c1 = 2.5
    for x in random_states(rng, 300):
        q, qdot = x[:2], x[2:]
        kappa = rng.normal(scale=3.0, size=2)
        gamma = partition.true_gamma(params, kappa[None, :])[0]
        structured, unstructured = plant.friction_torque(qdot)
        h = plant.coriolis_matrix(q, qdot) @ qdot + plant.gravity_torque(q) + structured
        lhs = partition.regressor(0.0, x) @ gamma + unstructured
        rhs = plant.mass_matrix(q) @ (kappa - c1 * qdot) + h + unstructured
        np.testing.assert_allclose(lhs, rhs, rtol=1e-10, atol=1e-10 * np.abs(rhs).max())


def test_regressor_shape_follows_friction_model():
    assert TwoLinkPartition.paper().regressor(0.0, np.zeros(4)).shape == (2, 15)
    stribeck = TwoLinkPartition.from_model(TwoLinkParameters(friction="stribeck"))
    assert stribeck.regressor(0.0, np.array([0, 0, 1.0, -1.0])).shape == (2, 17)


def test_printed_eq30_entry_is_wrong_and_the_errata_fix_is_right(rng):
    """Paper notes, item 1 (docs/paper_notes.md): with the printed γ1[1] = b2 κ1 + b3 κ2 the identity fails; with b4 κ2 it holds."""
    params = TwoLinkParameters()
    plant = TwoLinkArm(params)
    partition = TwoLinkPartition.from_model(params)
    b = params.lumped()
    x = np.array([0.3, 0.7, 0.2, -0.4])
    kappa = np.array([1.3, -2.1])
    gamma = partition.true_gamma(params, kappa[None, :])[0]
    target = plant.mass_matrix(x[:2]) @ (kappa - 2.0 * x[2:])
    target += plant.coriolis_matrix(x[:2], x[2:]) @ x[2:] + plant.gravity_torque(x[:2])
    target += plant.friction_torque(x[2:])[0]
    np.testing.assert_allclose(partition.regressor(0.0, x) @ gamma, target, rtol=1e-12)
    printed = gamma.copy()
    printed[1] = b[1] * kappa[0] + b[2] * kappa[1]
    assert np.abs(partition.regressor(0.0, x) @ printed - target).max() > 1e-3


def test_lambda_max_from_model_matches_errata_and_bounds_sampled_norm():
    params = TwoLinkParameters()
    lam1, lam2 = mass_derivative_bounds(params)
    b2, b4 = params.lumped()[[1, 3]]
    assert lam1 == 0.0
    assert lam2 == pytest.approx((b2 + np.sqrt(b2**2 + 4 * b4**2)) / 2.0, rel=1e-12)
    assert lam2 == pytest.approx(0.905, abs=5e-4)
    plant = TwoLinkArm(params)
    sampled = max(
        np.linalg.norm(plant.mass_matrix_derivative(np.array([0.0, q2]))[1], 2) for q2 in np.linspace(-np.pi, np.pi, 721)
    )
    assert sampled <= lam2 + 1e-12
    assert sampled > lam2 * (1 - 1e-4)


def test_paper_design_is_reproducible():
    partition = TwoLinkPartition.paper()
    assert partition.lambda_max == (0.0, 1.2)
    assert partition.l_g == pytest.approx(np.sqrt(2 * 0.15**2), rel=1e-12)
    l_g, rho = partition.bounds(0.0, np.array([0.0, 0.0, 0.5, -2.0]), np.zeros(4))
    assert l_g == pytest.approx(partition.l_g)
    assert rho == pytest.approx(1.2 * 2.0)


def test_partition_validation():
    with pytest.raises(InvalidParameterError, match="second order"):
        TwoLinkPartition(SlidingSurface((2.0, 3.0)), (0.0, 1.0), (0.1, 0.1))
    with pytest.raises(ShapeError, match="lambda_max"):
        TwoLinkPartition(SlidingSurface((2.0,)), (0.0, 1.0, 2.0), (0.1, 0.1))
    with pytest.raises(InvalidParameterError, match="disturbance_bounds"):
        TwoLinkPartition(SlidingSurface((2.0,)), (0.0, 1.0), (-0.1, 0.1))
    with pytest.raises(InvalidParameterError, match="friction"):
        TwoLinkPartition.paper().true_gamma(TwoLinkParameters(friction="stribeck"), np.zeros((1, 2)))
