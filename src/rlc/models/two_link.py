"""The two-link planar arm of Section 6, written once: parameters, ``M``, ``C``, ``G``, friction, regressor.

Dynamics (eq. 1 specialised): ``M(q) q̈ + C(q, q̇) q̇ + G(q) + F(q̇) = τ`` with

* ``M = [[b1 + b2 cos q2, b3 + b4 cos q2], [b3 + b4 cos q2, b3]]``;
* ``C q̇ = [−h (2 q̇1 q̇2 + q̇2²), h q̇1²]``, ``h = b4 sin q2``;
* ``G = [b5 cos q1 + b6 cos(q1 + q2), b6 cos(q1 + q2)]``;
* friction per joint, split as the partition sees it into a structured part and the unstructured ``d``:
  ``"paper"`` (the paper's unsigned model) ``f_c + f_v q̇_j`` and ``d_j = (f_s − f_c) exp(−|q̇_j/θ_s|^{δ_s})``;
  ``"stribeck"`` (physically signed) ``f_c sgn(q̇_j) + f_v q̇_j`` and ``d_j = sgn(q̇_j)(f_s − f_c) exp(...)``.

The lumped parameters (the paper prints ``I2`` inside the bracket of ``m11``; it belongs outside):
``b1 = m1 lc1² + I1 + m2 (l1² + lc2²) + I2``, ``b2 = 2 m2 l1 lc2``, ``b3 = m2 lc2² + I2``, ``b4 = m2 l1 lc2``,
``b5 = (m1 lc1 + m2 l1) g``, ``b6 = m2 lc2 g``. With ``θ = [b1, ..., b6, f_c, f_v]`` the model is linear in θ:
``Y(q, q̇, v, a) θ = M(q) a + C(q, q̇) v + G(q) + f_c c(q̇) + f_v q̇`` (Slotine–Li regressor, ``c = 1`` or
``sgn``). The plant (truth), the partition (knowledge), computed torque, adaptive control and the Pinocchio
model of the arm all use this module. Angles rad, torques N·m, masses kg, lengths m.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace
from typing import NamedTuple

import numpy as np

from rlc.errors import InvalidParameterError
from rlc.jit import nb
from rlc.validation import nonnegative_scalar, positive_scalar

FRICTION_MODELS = ("paper", "stribeck")
"""Friction models: the paper's unsigned one and the signed Stribeck one."""


class TwoLinkModel(NamedTuple):
    """The arm's parameters as the compiled functions take them.

    Attributes
    ----------
    theta : ndarray, shape (8,)
        ``[b1, ..., b6, f_c, f_v]``.
    spread : float
        ``f_s − f_c``, N·m: the bound of each joint's unstructured friction.
    theta_s : float
        Stribeck velocity, rad/s.
    delta_s : float
        Stribeck exponent.
    signed : bool
        Stribeck (signed) friction instead of the paper's.
    """

    theta: np.ndarray
    spread: float
    theta_s: float
    delta_s: float
    signed: bool


