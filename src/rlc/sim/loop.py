"""The compiled sampled-data loop over one period (trial): the signal chain of every sample.

At each sample ``t_k = t0 + k T_s``::

    plant x(t_k) → sensor y = measure(x, k) → σ (eq. 5/23), A, bounds → law: command u_k
                 → actuator: applied input → held (zero-order hold) while RK4 integrates the plant to t_{k+1}

The partition's ``A`` and bounds are computed only if the law needs them (compile-time flags, so a law that
needs neither pays for neither). At ``t_N = t0 + T_f`` the state is measured once more, σ recorded and the
period closed with the law's finish kernel. The logs hold the true state, the applied input and the
controller's σ (from the measurement).

The loop body is written once (:func:`_period_loop`) and specialised per (plant, partition, sensor, law,
actuator) family with :func:`rlc.kernels.specialise`: the families' compiled functions become globals of a
named copy of the loop, cached on disk by Numba and keyed by a hash of every source compiled into it.

Return status: 0 completed; 1 the state became non-finite or left ``|x_j| ≤ state_limit``; 2 the commanded
input became non-finite or left ``|u_j| ≤ input_limit``. The second return value is the sample index at which
it happened.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import numpy as np

from rlc.control.base import sigma_of
from rlc.kernels import specialise
from rlc.memo import by_value

STATUS_OK, STATUS_STATE, STATUS_INPUT = 0, 1, 2


class Timing(NamedTuple):
    """Sampling of one period: ``T_s`` (s), RK4 sub-steps per sample, samples per period N."""

    sample_period: float
    substeps: int
    n_samples: int


class Limits(NamedTuple):
    """Divergence bounds: ``|x_j|`` (state's units) and ``|u_j|`` (input's units) of the commanded input."""

    state: float
    input: float


class Logs(NamedTuple):
    """What one period records: true state (N+1, m n), applied input (N, n), the controller's σ (N+1, n)."""

    x: np.ndarray
    u: np.ndarray
    sigma: np.ndarray


class Part(NamedTuple):
    """Typed parameters and state of one element of the chain (sensor, law or actuator)."""

    params: tuple
    state: tuple


def _period_loop(x0, t0, timing, n_learned, reference, coefficients, plant_params, partition_params, sensor, law,
                 actuator, limits, logs):  # pragma: no cover - compiled
    """One period of the ZOH/RK4 loop. Shapes: x0 (m n,), reference (N+1, (m+1) n), logs as :class:`Logs`;
    ``n_learned`` is p, the width of ``A``. ``STATE_DIM`` (m n) and ``N_CHANNELS`` (n) are constants of the
    specialisation, so the loops over the state unroll."""
    nx = STATE_DIM  # noqa: F821 - bound by specialise
    n = N_CHANNELS  # noqa: F821
    n_samples = timing.n_samples
    x_log, u_log, sigma_log = logs.x, logs.u, logs.sigma
    sensor_params, sensor_state = sensor.params, sensor.state
    law_params, law_state = law.params, law.state
    actuator_params, actuator_state = actuator.params, actuator.state
    state_limit, input_limit = limits.state, limits.input
    sample_period = timing.sample_period
    substeps = timing.substeps
    a = np.zeros((n, n_learned))
    command = np.zeros(n)
    applied = np.zeros(n)
    sigma = np.zeros(n)
    y = np.zeros(nx)
    row = np.zeros(REFERENCE_LENGTH)  # noqa: F821
    x = x0.copy()
    k1 = np.zeros(nx)
    k2 = np.zeros(nx)
    k3 = np.zeros(nx)
    k4 = np.zeros(nx)
    stage = np.zeros(nx)
    h = sample_period / substeps
    l_g = 0.0
    rho_bb = 0.0
    for k in range(n_samples + 1):
        t = t0 + k * sample_period
        for i in range(nx):
            x_log[k, i] = x[i]
        for i in range(REFERENCE_LENGTH):  # noqa: F821
            row[i] = reference[k, i]
        measure(k, t, x, sensor_params, sensor_state, y)  # noqa: F821 - bound by specialise
        sigma_of(y, row, coefficients, sigma, N_CHANNELS, ORDER)  # noqa: F821
        for i in range(n):
            sigma_log[k, i] = sigma[i]
        if k == n_samples:
            break
        if NEEDS_REGRESSOR:  # noqa: F821
            regressor(t, y, partition_params, a)  # noqa: F821
        if NEEDS_BOUNDS:  # noqa: F821
            l_g, rho_bb = bounds(t, y, row, partition_params)  # noqa: F821
        control(k, t, y, row, sigma, a, l_g, rho_bb, law_params, law_state, command)  # noqa: F821
        for i in range(n):
            if not (abs(command[i]) <= input_limit):
                return STATUS_INPUT, k
        actuate(k, t, command, actuator_params, actuator_state, applied)  # noqa: F821
        for i in range(n):
            u_log[k, i] = applied[i]
        for sub in range(substeps):
            ts = t + sub * h
            dynamics(ts, x, applied, plant_params, k1)  # noqa: F821
            for i in range(nx):
                stage[i] = x[i] + 0.5 * h * k1[i]
            dynamics(ts + 0.5 * h, stage, applied, plant_params, k2)  # noqa: F821
            for i in range(nx):
                stage[i] = x[i] + 0.5 * h * k2[i]
            dynamics(ts + 0.5 * h, stage, applied, plant_params, k3)  # noqa: F821
            for i in range(nx):
                stage[i] = x[i] + h * k3[i]
            dynamics(ts + h, stage, applied, plant_params, k4)  # noqa: F821
            for i in range(nx):
                x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
        for i in range(nx):
            if not (abs(x[i]) <= state_limit):
                x_log[k + 1, i] = x[i]
                return STATUS_STATE, k + 1
    finish(n_samples, t0 + n_samples * sample_period, y, row, sigma, law_params, law_state)  # noqa: F821
    return STATUS_OK, n_samples


