"""What an online controller must refuse before it drives a motor, and what it commands instead.

:class:`SafetyLimits` are the bounds a hardware loop configures: the measured state's box, the largest tracking
error and |σ| it accepts, the output clip and rate limit per channel, and the deadline between two samples. A
sample that violates any of them puts the controller into a latched :class:`Fault`: from then on it commands the
safe input (zero, or damping ``−D ẋ_1`` on the velocity), reached through the rate limit, and it does not touch the
learning memory again until the fault is cleared. The way down is a ramp: each channel moves towards the safe
input by ``max(|u_fault|, |u_safe|) T_s / ramp_time`` per sample, never faster than the rate limit, so a torque
of ``u`` reaches zero within ``max(ramp_time, |u| / rate)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rlc.actuation import per_channel
from rlc.errors import InvalidParameterError, ShapeError
from rlc.jit import nb
from rlc.kernels import FixedSignature


@nb.njit(cache=True)
def first_refused(y, low, high):  # pragma: no cover - compiled
    """Index of the first entry of ``y`` that is not finite or outside ``[low, high]``, or −1."""
    for i in range(y.shape[0]):
        value = y[i]
        if not np.isfinite(value) or value < low[i] or value > high[i]:
            return i
    return -1


@nb.njit(cache=True)
def all_finite(values):  # pragma: no cover - compiled
    """Whether every entry of the vector is finite."""
    for i in range(values.shape[0]):
        if not np.isfinite(values[i]):
            return False
    return True


@nb.njit(cache=True)
def clip_and_limit(u, last, limit, step):  # pragma: no cover - compiled
    """``u`` clipped to ``±limit``, then to ``last ± step``, in place; ``last`` becomes it."""
    for i in range(u.shape[0]):
        value = min(max(u[i], -limit[i]), limit[i])
        value = min(max(value, last[i] - step[i]), last[i] + step[i])
        u[i] = value
        last[i] = value


@dataclass(frozen=True)
class SafetyLimits:
    """Bounds of a hardware loop (all optional; None: unbounded).

    Attributes
    ----------
    torque : float or tuple of float
        The output is clipped to ``±torque`` per channel, in the input's unit.
    rate : float or tuple of float
        Largest change of the output per second, per channel (``|Δu| ≤ rate T_s``).
    error : float
        Largest tracking error ``|x_1,d − y_1|`` accepted on any channel, in the output's unit.
    sigma : float
        Largest ``|σ_j|`` accepted.
    state_low, state_high : tuple of float
        The box of the measured state (m n,), e.g. joint and velocity limits.
    deadline : float
        Largest time between two samples on the caller's clock, in sampling periods (1.5: one missed sample
        faults; ``inf``: none).
    ramp_time : float
        Time in which the faulted output ramps to the safe input (unless the rate limit is slower), s.
    fault_command : {"zero", "damping"}
        What a faulted controller commands.
    damping : float or tuple of float
        ``D`` of ``u = −D ẋ_1`` in the damping fault command, per channel (input unit per velocity unit).
    """

    torque: float | tuple[float, ...] | None = None
    rate: float | tuple[float, ...] | None = None
    error: float | None = None
    sigma: float | None = None
    state_low: tuple[float, ...] | None = None
    state_high: tuple[float, ...] | None = None
    deadline: float = 1.5
    ramp_time: float = 0.04
    fault_command: str = "zero"
    damping: float | tuple[float, ...] = 0.0

    def __post_init__(self) -> None:
        if self.fault_command not in ("zero", "damping"):
            raise InvalidParameterError(f"fault_command must be 'zero' or 'damping', got {self.fault_command!r}")
        if not (np.isfinite(self.deadline) and self.deadline > 1.0) and self.deadline != np.inf:
            raise InvalidParameterError(f"deadline must be > 1 sampling period (inf: none), got {self.deadline}")
        if not (np.isfinite(self.ramp_time) and self.ramp_time > 0.0):
            raise InvalidParameterError(f"ramp_time must be a positive number of seconds, got {self.ramp_time}")
        for name in ("error", "sigma"):
            value = getattr(self, name)
            if value is not None and not (value > 0.0):
                raise InvalidParameterError(f"{name} must be > 0, got {value}")


@dataclass(frozen=True)
class Fault:
    """Why a controller stopped learning and commands its safe input.

    Attributes
    ----------
    reason : str
    time : float
        The time of the offending sample, s.
    sample : int
        Its index within the period.
    """

    reason: str
    time: float
    sample: int

    def __str__(self) -> str:
        return f"{self.reason} (t = {self.time:.4f} s, sample {self.sample})"


class Guard:
    """The bounds of one controller, resolved to arrays for its ``n`` channels and state of ``m n`` entries."""

    def __init__(self, limits: SafetyLimits, *, n_channels: int, state_dim: int, sample_period: float,
                 output_limit: np.ndarray | None = None) -> None:
        self.limits = limits
        self.torque = per_channel("torque", limits.torque, n_channels)
        if output_limit is not None:
            self.torque = np.minimum(self.torque, output_limit)
        self.rate_step = per_channel("rate", limits.rate, n_channels) * sample_period
        self.damping = np.broadcast_to(np.asarray(limits.damping, dtype=float), (n_channels,)).copy() \
            if np.size(limits.damping) in (1, n_channels) else None
        if self.damping is None or not np.all(np.isfinite(self.damping) & (self.damping >= 0.0)):
            raise InvalidParameterError(f"damping needs 1 or {n_channels} finite entries >= 0, got {limits.damping}")
        self.low = np.full(state_dim, -np.inf) if limits.state_low is None else np.asarray(limits.state_low, float)
        self.high = np.full(state_dim, np.inf) if limits.state_high is None else np.asarray(limits.state_high, float)
        if self.low.shape != (state_dim,) or self.high.shape != (state_dim,):
            raise ShapeError(f"state_low and state_high need {state_dim} entries, got {self.low.shape} and "
                             f"{self.high.shape}")
        if np.any(self.low >= self.high):
            raise InvalidParameterError("state_low must be below state_high")
        self.n = n_channels
        self.sample_period = sample_period
        self._first_refused = FixedSignature(first_refused)
        self._all_finite = FixedSignature(all_finite)
        self._clip_and_limit = FixedSignature(clip_and_limit)
        self.last_output = np.zeros(n_channels)
        self._ramp_from = np.zeros(n_channels)
        self._ramp_samples = max(1, math.floor(limits.ramp_time / sample_period + 1e-9))

    def measurement_fault(self, y: np.ndarray) -> str | None:
        """Why the measurement ``y`` (contiguous float64) is refused, or None."""
        j = self._first_refused(y, self.low, self.high)
        if j < 0:
            return None
        if not np.isfinite(y[j]):
            return f"the measured state is not finite: {np.array2string(y, precision=4)}"
        return f"the measured state's entry {j} = {y[j]:.4g} is outside [{self.low[j]:.4g}, {self.high[j]:.4g}]"

    def finite(self, values: np.ndarray) -> bool:
        """Whether every entry of the contiguous float64 vector is finite."""
        return self._all_finite(values)

    def tracking_fault(self, error: np.ndarray, sigma: np.ndarray) -> str | None:
        """Why a sample's tracking error (n,) or σ (n,) is refused, or None."""
        limits = self.limits
        if limits.error is not None and np.max(np.abs(error)) > limits.error:
            j = int(np.argmax(np.abs(error)))
            return f"tracking error {error[j]:.4g} on channel {j} exceeds the bound {limits.error:g}"
        if limits.sigma is not None and np.max(np.abs(sigma)) > limits.sigma:
            j = int(np.argmax(np.abs(sigma)))
            return f"|σ| = {abs(sigma[j]):.4g} on channel {j} exceeds the bound {limits.sigma:g}"
        return None

    def safe_command(self, y: np.ndarray | None) -> np.ndarray:
        """The input a faulted controller aims for (before the ramp): zero, or damping on a finite velocity."""
        n = self.n
        if self.limits.fault_command == "damping" and y is not None and y.shape[0] >= 2 * n \
                and np.all(np.isfinite(y[n:2 * n])):
            return -self.damping * y[n:2 * n]
        return np.zeros(n)

    def start_ramp(self) -> None:
        """Remember the output at the fault: the ramp's speed is set by it."""
        self._ramp_from = np.abs(self.last_output)

    def ramp_output(self, target: np.ndarray) -> np.ndarray:
        """One sample of the ramp from the last output towards ``target`` (clipped to the output limit)."""
        previous = self.last_output
        target = np.clip(target, -self.torque, self.torque)
        speed = np.maximum(self._ramp_from, np.abs(target)) * (1.0 + 1e-9) / self._ramp_samples
        step = np.minimum(speed, self.rate_step)
        u = previous + np.clip(target - previous, -step, step)
        self.last_output = u
        return u.copy()

    def shape_output(self, u: np.ndarray) -> np.ndarray:
        """``u`` (n,) clipped per channel and rate-limited against the last output, in place (a contiguous
        float64 array) and returned; remembered as the last output."""
        self._clip_and_limit(u, self.last_output, self.torque, self.rate_step)
        return u
