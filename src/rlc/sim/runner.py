"""Run a control law on a plant in one of the paper's modes: mode × engine × keep policy.

:func:`simulate` runs ``iterations`` trials (periods) of a law through the signal chain
``plant → sensor → law → actuator`` with the mode deciding where each trial starts and which clock it sees
(:mod:`rlc.sim.modes`), the engine the loop (compiled, or the plain-Python reference loop that drives
:class:`rlc.control.online.OnlineController` as a robot driver would), and the keep policy which iterations keep
their sampled signals (:mod:`rlc.sim.keep`). The runner knows no law: a law evaluates itself with the truth.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from rlc.actuation import Actuator
from rlc.control.base import ControllerSpec
from rlc.control.prepared import prepare_law
from rlc.errors import DivergenceError, InvalidParameterError, RLCError, SamplingError, ShapeError, SlowPathWarning
from rlc.jit import nb
from rlc.memo import by_value
from rlc.partitions.base import Partition
from rlc.plants.base import Plant
from rlc.sensing import PerfectSensor, Sensor
from rlc.sim.keep import KEEP_ALL, KeepPolicy
from rlc.sim.loop import STATUS_INPUT, STATUS_OK, Limits, Logs, Part, Timing, period_loop
from rlc.sim.modes import Mode, as_mode
from rlc.sim.reference import reference_period
from rlc.sim.results import RunResult, Trial
from rlc.trajectory import Trajectory, check_channels, reference_samples, require_category
from rlc.truth import Truth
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
        A run whose commanded ``|u_j|`` exceeds this (or becomes non-finite) is stopped as diverged, in the
        input's unit.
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


@dataclass(frozen=True)
class RunStart:
    """Where a run continues from (an earlier run's end).

    Attributes
    ----------
    memory : ndarray, optional
        The law's memory (its :meth:`~rlc.control.base.ControllerSpec.memory_shape`); the law's initial memory
        if None.
    state : ndarray, shape (m n,), optional
        Plant state at the start of the first trial in align and repetitive modes; ``x̄_d(0)`` plus the
        mode's initial error if None.
    iteration : int
        Index of the first iteration: numbers the iterations, sets the clock of the repetitive mode and
        selects the non-repeatable effects of each iteration.
    """

    memory: np.ndarray | None = None
    state: np.ndarray | None = None
    iteration: int = 0


@by_value(maxsize=32)
def _period_reference(trajectory: Trajectory, n_samples: int, sample_period: float, order: int) -> np.ndarray:
    """One period's reference samples ``[x̄_d, x_d^{(m)}]`` (N+1, (m+1) n), computed and checked finite once per
    (trajectory, sampling) for trajectories that are values (NonFiniteError naming the reference otherwise)."""
    return finite_array("reference", reference_samples(trajectory, np.arange(n_samples + 1) * sample_period, order))


def _engine(engine: str, plant: Plant, partition: Partition) -> str:
    """The engine to use: the reference loop when a plant or partition function is plain Python (with a warning)."""
    if engine not in ENGINES:
        raise InvalidParameterError(f"unknown engine {engine!r}; choose one of {ENGINES}")
    if engine == "reference" or (plant.compiled and getattr(partition, "compiled", True)):
        return engine
    plain = [*getattr(plant, "plain_functions", list)(), *getattr(partition, "plain_functions", list)()]
    if plain:
        warnings.warn(
            f"{', '.join(plain)} {'is' if len(plain) == 1 else 'are'} plain Python: this run uses the Python "
            f"reference loop, about 300 times slower than the compiled one. Decorate the system's functions with "
            f"@numba.njit (NumPy arrays in and out) to run in the compiled loop.",
            SlowPathWarning, stacklevel=3,
        )
    return "reference"


def _check_compatible(plant: Plant, partition: Partition, trajectory: Trajectory) -> None:
    if partition.n_channels != plant.n_channels:
        raise ShapeError(f"partition has {partition.n_channels} channels, the plant has {plant.n_channels}")
    if partition.order != plant.order:
        raise ShapeError(f"the sliding surface is of order {partition.order}, the plant of order {plant.order}")
    check_channels(trajectory, plant.n_channels)


def _count(name: str, value: object, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < minimum:
        raise InvalidParameterError(f"{name} must be an integer >= {minimum}, got {value!r}")
    return int(value)


def simulate(
    plant: Plant,
    partition: Partition,
    trajectory: Trajectory,
    *,
    controller: ControllerSpec,
    mode: str | Mode,
    iterations: int,
    options: SimulationOptions | None = None,
    sensor: Sensor | None = None,
    actuator: Actuator | None = None,
    start: RunStart | None = None,
    truth: Truth | None = None,
    engine: str = "compiled",
    keep: KeepPolicy = KEEP_ALL,
    on_iteration: Callable[[int, dict[str, float | np.ndarray]], None] | None = None,
) -> RunResult:
    """Run ``iterations`` trials (or periods) of a control law on ``plant``.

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
    mode : {"reset", "align", "repetitive"} or Mode
        Where trials start and which clock they see; a :class:`rlc.sim.modes.Mode` carries an initial-state
        error (``Reset(initial_error=...)``).
    iterations : int
        Number of trials (periods) to run, >= 1.
    options : SimulationOptions, optional
        Sampling, integration and divergence bounds.
    sensor : Sensor, optional
        The measurement port (:mod:`rlc.sensing`); the exact state by default.
    actuator : Actuator, optional
        Saturation and what the law knows of it (:mod:`rlc.actuation`); none by default.
    start : RunStart, optional
        Continue an earlier run: its memory, state and next iteration index.
    truth : Truth, optional
        If given, the law evaluates itself per iteration (RLC: ``E``, ``dE``, ``dE_bound`` of eqs. 13, 19).
    engine : {"compiled", "reference"}
        The compiled loop or the plain-Python reference loop.
    keep : KeepPolicy
        Which iterations keep their sampled signals (every one by default), judged by their number in the whole
        history: a run resumed at ``start.first`` keeps what one run of all ``start.first + iterations`` would
        from then on, so repeated short resumes do not keep every iteration they add.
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
    sensor = sensor if sensor is not None else PerfectSensor()
    actuator = actuator if actuator is not None else Actuator()
    start = start if start is not None else RunStart()
    mode = as_mode(mode)
    engine = _engine(engine, plant, partition)
    iterations = _count("iterations", iterations, 1)
    first = _count("start iteration", start.iteration, 0)
    _check_compatible(plant, partition, trajectory)
    require_category(trajectory, mode=mode.name, order=plant.order)
    period = trajectory.duration
    n_samples = options.samples_per_period(period)
    ts = options.sample_period
    nx, n, p = plant.state_dim, plant.n_channels, partition.n_learned
    errors = mode.errors(nx)
    previous_end = None if start.state is None else finite_array("initial state", start.state, shape=(nx,))
    reference = _period_reference(trajectory, n_samples, ts, plant.order)
    known_delay = actuator.known_delay() + sensor.known_delay()
    periodic = mode.name == "repetitive"
    if engine == "compiled":  # the law alone: the loop runs its kernels
        online = None
        law = prepare_law(controller, partition, n_samples=n_samples, sample_period=ts, memory=start.memory,
                          known_limit=actuator.known_limit(n), known_delay=known_delay, reference=reference)
        loop = period_loop(plant, partition, sensor, controller, actuator)
    else:  # the reference loop steps the law through the online controller, as a robot driver does
        from rlc.control.online import OnlineController  # the reference engine's alone (12 ms of imports)

        law = online = OnlineController(controller, partition, n_samples=n_samples, sample_period=ts,
                                        memory=start.memory, torque_limit=actuator.limits(n),
                                        limit_known=actuator.limit_known, known_delay=known_delay,
                                        reference=reference, periodic=periodic)
        loop = None
    sample_times = np.arange(n_samples + 1) * ts
    evaluate = controller.evaluator(truth, sample_times=sample_times, context=law.context) if truth else None
    timing = Timing(ts, options.substeps, n_samples)
    limits = Limits(options.state_limit, options.input_limit)
    partition_params = partition.kernel_params()
    coefficients = partition.surface.full_coefficients()
    sensor_part = Part(sensor.kernel_params(state_dim=nx, n_channels=n, sample_period=ts),
                       sensor.init_state(state_dim=nx, n_channels=n, n_samples=n_samples))
    actuator_part = Part(actuator.kernel_params(n_channels=n, sample_period=ts), actuator.init_state(n_channels=n))
    law_part = Part(law.params, law.state)

    def new_logs() -> Logs:
        return Logs(np.zeros((n_samples + 1, nx)), np.zeros((n_samples, n)), np.zeros((n_samples + 1, n)))

    logs = new_logs()

    result = RunResult(mode=mode.name, sample_period=ts, reference=reference)
    rows: list[dict[str, float | np.ndarray]] = []
    completed_memory = law.memory.copy()
    state = previous_end
    first_start = mode.start(first, desired=reference[0, :nx], previous_end=state, errors=errors)
    # (memory, end state) after each count of completed iterations that a Ctrl-C may still need: an iteration
    # counts once its metrics row is appended, so a Ctrl-C between its bookkeeping steps never pairs the metrics
    # of i iterations with the memory of i + 1 (a resume would then learn an iteration twice)
    snapshots = {0: (completed_memory, state)}

    def finished() -> RunResult:
        """The result of the iterations completed so far (those with a metrics row)."""
        done = len(rows)
        memory, end = snapshots[done]
        trials = [(index, trial) for index, trial in zip(result.kept, result.trials) if index < first + done]
        result.kept, result.trials = [index for index, _ in trials], [trial for _, trial in trials]
        result.metrics = _columns(rows)
        result.memory = memory
        result.final_state = first_start if end is None else end
        return result

    try:
        for i in range(first, first + iterations):
            t0 = mode.clock(i, period)
            x0 = np.ascontiguousarray(mode.start(i, desired=reference[0, :nx], previous_end=state, errors=errors))
            continuing = mode.continuing and state is not None
            law.begin_period(continuing=continuing)
            sensor.begin_period(sensor_part.state, x0=x0, iteration=i, continuing=continuing)
            actuator.begin_period(actuator_part.state, continuing=continuing)
            memory_before = completed_memory
            if loop is not None:
                status, sample = loop(x0, t0, timing, p, reference, coefficients, plant.kernel_params(i),
                                      partition_params, sensor_part, law_part, actuator_part, limits, logs)
                if status == STATUS_OK:
                    controller.after_period(law.state, context=law.context, periodic=periodic)
            else:
                status, sample = reference_period(plant, online, sensor_part=(sensor, sensor_part),
                                                  actuator_part=(actuator, actuator_part), x0=x0, t0=t0,
                                                  iteration=i, options=options, reference=reference, logs=logs)
            if status != STATUS_OK:
                what = "input" if status == STATUS_INPUT else "state"
                bound = options.input_limit if status == STATUS_INPUT else options.state_limit
                time = sample * ts
                raise DivergenceError(
                    f"run diverged in mode {mode.name!r} at iteration {i}, t = {time:.4f} s into the period "
                    f"(absolute t = {t0 + time:.4f} s): the {what} became non-finite or exceeded {bound:g}; "
                    f"{i - first} completed iteration(s) kept",
                    mode=mode.name, iteration=i, time=time, result=finished(),
                )
            metrics = _iteration_metrics(i, reference, logs, law.memory, ts)
            if evaluate is not None:
                metrics.update(evaluate(memory_before, law.memory, logs.x, logs.sigma))
            completed_memory = law.memory.copy()
            state = logs.x[n_samples].copy()
            snapshots[len(rows) + 1] = (completed_memory, state)
            if keep.keeps(i, first + iterations):  # of the whole history: a resumed run keeps as one run would
                # (the trial takes the logs; the next period writes new ones)
                result.trials.append(Trial(t0 + sample_times, logs.x, logs.sigma, logs.u, memory_before, reference))
                result.kept.append(i)
                logs = new_logs() if i + 1 < first + iterations else None
            rows.append(metrics)
            snapshots.pop(len(rows) - 1, None)
            if on_iteration is not None:
                on_iteration(i, metrics)
    except KeyboardInterrupt:
        raise RunInterrupted(
            f"run interrupted in mode {mode.name!r} after {len(rows)} completed iteration(s); they are kept",
            result=finished(),
        ) from None
    return finished()


def _columns(rows: list[dict[str, float | np.ndarray]]) -> dict[str, np.ndarray]:
    """Per-iteration metric rows as columns (every row complete: an iteration's metrics are added at once)."""
    if not rows:
        return {}
    return {key: np.array([row[key] for row in rows]) for key in rows[0]}


def _iteration_metrics(i: int, reference: np.ndarray, logs: Logs, memory: np.ndarray,
                       ts: float) -> dict[str, float | np.ndarray]:
    """max |e_j|, RMS σ, max |u|, the chattering index (see :mod:`rlc.sim.results`) and the RMS of the memory
    after iteration ``i``."""
    max_abs_e = np.zeros(logs.u.shape[1])
    rms_sigma, max_abs_u, variation, memory_rms = period_metrics(reference, logs.x, logs.sigma, logs.u,
                                                                 memory.reshape(-1), max_abs_e)
    return {"iteration": i, "max_abs_e": max_abs_e, "rms_sigma": rms_sigma, "max_abs_u": max_abs_u,
            "chattering": variation / (logs.u.shape[0] * ts), "memory_rms": memory_rms}


@nb.njit(cache=True)
def period_metrics(reference, x, sigma, u, memory, max_abs_e):  # pragma: no cover - compiled
    """One pass over a period's logs and the memory (flat): ``max_abs_e`` (n,) in place; returns (RMS σ, max |u|,
    Σ |Δu|, RMS of the memory; 0 for a law without one). Compiled: no BLAS call, so no BLAS thread pool is woken
    to spin beside the loop."""
    n = max_abs_e.shape[0]
    for k in range(x.shape[0]):
        for j in range(n):
            error = abs(reference[k, j] - x[k, j])
            if error > max_abs_e[j]:
                max_abs_e[j] = error
    square = 0.0
    for k in range(sigma.shape[0]):
        for j in range(sigma.shape[1]):
            square += sigma[k, j] * sigma[k, j]
    peak = 0.0
    variation = 0.0
    for k in range(u.shape[0]):
        for j in range(u.shape[1]):
            peak = max(peak, abs(u[k, j]))
            if k > 0:
                variation += abs(u[k, j] - u[k - 1, j])
    partial = np.zeros(4)  # four running sums: one long chain of dependent additions would be 4x slower
    size = memory.shape[0]
    for index in range(0, size - size % 4, 4):
        for lane in range(4):
            partial[lane] += memory[index + lane] * memory[index + lane]
    for index in range(size - size % 4, size):
        partial[0] += memory[index] * memory[index]
    memory_rms = math.sqrt((partial[0] + partial[1] + partial[2] + partial[3]) / size) if size else 0.0
    return math.sqrt(square / sigma.shape[0]), peak, variation, memory_rms  # scalars: no NumPy reduction needed
