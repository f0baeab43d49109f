"""The compiled sampled-data loop over one period (trial).

At each sample ``t_k = t0 + k T_s`` the controller measures ``x(t_k)``, computes σ (eq. 5/23), ``A``, the
bounds and the command ``u_k`` with the law's step kernel (:mod:`rlc.control.base`); the actuator clips it to
the torque limit and the applied ``u_k`` is held (zero-order hold) while a fixed-step RK4 with ``substeps``
steps integrates the plant to ``t_{k+1}``. At ``t_N = t0 + T_f`` the final state and σ are recorded and the
period is closed with the law's finish kernel. ``u_log`` records the applied (clipped) input.

The loop body is written once (:func:`_period_loop`) and specialised per (plant, partition, law) family with
:func:`rlc.kernels.specialise`: the families' compiled functions become globals of a named copy of the loop,
cached on disk by Numba and keyed by a hash of every source compiled into it.

Return status: 0 completed; 1 the state became non-finite or left ``|x_j| ≤ state_limit``; 2 the commanded
input became non-finite or left ``|u_j| ≤ input_limit``. The second return value is the sample index at which
it happened.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from rlc.control.base import SCRATCH_SIZE, sigma_into
from rlc.kernels import specialise

STATUS_OK, STATUS_STATE, STATUS_INPUT = 0, 1, 2


def _period_loop(
    x0, t0, sample_period, substeps, n_samples, n_learned, plant_params, partition_params, coefficients, reference,
    memory, controller_params, limit, limit_known, state_limit, input_limit, x_log, u_log, sigma_log,
):  # pragma: no cover - compiled
    """One period of the ZOH/RK4 loop. Shapes: x0 (nx,), reference (N+1, nx + n), memory (law's),
    limit (n,), x_log (N+1, nx), u_log (N, n), sigma_log (N+1, n)."""
    nx = x0.shape[0]
    n = u_log.shape[1]
    p = n_learned
    a = np.zeros((n, p))
    a_prev = np.zeros((n, p))
    scratch = np.zeros(SCRATCH_SIZE)
    u = np.zeros(n)
    sigma = np.zeros(n)
    x = x0.copy()
    k1 = np.zeros(nx)
    k2 = np.zeros(nx)
    k3 = np.zeros(nx)
    k4 = np.zeros(nx)
    stage = np.zeros(nx)
    h = sample_period / substeps
    has_prev = False
    for k in range(n_samples + 1):
        t = t0 + k * sample_period
        for i in range(nx):
            x_log[k, i] = x[i]
        sigma_into(x, reference[k], coefficients, sigma)
        for i in range(n):
            sigma_log[k, i] = sigma[i]
        if k == n_samples:
            break
        regressor(t, x, partition_params, a)
        l_g, rho_bb = bounds(t, x, reference[k], partition_params)
        control(k, t, x, reference[k], sigma, a, a_prev, has_prev, memory, l_g, rho_bb, controller_params, limit,
                limit_known, scratch, u)
        has_prev = True
        for i in range(n):
            if not (abs(u[i]) <= input_limit):
                return STATUS_INPUT, k
            if u[i] > limit[i]:
                u[i] = limit[i]
            elif u[i] < -limit[i]:
                u[i] = -limit[i]
            u_log[k, i] = u[i]
        for sub in range(substeps):
            ts = t + sub * h
            dynamics(ts, x, u, plant_params, k1)
            for i in range(nx):
                stage[i] = x[i] + 0.5 * h * k1[i]
            dynamics(ts + 0.5 * h, stage, u, plant_params, k2)
            for i in range(nx):
                stage[i] = x[i] + 0.5 * h * k2[i]
            dynamics(ts + 0.5 * h, stage, u, plant_params, k3)
            for i in range(nx):
                stage[i] = x[i] + h * k3[i]
            dynamics(ts + h, stage, u, plant_params, k4)
            for i in range(nx):
                x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
        for i in range(nx):
            if not (abs(x[i]) <= state_limit):
                x_log[k + 1, i] = x[i]
                return STATUS_STATE, k + 1
    finish(n_samples, sigma, x, reference[n_samples], a_prev, has_prev, memory, controller_params, limit_known,
           scratch)
    return STATUS_OK, n_samples


_SPECIALISED: dict[tuple[str, str, str], Callable[..., tuple[int, int]]] = {}


def period_loop(plant, partition, controller) -> Callable[..., tuple[int, int]]:
    """The compiled period loop for a plant, a partition and a law family (built once, cached on disk).

    Parameters
    ----------
    plant : rlc.plants.Plant
    partition : rlc.partitions.Partition
    controller : rlc.control.base.ControllerSpec

    Returns
    -------
    callable
        ``loop(x0, t0, sample_period, substeps, n_samples, n_learned, plant_params, partition_params, coefficients,
        reference, memory, controller_params, limit, limit_known, state_limit, input_limit, x_log, u_log,
        sigma_log) -> (status, sample)``.
    """
    key = (plant.name, partition.name, controller.name)
    if key not in _SPECIALISED:
        _SPECIALISED[key] = specialise(_period_loop, f"{plant.name}__{partition.name}__{controller.name}", {
            "dynamics": plant.kernel_dynamics,
            "regressor": partition.kernel_regressor,
            "bounds": partition.kernel_bounds,
            "control": controller.kernel_step,
            "finish": controller.kernel_finish,
        })
    return _SPECIALISED[key]
