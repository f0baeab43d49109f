"""The measurement port between plant and controller: ``y = measure(x, k)``, compiled in the loop.

The plant's state ``x`` is the truth; the controller sees only the measurement ``y``. A sensor is a frozen
dataclass with typed parameters, a typed state (what it remembers between samples: delay lines, filters, the
period's noise) and one kernel template, compiled per shape (``STATE_DIM`` = m n and ``N_CHANNELS`` = n are
constants of :meth:`Sensor.kernel`)::

    measure(k, t, x, params, state, y)

that writes ``y`` (m n,) from the true state ``x`` at sample ``k`` of the period.

* :class:`PerfectSensor` (the default) measures the exact state.
* :class:`EncoderSensor` is a robot's measurement chain: the position ``x_1`` plus Gaussian noise, quantized to
  the encoder's resolution per channel; the velocity either measured (the true velocity plus noise) or
  estimated from the quantized position by a backward difference followed by a first-order low-pass of given
  cut-off (``ŷ_{j+1}[k] = ŷ_{j+1}[k−1] + α ((ŷ_j[k] − ŷ_j[k−1])/T_s − ŷ_{j+1}[k−1])``,
  ``α = 1 − exp(−2π f_c T_s)``; higher blocks of a system of order m > 2 the same way from the block below);
  and a delay of ``d_y`` samples. The noise is drawn afresh for every period from ``default_rng([seed, 2, i])``,
  so a resumed run draws the same.
"""

from __future__ import annotations

import abc
import math
from dataclasses import dataclass
from typing import ClassVar, NamedTuple

import numpy as np

from rlc.errors import InvalidParameterError, ShapeError
from rlc.kernels import shaped
from rlc.validation import nonnegative_scalar


class Sensor(abc.ABC):
    """A measurement model (see the module docstring).

    Attributes
    ----------
    name : str
        Family name; names the compiled loop specialisation.
    """

    name: ClassVar[str]
    measure_template: ClassVar

    def kernel(self, *, state_dim: int, n_channels: int):
        """The compiled measurement kernel for this state's shape."""
        return shaped(type(self).measure_template, self.name, STATE_DIM=state_dim, N_CHANNELS=n_channels)

    @abc.abstractmethod
    def kernel_params(self, *, state_dim: int, n_channels: int, sample_period: float) -> NamedTuple:
        """Typed parameters of the kernel."""

    @abc.abstractmethod
    def init_state(self, *, state_dim: int, n_channels: int, n_samples: int) -> NamedTuple:
        """The sensor's state."""

    def begin_period(self, state: NamedTuple, *, x0: np.ndarray, iteration: int, continuing: bool) -> None:
        """Prepare a period that starts at the true state ``x0``; ``continuing`` when it follows the last one."""

    def known_delay(self) -> int:
        """Samples of measurement delay the controller knows of."""
        return 0


class PerfectParams(NamedTuple):
    """Parameters of the perfect sensor: none beyond the state's length."""

    state_dim: int


class PerfectState(NamedTuple):
    """State of the perfect sensor: none (one unused entry)."""

    unused: np.ndarray


def measure_exactly(k, t, x, params, state, y):  # pragma: no cover - compiled
    """``y = x``."""
    for i in range(STATE_DIM):  # noqa: F821 - a constant of the specialisation
        y[i] = x[i]


@dataclass(frozen=True)
class PerfectSensor(Sensor):
    """Measures the exact state: ``y = x``."""

    name: ClassVar[str] = "perfect"

    def kernel_params(self, *, state_dim: int, n_channels: int, sample_period: float) -> PerfectParams:
        return PerfectParams(state_dim)

    def init_state(self, *, state_dim: int, n_channels: int, n_samples: int) -> PerfectState:
        return PerfectState(np.zeros(1))


PerfectSensor.measure_template = staticmethod(measure_exactly)


