"""Bad input gets a specific exception and message before any simulation starts."""

from __future__ import annotations

import numpy as np
import pytest

from rlc import (
    FourierTrajectory, Reset, RLCGains, RunStart, SimulationOptions, SineCubedTrajectory, SlidingSurface, TwoLinkPartition, simulate,
)
from rlc.trajectory import Trajectory
from rlc.errors import (
    DivergenceError, InvalidParameterError, NonFiniteError, NotHurwitzError, SamplingError, ShapeError,
    TrajectoryCategoryError,
)


def _run(plant, partition, trajectory, **overrides):
    kwargs = dict(controller=RLCGains(), mode="reset", iterations=1)
    kwargs.update(overrides)
    return simulate(plant, partition, trajectory, **kwargs)


def test_non_hurwitz_surface():
    with pytest.raises(NotHurwitzError, match=r"\(-2.0,\).*not Hurwitz"):
        TwoLinkPartition(SlidingSurface((-2.0,)), (0.0, 1.2), (0.15, 0.15))


def test_trajectory_with_wrong_number_of_channels(paper_plant, paper_partition):
    three = SineCubedTrajectory((0.1, 0.1, 0.1), (0.0, 0.0, 0.0))
    with pytest.raises(ShapeError, match="trajectory has 3 channels, the plant has 2"):
        _run(paper_plant, paper_partition, three)


def test_mismatched_amplitude_and_offset():
    with pytest.raises(ShapeError, match="offset must have shape"):
        SineCubedTrajectory((0.1, 0.1), (0.0,))


def test_memory_with_wrong_shape(paper_plant, paper_partition, paper_trajectory):
    with pytest.raises(ShapeError, match=r"memory must have shape \(1000, 15\)"):
        _run(paper_plant, paper_partition, paper_trajectory, start=RunStart(memory=np.zeros((999, 15))))


def test_initial_error_with_wrong_shape(paper_plant, paper_partition, paper_trajectory):
    with pytest.raises(ShapeError, match="initial_state_error"):
        _run(paper_plant, paper_partition, paper_trajectory, mode=Reset(initial_error=np.zeros(2)))


def test_nan_gains():
    with pytest.raises(NonFiniteError, match="beta_ff must be finite"):
        RLCGains(beta_ff=float("nan"))
    with pytest.raises(NonFiniteError, match="beta_fb must be finite"):
        RLCGains(beta_fb=float("inf"))


def test_nan_in_memory_or_trajectory(paper_plant, paper_partition, paper_trajectory):
    memory = np.zeros((1000, 15))
    memory[3, 4] = np.nan
    with pytest.raises(NonFiniteError, match="memory"):
        _run(paper_plant, paper_partition, paper_trajectory, start=RunStart(memory=memory))
    with pytest.raises(NonFiniteError, match="amplitude"):
        SineCubedTrajectory((np.nan, 0.1), (0.0, 0.0))


class _NaNOnTheSampleGrid(SineCubedTrajectory):
    """A trajectory that is finite wherever its category is checked and NaN at one sample of the period grid."""

    def derivatives(self, t, order):
        values = super().derivatives(t, order)
        if np.size(t) == 1001:  # the 1 ms samples of the paper's 1 s period
            values[0][500, 1] = np.nan
        return values


@pytest.mark.parametrize("engine", ["compiled", "reference"])
def test_a_reference_that_is_not_finite_is_bad_input_on_both_engines(paper_plant, paper_partition, engine):
    trajectory = _NaNOnTheSampleGrid((np.deg2rad(10.0), np.deg2rad(10.0)), (-np.pi / 2, 0.0))
    with pytest.raises(NonFiniteError, match="reference"):
        simulate(paper_plant, paper_partition, trajectory, controller=RLCGains(), mode="reset", iterations=1,
                 engine=engine)


@pytest.mark.parametrize("period", [0.0, -1e-3, float("nan")])
def test_zero_negative_or_nan_sampling_period(period):
    with pytest.raises((SamplingError, NonFiniteError), match="sample_period"):
        SimulationOptions(sample_period=period)


def test_period_not_a_multiple_of_the_sampling_period(paper_plant, paper_partition, paper_trajectory):
    with pytest.raises(SamplingError, match="whole multiple"):
        _run(paper_plant, paper_partition, paper_trajectory, options=SimulationOptions(sample_period=3e-3))


def test_bad_substeps():
    with pytest.raises(SamplingError, match="substeps"):
        SimulationOptions(substeps=0)
    with pytest.raises(SamplingError, match="substeps"):
        SimulationOptions(substeps=1.5)


def test_trajectory_category_does_not_fit_mode(paper_plant, paper_partition, paper_trajectory):
    with pytest.raises(TrajectoryCategoryError, match="'repetitive' needs a category III.*period 2 T_f"):
        _run(paper_plant, paper_partition, paper_trajectory, mode="repetitive")
    # A Fourier series of period 2 s used as a 1 s task: x_d(0) != x_d(T_f), so alignment mode refuses it.
    fourier = FourierTrajectory(((0.0,), (0.0,)), ((0.2,), (0.1,)), (0.0, 0.0), 2.0)
    cut = _Cut(fourier, 1.0)
    with pytest.raises(TrajectoryCategoryError, match=r"'align' needs a category II.*x_d'\(0\) != x_d'\(T_f\)"):
        _run(paper_plant, paper_partition, cut, mode="align")
    _run(paper_plant, paper_partition, cut, mode="reset")  # category I is enough for resetting


class _Cut(Trajectory):
    """A trajectory restricted to a task of a shorter duration."""

    def __init__(self, inner, duration):
        self.inner, self.duration, self.n_channels = inner, duration, inner.n_channels

    def derivatives(self, t, order):
        return self.inner.derivatives(t, order)


def test_unknown_mode_engine_and_iterations(paper_plant, paper_partition, paper_trajectory):
    with pytest.raises(InvalidParameterError, match="unknown mode 'resetting'"):
        _run(paper_plant, paper_partition, paper_trajectory, mode="resetting")
    with pytest.raises(InvalidParameterError, match="unknown engine"):
        _run(paper_plant, paper_partition, paper_trajectory, engine="gpu")
    with pytest.raises(InvalidParameterError, match="iterations"):
        _run(paper_plant, paper_partition, paper_trajectory, iterations=0)


def test_divergence_is_reported_with_iteration_and_time(paper_plant, paper_partition, paper_trajectory):
    """An input bound that the first trial already exceeds partway: stopped, named, nothing half-kept."""
    options = SimulationOptions(input_limit=17.0)  # iteration 0 peaks at 16.8 N·m, iteration 1 at 29 N·m
    with pytest.raises(DivergenceError) as caught:
        _run(paper_plant, paper_partition, paper_trajectory, iterations=5, options=options)
    error = caught.value
    assert (error.mode, error.iteration) == ("reset", 1)
    assert 0.0 < error.time < 1.0
    assert "input" in str(error) and f"t = {error.time:.4f} s" in str(error)
    assert error.result.iterations == 1
    assert len(error.result.trials) == 1
