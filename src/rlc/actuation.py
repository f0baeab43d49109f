"""The actuator between controller and plant: the commanded input becomes the applied input, compiled in the loop.

An actuator is a frozen dataclass with typed parameters, a typed state and one compiled kernel::

    kernel_actuate(k, t, command, params, state, applied)

that writes the input the plant receives (held over the sample) from the controller's command. It also says
what the controller knows of it (:meth:`Actuator.known_limit`, :meth:`Actuator.known_delay`): the truth and
the knowledge are separate, as for the plant and the partition.

:class:`Actuator` models saturation: the applied input is clipped to ``±torque_limit`` per channel.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar, NamedTuple

import numba as nb
import numpy as np

from rlc.errors import ShapeError
from rlc.validation import positive_scalar


class ActuatorParams(NamedTuple):
    """Typed parameters of :func:`actuate`.

    Attributes
    ----------
    limit : ndarray, shape (n,)
        Saturation per channel (``inf``: none), in the input's unit.
    """

    limit: np.ndarray


class ActuatorState(NamedTuple):
    """State of the actuator: none (one unused entry)."""

    unused: np.ndarray


@nb.njit(cache=True)
def actuate(k, t, command, params, state, applied):  # pragma: no cover - compiled
    """Clip the command to ``±limit`` per channel."""
    for i in range(command.shape[0]):
        value = command[i]
        limit = params.limit[i]
        if value > limit:
            value = limit
        elif value < -limit:
            value = -limit
        applied[i] = value


def per_channel(name: str, value: float | tuple[float, ...] | None, n_channels: int) -> np.ndarray:
    """A per-channel limit as an array (n,): one value for all channels, one per channel, or ``inf`` for None."""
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
    """Actuator saturation, and what the controller knows of it.

    Attributes
    ----------
    torque_limit : float or tuple of float, optional
        Saturation per channel (one value for every channel or one each), in the input's unit; None: none.
    limit_known : bool
        Whether the control law knows the limit (learning laws then skip samples that saturate).
    """

    torque_limit: float | tuple[float, ...] | None = None
    limit_known: bool = False
    name: ClassVar[str] = "saturation"

    def __post_init__(self) -> None:
        if self.torque_limit is not None:
            per_channel("torque_limit", self.torque_limit, np.atleast_1d(self.torque_limit).size)

    def limits(self, n_channels: int) -> np.ndarray:
        """The saturation as an array (n,), infinite where there is none."""
        return per_channel("torque_limit", self.torque_limit, n_channels)

    def known_limit(self, n_channels: int) -> np.ndarray:
        """The limit as the controller knows it: the limit if ``limit_known``, else infinite."""
        return self.limits(n_channels) if self.limit_known else np.full(n_channels, np.inf)

    def known_delay(self) -> int:
        """Samples of command delay the controller knows of."""
        return 0

    def kernel_params(self, *, n_channels: int, sample_period: float) -> ActuatorParams:
        return ActuatorParams(self.limits(n_channels))

    def init_state(self, *, n_channels: int) -> ActuatorState:
        return ActuatorState(np.zeros(1))

    def begin_period(self, state: ActuatorState, *, continuing: bool) -> None:
        """Prepare a period; ``continuing`` when it follows the last one without a reset."""


Actuator.kernel_actuate = staticmethod(actuate)
