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

import warnings
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from rlc.control.base import ControllerSpec, OnlineController
from rlc.control.rlc import RLCGains
from rlc.diagnostics import Truth
from rlc.errors import DivergenceError, InvalidParameterError, RLCError, SamplingError, ShapeError, SlowPathWarning
from rlc.partitions.base import Partition
from rlc.plants.base import Plant
from rlc.sim.loop import STATUS_INPUT, STATUS_OK, period_loop
from rlc.sim.reference import reference_period
from rlc.sim.results import RunResult, Trial
from rlc.trajectory import MODE_CATEGORY, Trajectory, check_channels, reference_samples, require_category
from rlc.validation import finite_array, finite_scalar, positive_scalar

ENGINES = ("compiled", "reference")


class RunInterrupted(RLCError, KeyboardInterrupt):
    """A run stopped by Ctrl-C; ``result`` holds the iterations completed before it."""

    def __init__(self, message: str, *, result: RunResult) -> None:
        super().__init__(message)
        self.result = result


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
        A run whose commanded ``|u_j|`` exceeds this (or becomes non-finite) is stopped as diverged, N·m.
    torque_limit : tuple of float, optional
        Actuator saturation per channel, N·m: the applied input is clipped to ``±torque_limit``. None: no limit.
    limit_known : bool
        Whether the control law knows the torque limit (learning laws then skip samples that saturate).
    """

    sample_period: float = 1e-3
    substeps: int = 2
    state_limit: float = 1e3
    input_limit: float = 1e6
    torque_limit: tuple[float, ...] | None = None
    limit_known: bool = False

    def __post_init__(self) -> None:
        period = finite_scalar("sample_period", self.sample_period)
        if period <= 0.0:
            raise SamplingError(f"sample_period must be > 0 s, got {period:g}")
        object.__setattr__(self, "sample_period", period)
        for name in ("state_limit", "input_limit"):
            object.__setattr__(self, name, positive_scalar(name, getattr(self, name)))
        if self.torque_limit is not None:
            limits = tuple(positive_scalar("torque_limit", value) for value in self.torque_limit)
            object.__setattr__(self, "torque_limit", limits)
        if isinstance(self.substeps, bool) or not isinstance(self.substeps, (int, np.integer)) or self.substeps < 1:
            raise SamplingError(f"substeps must be an integer >= 1, got {self.substeps!r}")

    def torque_limits(self, n_channels: int) -> np.ndarray:
        """The actuator limit as an array (n,), infinite where there is none."""
        if self.torque_limit is None:
            return np.full(n_channels, np.inf)
        if len(self.torque_limit) != n_channels:
            raise ShapeError(f"torque_limit needs {n_channels} entries, got {len(self.torque_limit)}")
        return np.array(self.torque_limit, dtype=float)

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


InitialError = np.ndarray | Callable[[int], np.ndarray] | None
"""An initial-state error: one array (m n,) for every trial, an array (iterations, m n), or a function of the
iteration index returning (m n,)."""


def _initial_error_source(value: InitialError, start: int, iterations: int, nx: int) -> Callable[[int], np.ndarray]:
    """Normalise an :data:`InitialError` to a function of the absolute iteration index."""
    if value is None:
        zero = np.zeros(nx)
        return lambda i: zero
    if callable(value):
        return lambda i: finite_array(f"initial_state_error of iteration {i}", value(i), shape=(nx,))
    errors = finite_array("initial_state_error", value)
    if errors.shape == (nx,):
        return lambda i: errors
    if errors.shape == (iterations, nx):
        return lambda i: errors[i - start]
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
    controller: ControllerSpec,
    mode: str,
    iterations: int,
    options: SimulationOptions | None = None,
    initial_state_error: InitialError = None,
    memory: np.ndarray | None = None,
    initial_state: np.ndarray | None = None,
    start_iteration: int = 0,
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
    controller : ControllerSpec
        The control law and its parameters (:class:`rlc.control.rlc.RLCGains` or a baseline).
    mode : {"reset", "align", "repetitive"}
    iterations : int
        Number of trials (periods) to run, >= 1.
    options : SimulationOptions, optional
    initial_state_error : ndarray or callable, optional
        Added to ``x̄_d(0)`` at the start of every trial in reset mode, and of the first trial otherwise:
        an array (m n,), an array (iterations, m n), or ``f(iteration) -> (m n,)`` (absolute iteration index).
    memory : ndarray, shape (N, p), optional
        Initial learning memory (continue learning); zeros by default.
    initial_state : ndarray, shape (m n,), optional
        State at the start of the first trial in align and repetitive modes (continue a run); default
        ``x̄_d(0)`` plus the initial-state error.
    start_iteration : int
        Index of the first iteration (continue a run): numbers the iterations, sets the clock of the
        repetitive mode and selects the non-repeatable disturbance of each iteration.
    truth : Truth, optional
        If given and the law is RLC, ``E``, ``dE`` and ``dE_bound`` (eqs. 13, 19) are recorded.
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
    RunInterrupted
        On Ctrl-C; ``error.result`` holds the completed iterations.
    """
    options = options if options is not None else SimulationOptions()
    if mode not in MODE_CATEGORY:
        raise InvalidParameterError(f"unknown mode {mode!r}; choose one of {sorted(MODE_CATEGORY)}")
    if engine not in ENGINES:
        raise InvalidParameterError(f"unknown engine {engine!r}; choose one of {ENGINES}")
    if engine == "compiled" and not (plant.compiled and getattr(partition, "compiled", True)):
        engine = "reference"
        plain = [*getattr(plant, "plain_functions", list)(), *getattr(partition, "plain_functions", list)()]
    else:
        plain = []
    if plain:
        warnings.warn(
            f"{', '.join(plain)} {'is' if len(plain) == 1 else 'are'} plain Python: this run uses the Python "
            f"reference loop, about 300 times slower than the compiled one. Decorate the system's functions with "
            f"@numba.njit (NumPy arrays in and out) to run in the compiled loop.",
            SlowPathWarning, stacklevel=2,
        )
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
    if isinstance(start_iteration, bool) or not isinstance(start_iteration, (int, np.integer)) or start_iteration < 0:
        raise InvalidParameterError(f"start_iteration must be an integer >= 0, got {start_iteration!r}")
    initial_error = _initial_error_source(initial_state_error, start_iteration, iterations, nx)
    if initial_state is not None:
        initial_state = finite_array("initial_state", initial_state, shape=(nx,))
    limits = options.torque_limits(n)
    online = OnlineController(controller, partition, n_samples=n_samples, sample_period=ts, memory=memory,
                              torque_limit=limits, limit_known=options.limit_known)

    sample_times = np.arange(n_samples + 1) * ts
    reference_fixed = reference_samples(trajectory, sample_times, plant.order)
    evaluate = truth is not None and isinstance(controller, RLCGains)
    gamma = truth.gamma(sample_times[:-1]) if evaluate else None
    loop = period_loop(plant, partition, controller) if engine == "compiled" else None
    partition_params = partition.kernel_params()
    coefficients = partition.surface.full_coefficients()
    controller_params = controller.kernel_params(sample_period=ts)

    result = RunResult(mode=mode, sample_period=ts)
    rows: dict[str, list] = {"iteration": [], "max_abs_e": [], "rms_sigma": [], "max_abs_u": [], "chattering": []}
    if evaluate:
        rows.update(E=[], dE=[], dE_bound=[])
    first = start_iteration
    state = initial_state if initial_state is not None else reference_fixed[0, :nx] + initial_error(first)
    x_log = np.zeros((n_samples + 1, nx))
    u_log = np.zeros((n_samples, n))
    sigma_log = np.zeros((n_samples + 1, n))
    completed_memory = online.memory.copy()

    def finished() -> RunResult:
        """The result of the iterations completed so far."""
        result.metrics = {key: np.array(value) for key, value in rows.items()}
        result.memory = completed_memory
        result.final_state = state
        return result

    try:
        for i in range(first, first + iterations):
            t0 = i * period if mode == "repetitive" else 0.0
            reference = reference_samples(trajectory, t0 + sample_times, plant.order) if mode == "repetitive" \
                else reference_fixed
            x0 = reference_fixed[0, :nx] + initial_error(i) if mode == "reset" else state
            x0 = np.ascontiguousarray(x0, dtype=float)
            memory_before = completed_memory
            if loop is not None:
                status, sample = loop(
                    x0, t0, ts, options.substeps, n_samples, p, plant.kernel_params(i), partition_params,
                    coefficients, reference, online.memory, controller_params, limits, options.limit_known,
                    options.state_limit, options.input_limit, x_log, u_log, sigma_log,
                )
                if status == STATUS_OK:
                    controller.after_period(online.memory, sample_period=ts)
            else:
                status, sample = reference_period(
                    plant, online, x0=x0, t0=t0, iteration=i, sample_period=ts, substeps=options.substeps,
                    reference=reference, state_limit=options.state_limit, input_limit=options.input_limit,
                    x_log=x_log, u_log=u_log, sigma_log=sigma_log,
                )
            if status != STATUS_OK:
                what = "input" if status == STATUS_INPUT else "state"
                limit = options.input_limit if status == STATUS_INPUT else options.state_limit
                time = sample * ts
                raise DivergenceError(
                    f"run diverged in mode {mode!r} at iteration {i}, t = {time:.4f} s into the period "
                    f"(absolute t = {t0 + time:.4f} s): the {what} became non-finite or exceeded {limit:g}; "
                    f"{i - first} completed iteration(s) kept",
                    mode=mode, iteration=i, time=time, result=finished(),
                )
            metrics = _iteration_metrics(i, reference, x_log, u_log, sigma_log, n, ts)
            if evaluate:
                metrics.update(_evaluation(truth, gamma, memory_before, online.memory, sigma_log, x_log, controller, ts))
            relative = i - first
            if keep_every and (relative == 0 or relative == iterations - 1 or relative % keep_every == 0):
                result.trials.append(
                    Trial(t0 + sample_times, x_log.copy(), reference[:, :nx].copy(), sigma_log.copy(), u_log.copy(),
                          memory_before)
                )
                result.kept.append(i)
            completed_memory = online.memory.copy()
            state = x_log[n_samples].copy()
            for key, value in metrics.items():
                rows[key].append(value)
            if on_iteration is not None:
                on_iteration(i, metrics)
    except KeyboardInterrupt:
        done = len(rows["iteration"])
        raise RunInterrupted(
            f"run interrupted in mode {mode!r} after {done} completed iteration(s); they are kept",
            result=finished(),
        ) from None
    return finished()


