"""Run the RLC law in the paper's three modes (Theorems 1–3, 4–6).

All modes share one learning memory indexed by the sample within the period; they differ only in what happens
to the plant state at a period boundary:

* ``"reset"`` — iterative with resetting (Theorem 1): every trial starts at ``x̄_d(0)`` plus an optional
  initial-state error (imperfect resetting);
* ``"align"`` — iterative with alignment (Theorem 2): trial ``i + 1`` starts where trial ``i`` ended,
  ``x̄_{i+1}(0) = x̄_i(T_f)``, and the task clock restarts at 0; needs a category II trajectory;
* ``"repetitive"`` — one continuous run (Theorem 3, eq. 20): the clock runs on over the periods, the desired
  trajectory and the plant see absolute time; needs a category III trajectory.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from rlc.control.rlc import RLCController, RLCGains
from rlc.diagnostics import Truth
from rlc.errors import DivergenceError, InvalidParameterError, SamplingError, ShapeError
from rlc.partitions.base import Partition
from rlc.plants.base import Plant
from rlc.sim.loop import STATUS_INPUT, STATUS_OK, period_loop
from rlc.sim.reference import reference_period
from rlc.sim.results import RunResult, Trial
from rlc.trajectory import MODE_CATEGORY, Trajectory, check_channels, require_category
from rlc.validation import finite_array, finite_scalar, positive_scalar

ENGINES = ("compiled", "reference")


@dataclass(frozen=True)
class SimulationOptions:
    """Sampled-data settings.

    Attributes
    ----------
    sample_period : float
        Controller sampling period ``T_s``, s (paper: 1 ms). ``T_f / T_s`` must be an integer.
    substeps : int
        RK4 steps per sample (step ``T_s / substeps``).
    state_limit : float
        A run whose ``|x_j|`` exceeds this (or becomes non-finite) is stopped as diverged.
    input_limit : float
        A run whose ``|u_j|`` exceeds this (or becomes non-finite) is stopped as diverged, N·m.
    """

    sample_period: float = 1e-3
    substeps: int = 2
    state_limit: float = 1e3
    input_limit: float = 1e6

    def __post_init__(self) -> None:
        period = finite_scalar("sample_period", self.sample_period)
        if period <= 0.0:
            raise SamplingError(f"sample_period must be > 0 s, got {period:g}")
        object.__setattr__(self, "sample_period", period)
        for name in ("state_limit", "input_limit"):
            object.__setattr__(self, name, positive_scalar(name, getattr(self, name)))
        if isinstance(self.substeps, bool) or not isinstance(self.substeps, (int, np.integer)) or self.substeps < 1:
            raise SamplingError(f"substeps must be an integer >= 1, got {self.substeps!r}")

    def samples_per_period(self, period: float) -> int:
        """``N = T_f / T_s``; raises :class:`SamplingError` unless it is a whole number."""
        ratio = period / self.sample_period
        n = int(round(ratio))
        if n < 1 or abs(ratio - n) > 1e-9 * max(1.0, ratio):
            raise SamplingError(
                f"the period T_f = {period:g} s must be a whole multiple of the sampling period "
                f"T_s = {self.sample_period:g} s (T_f / T_s = {ratio:.6g})"
            )
        return n


def _initial_errors(value: np.ndarray | None, iterations: int, nx: int) -> np.ndarray:
    if value is None:
        return np.zeros((iterations, nx))
    errors = finite_array("initial_state_error", value)
    if errors.shape == (nx,):
        return np.broadcast_to(errors, (iterations, nx))
    if errors.shape == (iterations, nx):
        return errors
    raise ShapeError(f"initial_state_error must have shape ({nx},) or ({iterations}, {nx}), got {errors.shape}")


def _check_compatible(plant: Plant, partition: Partition, trajectory: Trajectory) -> None:
    if partition.n_channels != plant.n_channels:
        raise ShapeError(f"partition has {partition.n_channels} channels, the plant has {plant.n_channels}")
    if partition.order != plant.order:
        raise ShapeError(f"the sliding surface is of order {partition.order}, the plant of order {plant.order}")
    check_channels(trajectory, plant.n_channels)


def simulate(
    plant: Plant,
    partition: Partition,
    trajectory: Trajectory,
    *,
    gains: RLCGains,
    mode: str,
    iterations: int,
    options: SimulationOptions | None = None,
    initial_state_error: np.ndarray | None = None,
    memory: np.ndarray | None = None,
    truth: Truth | None = None,
    engine: str = "compiled",
    keep_every: int = 1,
    on_iteration: Callable[[int, dict[str, float | np.ndarray]], None] | None = None,
) -> RunResult:
    """Run ``iterations`` trials (or periods) of RLC on ``plant``.

    Parameters
    ----------
    plant : Plant
        The truth that is integrated.
    partition : Partition
        What the controller knows.
    trajectory : Trajectory
        Desired trajectory; its ``duration`` is the period ``T_f``. Its category must fit ``mode``.
    gains : RLCGains
    mode : {"reset", "align", "repetitive"}
    iterations : int
        Number of trials (periods), >= 1.
    options : SimulationOptions, optional
    initial_state_error : ndarray, shape (m n,) or (iterations, m n), optional
        Added to ``x̄_d(0)`` at the start of every trial in reset mode, and of the first trial otherwise.
    memory : ndarray, shape (N, p), optional
        Initial learning memory (continue learning); zeros by default.
    truth : Truth, optional
        If given, ``E``, ``dE`` and ``dE_bound`` (eqs. 13, 19) are recorded.
    engine : {"compiled", "reference"}
        The compiled loop or the plain-Python reference loop.
    keep_every : int
        Keep the sampled signals of every ``keep_every``-th iteration (and always the first and the last);
        0 keeps none.
    on_iteration : callable, optional
        Called after each iteration as ``on_iteration(i, metrics_of_iteration_i)``.

    Returns
    -------
    RunResult

    Raises
    ------
    DivergenceError
        If the state or input leaves its limit; ``error.result`` holds the completed iterations.
    """
    options = options if options is not None else SimulationOptions()
    if mode not in MODE_CATEGORY:
        raise InvalidParameterError(f"unknown mode {mode!r}; choose one of {sorted(MODE_CATEGORY)}")
    if engine not in ENGINES:
        raise InvalidParameterError(f"unknown engine {engine!r}; choose one of {ENGINES}")
    if isinstance(iterations, bool) or not isinstance(iterations, (int, np.integer)) or iterations < 1:
        raise InvalidParameterError(f"iterations must be an integer >= 1, got {iterations!r}")
    if keep_every < 0:
        raise InvalidParameterError(f"keep_every must be >= 0, got {keep_every}")
    _check_compatible(plant, partition, trajectory)
    require_category(trajectory, mode=mode, order=plant.order)
    period = trajectory.duration
    n_samples = options.samples_per_period(period)
    ts = options.sample_period
    nx, n, p = plant.state_dim, plant.n_channels, partition.n_learned
    errors = _initial_errors(initial_state_error, iterations, nx)
    controller = RLCController(partition, gains, n_samples=n_samples, memory=memory)

    sample_times = np.arange(n_samples + 1) * ts
    desired_fixed = np.ascontiguousarray(trajectory.state(sample_times, plant.order))
    gamma = truth.gamma(sample_times[:-1]) if truth is not None else None
    loop = period_loop(plant, partition) if engine == "compiled" else None
    plant_params = plant.kernel_params()
    partition_params = partition.kernel_params()
    coefficients = partition.surface.full_coefficients()
    gain_params = gains.kernel_params()

    result = RunResult(mode=mode, sample_period=ts)
    rows: dict[str, list] = {"max_abs_e": [], "rms_sigma": [], "max_abs_u": []}
    if truth is not None:
        rows.update(E=[], dE=[], dE_bound=[])
    state = desired_fixed[0] + errors[0]
    x_log = np.zeros((n_samples + 1, nx))
    u_log = np.zeros((n_samples, n))
    sigma_log = np.zeros((n_samples + 1, n))

    for i in range(iterations):
        t0 = i * period if mode == "repetitive" else 0.0
        if mode == "repetitive":
            x_desired = np.ascontiguousarray(trajectory.state(t0 + sample_times, plant.order))
        else:
            x_desired = desired_fixed
        if mode == "reset":
            state = desired_fixed[0] + errors[i]
        x0 = np.ascontiguousarray(state, dtype=float)
        memory_before = controller.memory.copy()
        if loop is not None:
            status, sample = loop(
                x0, t0, ts, options.substeps, plant_params, partition_params, coefficients, x_desired,
                controller.memory, gain_params, options.state_limit, options.input_limit, x_log, u_log, sigma_log,
            )
        else:
            status, sample = reference_period(
                plant, controller, x0=x0, t0=t0, sample_period=ts, substeps=options.substeps, x_desired=x_desired,
                state_limit=options.state_limit, input_limit=options.input_limit,
                x_log=x_log, u_log=u_log, sigma_log=sigma_log,
            )
        if status != STATUS_OK:
            result.metrics = {key: np.array(value) for key, value in rows.items()}
            result.memory = memory_before
            what = "input" if status == STATUS_INPUT else "state"
            limit = options.input_limit if status == STATUS_INPUT else options.state_limit
            time = sample * ts
            raise DivergenceError(
                f"run diverged in mode {mode!r} at iteration {i}, t = {time:.4f} s into the period "
                f"(absolute t = {t0 + time:.4f} s): the {what} became non-finite or exceeded {limit:g}; "
                f"{i} completed iteration(s) kept",
                mode=mode, iteration=i, time=time, result=result,
            )
        state = x_log[n_samples].copy()
        error = x_desired[:, :n] - x_log[:, :n]
        metrics: dict[str, float | np.ndarray] = {
            "max_abs_e": np.max(np.abs(error), axis=0),
            "rms_sigma": float(np.sqrt(np.mean(np.sum(sigma_log**2, axis=1)))),
            "max_abs_u": float(np.max(np.abs(u_log))),
        }
        if truth is not None:
            e_before = ts * float(np.sum((gamma - memory_before) ** 2))
            e_after = ts * float(np.sum((gamma - controller.memory) ** 2))
            s0, s_end = sigma_log[0], sigma_log[n_samples]
            bound = (
                -gains.beta_ff * s_end @ truth.inertia(x_log[n_samples]) @ s_end
                + gains.beta_ff * s0 @ truth.inertia(x_log[0]) @ s0
                - 2.0 * gains.beta_ff * gains.beta_fb * ts * float(np.sum(sigma_log[:-1] ** 2))
            )
            metrics.update(E=e_before, dE=e_after - e_before, dE_bound=float(bound))
        for key, value in metrics.items():
            rows[key].append(value)
        last = i == iterations - 1
        if keep_every and (i == 0 or last or i % keep_every == 0):
            result.trials.append(
                Trial(t0 + sample_times, x_log.copy(), x_desired.copy(), sigma_log.copy(), u_log.copy(), memory_before)
            )
            result.kept.append(i)
        if on_iteration is not None:
            on_iteration(i, metrics)
    result.metrics = {key: np.array(value) for key, value in rows.items()}
    result.memory = controller.memory.copy()
    result.final_state = state
    return result
