"""Sensor and actuator models on the measurement and actuator ports: each property checked on its own."""

from __future__ import annotations

import numpy as np
import pytest

from rlc import Actuator, RLCGains, SineCubedTrajectory, TwoLinkArm, simulate
from rlc.errors import DivergenceError, InvalidParameterError, ShapeError
from rlc.sensing import EncoderSensor
from rlc.sim.keep import KEEP_NONE

RESOLUTION = 2 * np.pi / 2**19


def measure_sequence(sensor, states, *, iteration=0, continuing=False, ts=1e-3):
    """Measurements of a sequence of true states (K, 4) through ``sensor``, as the loop calls it."""
    kernel = sensor.kernel(state_dim=4, n_channels=2)
    params = sensor.kernel_params(state_dim=4, n_channels=2, sample_period=ts)
    state = sensor.init_state(state_dim=4, n_channels=2, n_samples=len(states) - 1)
    sensor.begin_period(state, x0=states[0], iteration=iteration, continuing=continuing)
    out = []
    for k, x in enumerate(states):
        y = np.zeros(4)
        kernel(k, k * ts, np.ascontiguousarray(x), params, state, y)
        out.append(y)
    return np.array(out)


def test_encoder_quantizes_the_position_to_its_resolution(rng):
    states = np.column_stack([rng.uniform(-3, 3, (50, 2)), rng.normal(size=(50, 2))])
    y = measure_sequence(EncoderSensor(resolution=RESOLUTION), states)
    np.testing.assert_allclose(y[:, :2] / RESOLUTION, np.round(y[:, :2] / RESOLUTION), atol=1e-6)
    assert np.all(np.abs(y[:, :2] - states[:, :2]) <= RESOLUTION / 2 + 1e-15)
    np.testing.assert_array_equal(y[:, 2:], states[:, 2:])  # velocity measured exactly


def test_measurement_delay_shifts_by_whole_samples(rng):
    states = np.cumsum(rng.normal(size=(30, 4)), axis=0)
    y = measure_sequence(EncoderSensor(delay_samples=3), states)
    np.testing.assert_array_equal(y[3:], states[:-3])
    np.testing.assert_array_equal(y[:3], np.broadcast_to(states[0], (3, 4)))  # from rest: the first measurement


def test_velocity_from_the_filtered_difference_of_the_position():
    t = np.arange(2001) * 1e-3
    q = np.column_stack([np.sin(2 * np.pi * t), 0.5 * np.cos(2 * np.pi * t)])
    v = np.column_stack([2 * np.pi * np.cos(2 * np.pi * t), -np.pi * np.sin(2 * np.pi * t)])
    states = np.hstack([q, v])
    sensor = EncoderSensor(velocity="difference", velocity_cutoff_hz=100.0)
    y = measure_sequence(sensor, states)
    alpha = 1.0 - np.exp(-2 * np.pi * 100.0 * 1e-3)
    expected = np.zeros_like(v)
    expected[0] = v[0]
    for k in range(1, len(t)):  # the documented recursion, independently
        expected[k] = expected[k - 1] + alpha * ((q[k] - q[k - 1]) / 1e-3 - expected[k - 1])
    np.testing.assert_allclose(y[:, 2:], expected, rtol=1e-12, atol=1e-12)
    # a 1 Hz motion through a 100 Hz filter: the estimate lags by about 1/(2π·100) + T_s/2 s, small
    assert np.abs(y[500:, 2:] - v[500:]).max() < 0.02 * np.abs(v).max()


def test_noise_is_seeded_fresh_each_period_and_of_the_given_size():
    states = np.zeros((4001, 4))
    sensor = EncoderSensor(position_noise=1e-5, velocity_noise=(1e-3, 2e-3), seed=7)
    first = measure_sequence(sensor, states, iteration=0)
    again = measure_sequence(sensor, states, iteration=0)
    other = measure_sequence(sensor, states, iteration=1)
    np.testing.assert_array_equal(first, again)
    assert not np.allclose(first, other)
    np.testing.assert_allclose(first.std(axis=0), [1e-5, 1e-5, 1e-3, 2e-3], rtol=0.06)


def test_a_continuing_period_does_not_measure_its_first_instant_twice():
    states = np.cumsum(np.ones((5, 4)), axis=0)
    sensor = EncoderSensor(delay_samples=1)
    kernel = sensor.kernel(state_dim=4, n_channels=2)
    params = sensor.kernel_params(state_dim=4, n_channels=2, sample_period=1e-3)
    state = sensor.init_state(state_dim=4, n_channels=2, n_samples=4)
    sensor.begin_period(state, x0=states[0], iteration=0, continuing=False)
    y = np.zeros(4)
    for k, x in enumerate(states):
        kernel(k, 0.0, x, params, state, y)
    last = y.copy()
    sensor.begin_period(state, x0=states[-1], iteration=1, continuing=True)
    kernel(0, 0.0, states[-1], params, state, y)  # t = T_f again, as sample 0 of the next period
    np.testing.assert_array_equal(y, last)


