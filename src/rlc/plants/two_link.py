"""The paper's two-link planar manipulator (Section 6, with ERRATA items 2 and 4).

Dynamics (eq. 1 specialised): ``M(q) q̈ + C(q, q̇) q̇ + G(q) + F(q̇) = u`` with

* ``M = [[b1 + b2 cos q2, b3 + b4 cos q2], [b3 + b4 cos q2, b3]]``
* ``C q̇ = [−h (2 q̇1 q̇2 + q̇2²), h q̇1²]``, ``h = b4 sin q2``
* ``G = [b5 cos q1 + b6 cos(q1 + q2), b6 cos(q1 + q2)]``
* friction per joint. ``"paper"`` (default, the paper's unsigned model):
  ``F_j = f_c + (f_s − f_c) exp(−|q̇_j/θ_s|^{δ_s}) + f_v q̇_j``;
  ``"stribeck"`` (physically signed): ``F_j = sgn(q̇_j)[f_c + (f_s − f_c) exp(−|q̇_j/θ_s|^{δ_s})] + f_v q̇_j``.

``b1 = m1 lc1² + I1 + m2 (l1² + lc2²) + I2``, ``b2 = 2 m2 l1 lc2``, ``b3 = m2 lc2² + I2``, ``b4 = m2 l1 lc2``,
``b5 = (m1 lc1 + m2 l1) g``, ``b6 = m2 lc2 g``. Angles in rad, torques in N·m, masses in kg, lengths in m.

An optional external torque ``τ_j(t) = a_j sin(2π f t + φ_{i,j})`` acts on the joints
(``M q̈ + C q̇ + G + F = u + τ``): with ``repeatable=False`` the phases are drawn afresh for every iteration i
from the seed, a bounded non-repeatable disturbance (``|τ_j| ≤ a_j``) that learning cannot remove.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace

import numba as nb
import numpy as np

from rlc.errors import InvalidParameterError
from rlc.plants.base import Plant
from rlc.validation import nonnegative_scalar, positive_scalar

FRICTION_MODELS = ("paper", "stribeck")
"""Friction models: the paper's unsigned one (index 0) and the signed Stribeck one (index 1)."""

# Layout of the kernel parameter vector.
_B1, _B2, _B3, _B4, _B5, _B6, _FC, _FS, _FV, _THETA_S, _DELTA_S, _SIGNED = range(12)
_TAU_A1, _TAU_A2, _TAU_OMEGA, _TAU_PHI1, _TAU_PHI2 = range(12, 17)


@dataclass(frozen=True)
class TorqueDisturbance:
    """External joint torque ``τ_j(t) = amplitude_j sin(2π frequency t + φ_j)``.

    Attributes
    ----------
    amplitude : tuple of float
        ``a_j`` per joint, N·m (the bound ``|τ_j| ≤ a_j``).
    frequency : float
        Hz.
    repeatable : bool
        If True, the same phases every iteration (learnable); if False, fresh phases each iteration.
    seed : int
        Seed of the phases: iteration i uses ``default_rng([seed, i])``, so a resumed run draws the same.
    """

    amplitude: tuple[float, ...] = (0.0, 0.0)
    frequency: float = 1.0
    repeatable: bool = False
    seed: int = 0

    def __post_init__(self) -> None:
        amplitude = tuple(nonnegative_scalar("disturbance amplitude", a) for a in self.amplitude)
        object.__setattr__(self, "amplitude", amplitude)
        object.__setattr__(self, "frequency", nonnegative_scalar("disturbance frequency", self.frequency))

    def phases(self, iteration: int, n_joints: int) -> np.ndarray:
        """Phases ``φ_j`` of iteration ``iteration``, rad, shape (n_joints,)."""
        rng = np.random.default_rng([self.seed, 0 if self.repeatable else iteration])
        return rng.uniform(0.0, 2.0 * np.pi, size=n_joints)

    def torque(self, t: float, iteration: int) -> np.ndarray:
        """``τ(t)`` of iteration ``iteration``, N·m, shape (n_joints,)."""
        amplitude = np.asarray(self.amplitude)
        return amplitude * np.sin(2.0 * np.pi * self.frequency * t + self.phases(iteration, amplitude.size))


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
        """The lumped inertial parameters ``(b1, ..., b6)`` of Section 6 (ERRATA item 2), shape (6,)."""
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

    @property
    def friction_bound(self) -> float:
        """Bound of each joint's unstructured friction ``|d_j| ≤ f_s − f_c`` (eq. 33), N·m."""
        return self.f_s - self.f_c


