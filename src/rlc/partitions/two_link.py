"""Inverse-dynamics partition of the two-link arm: eqs. (30)–(33), corrected.

With ``κ = q̈_d + c1 q̇_d`` and ``π = −c1 q̇`` (eq. 32), ``u = A(x̄) γ(t) + d − M σ̇`` where (paper friction)

``ζ1 = [1, c2, π1, π1 c2, π2, π2 c2 − s2 (2 q̇1 q̇2 + q̇2²), cos q1, cos(q1+q2), q̇1]``
``γ1 = [b1 κ1 + b3 κ2 + f_c, b2 κ1 + b4 κ2, b1, b2, b3, b4, b5, b6, f_v]``
``ζ2 = [1, c2, π1 + π2, π1 c2 + s2 q̇1², cos(q1+q2), q̇2]``
``γ2 = [b3 (κ1 + κ2) + f_c, b4 κ1, b3, b4, b6, f_v]``

The paper prints the second entry of ``γ1`` as ``b2 κ1 + b3 κ2``; expanding ``m11 (κ1 + π1) + m12 (κ2 + π2)``
gives the ``cos q2`` coefficient ``b2 κ1 + b4 κ2``, which is what rlc uses (the identity test shows the printed
entry fails). Every state column is a column of the arm's Slotine–Li regressor ``Y(q, q̇, q̇, π)``
(:mod:`rlc.models.two_link`); the κ columns are ``[1, cos q2]``.

``A = diag(ζ1ᵀ, ζ2ᵀ)`` is 2×15. With the signed Stribeck friction, ``f_c`` leaves the first entry of each
``γ_i`` and gets its own column ``sgn(q̇_i)`` (2×17). ``l_g = ‖(bound_1, bound_2)‖`` (eqs. 10, 33) and
``ρ_BB = λ1,max |q̇1| + λ2,max |q̇2|`` with ``λ_l,max ≥ max_q ‖∂M/∂q_l‖``. The paper prints
``λ2,max = (b2² + 4 b4²)^½ = 0.88``; with its own numbers that expression is 1.06, and the true maximum over
q2 of ``‖∂M/∂q2‖`` is ``(b2 + (b2² + 4 b4²)^½)/2 ≈ 0.905`` — computed here from the model; the paper simulates
with 1.2 (:meth:`TwoLinkPartition.paper`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from rlc.errors import InvalidParameterError
from rlc.jit import nb
from rlc.models.two_link import FRICTION_MODELS, TwoLinkParameters, regressor_entries
from rlc.partitions.base import Partition
from rlc.surface import SlidingSurface
from rlc.validation import finite_array, nonnegative_scalar


class TwoLinkPartitionParams(NamedTuple):
    """Kernel parameters of the two-link partition.

    Attributes
    ----------
    c1 : float
        Sliding-surface coefficient, 1/s.
    lambda1, lambda2 : float
        Bounds on ``‖∂M/∂q_l‖``, kg·m²/rad.
    l_g : float
        Bound on ``‖g‖``, N·m.
    signed : bool
        Stribeck friction structure (2×17) instead of the paper's (2×15).
    """

    c1: float
    lambda1: float
    lambda2: float
    l_g: float
    signed: bool


@nb.njit(cache=True, inline="always")
def two_link_regressor(t, x, params, a):  # pragma: no cover - compiled
    """Compiled ``A(x̄)`` of eqs. (30)–(31); writes the non-zero entries of ``a`` of shape (2, 15) or (2, 17) (the
    block-diagonal zeros are the caller's: it passes a zeroed buffer and nothing else writes it)."""
    c1 = params.c1
    y = regressor_entries(x, x[2], x[3], -c1 * x[2], -c1 * x[3], params.signed)  # Y(q, q̇, q̇, π)
    c2 = math.cos(x[1])
    a[0, 0] = 1.0
    a[0, 1] = c2
    for j in range(6):
        a[0, 2 + j] = y[j]
    a[0, 8] = y[7]
    row2 = 9
    if params.signed:
        a[0, 9] = y[6]
        row2 = 10
    a[1, row2] = 1.0
    a[1, row2 + 1] = c2
    a[1, row2 + 2] = y[10]
    a[1, row2 + 3] = y[11]
    a[1, row2 + 4] = y[13]
    a[1, row2 + 5] = y[15]
    if params.signed:
        a[1, row2 + 6] = y[14]


@nb.njit(cache=True, inline="always")
def two_link_bounds(t, x, reference, params):  # pragma: no cover - compiled
    """Compiled ``(l_g, ρ_BB)``: constant ``l_g`` and ``ρ_BB = λ1 |q̇1| + λ2 |q̇2|``."""
    return params.l_g, params.lambda1 * abs(x[2]) + params.lambda2 * abs(x[3])


def mass_derivative_bounds(parameters: TwoLinkParameters) -> tuple[float, float]:
    """``(λ1,max, λ2,max)``: ``max_q ‖∂M/∂q_l‖`` of the two-link arm.

    ``M`` does not depend on ``q1`` (``λ1 = 0``); ``∂M/∂q2 = −sin q2 [[b2, b4], [b4, 0]]`` whose spectral norm is
    largest at ``|sin q2| = 1``: ``λ2 = (b2 + (b2² + 4 b4²)^½) / 2``. Computed here as the largest eigenvalue
    magnitude of ``[[b2, b4], [b4, 0]]``.
    """
    _, b2, _, b4, _, _ = parameters.lumped()
    return 0.0, float(np.max(np.abs(np.linalg.eigvalsh(np.array([[b2, b4], [b4, 0.0]])))))


@dataclass(frozen=True, eq=False)
class TwoLinkPartition(Partition):
    """The designer's partition of the two-link arm.

    Parameters
    ----------
    surface : SlidingSurface
        σ with coefficient ``c1`` (paper: 2).
    lambda_max : tuple of float
        ``(λ1,max, λ2,max)`` bounds on ``‖∂M/∂q_l‖``, kg·m²/rad. Compute them from a nominal model with
        :func:`mass_derivative_bounds`; the paper simulates with ``(0, 1.2)``.
    disturbance_bounds : tuple of float
        Per-joint bound on the unstructured torque ``|d_j|``, N·m; ``l_g`` is their Euclidean norm (eq. 10).
    friction : {"paper", "stribeck"}
        Which friction structure ``A`` carries (must match the plant's model to make ``g = d``).
    nominal : TwoLinkParameters, optional
        The designer's nominal model (its ``M(q)`` for the sampled-data gain check); set by :meth:`from_model`.
    """

    surface: SlidingSurface
    lambda_max: tuple[float, float]
    disturbance_bounds: tuple[float, float]
    friction: str = "paper"
    nominal: TwoLinkParameters | None = None
    name = "two_link"
    n_channels = 2

    def __post_init__(self) -> None:
        if self.surface.order != 2:
            raise InvalidParameterError(f"the two-link arm is second order; the surface has order {self.surface.order}")
        object.__setattr__(self, "lambda_max", tuple(finite_array("lambda_max", self.lambda_max, shape=(2,))))
        bounds = finite_array("disturbance_bounds", self.disturbance_bounds, shape=(2,))
        object.__setattr__(self, "disturbance_bounds", tuple(bounds))
        for name, values in (("lambda_max", self.lambda_max), ("disturbance_bounds", self.disturbance_bounds)):
            for value in values:
                nonnegative_scalar(name, value)
        if self.friction not in FRICTION_MODELS:
            raise InvalidParameterError(f"friction must be one of {FRICTION_MODELS}, got {self.friction!r}")

    @classmethod
    def from_model(
        cls,
        parameters: TwoLinkParameters,
        *,
        c1: float = 2.0,
        lambda_max: tuple[float, float] | None = None,
        extra_disturbance: tuple[float, float] = (0.0, 0.0),
    ) -> "TwoLinkPartition":
        """Build the partition from a (nominal) model: ``λ`` computed unless given, ``|d_j| ≤ f_s − f_c + extra``."""
        lam = mass_derivative_bounds(parameters) if lambda_max is None else lambda_max
        spread = parameters.friction_bound
        bounds = (spread + extra_disturbance[0], spread + extra_disturbance[1])
        return cls(SlidingSurface((c1,)), lam, bounds, parameters.friction, parameters)

    @classmethod
    def paper(cls) -> "TwoLinkPartition":
        """The paper's design: ``c1 = 2``, ``λ = (0, 1.2)``, ``l_g = ((f_s − f_c)² · 2)^½``."""
        return cls.from_model(TwoLinkParameters(), c1=2.0, lambda_max=(0.0, 1.2))

    @property
    def n_learned(self) -> int:  # type: ignore[override]
        return 17 if self.friction == "stribeck" else 15

    @property
    def l_g(self) -> float:
        """Bound on ``‖g‖`` (eq. 10), N·m."""
        return float(np.hypot(*self.disturbance_bounds))

    def nominal_inertia(self, x: np.ndarray) -> np.ndarray | None:
        """``M(q)`` of the nominal model, kg·m²."""
        return None if self.nominal is None else self.nominal.mass_matrix(x[:2])

    kernel_regressor = staticmethod(two_link_regressor)
    kernel_bounds = staticmethod(two_link_bounds)

    def kernel_params(self) -> TwoLinkPartitionParams:
        return TwoLinkPartitionParams(float(self.surface.coefficients[0]), float(self.lambda_max[0]),
                                      float(self.lambda_max[1]), self.l_g, self.friction == "stribeck")

    def parameter_names(self) -> tuple[str, ...]:
        """A name for each entry of γ (what the memory learns), in order."""
        signed = self.friction == "stribeck"
        first = "b1·κ1+b3·κ2" if signed else "b1·κ1+b3·κ2+f_c"
        row1 = [f"γ1: {first}", "γ1: b2·κ1+b4·κ2", *(f"γ1: b{j}" for j in range(1, 7)), "γ1: f_v"]
        row2 = ["γ2: b3·(κ1+κ2)" + ("" if signed else "+f_c"), "γ2: b4·κ1", "γ2: b3", "γ2: b4", "γ2: b6", "γ2: f_v"]
        if signed:
            row1.append("γ1: f_c")
            row2.append("γ2: f_c")
        return tuple(row1 + row2)

    def true_gamma(self, parameters: TwoLinkParameters, kappa: np.ndarray) -> np.ndarray:
        """The γ(t) that the plant with ``parameters`` realises (for diagnostics and tests).

        Parameters
        ----------
        parameters : TwoLinkParameters
            The true plant.
        kappa : ndarray, shape (T, 2)
            ``κ = q̈_d + c1 q̇_d`` at each time.

        Returns
        -------
        ndarray, shape (T, n_learned)
        """
        if parameters.friction != self.friction:
            raise InvalidParameterError("true γ needs the plant's friction model to match the partition's")
        b1, b2, b3, b4, b5, b6, fc, fv = parameters.theta()
        k1, k2 = kappa[:, 0], kappa[:, 1]
        ones = np.ones_like(k1)
        signed = self.friction == "stribeck"
        offset = 0.0 if signed else fc
        row1 = [b1 * k1 + b3 * k2 + offset, b2 * k1 + b4 * k2] + [c * ones for c in (b1, b2, b3, b4, b5, b6, fv)]
        row2 = [b3 * (k1 + k2) + offset, b4 * k1] + [c * ones for c in (b3, b4, b6, fv)]
        if signed:
            row1.append(fc * ones)
            row2.append(fc * ones)
        return np.stack(row1 + row2, axis=1)
