"""Any control law for an online loop: one call per sample, as a robot driver uses it.

:class:`OnlineController` runs the same compiled kernels as the simulation loop — σ (eq. 5/23), the partition's
``A`` and bounds when the law needs them, the law's step (eq. 11 with 17/21 for RLC, the learning law eq. 12) —
one sample at a time from Python, and closes each period with the law's finish kernel and its Python-side
processing. The per-sample work is one compiled call (:func:`online_kernels`), called through its entry point so
Python pays no type resolution per sample.

Before any kernel runs, every input is checked: shapes (a :class:`~rlc.errors.ShapeError`: a programming error),
finiteness and the configured bounds (:class:`~rlc.control.safety.SafetyLimits`: a latched
:class:`~rlc.control.safety.Fault`, after which the controller commands its safe input through the rate limit
and never touches the memory). The sample index follows the caller's clock, not a call counter: a missed sample
leaves its memory row alone instead of shifting the memory. The memory is saved with everything it belongs to
(:mod:`rlc.control.memory_file`).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from rlc.control import memory_file
from rlc.control.base import ControllerSpec, sigma_into, sigma_of
from rlc.control.prepared import prepare_law
from rlc.control.safety import Fault, Guard, SafetyLimits
from rlc.errors import InvalidParameterError, ShapeError
from rlc.jit import nb
from rlc.kernels import FixedSignature, is_compiled, specialise
from rlc.partitions.base import Partition
from rlc.trajectory import Trajectory, fingerprint, reference_samples
from rlc.validation import finite_array

DEFAULT_SAFETY = SafetyLimits()
"""The bounds of a controller given none (frozen: one instance serves every controller)."""


def _online_step(k, t, y, reference, coefficients, partition_params, a, params, state, sigma, u):  # pragma: no cover
    """σ, ``A`` (if compiled and needed), the bounds (if needed) and the law's command for one sample."""
    sigma_of(y, reference, coefficients, sigma, N_CHANNELS, ORDER)  # noqa: F821
    if COMPILED_REGRESSOR:  # noqa: F821 - bound by specialise
        regressor(t, y, partition_params, a)  # noqa: F821
    l_g = 0.0
    rho_bb = 0.0
    if NEEDS_BOUNDS:  # noqa: F821
        l_g, rho_bb = bounds(t, y, reference, partition_params)  # noqa: F821
    control(k, t, y, reference, sigma, a, l_g, rho_bb, params, state, u)  # noqa: F821


def _online_finish(n_samples, t, y, reference, coefficients, params, state, sigma):  # pragma: no cover - compiled
    """σ at ``t = T_f`` and the law's finish kernel."""
    sigma_of(y, reference, coefficients, sigma, N_CHANNELS, ORDER)  # noqa: F821
    finish(n_samples, t, y, reference, sigma, params, state)  # noqa: F821


@nb.njit(cache=True)
def _no_regressor(t, y, params, a):  # pragma: no cover - compiled
    """Stands in for a regressor that is not compiled (the controller calls it from Python instead)."""


_ONLINE: dict[tuple, tuple[Callable[..., None], Callable[..., None]]] = {}


def online_kernels(partition: Partition, spec: ControllerSpec) -> tuple[Callable[..., None], Callable[..., None]]:
    """The fused per-sample kernel and the period-closing kernel of a (partition, law) family (built once).

    Returns
    -------
    (step, finish)
        ``step(k, t, y, reference, coefficients, partition_params, a, params, state, sigma, u)`` and
        ``finish(n_samples, t, y, reference, coefficients, params, state, sigma)``.
    """
    needs = spec.needs()
    compiled_regressor = needs.regressor and is_compiled(partition.kernel_regressor)
    shape = f"{partition.order}x{partition.n_channels}x{partition.n_learned}"
    law = spec.kernel_family()
    key = (partition.name, law, compiled_regressor, needs.bounds, shape)
    if key not in _ONLINE:
        flags = f"{'A' if compiled_regressor else ''}{'B' if needs.bounds else ''}"
        label = f"{partition.name}__{law}__{flags}__{shape}"
        step, finish = spec.kernels(partition)
        bindings = {"regressor": partition.kernel_regressor if compiled_regressor else _no_regressor,
                    "bounds": partition.kernel_bounds, "control": step}
        shapes = {"N_CHANNELS": partition.n_channels, "ORDER": partition.order}
        constants = {"COMPILED_REGRESSOR": compiled_regressor, "NEEDS_BOUNDS": needs.bounds, **shapes}
        _ONLINE[key] = (specialise(_online_step, label, bindings, constants=constants),
                        specialise(_online_finish, f"{law}__{shape}", {"finish": finish}, constants=shapes))
    return _ONLINE[key]


