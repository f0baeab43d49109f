"""Sliding surface σ (eqs. 5, 23) and its Hurwitz check."""

from __future__ import annotations

import numpy as np
import pytest

from rlc import SlidingSurface
from rlc.errors import NonFiniteError, NotHurwitzError, ShapeError


def test_sigma_of_second_order_surface():
    surface = SlidingSurface((2.0,))
    x = np.array([0.1, 0.2, 0.3, 0.4])
    xd = np.array([0.0, 0.5, 1.0, 0.0])
    # σ = c1 (q_d − q) + (q̇_d − q̇)
    np.testing.assert_allclose(surface.sigma(x, xd), 2.0 * (xd[:2] - x[:2]) + (xd[2:] - x[2:]))


def test_third_order_surface():
    surface = SlidingSurface((6.0, 5.0))  # s² + 5 s + 6 = (s + 2)(s + 3)
    np.testing.assert_allclose(np.sort(surface.roots().real), [-3.0, -2.0])
    x = np.array([1.0, 2.0, 3.0])
    np.testing.assert_allclose(surface.sigma(x, np.zeros(3)), [-(6.0 + 10.0 + 3.0)])


@pytest.mark.parametrize("coefficients", [(-1.0,), (0.0,), (6.0, -5.0), (-6.0, 5.0), (0.0, 1.0)])
def test_non_hurwitz_coefficients_are_refused(coefficients):
    with pytest.raises(NotHurwitzError, match="not Hurwitz"):
        SlidingSurface(coefficients)


def test_nan_coefficient_is_refused():
    with pytest.raises(NonFiniteError):
        SlidingSurface((float("nan"),))


def test_shape_mismatch_is_refused():
    with pytest.raises(ShapeError):
        SlidingSurface((2.0,)).sigma(np.zeros(4), np.zeros(3))