@dataclass(frozen=True)
class TwoLinkParameters:
    """Physical parameters of the two-link arm; defaults are the paper's (Section 6).

    Attributes
    ----------
    m1, m2 : float
        Link masses, kg.
    l1, l2 : float
        Link lengths, m (``l2`` does not enter the joint-space dynamics).
    lc1, lc2 : float
        Distance from each joint to its link's centre of mass, m.
    inertia1, inertia2 : float
        Link inertias about the centre of mass, kg·m².
    f_c, f_s : float
        Coulomb and static friction levels, N·m (``f_s ≥ f_c``).
    f_v : float
        Viscous friction, N·m·s/rad.
    theta_s : float
        Stribeck velocity, rad/s.
    delta_s : float
        Stribeck exponent (dimensionless).
    gravity : float
        m/s².
    friction : {"paper", "stribeck"}
        Friction model, see the module docstring.
    """

    m1: float = 4.0
    m2: float = 3.0
    l1: float = 0.5
    l2: float = 0.5
    lc1: float = 0.3
    lc2: float = 0.25
    inertia1: float = 0.4
    inertia2: float = 0.25
    f_c: float = 3.5
    f_s: float = 3.65
    f_v: float = 1.06
    theta_s: float = 0.1
    delta_s: float = 0.05
    gravity: float = 9.81
    friction: str = "paper"

    def __post_init__(self) -> None:
        for item in fields(self):
            if item.name == "friction":
                continue
            value = getattr(self, item.name)
            if item.name in ("m1", "m2", "l1", "l2", "theta_s", "delta_s"):
                object.__setattr__(self, item.name, positive_scalar(item.name, value))
            else:
                object.__setattr__(self, item.name, nonnegative_scalar(item.name, value))
        if self.friction not in FRICTION_MODELS:
            raise InvalidParameterError(f"friction must be one of {FRICTION_MODELS}, got {self.friction!r}")
        if self.f_s < self.f_c:
            raise InvalidParameterError(f"f_s ({self.f_s}) must be >= f_c ({self.f_c})")

    def with_changes(self, **changes: float | str) -> "TwoLinkParameters":
        """A copy with some parameters replaced (validated again)."""
        return replace(self, **changes)

    def lumped(self) -> np.ndarray:
        """The lumped inertial parameters ``(b1, ..., b6)`` of Section 6, shape (6,)."""
        m1, m2, l1, lc1, lc2 = self.m1, self.m2, self.l1, self.lc1, self.lc2
        return np.array(
            [
                m1 * lc1**2 + self.inertia1 + m2 * (l1**2 + lc2**2) + self.inertia2,
                2.0 * m2 * l1 * lc2,
                m2 * lc2**2 + self.inertia2,
                m2 * l1 * lc2,
                (m1 * lc1 + m2 * l1) * self.gravity,
                m2 * lc2 * self.gravity,
            ]
        )

    def theta(self) -> np.ndarray:
        """``θ = [b1, ..., b6, f_c, f_v]``, the parameters the model is linear in, shape (8,)."""
        return np.array([*self.lumped(), self.f_c, self.f_v])

    @property
    def friction_bound(self) -> float:
        """Bound of each joint's unstructured friction ``|d_j| ≤ f_s − f_c`` (eq. 33), N·m."""
        return self.f_s - self.f_c

    def model(self) -> TwoLinkModel:
        """The parameters as the compiled functions take them."""
        return TwoLinkModel(self.theta(), self.friction_bound, self.theta_s, self.delta_s, self.friction == "stribeck")

    # --- NumPy views of the compiled physics, for tests, truth and diagnostics ------------------------------
    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """``M(q)``, shape (2, 2), kg·m²."""
        m11, m12, m22 = mass_matrix_entries(float(q[1]), self.theta())
        return np.array([[m11, m12], [m12, m22]])

    def mass_matrix_derivative(self, q: np.ndarray) -> np.ndarray:
        """``∂M/∂q``, shape (2, 2, 2): ``out[l] = ∂M/∂q_l``."""
        _, b2, _, b4, _, _ = self.lumped()
        s2 = np.sin(q[1])
        return np.array([np.zeros((2, 2)), [[-b2 * s2, -b4 * s2], [-b4 * s2, 0.0]]])

    def coriolis_matrix(self, q: np.ndarray, qdot: np.ndarray) -> np.ndarray:
        """Christoffel-form ``C(q, q̇)`` with ``C q̇`` the Coriolis/centrifugal torque, shape (2, 2)."""
        out = np.zeros((2, 2))
        coriolis_matrix_into(float(q[1]), float(qdot[0]), float(qdot[1]), self.theta(), out)
        return out

    def gravity_torque(self, q: np.ndarray) -> np.ndarray:
        """``G(q)``, shape (2,), N·m."""
        return np.array(gravity_torque(float(q[0]), float(q[1]), self.theta()))

    def friction_torque(self, qdot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Friction as the partition sees it: (structured part, unstructured part ``d``), each (2,), N·m."""
        model = self.model()
        parts = np.array([friction(float(w), model) for w in np.asarray(qdot, dtype=float)])
        return parts[:, 0], parts[:, 1]

    def bias_torque(self, q: np.ndarray, qdot: np.ndarray) -> np.ndarray:
        """``h(x̄) + d(x̄) = C q̇ + G + F``, shape (2,)."""
        structured, unstructured = self.friction_torque(qdot)
        return self.coriolis_matrix(q, qdot) @ qdot + self.gravity_torque(q) + structured + unstructured

    def inverse_dynamics(self, q: np.ndarray, qdot: np.ndarray, qddot: np.ndarray) -> np.ndarray:
        """``τ = M q̈ + C q̇ + G + F``, shape (2,)."""
        return self.mass_matrix(q) @ qddot + self.bias_torque(q, qdot)


@nb.njit(cache=True, error_model="numpy", inline="always")
def stribeck(ratio, exponent):  # pragma: no cover - compiled
    """``exp(−|ratio|^exponent)`` (1 at ratio = 0), computed as ``exp(−exp(exponent · ln|ratio|))``."""
    magnitude = abs(ratio)
    if magnitude == 0.0:
        return 1.0
    return math.exp(-math.exp(exponent * math.log(magnitude)))


@nb.njit(cache=True, inline="always")
def mass_matrix_entries(q2, theta):  # pragma: no cover - compiled
    """``(m11, m12, m22)`` of ``M(q)``; only ``q2`` enters."""
    c2 = math.cos(q2)
    return theta[0] + theta[1] * c2, theta[2] + theta[3] * c2, theta[2]


@nb.njit(cache=True, inline="always")
def gravity_torque(q1, q2, theta):  # pragma: no cover - compiled
    """``G(q)`` as a pair, N·m."""
    c12 = math.cos(q1 + q2)
    return theta[4] * math.cos(q1) + theta[5] * c12, theta[5] * c12


@nb.njit(cache=True)
def coriolis_matrix_into(q2, w1, w2, theta, out):  # pragma: no cover - compiled
    """Christoffel-form ``C(q, q̇)`` into ``out`` (2, 2)."""
    h = theta[3] * math.sin(q2)
    out[0, 0] = -h * w2
    out[0, 1] = -h * (w1 + w2)
    out[1, 0] = h * w1
    out[1, 1] = 0.0


@nb.njit(cache=True, error_model="numpy", inline="always")
def friction(w, model):  # pragma: no cover - compiled
    """One joint's friction at velocity ``w``: (structured part, unstructured part ``d``), N·m."""
    theta = model.theta
    unstructured = model.spread * stribeck(w / model.theta_s, model.delta_s)
    if model.signed:
        if w == 0.0:
            return theta[7] * w, 0.0
        sign = math.copysign(1.0, w)
        return theta[6] * sign + theta[7] * w, sign * unstructured
    return theta[6] + theta[7] * w, unstructured


@nb.njit(cache=True, error_model="numpy", inline="always")
def forward_dynamics(x, tau1, tau2, model, dx):  # pragma: no cover - compiled
    """``ẋ = [q̇, M⁻¹(τ − C q̇ − G − F)]`` into ``dx`` (4,), from ``x = [q1, q2, q̇1, q̇2]`` and the joint torques."""
    q1, q2, w1, w2 = x[0], x[1], x[2], x[3]
    theta = model.theta
    m11, m12, m22 = mass_matrix_entries(q2, theta)
    g1, g2 = gravity_torque(q1, q2, theta)
    h = theta[3] * math.sin(q2)
    s1, d1 = friction(w1, model)
    s2, d2 = friction(w2, model)
    rhs1 = tau1 + h * (2.0 * w1 * w2 + w2 * w2) - g1 - (s1 + d1)
    rhs2 = tau2 - h * w1 * w1 - g2 - (s2 + d2)
    det = m11 * m22 - m12 * m12
    dx[0] = w1
    dx[1] = w2
    dx[2] = (m22 * rhs1 - m12 * rhs2) / det
    dx[3] = (m11 * rhs2 - m12 * rhs1) / det


@nb.njit(cache=True, inline="always")
def regressor_entries(x, v0, v1, a0, a1, signed):  # pragma: no cover - compiled
    """The Slotine–Li regressor ``Y(q, q̇, v, a)`` (2×8) as 16 scalars, row-major.

    ``Y θ = M(q) a + C(q, q̇) v + G(q) + f_c c(q̇) + f_v q̇`` with ``θ = [b1..b6, f_c, f_v]`` and
    ``c(q̇) = 1`` (paper friction) or ``sgn q̇`` (Stribeck).
    """
    q1, q2, w1, w2 = x[0], x[1], x[2], x[3]
    c2 = math.cos(q2)
    s2 = math.sin(q2)
    c12 = math.cos(q1 + q2)
    coulomb1, coulomb2 = 1.0, 1.0
    if signed:
        coulomb1 = 0.0 if w1 == 0.0 else math.copysign(1.0, w1)
        coulomb2 = 0.0 if w2 == 0.0 else math.copysign(1.0, w2)
    return (a0, c2 * a0, a1, c2 * a1 - s2 * (w2 * v0 + (w1 + w2) * v1), math.cos(q1), c12, coulomb1, w1,
            0.0, 0.0, a0 + a1, c2 * a0 + s2 * w1 * v0, 0.0, c12, coulomb2, w2)


@nb.njit(cache=True)
def regressor_into(x, v, a, signed, y):  # pragma: no cover - compiled
    """The Slotine–Li regressor ``Y(q, q̇, v, a)`` into ``y`` (2, 8); see :func:`regressor_entries`."""
    entries = regressor_entries(x, v[0], v[1], a[0], a[1], signed)
    for index in range(16):
        y[index // 8, index % 8] = entries[index]
