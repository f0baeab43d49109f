"""The plant interface: what the simulator integrates.

A plant is *truth*: ``ẋ = dynamics(t, x, u)``. It offers a NumPy implementation (used by the reference loop,
SciPy cross-checks and tests) and a compiled kernel ``kernel_dynamics(t, x, u, params, dx)`` with its parameter
vector ``kernel_params()``, used by the compiled simulation loop.
"""

from __future__ import annotations

import abc
from collections.abc import Callable

import numpy as np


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
    """

    name: str
    order: int
    n_channels: int
    kernel_dynamics: Callable[..., None]

    @property
    def state_dim(self) -> int:
        """Length of the state vector, ``order * n_channels``."""
        return self.order * self.n_channels

    @abc.abstractmethod
    def kernel_params(self, iteration: int = 0) -> np.ndarray:
        """Parameter vector passed to ``kernel_dynamics`` during iteration ``iteration``, shape (P,).

        Non-repeatable effects (a disturbance drawn afresh each iteration) enter through ``iteration``.
        """

    @abc.abstractmethod
    def dynamics(self, t: float, x: np.ndarray, u: np.ndarray, iteration: int = 0) -> np.ndarray:
        """``ẋ`` in NumPy, shape (state_dim,), from ``x`` (state_dim,) and ``u`` (n_channels,)."""
