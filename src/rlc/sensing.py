"""The measurement port between plant and controller: ``y = measure(x, k)``, compiled in the loop.

The plant's state ``x`` is the truth; the controller sees only the measurement ``y``. A sensor is a frozen
dataclass with typed parameters, a typed state (what it remembers between samples: delay lines, filters) and one
compiled kernel::

    kernel_measure(k, t, x, params, state, y)

that writes ``y`` (m n,) from the true state ``x`` at sample ``k`` of the period. :class:`PerfectSensor` (the
default) measures the exact state.
"""

from __future__ import annotations

import abc
from dataclasses import dataclass
from typing import ClassVar, NamedTuple

import numba as nb
import numpy as np


class Sensor(abc.ABC):
    """A measurement model (see the module docstring).

    Attributes
    ----------
    name : str
        Family name; names the compiled loop specialisation.
    """

    name: ClassVar[str]
    kernel_measure: ClassVar

    @abc.abstractmethod
    def kernel_params(self, *, state_dim: int, n_channels: int, sample_period: float) -> NamedTuple:
        """Typed parameters of the kernel."""

    @abc.abstractmethod
    def init_state(self, *, state_dim: int, n_channels: int, n_samples: int) -> NamedTuple:
        """The sensor's state."""

    def begin_period(self, state: NamedTuple, *, x0: np.ndarray, iteration: int, continuing: bool) -> None:
        """Prepare a period that starts at the true state ``x0``; ``continuing`` when it follows the last one."""


class PerfectParams(NamedTuple):
    """Parameters of the perfect sensor: none beyond the state's length."""

    state_dim: int


class PerfectState(NamedTuple):
    """State of the perfect sensor: none (one unused entry)."""

    unused: np.ndarray


@nb.njit(cache=True)
def measure_exactly(k, t, x, params, state, y):  # pragma: no cover - compiled
    """``y = x``."""
    for i in range(params.state_dim):
        y[i] = x[i]


@dataclass(frozen=True)
class PerfectSensor(Sensor):
    """Measures the exact state: ``y = x``."""

    name: ClassVar[str] = "perfect"

    def kernel_params(self, *, state_dim: int, n_channels: int, sample_period: float) -> PerfectParams:
        return PerfectParams(state_dim)

    def init_state(self, *, state_dim: int, n_channels: int, n_samples: int) -> PerfectState:
        return PerfectState(np.zeros(1))


PerfectSensor.kernel_measure = staticmethod(measure_exactly)
