"""Any control law for an online loop: one call per sample, as a robot driver uses it.

:class:`OnlineController` runs the same compiled kernels as the simulation loop — σ (eq. 5/23), the partition's
``A`` and bounds when the law needs them, the law's step — one sample at a time from Python, and closes each
period with the law's finish kernel and its Python-side processing. The per-sample work is one compiled call
(:func:`online_kernels`: σ, ``A`` if the partition's regressor is compiled, bounds and the law fused), called
through its entry point so Python pays no type resolution per sample.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import numba as nb
import numpy as np

from rlc.atomic import atomic_path
from rlc.control.base import ControllerSpec, LawContext, sigma_into, sigma_of
from rlc.errors import InvalidParameterError, ShapeError
from rlc.kernels import FixedSignature, is_compiled, specialise
from rlc.partitions.base import Partition
from rlc.trajectory import Trajectory, fingerprint, reference_samples
from rlc.validation import finite_array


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
    key = (partition.name, spec.name, compiled_regressor, needs.bounds, shape)
    if key not in _ONLINE:
        flags = f"{'A' if compiled_regressor else ''}{'B' if needs.bounds else ''}"
        label = f"{partition.name}__{spec.name}__{flags}__{shape}"
        step, finish = spec.kernels(partition)
        bindings = {"regressor": partition.kernel_regressor if compiled_regressor else _no_regressor,
                    "bounds": partition.kernel_bounds, "control": step}
        shapes = {"N_CHANNELS": partition.n_channels, "ORDER": partition.order}
        constants = {"COMPILED_REGRESSOR": compiled_regressor, "NEEDS_BOUNDS": needs.bounds, **shapes}
        _ONLINE[key] = (specialise(_online_step, label, bindings, constants=constants),
                        specialise(_online_finish, f"{spec.name}__{shape}", {"finish": finish}, constants=shapes))
    return _ONLINE[key]


class OnlineController:
    """Any control law for an online loop: one call per sample.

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
        Initial memory (continue learning); the law's initial memory by default. Copied.
    torque_limit : ndarray, shape (n,), optional
        Actuator limit the law may take into account (``limit_known``); none by default.
    limit_known : bool
        Whether the law may use the limit (learning laws skip saturated samples).
    known_delay : int
        Samples of command delay the law knows of (the shifted law's lead is 1 + this).
    trajectory : Trajectory, optional
        The task; its reference is sampled once, so :meth:`step` needs only ``(t, y)``. Without it (or
        ``reference``), pass the reference to :meth:`step` and :meth:`end_period`.
    reference : ndarray, shape (N + 1, (m + 1) n), optional
        The task's reference samples, instead of ``trajectory``.
    periodic : bool
        Whether the memory is periodic (repetitive mode): a law's between-period filter then wraps around.

    Examples
    --------
    A robot driver's loop (repetitive mode: the same calls, period after period)::

        controller = OnlineController(RLCGains(), partition, n_samples=N, sample_period=Ts, trajectory=task)
        for period in range(P):
            controller.begin_period()
            for k in range(N):
                u = controller.step(k * Ts, read_state())   # once per sample
                apply_torque(u)                             # held until the next sample
            controller.end_period(read_state())
        controller.save("memory.npz")                       # and OnlineController.load next session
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
    ) -> None:
        if n_samples < 1:
            raise InvalidParameterError(f"n_samples must be >= 1, got {n_samples}")
        self.spec = spec
        self.partition = partition
        self.n_samples = int(n_samples)
        self.sample_period = float(sample_period)
        self.periodic = bool(periodic)
        shape = spec.memory_shape(self.n_samples, partition)
        if memory is None:
            initial = spec.initial_memory(self.n_samples, partition)
        else:
            initial = finite_array("memory", memory)
            if initial.shape != shape:
                raise ShapeError(f"memory must have shape {shape}, got {initial.shape}")
            initial = initial.copy()
        n = partition.n_channels
        self.torque_limit = np.full(n, np.inf) if torque_limit is None else np.array(torque_limit, dtype=float)
        if self.torque_limit.shape != (n,) or np.any(np.isnan(self.torque_limit)) or np.any(self.torque_limit <= 0):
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
        analysis = None
        if spec.needs_analysis and self.reference is not None:
            analysis = spec.gain_analysis(partition, self.reference, sample_period=self.sample_period,
                                          delay=float(known_delay))
        self.context = LawContext(self.sample_period, self.n_samples, known_limit, int(known_delay), analysis)
        self.params = spec.kernel_params(self.context, partition)
        self.state = spec.init_state(initial, partition, self.context)
        self.needs = spec.needs()
        step, finish = online_kernels(partition, spec)
        self._step = FixedSignature(step)
        self._finish = FixedSignature(finish)
        self._python_regressor = self.needs.regressor and not is_compiled(partition.kernel_regressor)
        self._partition_params = partition.kernel_params()
        self._state_dim = partition.order * n
        self._reference_length = (partition.order + 1) * n
        self._coefficients = partition.surface.full_coefficients()
        self._sigma = np.zeros(n)
        self._a = np.zeros((n, partition.n_learned))
        self._next_sample = 0
        self._continuing = False

    @property
    def memory(self) -> np.ndarray:
        """The law's memory (its own array: changes as the controller learns)."""
        return self.state.memory

    def begin_period(self, *, continuing: bool | None = None) -> None:
        """Start a trial (or period): the next :meth:`step` is sample 0. ``continuing`` (default: whether a
        period was closed before) says the state carries over from the last period without a reset."""
        self.spec.begin_period(self.state, continuing=self._continuing if continuing is None else continuing)
        self._next_sample = 0

    @property
    def last_sigma(self) -> np.ndarray:
        """σ of the last :meth:`step` (or of the measurement that closed the period), shape (n,); a copy."""
        return self._sigma.copy()

    def sigma(self, y: np.ndarray, x_desired: np.ndarray) -> np.ndarray:
        """σ (eq. 5/23) at one sample, shape (n,), from the first m blocks of ``x_desired``."""
        out = np.zeros(self.partition.n_channels)
        sigma_into(np.ascontiguousarray(y, dtype=float), np.ascontiguousarray(x_desired, dtype=float),
                   self._coefficients, out)
        return out

    def step(self, t: float, y: np.ndarray, reference: np.ndarray | None = None) -> np.ndarray:
        """Command for the next sample of the period.

        Parameters
        ----------
        t : float
            Time, s.
        y : ndarray, shape (m n,)
            Measured state.
        reference : ndarray, shape ((m + 1) n,), optional
            Desired ``[x̄_d, x_d^{(m)}]`` at this sample; from the controller's trajectory if omitted.

        Returns
        -------
        ndarray, shape (n,)
            The commanded input (the actuator clips it to its limit).
        """
        k = self._next_sample
        if k >= self.n_samples:
            raise InvalidParameterError(f"period has {self.n_samples} samples; call end_period() first")
        y = self._measurement(y)
        reference = self._reference_at(k, reference)
        t = float(t)
        if self._python_regressor:
            self.partition.kernel_regressor(t, y, self._partition_params, self._a)
        u = np.zeros(self.partition.n_channels)
        self._step(k, t, y, reference, self._coefficients, self._partition_params, self._a, self.params, self.state,
                   self._sigma, u)
        self._next_sample = k + 1
        return u

    def _measurement(self, y: np.ndarray) -> np.ndarray:
        """``y`` as a contiguous float64 vector of the state's length (the compiled kernels read it unchecked)."""
        y = np.ascontiguousarray(y, dtype=np.float64)
        if y.shape != (self._state_dim,):
            raise ShapeError(f"the measured state must have shape ({self._state_dim},), got {y.shape}")
        return y

    def _reference_at(self, k: int, reference: np.ndarray | None) -> np.ndarray:
        if reference is not None:
            reference = np.ascontiguousarray(reference, dtype=np.float64)
            if reference.shape != (self._reference_length,):
                raise ShapeError(f"the reference must have shape ({self._reference_length},) "
                                 f"([x̄_d, x_d^(m)]), got {reference.shape}")
            return reference
        if self.reference is None:
            raise InvalidParameterError("no trajectory was given to the controller: pass the reference")
        return self.reference[k]

    def close_period(self, y_end: np.ndarray, reference_end: np.ndarray | None = None, *, t: float = 0.0) -> None:
        """Close the period with the measurement at ``t = T_f`` (laws that learn from the next sample use it) and
        run the law's between-period processing."""
        y_end = self._measurement(y_end)
        reference_end = self._reference_at(self.n_samples, reference_end)
        self._finish(self.n_samples, float(t), y_end, reference_end, self._coefficients, self.params, self.state,
                     self._sigma)
        self.spec.after_period(self.state, context=self.context, periodic=self.periodic)
        self._continuing = True

    def end_period(self, y_end: np.ndarray, reference_end: np.ndarray | None = None, *, t: float = 0.0) -> None:
        """:meth:`close_period`, then :meth:`begin_period` of the next period (which continues this one)."""
        self.close_period(y_end, reference_end, t=t)
        self.begin_period()

    def _identity(self) -> dict[str, object]:
        reference = self.reference if self.reference is not None else np.zeros((1, 1))
        return {"law": self.spec.name, "n_samples": self.n_samples, "sample_period": self.sample_period,
                "shape": list(self.memory.shape),
                "task": fingerprint(reference, self.sample_period, self.memory.shape[1])}

    def save(self, path: str | Path) -> None:
        """Save the learning memory (atomically) with what it belongs to: law, sampling, shape, task."""
        with atomic_path(path) as temporary, open(temporary, "wb") as stream:
            np.savez(stream, memory=self.memory, identity=json.dumps(self._identity()))

    def load(self, path: str | Path) -> None:
        """Continue from a memory saved by :meth:`save`; refuses one of another law, sampling, shape or task."""
        with np.load(path, allow_pickle=False) as saved:
            identity = json.loads(str(saved["identity"]))
            memory = saved["memory"]
        mine = self._identity()
        for key in ("law", "n_samples", "sample_period", "shape", "task"):
            if identity[key] != mine[key]:
                raise ShapeError(f"{path}: the saved memory's {key} is {identity[key]!r}, this controller's is "
                                 f"{mine[key]!r}")
        self.memory[...] = memory
