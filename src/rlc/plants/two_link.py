"""The paper's two-link planar manipulator (Section 6) as a plant: the truth the simulator integrates.

The physics (``M``, ``C``, ``G``, friction) lives in :mod:`rlc.models.two_link`; this module adds what only the
truth has: an optional external torque ``τ_j(t) = a_j sin(2π f t + φ_{i,j})`` on the joints
(``M q̈ + C q̇ + G + F = u + τ``). With ``repeatable=False`` the phases are drawn afresh for every iteration i
from the seed: a bounded non-repeatable disturbance (``|τ_j| ≤ a_j``) that learning cannot remove.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from rlc.errors import InvalidParameterError
from rlc.jit import nb
from rlc.models.two_link import FRICTION_MODELS, TwoLinkModel, TwoLinkParameters, forward_dynamics
from rlc.plants.base import Plant
from rlc.signals import Signals
from rlc.validation import nonnegative_scalar

__all__ = ["FRICTION_MODELS", "TorqueDisturbance", "TwoLinkArm", "TwoLinkParameters", "TwoLinkPlantParams",
           "two_link_dynamics"]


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


class TwoLinkPlantParams(NamedTuple):
    """Kernel parameters of the two-link plant in one iteration.

    Attributes
    ----------
    model : TwoLinkModel
        The true arm.
    tau_amplitude, tau_phase : ndarray, shape (2,)
        External torque amplitude (N·m) and phase (rad) per joint.
    tau_omega : float
        External torque angular frequency, rad/s.
    disturbed : bool
        Whether any amplitude is non-zero (skips the sines otherwise).
    """

    model: TwoLinkModel
    tau_amplitude: np.ndarray
    tau_phase: np.ndarray
    tau_omega: float
    disturbed: bool


@nb.njit(cache=True, error_model="numpy", inline="always")
def two_link_dynamics(t, x, u, params, dx):  # pragma: no cover - compiled
    """Compiled ``ẋ`` of the arm under input ``u`` plus the external torque; writes into ``dx`` (4,)."""
    tau1 = u[0]
    tau2 = u[1]
    if params.disturbed:
        omega_t = params.tau_omega * t
        tau1 += params.tau_amplitude[0] * math.sin(omega_t + params.tau_phase[0])
        tau2 += params.tau_amplitude[1] * math.sin(omega_t + params.tau_phase[1])
    forward_dynamics(x, tau1, tau2, params.model, dx)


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
    signals = Signals(("q1", "q2"), ("rad", "rad"), ("u1", "u2"), ("N·m", "N·m"), 2)
    kernel_dynamics = staticmethod(two_link_dynamics)

    def __init__(self, parameters: TwoLinkParameters | None = None, *, disturbance: TorqueDisturbance | None = None) -> None:
        self.parameters = parameters if parameters is not None else TwoLinkParameters()
        self.disturbance = disturbance if disturbance is not None else TorqueDisturbance()
        if len(self.disturbance.amplitude) != 2:
            raise InvalidParameterError(f"disturbance amplitude needs 2 entries, got {len(self.disturbance.amplitude)}")
        self._model: TwoLinkModel = self.parameters.model()
        self._amplitude = np.array(self.disturbance.amplitude, dtype=float)
        self._disturbed = bool(np.any(self._amplitude != 0.0))
        self._undisturbed = TwoLinkPlantParams(self._model, self._amplitude, np.zeros(2), 0.0, False)
        """The parameters of every iteration when no torque acts (the kernels only read them)."""

    def kernel_params(self, iteration: int = 0) -> TwoLinkPlantParams:
        if not self._disturbed:
            return self._undisturbed
        tau = self.disturbance
        return TwoLinkPlantParams(self._model, self._amplitude, tau.phases(iteration, 2), 2.0 * np.pi * tau.frequency,
                                  True)

    # --- the truth's model terms, for tests, diagnostics and baselines --------------------------------------
    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """``M(q)``, shape (2, 2), kg·m²."""
        return self.parameters.mass_matrix(q)

    def mass_matrix_derivative(self, q: np.ndarray) -> np.ndarray:
        """``∂M/∂q``, shape (2, 2, 2): ``out[l] = ∂M/∂q_l``."""
        return self.parameters.mass_matrix_derivative(q)

    def coriolis_matrix(self, q: np.ndarray, qdot: np.ndarray) -> np.ndarray:
        """Christoffel-form ``C(q, q̇)``, shape (2, 2)."""
        return self.parameters.coriolis_matrix(q, qdot)

    def gravity_torque(self, q: np.ndarray) -> np.ndarray:
        """``G(q)``, shape (2,), N·m."""
        return self.parameters.gravity_torque(q)

    def friction_torque(self, qdot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Friction split as the partition sees it: (structured part, unstructured part ``d``), each (2,)."""
        return self.parameters.friction_torque(qdot)

    def bias_torque(self, q: np.ndarray, qdot: np.ndarray) -> np.ndarray:
        """``h(x̄) + d(x̄) = C q̇ + G + F``, shape (2,)."""
        return self.parameters.bias_torque(q, qdot)

    def inverse_dynamics(self, q: np.ndarray, qdot: np.ndarray, qddot: np.ndarray) -> np.ndarray:
        """``u = M q̈ + C q̇ + G + F``, shape (2,)."""
        return self.parameters.inverse_dynamics(q, qdot, qddot)

    def dynamics(self, t: float, x: np.ndarray, u: np.ndarray, iteration: int = 0) -> np.ndarray:
        q, qdot = x[:2], x[2:]
        torque = np.asarray(u, dtype=float) + self.disturbance.torque(t, iteration)
        qddot = np.linalg.solve(self.mass_matrix(q), torque - self.bias_torque(q, qdot))
        return np.concatenate([qdot, qddot])
