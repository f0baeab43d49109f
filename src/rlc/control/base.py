"""The controller interface: a control law is a frozen dataclass of parameters plus two compiled kernels.

Kernels (all compiled with Numba; the simulation loop inlines them, :class:`OnlineController` calls them one
sample at a time from Python)::

    kernel_step(k, t, x, reference, sigma, a, a_prev, has_prev, memory, l_g, rho_bb, params,
                limit, limit_known, scratch, u)
    kernel_finish(n_samples, sigma_end, x_end, reference_end, a_prev, has_prev, memory, params,
                  limit_known, scratch)

``k`` is the sample within the period, ``x`` the measured state (m n,), ``reference`` the desired
``[x̄_d, x_d^{(m)}]`` at the sample ((m+1) n,), ``sigma`` σ (n,), ``a``/``a_prev`` the partition's ``A`` now
and at the previous sample (n, p), ``memory`` the law's persistent array (its own shape), ``l_g``/``rho_bb``
the partition's bounds, ``params`` :meth:`ControllerSpec.kernel_params`, ``limit`` the actuator torque limit
(n,) — applied by the loop after the step — and ``limit_known`` whether the law may use it, ``scratch`` a
per-period work array (8,) zeroed at each period start, ``u`` the output (n,).
"""

from __future__ import annotations

import abc
import json
from collections.abc import Callable
from pathlib import Path
from typing import ClassVar

import numba as nb
import numpy as np

from rlc.atomic import atomic_path
from rlc.errors import InvalidParameterError, ShapeError
from rlc.partitions.base import Partition
from rlc.trajectory import Trajectory, fingerprint, reference_samples
from rlc.validation import finite_array

SCRATCH_SIZE = 8


@nb.njit(cache=True)
def sigma_into(x, reference, coefficients, out):  # pragma: no cover - compiled
    """σ = Σ_j c_j (x_{j,d} − x_j) (eq. 23) into ``out`` (n,), from the first m blocks of ``reference``."""
    n = out.shape[0]
    order = coefficients.shape[0]
    for i in range(n):
        s = 0.0
        for j in range(order):
            s += coefficients[j] * (reference[j * n + i] - x[j * n + i])
        out[i] = s


class ControllerSpec(abc.ABC):
    """Parameters and kernels of one control law.

    Attributes
    ----------
    name : str
        Family name; names the compiled loop specialisation.
    """

    name: ClassVar[str]
    kernel_step: ClassVar[Callable[..., None]]
    kernel_finish: ClassVar[Callable[..., None]]

    @abc.abstractmethod
    def kernel_params(self, *, sample_period: float) -> np.ndarray:
        """Parameter vector of the kernels, shape (P,)."""

    @abc.abstractmethod
    def memory_shape(self, n_samples: int, partition: Partition) -> tuple[int, int]:
        """Shape of the persistent memory for ``n_samples`` samples per period."""

    def initial_memory(self, n_samples: int, partition: Partition) -> np.ndarray:
        """Memory at the first iteration (zeros unless the law starts from prior knowledge)."""
        return np.zeros(self.memory_shape(n_samples, partition))

    def after_period(self, memory: np.ndarray, *, sample_period: float) -> None:
        """Python-side processing of the memory between periods (e.g. a zero-phase filter); in place."""


