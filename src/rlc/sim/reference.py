"""Plain-Python reference loop with the compiled loop's semantics (ZOH, RK4 sub-steps, memory update).

It advances the plant with :meth:`rlc.plants.base.Plant.advance` (RK4 of its NumPy dynamics, or an engine such
as MuJoCo) and drives :class:`rlc.control.base.OnlineController` one sample
at a time — the same path an external engine or a robot driver uses — so comparing it with the compiled loop
checks the loop itself (indexing, hold, integration, period closing), not just the law.
"""

from __future__ import annotations

import numpy as np

from rlc.control.base import OnlineController
from rlc.plants.base import Plant
from rlc.sim.loop import STATUS_INPUT, STATUS_OK, STATUS_STATE


def reference_period(
    plant: Plant,
    controller: OnlineController,
    *,
    x0: np.ndarray,
    t0: float,
    iteration: int,
    sample_period: float,
    substeps: int,
    reference: np.ndarray,
    state_limit: float,
    input_limit: float,
    x_log: np.ndarray,
    u_log: np.ndarray,
    sigma_log: np.ndarray,
) -> tuple[int, int]:
    """One period, same arguments and outputs as the compiled loop (see :mod:`rlc.sim.loop`)."""
    n_samples = controller.n_samples
    x = np.array(x0, dtype=float)
    controller.begin_period()
    for k in range(n_samples):
        t = t0 + k * sample_period
        x_log[k] = x
        sigma_log[k] = controller.sigma(x, reference[k])
        u = controller.step(t, x, reference[k])
        if not np.all(np.abs(u) <= input_limit):
            return STATUS_INPUT, k
        u = np.clip(u, -controller.torque_limit, controller.torque_limit)
        u_log[k] = u
        x = plant.advance(t, x, u, sample_period=sample_period, substeps=substeps, iteration=iteration)
        if not np.all(np.abs(x) <= state_limit):
            x_log[k + 1] = x
            return STATUS_STATE, k + 1
    x_log[n_samples] = x
    sigma_log[n_samples] = controller.sigma(x, reference[n_samples])
    controller.end_period(x, reference[n_samples])
    return STATUS_OK, n_samples
