"""Sliding surface (extended tracking error) of the paper, eqs. (5) and (23).

For a system of order ``m`` with ``n`` channels, state ``x̄ = [x_1, ..., x_m]`` (each ``x_j`` of length n)::

    σ = Σ_{j=1}^{m} c_j (x_{j,d} − x_j),    c_m = 1

with ``c_1 .. c_{m-1}`` the coefficients of a Hurwitz polynomial ``c_1 + c_2 s + ... + s^{m-1}``, so that
``σ ≡ 0`` drives the tracking error to zero. For the robot (m = 2): ``σ = c1 (q_d − q) + (q̇_d − q̇)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rlc.errors import NonFiniteError, NotHurwitzError, ShapeError


@dataclass(frozen=True)
class SlidingSurface:
    """The surface ``σ = Σ c_j (x_{j,d} − x_j)`` with ``c_m = 1``.

    Parameters
    ----------
    coefficients : tuple of float
        ``(c_1, ..., c_{m-1})``, length ``m - 1`` (the leading ``c_m = 1`` is implied). For the robot,
        ``(c1,)``; empty for a first-order system. The polynomial ``c_1 + c_2 s + ... + s^{m-1}`` must be
        Hurwitz.
    """

    coefficients: tuple[float, ...]

    def __post_init__(self) -> None:
        coefficients = tuple(float(c) for c in np.atleast_1d(np.asarray(self.coefficients, dtype=float)))
        object.__setattr__(self, "coefficients", coefficients)
        if not all(np.isfinite(coefficients)):
            raise NonFiniteError(f"sliding-surface coefficients must be finite, got {coefficients}")
        roots = self.roots()
        if np.any(roots.real >= 0.0):
            raise NotHurwitzError(
                f"sliding-surface coefficients {coefficients} (c_m = 1 implied) are not Hurwitz: the polynomial "
                f"c_1 + c_2 s + ... + s^(m-1) has roots {np.array2string(roots, precision=4)} with "
                f"non-negative real part; every root must have negative real part"
            )

    @classmethod
    def first_order(cls) -> "SlidingSurface":
        """The surface of a first-order system (m = 1): ``σ = x_d − x``."""
        return cls(())

    @property
    def order(self) -> int:
        """System order ``m`` (number of state blocks)."""
        return len(self.coefficients) + 1

    def full_coefficients(self) -> np.ndarray:
        """``(c_1, ..., c_m)`` with ``c_m = 1``, shape ``(m,)``."""
        return np.array((*self.coefficients, 1.0))

    def roots(self) -> np.ndarray:
        """Roots of ``c_1 + c_2 s + ... + s^{m-1}``, shape ``(m - 1,)``."""
        return np.roots(self.full_coefficients()[::-1])

    def sigma(self, x: np.ndarray, x_desired: np.ndarray) -> np.ndarray:
        """Evaluate σ.

        Parameters
        ----------
        x, x_desired : ndarray, shape (m * n,) or (T, m * n)
            Actual and desired state, blocks ``[x_1, ..., x_m]``.

        Returns
        -------
        ndarray, shape (n,) or (T, n)
        """
        x = np.asarray(x, dtype=float)
        x_desired = np.asarray(x_desired, dtype=float)
        if x.shape != x_desired.shape or x.shape[-1] % self.order:
            raise ShapeError(
                f"state shapes {x.shape} and {x_desired.shape} must match with last axis a multiple of m = {self.order}"
            )
        n = x.shape[-1] // self.order
        error = (x_desired - x).reshape(*x.shape[:-1], self.order, n)
        return np.tensordot(error, self.full_coefficients(), axes=([-2], [0]))
