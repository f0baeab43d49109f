"""Plain-Python reference loop with the compiled loop's semantics (the same signal chain, ZOH, RK4 sub-steps).

It advances the plant with :meth:`rlc.plants.base.Plant.advance` (RK4 of its NumPy dynamics, or an engine such
as MuJoCo), measures with the sensor's kernel, drives :class:`rlc.control.online.OnlineController` one sample at
a time — the same path an external engine or a robot driver uses — and applies the actuator's kernel, so
comparing it with the compiled loop checks the loop itself (indexing, hold, integration, period closing), not
just the law.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from rlc.actuation import Actuator
from rlc.kernels import FixedSignature
from rlc.plants.base import Plant
from rlc.sensing import Sensor
from rlc.sim.loop import STATUS_INPUT, STATUS_OK, STATUS_STATE, Logs, Part

if TYPE_CHECKING:  # the compiled engine, which imports this module too, never makes one
    from rlc.control.online import OnlineController


def reference_period(
    plant: Plant,
    controller: OnlineController,
    *,
    sensor_part: tuple[Sensor, Part],
    actuator_part: tuple[Actuator, Part],
    x0: np.ndarray,
    t0: float,
    iteration: int,
    options,
    reference: np.ndarray,
    logs: Logs,
) -> tuple[int, int]:
    """One period, same arguments and outputs as the compiled loop (see :mod:`rlc.sim.loop`).

    ``options`` is the run's :class:`rlc.sim.runner.SimulationOptions`.
    """
    sensor, sensed = sensor_part
    actuator, actuated = actuator_part
    measure = FixedSignature(sensor.kernel(state_dim=plant.state_dim, n_channels=plant.n_channels))
    actuate = FixedSignature(actuator.kernel(n_channels=plant.n_channels))
    n_samples = controller.n_samples
    ts = options.sample_period
    x = np.array(x0, dtype=float)
    y = np.zeros_like(x)
    applied = np.zeros(plant.n_channels)
    for k in range(n_samples):
        t = t0 + k * ts
        logs.x[k] = x
        measure(k, t, x, sensed.params, sensed.state, y)
        command = controller.step(t, y, reference[k], sample=k)
        if controller.fault is not None:
            return STATUS_INPUT, k
        logs.sigma[k] = controller.last_sigma
        if not np.all(np.abs(command) <= options.input_limit):
            return STATUS_INPUT, k
        actuate(k, t, command, actuated.params, actuated.state, applied)
        logs.u[k] = applied
        x = np.ascontiguousarray(plant.advance(t, x, applied.copy(), sample_period=ts, substeps=options.substeps,
                                               iteration=iteration), dtype=np.float64)
        if not np.all(np.abs(x) <= options.state_limit):
            logs.x[k + 1] = x
            return STATUS_STATE, k + 1
    t_end = t0 + n_samples * ts
    logs.x[n_samples] = x
    measure(n_samples, t_end, x, sensed.params, sensed.state, y)
    controller.close_period(y, reference[n_samples], t=t_end)
    logs.sigma[n_samples] = controller.last_sigma
    return STATUS_OK, n_samples
