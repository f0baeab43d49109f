"""The actuator between controller and plant: the commanded input becomes the applied input, compiled in the loop.

An actuator is a frozen dataclass with typed parameters, a typed state and one kernel template, compiled per
number of channels (``N_CHANNELS``, :meth:`Actuator.kernel`)::

    actuate(k, t, command, params, state, applied)

that writes the input the plant receives (held over the sample) from the controller's command. It also says
what the controller knows of it (:meth:`Actuator.known_limit`, :meth:`Actuator.known_delay`): the truth and
the knowledge are separate, as for the plant and the partition.

:class:`Actuator` models, in this order: a command delay of ``d_u`` samples (the plant receives the command of
``d_u`` samples ago; zero before the first command of a trial from rest), a rate limit per channel
(``|u[k] − u[k−1]| ≤ rate T_s``), saturation per channel (``|u| ≤ limit``) and an optional first-order lag of time
constant τ (``u[k] = u[k−1] + (1 − e^{−T_s/τ})(u_sat[k] − u[k−1])``, the drive's current loop).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar, NamedTuple

import numpy as np

from rlc.errors import InvalidParameterError, ShapeError
from rlc.kernels import shaped
from rlc.memo import by_value
from rlc.validation import nonnegative_scalar, positive_scalar


class ActuatorParams(NamedTuple):
    """Typed parameters of :func:`actuate`.

    Attributes
    ----------
    limit : ndarray, shape (n,)
        Saturation per channel (``inf``: none), in the input's unit.
    rate_step : ndarray, shape (n,)
        Largest change per sample, ``rate T_s`` (``inf``: none).
    delay : int
        ``d_u``, samples.
    lag : float
        ``1 − e^{−T_s/τ}`` (1: no lag).
    """

    limit: np.ndarray
    rate_step: np.ndarray
    delay: int
    lag: float


class ActuatorState(NamedTuple):
    """State of the actuator.

    Attributes
    ----------
    line : ndarray, shape (d_u + 1, n)
        Delay line of commands.
    head : ndarray, shape (1,), int64
        The slot of the line written next (the oldest command).
    limited : ndarray, shape (n,)
        The last rate-limited, saturated input.
    output : ndarray, shape (n,)
        The last applied input (after the lag).
    """

    line: np.ndarray
    head: np.ndarray
    limited: np.ndarray
    output: np.ndarray


def actuate(k, t, command, params, state, applied):  # pragma: no cover - compiled
    """Delay, rate limit, saturation and lag of the command (see the module docstring)."""
    line = state.line
    depth = line.shape[0]
    slot = state.head[0]
    for i in range(N_CHANNELS):  # noqa: F821 - a constant of the specialisation
        line[slot, i] = command[i]
    oldest = slot + 1 if slot + 1 < depth else 0
    state.head[0] = oldest
    for i in range(N_CHANNELS):  # noqa: F821
        value = line[oldest, i]
        previous = state.limited[i]
        step = params.rate_step[i]
        if value > previous + step:
            value = previous + step
        elif value < previous - step:
            value = previous - step
        limit = params.limit[i]
        if value > limit:
            value = limit
        elif value < -limit:
            value = -limit
        state.limited[i] = value
        output = value + (1.0 - params.lag) * (state.output[i] - value)  # exactly value without a lag
        state.output[i] = output
        applied[i] = output


def per_channel(name: str, value: float | tuple[float, ...] | None, n_channels: int) -> np.ndarray:
    """A per-channel positive limit as an array (n,): one value for all channels, one per channel, or ``inf``
    for None."""
    if value is None:
        return np.full(n_channels, np.inf)
    values = np.atleast_1d(np.asarray(value, dtype=float))
    if values.ndim != 1 or values.size not in (1, n_channels):
        raise ShapeError(f"{name} needs 1 or {n_channels} entries (one per channel), got {values.size}")
    values = np.broadcast_to(values, (n_channels,)).copy()
    for entry in values:
        positive_scalar(name, entry)
    return values


@dataclass(frozen=True)
class Actuator:
    """The actuator between the law's command and the plant, and what the law knows of it.

    Attributes
    ----------
    torque_limit : float or tuple of float, optional
        Saturation per channel (one value for every channel or one each), in the input's unit; None: none.
    limit_known : bool
        Whether the control law knows the limit (learning laws then skip samples that saturate).
    delay_samples : int
        ``d_u``: the plant receives the command of ``d_u`` samples ago.
    delay_known : bool
        Whether the law knows that delay (the shifted learning law's lead becomes ``1 + d_u``).
    rate_limit : float or tuple of float, optional
        Largest rate of change of the input per channel, in the input's unit per second; None: none.
    lag_s : float
        Time constant τ of a first-order lag of the applied input, s; 0: none.
    """

    torque_limit: float | tuple[float, ...] | None = None
    limit_known: bool = False
    delay_samples: int = 0
    delay_known: bool = True
    rate_limit: float | tuple[float, ...] | None = None
    lag_s: float = 0.0
    name: ClassVar[str] = "actuator"

    def __post_init__(self) -> None:
        for name in ("torque_limit", "rate_limit"):
            value = getattr(self, name)
            if value is not None:
                per_channel(name, value, np.atleast_1d(value).size)
        if isinstance(self.delay_samples, bool) or not isinstance(self.delay_samples, (int, np.integer)) \
                or not 0 <= self.delay_samples <= 1000:
            raise InvalidParameterError(f"delay_samples must be an integer in [0, 1000], got {self.delay_samples!r}")
        object.__setattr__(self, "lag_s", nonnegative_scalar("lag_s", self.lag_s))

    def kernel(self, *, n_channels: int):
        """The compiled actuator kernel for ``n_channels`` channels."""
        return shaped(actuate, self.name, N_CHANNELS=n_channels)

    def limits(self, n_channels: int) -> np.ndarray:
        """The saturation as an array (n,), infinite where there is none."""
        return per_channel("torque_limit", self.torque_limit, n_channels)

    def known_limit(self, n_channels: int) -> np.ndarray:
        """The limit as the controller knows it: the limit if ``limit_known``, else infinite."""
        return self.limits(n_channels) if self.limit_known else np.full(n_channels, np.inf)

    def known_delay(self) -> int:
        """Samples of command delay the controller knows of."""
        return int(self.delay_samples) if self.delay_known else 0

    def kernel_params(self, *, n_channels: int, sample_period: float) -> ActuatorParams:
        """Typed parameters of the kernel (built once per actuator and sampling; the kernel only reads them)."""
        return _actuator_params(self, n_channels, sample_period)

    def init_state(self, *, n_channels: int) -> ActuatorState:
        return ActuatorState(np.zeros((int(self.delay_samples) + 1, n_channels)), np.zeros(1, dtype=np.int64),
                             np.zeros(n_channels), np.zeros(n_channels))

    def begin_period(self, state: ActuatorState, *, continuing: bool) -> None:
        """From rest (not ``continuing``) the delay line holds no command and the input starts at zero."""
        if not continuing:
            state.line[:] = 0.0
            state.head[0] = 0
            state.limited[:] = 0.0
            state.output[:] = 0.0


@by_value(maxsize=64)
def _actuator_params(actuator: Actuator, n_channels: int, sample_period: float) -> ActuatorParams:
    rate = per_channel("rate_limit", actuator.rate_limit, n_channels) * sample_period
    lag = 1.0 if actuator.lag_s == 0.0 else 1.0 - math.exp(-sample_period / actuator.lag_s)
    return ActuatorParams(actuator.limits(n_channels), rate, int(actuator.delay_samples), lag)