class EncoderParams(NamedTuple):
    """Typed parameters of :func:`measure_encoder`.

    Attributes
    ----------
    resolution : ndarray, shape (n,)
        Quantum of the position per channel (0: not quantized), in the output's unit.
    estimate_velocity : bool
        Whether blocks 2..m are estimated from the block below (else measured: true value plus noise).
    alpha : float
        ``1 − exp(−2π f_c T_s)`` of the low-pass after the difference.
    sample_period : float
        ``T_s``, s.
    delay : int
        ``d_y``, samples.
    """

    resolution: np.ndarray
    estimate_velocity: bool
    alpha: float
    sample_period: float
    delay: int


class EncoderState(NamedTuple):
    """State of the encoder sensor.

    Attributes
    ----------
    noise : ndarray, shape (N + 1, m n)
        This period's noise, drawn in :meth:`EncoderSensor.begin_period`.
    scale : ndarray, shape (m n,)
        Standard deviation of the noise on each state entry.
    previous : ndarray, shape (m n,)
        The last undelayed measurement (the differences and filters start from it).
    line : ndarray, shape (d_y + 1, m n)
        Delay line of undelayed measurements.
    head : ndarray, shape (1,), int64
        The slot of the delay line written next (it holds the oldest measurement, the one output last).
    fresh : ndarray, shape (1,), bool
        The next sample starts a trial from rest: initialise filters and delay line from it.
    hold : ndarray, shape (1,), bool
        The next sample is the instant already measured (a period that continues the last): repeat its output.
    raw : ndarray, shape (m n,)
        Work space: the undelayed measurement being formed.
    """

    noise: np.ndarray
    scale: np.ndarray
    previous: np.ndarray
    line: np.ndarray
    head: np.ndarray
    fresh: np.ndarray
    hold: np.ndarray
    raw: np.ndarray


def measure_encoder(k, t, x, params, state, y):  # pragma: no cover - compiled
    """Noisy, quantized position; measured or estimated velocity; delayed by ``d_y`` samples."""
    n = N_CHANNELS  # noqa: F821 - a constant of the specialisation
    nx = STATE_DIM  # noqa: F821
    line, previous, raw = state.line, state.previous, state.raw
    depth = line.shape[0]
    if state.hold[0]:  # the first sample of a period that continues the last: the same instant, measured once
        state.hold[0] = False
        for i in range(nx):
            y[i] = line[state.head[0], i]
        return
    noise = state.noise
    row = k if k < noise.shape[0] else noise.shape[0] - 1
    for i in range(n):
        value = x[i] + noise[row, i]
        step = params.resolution[i]
        if step > 0.0:
            value = step * math.floor(value / step + 0.5)
        raw[i] = value
    fresh = state.fresh[0]
    for i in range(n, nx):
        if fresh or not params.estimate_velocity:
            raw[i] = x[i] + noise[row, i]
        else:
            slope = (raw[i - n] - previous[i - n]) / params.sample_period
            raw[i] = previous[i] + params.alpha * (slope - previous[i])
    for i in range(nx):
        previous[i] = raw[i]
    if fresh:
        for slot in range(depth):
            for i in range(nx):
                line[slot, i] = raw[i]
        state.fresh[0] = False
    slot = state.head[0]
    for i in range(nx):
        line[slot, i] = raw[i]
    oldest = slot + 1 if slot + 1 < depth else 0
    for i in range(nx):
        y[i] = line[oldest, i]
    state.head[0] = oldest


def _channels(name: str, value: float | tuple[float, ...], n_channels: int) -> np.ndarray:
    values = np.atleast_1d(np.asarray(value, dtype=float))
    if values.ndim != 1 or values.size not in (1, n_channels):
        raise ShapeError(f"{name} needs 1 or {n_channels} entries (one per channel), got {values.size}")
    values = np.broadcast_to(values, (n_channels,)).copy()
    for entry in values:
        nonnegative_scalar(name, entry)
    return values