class OnlineController:
    """Any control law for an online loop: one call per sample, as a robot driver uses it.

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
    trajectory : Trajectory, optional
        The task; its reference is sampled once, so :meth:`step` needs only ``(t, x)``. Without it, pass the
        reference to :meth:`step` and :meth:`end_period`.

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
        trajectory: Trajectory | None = None,
    ) -> None:
        if n_samples < 1:
            raise InvalidParameterError(f"n_samples must be >= 1, got {n_samples}")
        self.spec = spec
        self.partition = partition
        self.n_samples = int(n_samples)
        self.sample_period = float(sample_period)
        shape = spec.memory_shape(self.n_samples, partition)
        if memory is None:
            self.memory = spec.initial_memory(self.n_samples, partition)
        else:
            memory = finite_array("memory", memory)
            if memory.shape != shape:
                raise ShapeError(f"memory must have shape {shape}, got {memory.shape}")
            self.memory = memory.copy()
        n = partition.n_channels
        self.torque_limit = np.full(n, np.inf) if torque_limit is None else np.array(torque_limit, dtype=float)
        if self.torque_limit.shape != (n,) or np.any(np.isnan(self.torque_limit)) or np.any(self.torque_limit <= 0):
            raise ShapeError(f"torque_limit must be {n} positive values (inf for none), got {torque_limit!r}")
        self.limit_known = bool(limit_known)
        self._params = spec.kernel_params(sample_period=self.sample_period)
        self._partition_params = partition.kernel_params()
        self._coefficients = partition.surface.full_coefficients()
        self._sigma = np.zeros(n)
        self._a = np.zeros((n, partition.n_learned))
        self._a_prev = np.zeros_like(self._a)
        self._scratch = np.zeros(SCRATCH_SIZE)
        self._has_prev = False
        self._next_sample = 0
        self.reference = None
        if trajectory is not None:
            times = np.arange(self.n_samples + 1) * self.sample_period
            self.reference = reference_samples(trajectory, times, partition.order)

    def begin_period(self) -> None:
        """Start a trial (or period): the next :meth:`step` is sample 0."""
        self._has_prev = False
        self._next_sample = 0
        self._scratch[:] = 0.0

    def sigma(self, x: np.ndarray, x_desired: np.ndarray) -> np.ndarray:
        """σ (eq. 5/23) at one sample, shape (n,), from the first m blocks of ``x_desired``."""
        out = np.zeros(self.partition.n_channels)
        sigma_into(np.ascontiguousarray(x, dtype=float), np.ascontiguousarray(x_desired, dtype=float),
                   self._coefficients, out)
        return out

    def step(self, t: float, x: np.ndarray, reference: np.ndarray | None = None) -> np.ndarray:
        """Control input for the next sample of the period.

        Parameters
        ----------
        t : float
            Time, s.
        x : ndarray, shape (m n,)
            Measured state.
        reference : ndarray, shape ((m + 1) n,), optional
            Desired ``[x̄_d, x_d^{(m)}]`` at this sample; from the controller's trajectory if omitted.

        Returns
        -------
        ndarray, shape (n,)
            The commanded input (the actuator clips it to ``torque_limit``).
        """
        k = self._next_sample
        if k >= self.n_samples:
            raise InvalidParameterError(f"period has {self.n_samples} samples; call end_period() first")
        x = np.ascontiguousarray(x, dtype=float)
        reference = self._reference_at(k, reference)
        sigma = self._sigma
        sigma_into(x, reference, self._coefficients, sigma)
        self.partition.kernel_regressor(float(t), x, self._partition_params, self._a)
        l_g, rho_bb = self.partition.kernel_bounds(float(t), x, reference, self._partition_params)
        u = np.zeros(self.partition.n_channels)
        self.spec.kernel_step(k, float(t), x, reference, sigma, self._a, self._a_prev, self._has_prev, self.memory,
                              l_g, rho_bb, self._params, self.torque_limit, self.limit_known, self._scratch, u)
        self._has_prev = True
        self._next_sample = k + 1
        return u

    def _reference_at(self, k: int, reference: np.ndarray | None) -> np.ndarray:
        if reference is not None:
            return np.ascontiguousarray(reference, dtype=float)
        if self.reference is None:
            raise InvalidParameterError("no trajectory was given to the controller: pass the reference")
        return self.reference[k]

    def end_period(self, x_end: np.ndarray, reference_end: np.ndarray | None = None) -> None:
        """Close the period with the state at ``t = T_f`` (laws that learn from the next sample use it)."""
        x_end = np.ascontiguousarray(x_end, dtype=float)
        reference_end = self._reference_at(self.n_samples, reference_end)
        self.spec.kernel_finish(self.n_samples, self.sigma(x_end, reference_end), x_end, reference_end,
                                self._a_prev, self._has_prev, self.memory, self._params, self.limit_known,
                                self._scratch)
        self.spec.after_period(self.memory, sample_period=self.sample_period)
        self.begin_period()

    def _identity(self) -> dict[str, object]:
        reference = self.reference if self.reference is not None else np.zeros((1, 1))
        return {"law": self.spec.name, "n_samples": self.n_samples, "sample_period": self.sample_period,
                "shape": list(self.memory.shape), "task": fingerprint(reference, self.sample_period, self.memory.shape[1])}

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
