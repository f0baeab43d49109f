"""The plant interface: what the simulator integrates.

A plant is *truth*: ``ẋ = dynamics(t, x, u)``. It offers a NumPy implementation (used by the reference loop,
SciPy cross-checks and tests), :meth:`Plant.advance` (one sampling period under a zero-order hold: RK4 of the
dynamics, or an engine's own stepping), and — when ``compiled`` — a kernel ``kernel_dynamics(t, x, u, params,
dx)`` with its typed parameters ``kernel_params(iteration)`` (a NamedTuple), used by the compiled simulation loop.
A plant names its signals (:class:`rlc.signals.Signals`): names and units of the tracked output and the input.
"""

from __future__ import annotations

import abc
from collections.abc import Callable

import numpy as np

from rlc.signals import Signals


class Plant(abc.ABC):
    """A plant of order ``order`` with ``n_channels`` inputs and state ``[x_1, ..., x_m]``.

    Attributes
    ----------
    name : str
        Short name of the plant family; names the compiled kernel.
    order : int
        Number of state blocks m (2 for a manipulator: ``x = [q, q̇]``).
    n_channels : int
        Inputs (joints) n; the state has ``order * n_channels`` entries.
    kernel_dynamics : numba dispatcher
        ``(t, x, u, params, dx) -> None``; writes ``ẋ`` into ``dx``.
    signals : Signals
        Names and units of the output ``x_1`` and of the input, per channel.
    """

    name: str
    order: int
    n_channels: int
    signals: Signals
    kernel_dynamics: Callable[..., None]
    compiled: bool = True

    @property
    def state_dim(self) -> int:
        """Length of the state vector, ``order * n_channels``."""
        return self.order * self.n_channels

    @abc.abstractmethod
    def kernel_params(self, iteration: int = 0) -> tuple:
        """Typed parameters (a NamedTuple) passed to ``kernel_dynamics`` during iteration ``iteration``.

        Non-repeatable effects (a disturbance drawn afresh each iteration) enter through ``iteration``.
        """

    @abc.abstractmethod
    def dynamics(self, t: float, x: np.ndarray, u: np.ndarray, iteration: int = 0) -> np.ndarray:
        """``ẋ`` in NumPy, shape (state_dim,), from ``x`` (state_dim,) and ``u`` (n_channels,)."""

    def advance(self, t: float, x: np.ndarray, u: np.ndarray, *, sample_period: float, substeps: int,
                iteration: int = 0) -> np.ndarray:
        """The state one sampling period later with ``u`` held: ``substeps`` classical RK4 steps of
        :meth:`dynamics`. Plants with an engine of their own (MuJoCo) override this."""
        h = sample_period / substeps
        for sub in range(substeps):
            ts = t + sub * h
            k1 = self.dynamics(ts, x, u, iteration)
            k2 = self.dynamics(ts + 0.5 * h, x + 0.5 * h * k1, u, iteration)
            k3 = self.dynamics(ts + 0.5 * h, x + 0.5 * h * k2, u, iteration)
            k4 = self.dynamics(ts + h, x + h * k3, u, iteration)
            x = x + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        return x
