"""The partition interface: what the designer knows.

A partition provides, for the controller, the known matrix ``A(x̄, t)`` of eq. (7)/(24), the bound ``l_g`` on
the unstructured part ``g`` (eqs. 10, 26) and the bound ``ρ_BB`` on ``‖Ṁ‖`` (or ``‖B⁻¹ḂB⁻¹‖``, eq. 28). The
controller is built from a partition alone, so the same controller runs on any plant.

Compiled kernels (all take the typed parameters ``kernel_params()``, a NamedTuple):

* ``kernel_regressor(t, x, params, A)`` writes ``A(x̄, t)``, shape (n, p), into ``A`` (a buffer the caller
  zeroed once and passes to this regressor only: a structured ``A`` may write just its non-zero entries);
* ``kernel_bounds(t, x, reference, params) -> (l_g, rho_bb)``.

The loop calls only the kernels the control law declares it needs (:class:`rlc.control.base.Needs`).
"""

from __future__ import annotations

import abc
from collections.abc import Callable

import numpy as np

from rlc.surface import SlidingSurface


class Partition(abc.ABC):
    """Known structure of a plant's inverse dynamics.

    Attributes
    ----------
    name : str
        Short family name; names the compiled kernel.
    surface : SlidingSurface
        The surface σ whose coefficients enter ``A`` through ``π``.
    n_channels : int
        Inputs n.
    n_learned : int
        Length p of the learned vector γ.
    """

    name: str
    surface: SlidingSurface
    n_channels: int
    n_learned: int
    kernel_regressor: Callable[..., None]
    kernel_bounds: Callable[..., tuple[float, float]]

    @property
    def order(self) -> int:
        """System order m."""
        return self.surface.order

    @abc.abstractmethod
    def kernel_params(self) -> tuple:
        """Typed parameters of the compiled kernels (a NamedTuple)."""

    def nominal_inertia(self, x: np.ndarray) -> np.ndarray | None:
        """The designer's nominal ``M(q)`` at the state ``x`` (or a matrix below ``B⁻¹``), shape (n, n), for the
        sampled-data gain check (:mod:`rlc.control.gains`); None when the designer knows none."""
        return None

    def regressor(self, t: float, x: np.ndarray) -> np.ndarray:
        """``A(x̄, t)``, shape (n_channels, n_learned)."""
        out = np.zeros((self.n_channels, self.n_learned))
        self.kernel_regressor(float(t), np.ascontiguousarray(x, dtype=float), self.kernel_params(), out)
        return out

    def bounds(self, t: float, x: np.ndarray, x_desired: np.ndarray) -> tuple[float, float]:
        """``(l_g, ρ_BB)`` at one state."""
        return self.kernel_bounds(
            float(t),
            np.ascontiguousarray(x, dtype=float),
            np.ascontiguousarray(x_desired, dtype=float),
            self.kernel_params(),
        )