def _iteration_metrics(
    i: int, reference: np.ndarray, x_log: np.ndarray, u_log: np.ndarray, sigma_log: np.ndarray, n: int, ts: float
) -> dict[str, float | np.ndarray]:
    """max |e_j|, RMS σ, max |u| and the chattering index of one iteration (see :mod:`rlc.sim.results`)."""
    error = reference[:, :n] - x_log[:, :n]
    duration = u_log.shape[0] * ts
    return {
        "iteration": i,
        "max_abs_e": np.max(np.abs(error), axis=0),
        "rms_sigma": float(np.sqrt(np.mean(np.sum(sigma_log**2, axis=1)))),
        "max_abs_u": float(np.max(np.abs(u_log))),
        "chattering": float(np.sum(np.abs(np.diff(u_log, axis=0))) / duration),
    }


def _evaluation(
    truth: Truth, gamma: np.ndarray, memory_before: np.ndarray, memory_after: np.ndarray, sigma_log: np.ndarray,
    x_log: np.ndarray, gains: RLCGains, ts: float,
) -> dict[str, float]:
    """``E_i`` (eq. 13, rectangle rule), ``ΔE_i`` and the right-hand side of inequality (19)."""
    e_before = ts * float(np.sum((gamma - memory_before) ** 2))
    e_after = ts * float(np.sum((gamma - memory_after) ** 2))
    s0, s_end = sigma_log[0], sigma_log[-1]
    period = ts * (x_log.shape[0] - 1)
    bound = (
        -gains.beta_ff * s_end @ truth.inertia(x_log[-1], period) @ s_end
        + gains.beta_ff * s0 @ truth.inertia(x_log[0], 0.0) @ s0
        - 2.0 * gains.beta_ff * gains.beta_fb * ts * float(np.sum(sigma_log[:-1] ** 2))
    )
    return {"E": e_before, "dE": e_after - e_before, "dE_bound": float(bound)}