class OnlineController:
    """Any control law for an online loop: one call per sample, checked before it reaches a kernel.

    Parameters
    ----------
    spec : ControllerSpec
        The law and its parameters.
    partition : Partition
        What the controller knows (``A``, ``l_g``, ``ρ_BB``, σ).
    n_samples : int
        Samples per period ``N = T_f / T_s``.
    sample_period : float
        ``T_s``, s.
    memory : ndarray, optional
        Initial memory (continue learning); the law's initial memory by default. Copied; must be finite and of
        the law's shape.
    torque_limit : ndarray, shape (n,), optional
        Actuator limit (input unit): the output is clipped to it; the law takes it into account if
        ``limit_known``.
    limit_known : bool
        Whether the law may use the limit (learning laws skip saturated samples).
    known_delay : int
        Samples of command delay the law knows of (the shifted law's lead is 1 + this).
    trajectory : Trajectory, optional
        The task; its reference is sampled once, so :meth:`step` needs only ``(t, y)``. Without it (or
        ``reference``), pass the reference to :meth:`step` and :meth:`close_period`.
    reference : ndarray, shape (N + 1, (m + 1) n), optional
        The task's reference samples, instead of ``trajectory``.
    periodic : bool
        Whether the memory is periodic (repetitive mode): a law's between-period filter then wraps around.
    safety : SafetyLimits, optional
        Bounds that fault the controller (default: non-finite input only, deadline 1.5 T_s, no clip but
        ``torque_limit``, no rate limit).
    iteration : int
        Periods already learned into ``memory`` (carried into the memory file).
    memory_buffer : ndarray, optional
        Where the memory lives (float64, C-contiguous, the law's memory shape), e.g. shared memory another process
        checkpoints from; it is filled with the initial memory.

    Examples
    --------
    A robot driver's loop on the robot's clock (repetitive mode: periods follow each other)::

        controller = OnlineController(RLCGains(), partition, n_samples=N, sample_period=Ts, trajectory=task,
                                      safety=SafetyLimits(torque=87.0, rate=900.0, error=0.2))
        controller.warmup()                         # compile and exercise every kernel before enabling motors
        t = 0.0
        while running:
            u = controller.command(t, read_state())  # t: robot time since the start, s
            apply_torque(u)
            if controller.fault is not None: ...     # u ramps to the safe input; finish once it is there
            t += robot_time_step()
        controller.save("memory.npz")               # OnlineController(...).load("memory.npz") next session
    """

    def __init__(
        self,
        spec: ControllerSpec,
        partition: Partition,
        *,
        n_samples: int,
        sample_period: float,
        memory: np.ndarray | None = None,
        torque_limit: np.ndarray | None = None,
        limit_known: bool = False,
        known_delay: int = 0,
        trajectory: Trajectory | None = None,
        reference: np.ndarray | None = None,
        periodic: bool = False,
        safety: SafetyLimits | None = None,
        iteration: int = 0,
        memory_buffer: np.ndarray | None = None,
    ) -> None:
        if int(n_samples) != n_samples or n_samples < 1:
            raise InvalidParameterError(f"n_samples must be an integer >= 1, got {n_samples}")
        if not (np.isfinite(sample_period) and sample_period > 0.0):
            raise InvalidParameterError(f"sample_period must be a positive number of seconds, got {sample_period}")
        if int(iteration) != iteration or iteration < 0:
            raise InvalidParameterError(f"iteration must be an integer >= 0, got {iteration}")
        self.spec = spec
        self.partition = partition
        self.n_samples = int(n_samples)
        self.sample_period = float(sample_period)
        self.periodic = bool(periodic)
        self.iteration = int(iteration)
        n = partition.n_channels
        self._memory_shape = spec.memory_shape(self.n_samples, partition)
        self.torque_limit = np.full(n, np.inf) if torque_limit is None else np.array(torque_limit, dtype=float)
        if self.torque_limit.shape != (n,) or not np.all(self.torque_limit > 0.0):  # (NaN > 0 is False)
            raise ShapeError(f"torque_limit must be {n} positive values (inf for none), got {torque_limit!r}")
        self.limit_known = bool(limit_known)
        known_limit = self.torque_limit if self.limit_known else np.full(n, np.inf)
        self.reference = None
        if trajectory is not None:
            times = np.arange(self.n_samples + 1) * self.sample_period
            self.reference = reference_samples(trajectory, times, partition.order)
        elif reference is not None:
            self.reference = finite_array("reference", reference,
                                          shape=(self.n_samples + 1, (partition.order + 1) * n))
        prepared = prepare_law(spec, partition, n_samples=self.n_samples, sample_period=self.sample_period,
                               known_limit=known_limit, known_delay=known_delay, memory=memory,
                               reference=self.reference, memory_buffer=memory_buffer)
        self.context, self.params, self.state = prepared.context, prepared.params, prepared.state
        self.needs = spec.needs()
        step, finish = online_kernels(partition, spec)
        self._step = FixedSignature(step)
        self._finish = FixedSignature(finish)
        self._python_regressor = self.needs.regressor and not is_compiled(partition.kernel_regressor)
        self._partition_params = partition.kernel_params()
        self._state_dim = partition.order * n
        self._reference_length = (partition.order + 1) * n
        self._coefficients = partition.surface.full_coefficients()
        self.safety = DEFAULT_SAFETY if safety is None else safety
        # The default bounds are valid by construction and a simulation never steps through them: their guard is
        # built on first use. Bounds a caller gives are checked here, before anything runs.
        self._built_guard = None if safety is None else self._new_guard()
        self._check_sigma = self.safety.sigma is not None
        self._check_error = self.safety.error is not None
        self._sigma = np.zeros(n)
        self._a = np.zeros((n, partition.n_learned))
        self._fault: Fault | None = None
        self._safe_target = np.zeros(n)
        self._period_of_run = 0
        self._continuing = False
        self._open = False
        self._start_time = 0.0
        self._begun = False
        self._base = 0            # absolute index of this period's sample 0 (counted over all periods)
        self._last = None         # absolute index of the last sample stepped (None: nothing to be late against)
        self._last_in_period = -1

    def _new_guard(self) -> Guard:
        return Guard(self.safety, n_channels=self.partition.n_channels, state_dim=self._state_dim,
                     sample_period=self.sample_period, output_limit=self.torque_limit)

    @property
    def _guard(self) -> Guard:
        """The safety bounds resolved for this controller (built on first use for the default bounds)."""
        if self._built_guard is None:
            self._built_guard = self._new_guard()
        return self._built_guard

    # ------------------------------------------------------------------ what the controller holds

    @property
    def memory(self) -> np.ndarray:
        """The law's memory (its own array: changes as the controller learns)."""
        return self.state.memory

    @property
    def fault(self) -> Fault | None:
        """Why the controller stopped learning and commands its safe input, or None."""
        return self._fault

    @property
    def last_output(self) -> np.ndarray:
        """The last command returned (after clipping, rate limit or ramp), shape (n,); a copy."""
        return self._guard.last_output.copy()

    def continue_output(self, u: np.ndarray) -> None:
        """Take over from another controller (an approach move) whose last command was ``u`` (n,): the rate
        limit starts from it."""
        u = np.asarray(u, dtype=float)
        if u.shape != (self.partition.n_channels,) or not np.all(np.isfinite(u)):
            raise ShapeError(f"the last output must be {self.partition.n_channels} finite values, got {u!r}")
        self._guard.last_output = u.copy()

    @property
    def at_rest(self) -> bool:
        """Faulted and the output has reached the safe input (a driver may now finish its motion)."""
        return self._fault is not None and bool(np.all(self._guard.last_output == self._safe_target))

    @property
    def last_sigma(self) -> np.ndarray:
        """σ of the last :meth:`step` (or of the measurement that closed the period), shape (n,); a copy."""
        return self._sigma.copy()

    def sigma(self, y: np.ndarray, x_desired: np.ndarray) -> np.ndarray:
        """σ (eq. 5/23) at one sample, shape (n,), from the first m blocks of ``x_desired``."""
        out = np.zeros(self.partition.n_channels)
        sigma_into(self._measurement(y), np.ascontiguousarray(x_desired, dtype=float), self._coefficients, out)
        return out

    # ------------------------------------------------------------------ faults

    def trip(self, reason: str, *, time_s: float = float("nan"), sample: int = -1) -> Fault:
        """Put the controller into its fault state (if it is not already): it stops learning and ramps to its
        safe input. A driver calls this on Ctrl-C or on a fault of its own (``reason`` is reported)."""
        if self._fault is None:
            self._fault = Fault(reason, float(time_s), int(sample))
            self._guard.start_ramp()
            self._safe_target = np.zeros(self.partition.n_channels)
        return self._fault

    def clear_fault(self) -> None:
        """Leave the fault state; the next period starts afresh (:meth:`begin_period` without continuing)."""
        self._fault = None
        self._open = False
        self._continuing = False
        self._last = None

    def _safe(self, y: np.ndarray | None) -> np.ndarray:
        self._safe_target = self._guard.safe_command(y)
        return self._guard.ramp_output(self._safe_target)

    # ------------------------------------------------------------------ periods and samples

    def begin_period(self, *, continuing: bool | None = None, start_time: float | None = None) -> None:
        """Start a trial (or period) whose sample 0 is at ``start_time`` on the caller's clock, s.

        ``start_time`` defaults to ``iteration × T_f``: the clock of periods that follow each other (repetitive
        and align mode, also across a saved and loaded memory). Trials whose clock restarts at 0 (reset mode)
        pass ``start_time=0.0``. ``continuing`` (default: whether a period was closed before) says the state
        carries over from the last period without a reset: then a gap between its last sample and this one
        counts against the deadline.
        """
        continuing = self._continuing if continuing is None else bool(continuing)
        self.spec.begin_period(self.state, continuing=continuing)
        if self._begun and not (self._open and self._last_in_period < 0):  # (re-opening an unused period: same)
            self._base += self.n_samples
        self._begun = True
        if not continuing:
            self._last = None
        self._start_time = self.iteration * self.n_samples * self.sample_period if start_time is None \
            else float(start_time)
        self._last_in_period = -1
        self._open = True

    def step(self, t: float, y: np.ndarray, reference: np.ndarray | None = None, *,
             sample: int | None = None) -> np.ndarray:
        """The command for the sample at time ``t`` of the open period.

        Parameters
        ----------
        t : float
            Time on the caller's clock, s. The sample index is ``round((t − start_time) / T_s)`` unless
            ``sample`` is given; a skipped index is a missed sample (its memory row is left alone).
        y : ndarray, shape (m n,)
            Measured state.
        reference : ndarray, shape ((m + 1) n,), optional
            Desired ``[x̄_d, x_d^{(m)}]`` at this sample; from the controller's trajectory if omitted.
        sample : int, optional
            The sample index within the period, instead of deriving it from ``t``.

        Returns
        -------
        ndarray, shape (n,)
            The command: the law's, clipped and rate-limited; the ramp to the safe input once faulted.

        Raises
        ------
        ShapeError
            ``y`` or ``reference`` of the wrong length (nothing is computed).
        InvalidParameterError
            No open period, a sample index outside the period, or no reference.
        """
        y = self._measurement(y)
        t = float(t)
        if not self._open:
            if self._begun:
                raise InvalidParameterError("no open period: call begin_period() first (or use command())")
            self.begin_period()   # the very first period opens by itself
        if sample is None:
            if not np.isfinite(t):
                return self._refuse(f"the time is not finite: {t}", t, -1, y)
            sample = int(round((t - self._start_time) / self.sample_period))
        if not 0 <= sample < self.n_samples:
            raise InvalidParameterError(f"sample {sample} (t = {t:.6g} s) is outside the period's samples "
                                        f"0..{self.n_samples - 1}: close the period first")
        reference = self._reference_at(sample, reference)
        if self._fault is not None:
            return self._safe(y)
        absolute = self._base + sample
        if self._last is not None:
            gap = absolute - self._last
            if gap <= 0:
                return self._refuse(f"sample {sample} comes after sample {self._last - self._base}: the clock went "
                                    "backwards or repeated a sample", t, sample, y)
            if gap > self.safety.deadline:
                return self._refuse(f"missed deadline: {gap * self.sample_period * 1e3:.3g} ms since the last sample "
                                    f"(limit {self.safety.deadline * self.sample_period * 1e3:.3g} ms)", t, sample,
                                    y)
        reason = self._guard.measurement_fault(y)
        if reason is None and not self._guard.finite(reference):
            reason = "the reference is not finite"
        if reason is None and (self._check_error or self._check_sigma):
            n = self.partition.n_channels
            if self._check_sigma:
                sigma_into(y, reference, self._coefficients, self._sigma)
            reason = self._guard.tracking_fault(reference[:n] - y[:n], self._sigma)
        if reason is not None:
            return self._refuse(reason, t, sample, y)
        self.spec.at_sample(self.state, sample=sample, absolute=absolute)
        if self._python_regressor:
            self.partition.kernel_regressor(t, y, self._partition_params, self._a)
            if not np.all(np.isfinite(self._a)):
                return self._refuse("the partition's A is not finite at this state", t, sample, y)
        u = np.zeros(self.partition.n_channels)
        self._step(sample, t, y, reference, self._coefficients, self._partition_params, self._a, self.params,
                   self.state, self._sigma, u)
        self._last = absolute
        self._last_in_period = sample
        if not self._guard.finite(u):
            return self._refuse("the law's command is not finite", t, sample, y)
        return self._guard.shape_output(u)

    def _refuse(self, reason: str, t: float, sample: int, y: np.ndarray) -> np.ndarray:
        self.trip(reason, time_s=t, sample=sample)
        return self._safe(y)

    def command(self, t: float, y: np.ndarray) -> np.ndarray:
        """The command at time ``t`` of a run whose periods follow each other (repetitive or align mode).

        ``t`` is the robot's time since the run started, s: the period is ``⌊t / T_f⌋`` and the sample within it
        ``round(t / T_s) mod N``. Crossing into the next period closes the last one with this measurement (its
        learning at ``T_f`` only if this is exactly the boundary sample) and opens the next.
        """
        if self.reference is None:
            raise InvalidParameterError("command() needs the controller's trajectory (or reference)")
        t = float(t)
        if not np.isfinite(t) or t < 0.0:
            y = self._measurement(y)
            if self._fault is None:
                self.trip(f"the robot time is not a finite time >= 0: {t}", time_s=t)
            return self._safe(y)
        index = int(round(t / self.sample_period))
        period, sample = divmod(index, self.n_samples)
        duration = self.n_samples * self.sample_period
        if self._fault is not None:
            return self._safe(self._measurement(y))
        if not self._open:
            self.begin_period(start_time=period * duration)
            self._period_of_run = period
        elif period > self._period_of_run:
            for passed in range(self._period_of_run, period):
                boundary = passed == period - 1 and sample == 0
                self.close_period(y if boundary else None, t=t)
                self.begin_period(start_time=(passed + 1) * duration)
            self._period_of_run = period
        elif period < self._period_of_run:
            self.trip(f"the robot time {t:.6g} s went back to an earlier period", time_s=t, sample=sample)
        if self._fault is not None:
            return self._safe(self._measurement(y))
        return self.step(t, y, sample=sample)

    def close_period(self, y_end: np.ndarray | None, reference_end: np.ndarray | None = None, *,
                     t: float = 0.0) -> None:
        """Close the open period with the measurement at ``t = T_f`` and run the law's between-period processing.

        ``y_end`` is None when the sample at ``T_f`` was missed: then nothing learns from it. A faulted
        controller closes nothing (its memory stays as it was); an invalid ``y_end`` faults it.
        """
        if not self._open:
            raise InvalidParameterError("no open period to close")
        self._open = False
        if self._fault is not None:
            return
        if y_end is not None:
            y_end = self._measurement(y_end)
            reference_end = self._reference_at(self.n_samples, reference_end)
            reason = self._guard.measurement_fault(y_end)
            if reason is None and not self._guard.finite(reference_end):
                reason = "the reference is not finite"
            if reason is not None:
                self.trip(reason, time_s=t, sample=self.n_samples)
                return
            absolute = self._base + self.n_samples
            if self._last is None or absolute - self._last <= self.safety.deadline:
                self.spec.at_sample(self.state, sample=self.n_samples, absolute=absolute)
                self._finish(self.n_samples, float(t), y_end, reference_end, self._coefficients, self.params,
                             self.state, self._sigma)
        self.spec.after_period(self.state, context=self.context, periodic=self.periodic)
        self.iteration += 1
        self._continuing = True

    def end_period(self, y_end: np.ndarray, reference_end: np.ndarray | None = None, *, t: float = 0.0) -> None:
        """:meth:`close_period`, then :meth:`begin_period` of the next period (which continues this one)."""
        self.close_period(y_end, reference_end, t=t)
        self.begin_period()

    def _measurement(self, y: np.ndarray) -> np.ndarray:
        """``y`` as a contiguous float64 vector of the state's length (the compiled kernels read it unchecked)."""
        y = np.ascontiguousarray(y, dtype=np.float64)
        if y.shape != (self._state_dim,):
            raise ShapeError(f"the measured state must have shape ({self._state_dim},), got {y.shape}")
        return y if y.flags.writeable else y.copy()   # the kernels are called for one array type

    def _reference_at(self, k: int, reference: np.ndarray | None) -> np.ndarray:
        if reference is not None:
            reference = np.ascontiguousarray(reference, dtype=np.float64)
            if reference.shape != (self._reference_length,):
                raise ShapeError(f"the reference must have shape ({self._reference_length},) "
                                 f"([x̄_d, x_d^(m)]), got {reference.shape}")
            return reference if reference.flags.writeable else reference.copy()
        if self.reference is None:
            raise InvalidParameterError("no trajectory was given to the controller: pass the reference")
        return self.reference[k]

    # ------------------------------------------------------------------ before the motors are enabled

    def warmup(self) -> float:
        """Compile (or load from the cache) and run every kernel once on copies, so the first real sample is as
        fast as the others; the controller's memory, state and output are untouched. Returns the seconds taken.
        """
        started = time.perf_counter()
        state = type(self.state)(*(np.array(field, copy=True) if isinstance(field, np.ndarray) else field
                                   for field in self.state))
        reference = self.reference[0] if self.reference is not None else np.zeros(self._reference_length)
        y = np.ascontiguousarray(reference[:self._state_dim])
        a = np.zeros_like(self._a)
        sigma = np.zeros_like(self._sigma)
        u = np.zeros(self.partition.n_channels)
        if self._python_regressor:
            self.partition.kernel_regressor(0.0, y, self._partition_params, a)
        self._step(0, 0.0, y, reference, self._coefficients, self._partition_params, a, self.params, state, sigma, u)
        self._finish(self.n_samples, 0.0, y, reference, self._coefficients, self.params, state, sigma)
        sigma_into(y, reference, self._coefficients, sigma)
        self.spec.at_sample(state, sample=0, absolute=0)
        self.spec.after_period(state, context=self.context, periodic=self.periodic)
        self._guard.measurement_fault(y)
        self._guard.tracking_fault(sigma, sigma)
        return time.perf_counter() - started

    # ------------------------------------------------------------------ the memory on disk

    def identity(self) -> dict[str, object]:
        """What this controller's memory belongs to (:func:`rlc.control.memory_file.identity`)."""
        reference = self.reference if self.reference is not None else np.zeros((1, 1))
        return memory_file.identity(
            law=self.spec.name, gains=memory_file.gains_of(self.spec), partition=self.partition.name,
            shape=self._memory_shape, n_samples=self.n_samples, sample_period=self.sample_period,
            task=fingerprint(reference, self.sample_period, self.partition.n_learned), iteration=self.iteration)

    def save(self, path: str | Path) -> None:
        """Save the learning memory atomically with what it belongs to: law, gains, partition, sampling, task,
        iteration and rlc version. Refuses a memory with non-finite entries."""
        memory_file.write_memory(path, self.memory, self.identity())

    def load(self, path: str | Path) -> None:
        """Continue from a memory saved by :meth:`save` (or ``rlc memory export``): refuses, naming the entry, one
        of another law, gains, partition, sampling, shape, task or rlc version, and a malformed or non-finite
        memory; takes over its iteration count."""
        memory, saved = memory_file.read_memory(path)
        memory_file.check_identity(path, saved, self.identity())
        self.memory[...] = memory
        self.iteration = int(saved["iteration"])