@dataclass(frozen=True)
class EncoderSensor(Sensor):
    """A robot's measurement chain (see the module docstring).

    Attributes
    ----------
    resolution : float or tuple of float
        Encoder quantum per channel (one value or one per channel), in the output's unit (rad for a joint:
        ``2π/2**19`` for a 19-bit encoder); 0: not quantized.
    position_noise : float or tuple of float
        Standard deviation of the additive Gaussian noise on the position, per channel.
    velocity_noise : float or tuple of float
        Standard deviation of the additive noise on a measured velocity (and higher blocks), per channel.
    velocity : {"measured", "difference"}
        Measured velocity, or estimated from the quantized position (backward difference, first-order low-pass).
    velocity_cutoff_hz : float
        Cut-off of that low-pass, Hz (below Nyquist).
    delay_samples : int
        ``d_y``: the controller sees the measurement of ``d_y`` samples ago.
    delay_known : bool
        Whether the controller knows that delay (its learning lead grows by it).
    seed : int
        Seed of the noise (period ``i`` draws from ``default_rng([seed, 2, i])``).
    """

    resolution: float | tuple[float, ...] = 0.0
    position_noise: float | tuple[float, ...] = 0.0
    velocity_noise: float | tuple[float, ...] = 0.0
    velocity: str = "measured"
    velocity_cutoff_hz: float = 100.0
    delay_samples: int = 0
    delay_known: bool = True
    seed: int = 0
    name: ClassVar[str] = "encoder"

    def __post_init__(self) -> None:
        if self.velocity not in ("measured", "difference"):
            raise InvalidParameterError(f"velocity must be 'measured' or 'difference', got {self.velocity!r}")
        if not (math.isfinite(self.velocity_cutoff_hz) and self.velocity_cutoff_hz > 0.0):
            raise InvalidParameterError(f"velocity_cutoff_hz must be finite and > 0, got {self.velocity_cutoff_hz}")
        if isinstance(self.delay_samples, bool) or not isinstance(self.delay_samples, (int, np.integer)) \
                or not 0 <= self.delay_samples <= 1000:
            raise InvalidParameterError(f"delay_samples must be an integer in [0, 1000], got {self.delay_samples!r}")
        for name in ("resolution", "position_noise", "velocity_noise"):
            value = getattr(self, name)
            _channels(name, value, np.atleast_1d(value).size)

    def known_delay(self) -> int:
        return int(self.delay_samples) if self.delay_known else 0

    def kernel_params(self, *, state_dim: int, n_channels: int, sample_period: float) -> EncoderParams:
        nyquist = 0.5 / sample_period
        if self.velocity == "difference" and self.velocity_cutoff_hz >= nyquist:
            raise InvalidParameterError(f"velocity_cutoff_hz ({self.velocity_cutoff_hz:g}) must be below Nyquist "
                                        f"({nyquist:g} Hz)")
        alpha = 1.0 - math.exp(-2.0 * math.pi * self.velocity_cutoff_hz * sample_period)
        return EncoderParams(_channels("resolution", self.resolution, n_channels), self.velocity == "difference",
                             alpha, float(sample_period), int(self.delay_samples))

    def init_state(self, *, state_dim: int, n_channels: int, n_samples: int) -> EncoderState:
        blocks = state_dim // n_channels
        scale = np.concatenate([_channels("position_noise", self.position_noise, n_channels),
                                *[_channels("velocity_noise", self.velocity_noise, n_channels)] * (blocks - 1)])
        return EncoderState(np.zeros((n_samples + 1, state_dim)), scale, np.zeros(state_dim),
                            np.zeros((int(self.delay_samples) + 1, state_dim)), np.zeros(1, dtype=np.int64),
                            np.ones(1, dtype=np.bool_), np.zeros(1, dtype=np.bool_), np.zeros(state_dim))

    def begin_period(self, state: EncoderState, *, x0: np.ndarray, iteration: int, continuing: bool) -> None:
        """Draw this period's noise; from rest (not ``continuing``) the filters and delay line restart."""
        rng = np.random.default_rng([self.seed, 2, iteration])
        state.noise[:] = rng.standard_normal(state.noise.shape) * state.scale
        if continuing:
            state.hold[0] = True
        else:
            state.fresh[0] = True
            state.hold[0] = False


EncoderSensor.measure_template = staticmethod(measure_encoder)
