"""Desired trajectories: analytic derivatives and the category checks of §2.2."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

from rlc import FourierTrajectory, SineCubedTrajectory, classify
from rlc.errors import TrajectoryCategoryError
from rlc.trajectory import Trajectory, require_category


@dataclass(frozen=True)
class Ramp(Trajectory):
    """x_d = t² on [0, 1]: category I only (x_d(0) != x_d(T_f))."""

    n_channels: int = 1
    duration: float = 1.0

    def derivatives(self, t, order):
        t = np.atleast_1d(t)
        terms = [t**2, 2 * t, 2 * np.ones_like(t)] + [np.zeros_like(t)] * order
        return np.stack(terms[: order + 1])[:, :, None]


@dataclass(frozen=True)
class AbsSine(Trajectory):
    """x_d = |sin(π t)|: periodic with period 1 but its first derivative jumps (not C²)."""

    n_channels: int = 1
    duration: float = 1.0

    def derivatives(self, t, order):
        t = np.mod(np.atleast_1d(t), 1.0)
        w = np.pi
        terms = [np.sin(w * t), w * np.cos(w * t), -(w**2) * np.sin(w * t)]
        return np.stack(terms[: order + 1])[:, :, None]


def _check_derivatives(trajectory, times, order):
    h = 1e-6
    d = trajectory.derivatives(times, order)
    numeric = (trajectory.derivatives(times + h, order)[:-1] - trajectory.derivatives(times - h, order)[:-1]) / (2 * h)
    for j in range(order):
        scale = 1.0 + np.abs(d[j + 1]).max()
        np.testing.assert_allclose(numeric[j], d[j + 1], atol=1e-6 * scale)


def test_sine_cubed_derivatives_match_finite_differences():
    _check_derivatives(SineCubedTrajectory.paper(), np.linspace(0.05, 0.95, 23), 4)
    _check_derivatives(SineCubedTrajectory.paper(periodic_extension=True), np.linspace(1.05, 1.95, 23), 4)


def test_fourier_derivatives_match_finite_differences():
    trajectory = FourierTrajectory(((0.3, -0.1), (0.0, 0.2)), ((0.1, 0.05), (-0.2, 0.0)), (0.5, -0.2), 2.0)
    _check_derivatives(trajectory, np.linspace(0.0, 4.0, 31), 4)


def test_paper_profile_values():
    trajectory = SineCubedTrajectory.paper()
    values = trajectory.derivatives(np.array([0.0, 0.5, 1.0]), 0)[0]
    theta0 = np.deg2rad(10.0)
    np.testing.assert_allclose(values, [[-np.pi / 2, 0.0], [theta0 - np.pi / 2, theta0], [-np.pi / 2, 0.0]], atol=1e-15)


def test_literal_sine_cubed_is_category_two_with_period_two_tf():
    result = classify(SineCubedTrajectory.paper(), order=2)
    assert result.category == 2
    assert "2 T_f" in result.reasons[3]
    assert "derivative 0" in result.reasons[3]


def test_periodic_extension_and_fourier_are_category_three():
    assert classify(SineCubedTrajectory.paper(periodic_extension=True), order=2).category == 3
    fourier = FourierTrajectory(((0.3,), (0.1,)), ((0.0,), (0.2,)), (0.0, 0.0))
    assert classify(fourier, order=2).category == 3


def test_periodic_extension_is_not_c3():
    """|sin|³ has a jumping third derivative: category III for order 2 but not for order 3."""
    result = classify(SineCubedTrajectory.paper(periodic_extension=True), order=3)
    assert result.category == 2
    assert "jumps" in result.reasons[3]


def test_ramp_is_category_one_only():
    result = classify(Ramp(), order=2)
    assert result.category == 1
    assert "x_d(0) != x_d(T_f) for channel 1" in result.reasons[2]


def test_kinked_periodic_is_not_category_three():
    result = classify(AbsSine(), order=2)
    assert result.category == 2
    assert "jumps" in result.reasons[3]


def test_modes_refuse_trajectories_that_do_not_fit():
    require_category(Ramp(), mode="reset", order=2)
    with pytest.raises(TrajectoryCategoryError, match="category II.*x_d\\(0\\) != x_d\\(T_f\\)"):
        require_category(Ramp(), mode="align", order=2)
    with pytest.raises(TrajectoryCategoryError, match="category III.*period 2 T_f"):
        require_category(SineCubedTrajectory.paper(), mode="repetitive", order=2)
    require_category(SineCubedTrajectory.paper(), mode="align", order=2)
    require_category(SineCubedTrajectory.paper(periodic_extension=True), mode="repetitive", order=2)