@nb.njit(cache=True, error_model="numpy")
def stribeck(ratio, exponent):  # pragma: no cover - compiled
    """``exp(−|ratio|^exponent)`` (1 at ratio = 0), computed as ``exp(−exp(exponent · ln|ratio|))``."""
    magnitude = abs(ratio)
    if magnitude == 0.0:
        return 1.0
    return math.exp(-math.exp(exponent * math.log(magnitude)))


@nb.njit(cache=True, error_model="numpy", inline="always")
def two_link_dynamics(t, x, u, params, dx):  # pragma: no cover - compiled
    """Compiled forward dynamics ``ẋ = [q̇, M⁻¹(u − C q̇ − G − F)]``; writes into ``dx`` (4,)."""
    q1, q2, w1, w2 = x[0], x[1], x[2], x[3]
    c2 = math.cos(q2)
    s2 = math.sin(q2)
    m11 = params[_B1] + params[_B2] * c2
    m12 = params[_B3] + params[_B4] * c2
    m22 = params[_B3]
    h = params[_B4] * s2
    c12 = math.cos(q1 + q2)
    tau1 = 0.0
    tau2 = 0.0
    if params[_TAU_A1] != 0.0 or params[_TAU_A2] != 0.0:
        omega_t = params[_TAU_OMEGA] * t
        tau1 = params[_TAU_A1] * math.sin(omega_t + params[_TAU_PHI1])
        tau2 = params[_TAU_A2] * math.sin(omega_t + params[_TAU_PHI2])
    rhs1 = u[0] + tau1 + h * (2.0 * w1 * w2 + w2 * w2) - params[_B5] * math.cos(q1) - params[_B6] * c12
    rhs2 = u[1] + tau2 - h * w1 * w1 - params[_B6] * c12
    spread = params[_FS] - params[_FC]
    inv_theta = 1.0 / params[_THETA_S]
    f1 = params[_FC] + spread * stribeck(w1 * inv_theta, params[_DELTA_S])
    f2 = params[_FC] + spread * stribeck(w2 * inv_theta, params[_DELTA_S])
    if params[_SIGNED] != 0.0:
        f1 = math.copysign(f1, w1) if w1 != 0.0 else 0.0
        f2 = math.copysign(f2, w2) if w2 != 0.0 else 0.0
    rhs1 -= f1 + params[_FV] * w1
    rhs2 -= f2 + params[_FV] * w2
    det = m11 * m22 - m12 * m12
    dx[0] = w1
    dx[1] = w2
    dx[2] = (m22 * rhs1 - m12 * rhs2) / det
    dx[3] = (m11 * rhs2 - m12 * rhs1) / det


