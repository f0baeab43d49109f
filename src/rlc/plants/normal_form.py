"""The m-th order MIMO normal form of Section 5 (eq. 22) as a plant.

``ẋ_j = x_{j+1}`` (j < m), ``ẋ_m = f(x̄, t) + h(x̄, t) + d(x̄, t, i) + B(z, t) u`` with ``x̄ = [x_1, ..., x_m]``
(each of n channels) and ``z = [x_1, ..., x_{m-1}]``. The four functions are the truth the simulator
integrates; the controller never sees them.

User functions (NumPy arrays in and out; decorate with ``@numba.njit`` to run in the compiled loop):

* ``f(x, t) -> (n,)``, ``h(x, t) -> (n,)`` — ``x`` the full state (m n,), ``t`` in s;
* ``d(x, t, iteration) -> (n,)`` — the unstructured, possibly aperiodic part (``iteration`` lets it change
  from trial to trial);
* ``B(x, t) -> (n, n)`` — the input matrix (a function of z only, by Assumption 4).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import numpy as np

from rlc.errors import InvalidParameterError
from rlc.kernels import is_compiled, source_fingerprint, specialise
from rlc.plants.base import Plant
from rlc.signals import Signals


class NormalFormPlantParams(NamedTuple):
    """Kernel parameters of a normal-form plant: the iteration (``d`` may change from trial to trial)."""

    iteration: int


def _normal_form_dynamics(t, x, u, params, dx):  # pragma: no cover - compiled per system
    """``dx`` of eq. (22)."""
    n = u.shape[0]
    nx = x.shape[0]
    for i in range(nx - n):
        dx[i] = x[i + n]
    drift_f = user_f(x, t)  # noqa: F821 - bound by specialise
    drift_h = user_h(x, t)  # noqa: F821
    disturbance = user_d(x, t, params.iteration)  # noqa: F821
    gain = user_b(x, t)  # noqa: F821
    for i in range(n):
        acc = drift_f[i] + drift_h[i] + disturbance[i]
        for j in range(n):
            acc += gain[i, j] * u[j]
        dx[nx - n + i] = acc


class NormalFormPlant(Plant):
    """A plant of the class (22).

    Parameters
    ----------
    order : int
        m ≥ 1.
    n_channels : int
        n ≥ 1.
    f, h, d, B : callable
        See the module docstring.
    name : str, optional
        Family name (a hash of the functions' sources is appended, so distinct systems never share a kernel).
    signals : Signals, optional
        Names and units of the output and input channels; ``y1..yn`` and ``u1..un`` without units by default.
    """

    def __init__(self, *, order: int, n_channels: int, f: Callable, h: Callable, d: Callable, B: Callable,
                 name: str = "normal_form", signals: Signals | None = None) -> None:
        if order < 1 or n_channels < 1:
            raise InvalidParameterError(f"order and n_channels must be >= 1, got {order} and {n_channels}")
        self.order = int(order)
        self.n_channels = int(n_channels)
        self.signals = signals if signals is not None else Signals.uniform(
            self.n_channels, order=self.order, output="y", output_unit="1", input="u", input_unit="1")
        self.functions = {"user_f": f, "user_h": h, "user_d": d, "user_b": B}
        self.name = f"{name}_{source_fingerprint(self.functions.values())}"
        self.compiled = all(is_compiled(fn) for fn in self.functions.values())
        self.kernel_dynamics = specialise(_normal_form_dynamics, self.name, self.functions)

    def plain_functions(self) -> list[str]:
        """Names of the user functions that are plain Python (they keep the run out of the compiled loop)."""
        return [name.removeprefix("user_") for name, fn in self.functions.items() if not is_compiled(fn)]

    def kernel_params(self, iteration: int = 0) -> NormalFormPlantParams:
        return NormalFormPlantParams(int(iteration))

    def dynamics(self, t: float, x: np.ndarray, u: np.ndarray, iteration: int = 0) -> np.ndarray:
        out = np.zeros(self.state_dim)
        self.kernel_dynamics(float(t), np.ascontiguousarray(x, dtype=float), np.ascontiguousarray(u, dtype=float),
                             self.kernel_params(iteration), out)
        return out

    def input_matrix(self, x: np.ndarray, t: float) -> np.ndarray:
        """``B(z, t)``, shape (n, n)."""
        return np.asarray(self.functions["user_b"](np.ascontiguousarray(x, dtype=float), float(t)))