_SPECIALISED: dict[tuple, Callable[..., tuple[int, int]]] = {}


@by_value(maxsize=256)
def _family_of(controller) -> tuple[str, object]:
    """The law's kernel family and needs (once per law that is a value; a law that can change is asked every
    time)."""
    return controller.kernel_family(), controller.needs()


def period_loop(plant, partition, sensor, controller, actuator) -> Callable[..., tuple[int, int]]:
    """The compiled period loop for one (plant, partition, sensor, law, actuator) family (built once, cached).

    Parameters
    ----------
    plant : rlc.plants.Plant
    partition : rlc.partitions.Partition
    sensor : rlc.sensing.Sensor
    controller : rlc.control.base.ControllerSpec
    actuator : rlc.actuation.Actuator

    Returns
    -------
    callable
        ``loop(x0, t0, timing, n_learned, reference, coefficients, plant_params, partition_params, sensor, law,
        actuator, limits, logs) -> (status, sample)`` with ``sensor``, ``law``, ``actuator`` each a :class:`Part`.
    """
    law, needs = _family_of(controller)
    shape = f"{plant.order}x{partition.n_channels}x{partition.n_learned}"
    key = (plant.name, partition.name, sensor.name, law, actuator.name, needs.regressor, needs.bounds, shape)
    if key not in _SPECIALISED:
        flags = ("A" if needs.regressor else "") + ("B" if needs.bounds else "") or "none"
        label = "__".join([plant.name, partition.name, sensor.name, law, actuator.name, flags, shape])
        step, finish = controller.kernels(partition)
        _SPECIALISED[key] = specialise(_period_loop, label, {
            "dynamics": plant.kernel_dynamics,
            "regressor": partition.kernel_regressor,
            "bounds": partition.kernel_bounds,
            "measure": sensor.kernel(state_dim=plant.state_dim, n_channels=plant.n_channels),
            "control": step,
            "finish": finish,
            "actuate": actuator.kernel(n_channels=plant.n_channels),
        }, constants={"NEEDS_REGRESSOR": needs.regressor, "NEEDS_BOUNDS": needs.bounds, "STATE_DIM": plant.state_dim,
                      "N_CHANNELS": plant.n_channels, "ORDER": plant.order, "REFERENCE_LENGTH": (plant.order + 1) * plant.n_channels})
    return _SPECIALISED[key]