class TwoLinkArm(Plant):
    """The two-link arm as a plant (truth).

    Parameters
    ----------
    parameters : TwoLinkParameters, optional
        Physical parameters; the paper's by default.
    disturbance : TorqueDisturbance, optional
        External torque acting on the joints; none by default.
    """

    name = "two_link"
    order = 2
    n_channels = 2
    kernel_dynamics = staticmethod(two_link_dynamics)

    def __init__(self, parameters: TwoLinkParameters | None = None, *, disturbance: TorqueDisturbance | None = None) -> None:
        self.parameters = parameters if parameters is not None else TwoLinkParameters()
        self.disturbance = disturbance if disturbance is not None else TorqueDisturbance()
        if len(self.disturbance.amplitude) != 2:
            raise InvalidParameterError(f"disturbance amplitude needs 2 entries, got {len(self.disturbance.amplitude)}")

    def kernel_params(self, iteration: int = 0) -> np.ndarray:
        p, tau = self.parameters, self.disturbance
        signed = float(FRICTION_MODELS.index(p.friction))
        phases = tau.phases(iteration, 2)
        return np.concatenate(
            [
                p.lumped(),
                [p.f_c, p.f_s, p.f_v, p.theta_s, p.delta_s, signed],
                [*tau.amplitude, 2.0 * np.pi * tau.frequency, *phases],
            ]
        )

    # --- model terms (NumPy), the physics the tests check -------------------------------------------------
    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """``M(q)``, shape (2, 2), kg·m²."""
        b1, b2, b3, b4, _, _ = self.parameters.lumped()
        c2 = np.cos(q[1])
        return np.array([[b1 + b2 * c2, b3 + b4 * c2], [b3 + b4 * c2, b3]])

    def mass_matrix_derivative(self, q: np.ndarray) -> np.ndarray:
        """``∂M/∂q``, shape (2, 2, 2): ``out[l] = ∂M/∂q_l``."""
        _, b2, _, b4, _, _ = self.parameters.lumped()
        s2 = np.sin(q[1])
        return np.array([np.zeros((2, 2)), [[-b2 * s2, -b4 * s2], [-b4 * s2, 0.0]]])

    def coriolis_matrix(self, q: np.ndarray, qdot: np.ndarray) -> np.ndarray:
        """Christoffel-form ``C(q, q̇)`` with ``C q̇`` the Coriolis/centrifugal torque, shape (2, 2)."""
        h = self.parameters.lumped()[3] * np.sin(q[1])
        return np.array([[-h * qdot[1], -h * (qdot[0] + qdot[1])], [h * qdot[0], 0.0]])

    def gravity_torque(self, q: np.ndarray) -> np.ndarray:
        """``G(q)``, shape (2,), N·m."""
        b5, b6 = self.parameters.lumped()[4:]
        c12 = np.cos(q[0] + q[1])
        return np.array([b5 * np.cos(q[0]) + b6 * c12, b6 * c12])

    def friction_torque(self, qdot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Friction split as the partition sees it: (structured part, unstructured part ``d``), each (2,).

        The structured part is ``f_c + f_v q̇`` (paper) or ``f_c sgn(q̇) + f_v q̇`` (Stribeck); ``d`` is the
        exponential Stribeck term, ``0 ≤ |d_j| ≤ f_s − f_c``.
        """
        p = self.parameters
        qdot = np.asarray(qdot, dtype=float)
        stribeck = (p.f_s - p.f_c) * np.exp(-(np.abs(qdot / p.theta_s) ** p.delta_s))
        if p.friction == "paper":
            return p.f_c + p.f_v * qdot, stribeck
        return p.f_c * np.sign(qdot) + p.f_v * qdot, np.sign(qdot) * stribeck

    def bias_torque(self, q: np.ndarray, qdot: np.ndarray) -> np.ndarray:
        """``h(x̄) + d(x̄) = C q̇ + G + F``, shape (2,)."""
        structured, unstructured = self.friction_torque(qdot)
        return self.coriolis_matrix(q, qdot) @ qdot + self.gravity_torque(q) + structured + unstructured

    def inverse_dynamics(self, q: np.ndarray, qdot: np.ndarray, qddot: np.ndarray) -> np.ndarray:
        """``u = M q̈ + C q̇ + G + F``, shape (2,)."""
        return self.mass_matrix(q) @ qddot + self.bias_torque(q, qdot)

    def dynamics(self, t: float, x: np.ndarray, u: np.ndarray, iteration: int = 0) -> np.ndarray:
        q, qdot = x[:2], x[2:]
        torque = np.asarray(u, dtype=float) + self.disturbance.torque(t, iteration)
        qddot = np.linalg.solve(self.mass_matrix(q), torque - self.bias_torque(q, qdot))
        return np.concatenate([qdot, qddot])
