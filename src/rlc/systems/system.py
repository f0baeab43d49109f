"""A normal-form system described once: the truth (f, h, d, B), what the designer knows, where it lives.

:class:`NormalFormSystem` builds the plant (:class:`rlc.plants.normal_form.NormalFormPlant`), the partition for
a chosen sliding surface (:class:`rlc.partitions.normal_form.NormalFormPartition`) and, when the truth's
parameter functions ``φ(t)``, ``θ(t)`` are given, the diagnostics (true γ, ``B⁻¹`` for inequality 27).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from rlc.errors import InvalidParameterError, ShapeError
from rlc.partitions.normal_form import NormalFormPartition
from rlc.plants.normal_form import NormalFormPlant
from rlc.signals import Signals
from rlc.surface import SlidingSurface
from rlc.trajectory import Trajectory
from rlc.truth import Truth
from rlc.validation import finite_array


@dataclass(frozen=True, eq=False)
class NormalFormSystem:
    """Everything about one system of the class (22).

    Attributes
    ----------
    name : str
    order, n_channels : int
        m and n.
    f, h, d, B : callable
        The truth (see :mod:`rlc.plants.normal_form`).
    xi, xi_sizes, eta, eta_sizes : callable and sizes
        The designer's known functions (see :mod:`rlc.partitions.normal_form`).
    lipschitz, d_min, d_max, lambda_min, lambda_max
        The designer's bounds (Assumptions 1, 3, 4).
    box_low, box_high : tuple of float
        The box of states (m n,) on which the assumptions are claimed and checked.
    phi, theta : callable, optional
        The truth's ``φ(t)`` (flat, eta layout) and ``θ(t)`` (flat, xi layout), for the true γ.
    description : str
    signals : Signals, optional
        Names and units of the output ``x_1`` and of the input per channel (``y1..``, ``u1..``, unit ``1`` if
        omitted): figures, storage and the report use them.
    gain_max : float, optional
        Upper bound of the eigenvalues of B (``B ≤ gain_max I``): with it the sampled-data gain check knows
        ``λ_min(B⁻¹) ≥ 1/gain_max`` (:mod:`rlc.control.gains`); checked on the box with Assumption 4.
    """

    name: str
    order: int
    n_channels: int
    f: Callable
    h: Callable
    d: Callable
    B: Callable
    xi: Callable
    xi_sizes: tuple[int, ...]
    eta: Callable
    eta_sizes: tuple[tuple[int, ...], ...]
    lipschitz: float
    d_min: tuple[float, ...]
    d_max: tuple[float, ...]
    lambda_min: float
    lambda_max: tuple[float, ...]
    box_low: tuple[float, ...]
    box_high: tuple[float, ...]
    phi: Callable | None = None
    theta: Callable | None = None
    description: str = ""
    signals: Signals | None = None
    gain_max: float | None = None

    def __post_init__(self) -> None:
        nx = self.order * self.n_channels
        if self.signals is not None and (self.signals.n_channels != self.n_channels or
                                         self.signals.order != self.order):
            raise ShapeError(f"signals describe {self.signals.n_channels} channels of order {self.signals.order}; "
                             f"the system has {self.n_channels} of order {self.order}")
        low = finite_array("box_low", self.box_low, shape=(nx,))
        high = finite_array("box_high", self.box_high, shape=(nx,))
        if np.any(low >= high):
            raise InvalidParameterError(f"box_low {tuple(low)} must be below box_high {tuple(high)}")

    @property
    def state_dim(self) -> int:
        return self.order * self.n_channels

    def plant(self) -> NormalFormPlant:
        """The truth as a plant."""
        return NormalFormPlant(order=self.order, n_channels=self.n_channels, f=self.f, h=self.h, d=self.d,
                               B=self.B, name=self.name, signals=self.signals)

    def partition(self, surface: SlidingSurface) -> NormalFormPartition:
        """The designer's partition for the surface ``surface`` (of order m)."""
        if surface.order != self.order:
            raise ShapeError(f"{self.name} is of order {self.order}; the surface has order {surface.order}")
        return NormalFormPartition(surface, self.n_channels, self.xi, self.eta, self.xi_sizes, self.eta_sizes,
                                   self.lipschitz, self.d_min, self.d_max, self.lambda_min, self.lambda_max,
                                   self.name, gain_max=self.gain_max)

    def kappa(self, surface: SlidingSurface, trajectory: Trajectory, times: np.ndarray) -> np.ndarray:
        """``κ = Σ_j c_j x_d^{(j)} − f(x̄_d, t)`` at ``times``, shape (T, n)."""
        derivatives = trajectory.derivatives(times, self.order)  # (m+1, T, n)
        c = surface.full_coefficients()
        desired = np.concatenate(list(derivatives[: self.order]), axis=-1)
        weighted = sum(c[j] * derivatives[j + 1] for j in range(self.order))
        drift = np.array([np.asarray(self.f(np.ascontiguousarray(x), float(t))) for x, t in zip(desired, times)])
        return weighted - drift

    def truth(self, partition: NormalFormPartition, trajectory: Trajectory) -> Truth | None:
        """True γ(t) and ``B⁻¹`` (for eqs. 13 and 27), if the truth's φ and θ are known."""
        if self.phi is None or self.theta is None:
            return None
        surface = partition.surface

        def gamma(t: np.ndarray) -> np.ndarray:
            kappa = self.kappa(surface, trajectory, np.asarray(t, dtype=float))
            return np.array([partition.true_gamma(k, np.asarray(self.phi(float(s))), np.asarray(self.theta(float(s))))
                             for k, s in zip(kappa, t)])

        def inverse_gain(x: np.ndarray, t: float) -> np.ndarray:
            return np.linalg.inv(np.asarray(self.B(np.ascontiguousarray(x, dtype=float), float(t))))

        return Truth(gamma=gamma, inertia=inverse_gain)