def actuate_sequence(actuator, commands, ts=1e-3):
    kernel = actuator.kernel(n_channels=commands.shape[1])
    params = actuator.kernel_params(n_channels=commands.shape[1], sample_period=ts)
    state = actuator.init_state(n_channels=commands.shape[1])
    actuator.begin_period(state, continuing=False)
    out = []
    for k, u in enumerate(commands):
        applied = np.zeros(commands.shape[1])
        kernel(k, k * ts, np.ascontiguousarray(u), params, state, applied)
        out.append(applied)
    return np.array(out)


def test_command_delay_rate_limit_saturation_and_lag(rng):
    commands = rng.normal(scale=10.0, size=(200, 2))
    delayed = actuate_sequence(Actuator(delay_samples=2), commands)
    np.testing.assert_array_equal(delayed[2:], commands[:-2])
    np.testing.assert_array_equal(delayed[:2], 0.0)
    limited = actuate_sequence(Actuator(rate_limit=(1000.0, 500.0)), commands)
    steps = np.abs(np.diff(np.vstack([np.zeros(2), limited]), axis=0))
    assert np.all(steps <= np.array([1.0, 0.5]) + 1e-12)
    assert np.any(np.isclose(steps[:, 0], 1.0))
    clipped = actuate_sequence(Actuator(torque_limit=4.0), commands)
    np.testing.assert_array_equal(clipped, np.clip(commands, -4.0, 4.0))
    step = np.ones((100, 1))
    lagged = actuate_sequence(Actuator(lag_s=0.01), step)
    k = np.arange(1, 101)
    np.testing.assert_allclose(lagged[:, 0], 1.0 - np.exp(-k * 1e-3 / 0.01), rtol=1e-12)


def test_bad_sensor_and_actuator_settings_are_refused():
    with pytest.raises(InvalidParameterError, match="velocity"):
        EncoderSensor(velocity="estimated")
    with pytest.raises(InvalidParameterError, match="Nyquist"):
        EncoderSensor(velocity="difference", velocity_cutoff_hz=600.0).kernel_params(
            state_dim=4, n_channels=2, sample_period=1e-3)
    with pytest.raises(InvalidParameterError, match="delay_samples"):
        Actuator(delay_samples=-1)
    with pytest.raises(InvalidParameterError, match="rate_limit"):
        Actuator(rate_limit=0.0)
    with pytest.raises(ShapeError, match="resolution needs 1 or 2"):
        EncoderSensor(resolution=(1e-5, 1e-5, 1e-5)).kernel_params(state_dim=4, n_channels=2, sample_period=1e-3)


CHAIN = dict(sensor=EncoderSensor(resolution=RESOLUTION, position_noise=1e-5, velocity="difference",
                                  velocity_cutoff_hz=200.0, seed=3),
             actuator=Actuator(delay_samples=1, rate_limit=1000.0))


@pytest.mark.parametrize("mode", ["reset", "repetitive"])
def test_compiled_loop_equals_reference_loop_with_the_whole_chain(paper_partition, mode):
    plant = TwoLinkArm()
    trajectory = SineCubedTrajectory.paper(periodic_extension=mode == "repetitive")
    kwargs = dict(controller=RLCGains(q_filter_hz=20.0), mode=mode, iterations=2, **CHAIN)
    compiled = simulate(plant, paper_partition, trajectory, **kwargs)
    reference = simulate(plant, paper_partition, trajectory, engine="reference", **kwargs)
    for fast, slow in zip(compiled.trials, reference.trials, strict=True):
        np.testing.assert_allclose(fast.x, slow.x, rtol=0, atol=1e-12)
        np.testing.assert_allclose(fast.u, slow.u, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(fast.sigma, slow.sigma, rtol=0, atol=1e-9)
    np.testing.assert_allclose(compiled.memory, reference.memory, rtol=1e-9, atol=1e-9)


def test_the_learning_lead_must_know_the_command_delay(paper_plant, paper_partition, paper_trajectory):
    """One sample of command delay: with the lead 1 + 1 the default law converges; not knowing it (lead 1), the
    learning pairs each command with a σ it did not yet affect and diverges (measured: iteration 25)."""
    known = simulate(paper_plant, paper_partition, paper_trajectory, controller=RLCGains(), mode="reset",
                     iterations=40, keep=KEEP_NONE, actuator=Actuator(delay_samples=1)).max_abs_e.max(axis=1)
    assert known[-1] < 1e-3 and known[-1] < 0.01 * known[0]
    with pytest.raises(DivergenceError) as caught:
        simulate(paper_plant, paper_partition, paper_trajectory, controller=RLCGains(), mode="reset", iterations=40,
                 keep=KEEP_NONE, actuator=Actuator(delay_samples=1, delay_known=False))
    assert 10 <= caught.value.iteration < 40
