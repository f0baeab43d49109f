"""Baseline controllers to compare RLC against, on the same plant, trajectory, sampling and integrator.

* :class:`ILCGains` — classical iterative learning control: PD feedback ``u = u_ff + K_p e + K_d ė`` plus a
  learned feed-forward ``u_ff,i+1[k] = Q(u_ff,i[k] + L_p e_i[k+1] + L_d ė_i[k+1])`` (Arimoto P-type with
  ``L_d = 0``, PD-type with both), with an optional zero-phase Butterworth Q-filter applied between iterations.
* :class:`TwoLinkComputedTorque` — ``u = M̂(q)(q̈_d + K_d ė + K_p e) + Ĉ(q, q̇) q̇ + Ĝ(q) + F̂(q̇)`` with a
  nominal model (its parameters may be off).
* :class:`TwoLinkAdaptive` — Slotine–Li adaptive control: ``q̇_r = q̇_d + c1 e``, ``s = q̇ − q̇_r = −σ``,
  ``u = Y(q, q̇, q̇_r, q̈_r) θ̂ − K_D s``, ``θ̂̇ = −Γ Yᵀ s`` (Euler at the sampling period), with the constant
  parameters ``θ = [b1..b6, f_c, f_v]`` of the same regressor structure as the RLC partition; θ̂ carries
  over from iteration to iteration.

Robust control alone and learning alone are RLC variants: ``RLCGains(learning_law="none")`` and
``RLCGains(robust_part="linear")``. e = q_d − q throughout.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import ClassVar

import numba as nb
import numpy as np
from scipy.signal import butter, filtfilt

from rlc.control.base import ControllerSpec
from rlc.control.rlc import saturates
from rlc.errors import InvalidParameterError
from rlc.partitions.base import Partition
from rlc.plants.two_link import FRICTION_MODELS, TwoLinkParameters
from rlc.validation import nonnegative_scalar, positive_scalar


@dataclass(frozen=True)
class ILCGains(ControllerSpec):
    """Classical ILC with PD feedback.

    Attributes
    ----------
    kp, kd : float
        Feedback gains, N·m/rad and N·m·s/rad.
    learn_p, learn_d : float
        Learning gains on e and ė (P-type: ``learn_d = 0``).
    q_filter_hz : float or None
        Cut-off of the zero-phase 2nd-order Butterworth Q-filter, Hz; None for no filter.
    """

    kp: float = 20.0
    kd: float = 10.0
    learn_p: float = 20.0
    learn_d: float = 10.0
    q_filter_hz: float | None = None
    name: ClassVar[str] = "ilc"

    def __post_init__(self) -> None:
        for key in ("kp", "kd", "learn_p", "learn_d"):
            object.__setattr__(self, key, nonnegative_scalar(key, getattr(self, key)))
        if self.q_filter_hz is not None:
            object.__setattr__(self, "q_filter_hz", positive_scalar("q_filter_hz", self.q_filter_hz))

    def kernel_params(self, *, sample_period: float = 0.0) -> np.ndarray:
        return np.array([self.kp, self.kd, self.learn_p, self.learn_d])

    def memory_shape(self, n_samples: int, partition: Partition) -> tuple[int, int]:
        """The feed-forward input per sample: (N, n)."""
        return (n_samples, partition.n_channels)

    def after_period(self, memory: np.ndarray, *, sample_period: float) -> None:
        """Zero-phase Q-filter of the feed-forward along time (if configured)."""
        if self.q_filter_hz is None:
            return
        nyquist = 0.5 / sample_period
        if self.q_filter_hz >= nyquist:
            raise InvalidParameterError(f"q_filter_hz ({self.q_filter_hz}) must be below Nyquist ({nyquist:g} Hz)")
        b, a = butter(2, self.q_filter_hz / nyquist)
        memory[:] = filtfilt(b, a, memory, axis=0)


@nb.njit(cache=True)
def ilc_learn(row, x, reference, memory, params):  # pragma: no cover - compiled
    """``u_ff[row] += L_p e + L_d ė`` with the errors of the state ``x``."""
    n = memory.shape[1]
    for i in range(n):
        memory[row, i] += params[2] * (reference[i] - x[i]) + params[3] * (reference[n + i] - x[n + i])


@nb.njit(cache=True)
def ilc_step(k, t, x, reference, sigma, a, a_prev, has_prev, memory, l_g, rho_bb, params, limit, limit_known,
             scratch, u):  # pragma: no cover - compiled
    """PD feedback plus learned feed-forward; learns row k−1 from the errors at sample k."""
    n = u.shape[0]
    for i in range(n):
        u[i] = memory[k, i] + params[0] * (reference[i] - x[i]) + params[1] * (reference[n + i] - x[n + i])
    if has_prev and scratch[0] == 0.0:
        ilc_learn(k - 1, x, reference, memory, params)
    scratch[0] = 1.0 if (limit_known and saturates(u, limit)) else 0.0


@nb.njit(cache=True)
def ilc_finish(n_samples, sigma_end, x_end, reference_end, a_prev, has_prev, memory, params, limit_known,
               scratch):  # pragma: no cover - compiled
    """Learn the last row from the errors at ``t = T_f``."""
    if has_prev and scratch[0] == 0.0:
        ilc_learn(n_samples - 1, x_end, reference_end, memory, params)


ILCGains.kernel_step = staticmethod(ilc_step)
ILCGains.kernel_finish = staticmethod(ilc_finish)


def _model_vector(model: TwoLinkParameters) -> list[float]:
    """``[b1..b6, f_c, f_v, signed]`` of a (nominal) model."""
    return [*model.lumped(), model.f_c, model.f_v, float(FRICTION_MODELS.index(model.friction))]


@nb.njit(cache=True)
def _coulomb(velocity, signed):  # pragma: no cover - compiled
    if signed == 0.0:
        return 1.0
    if velocity == 0.0:
        return 0.0
    return math.copysign(1.0, velocity)


@nb.njit(cache=True)
def two_link_model_regressor(x, v, acc, signed, y):  # pragma: no cover - compiled
    """Slotine–Li regressor ``Y`` (2×8) with ``Y θ = M(q) acc + C(q, q̇) v + G(q) + f_c c(q̇) + f_v q̇``."""
    q1, q2, w1, w2 = x[0], x[1], x[2], x[3]
    c2 = math.cos(q2)
    s2 = math.sin(q2)
    c12 = math.cos(q1 + q2)
    y[:, :] = 0.0
    y[0, 0] = acc[0]
    y[0, 1] = c2 * acc[0]
    y[0, 2] = acc[1]
    y[0, 3] = c2 * acc[1] - s2 * (w2 * v[0] + (w1 + w2) * v[1])
    y[0, 4] = math.cos(q1)
    y[0, 5] = c12
    y[0, 6] = _coulomb(w1, signed)
    y[0, 7] = w1
    y[1, 2] = acc[0] + acc[1]
    y[1, 3] = c2 * acc[0] + s2 * w1 * v[0]
    y[1, 5] = c12
    y[1, 6] = _coulomb(w2, signed)
    y[1, 7] = w2


@dataclass(frozen=True)
class TwoLinkComputedTorque(ControllerSpec):
    """Computed torque with a nominal two-link model.

    Attributes
    ----------
    nominal : TwoLinkParameters
        The model the controller believes (e.g. ``TwoLinkParameters().with_changes(m2=...)``).
    kp, kd : float
        Outer-loop gains, 1/s² and 1/s (``q̈ = q̈_d + K_d ė + K_p e``).
    """

    nominal: TwoLinkParameters = field(default_factory=TwoLinkParameters)
    kp: float = 100.0
    kd: float = 20.0
    name: ClassVar[str] = "computed_torque"

    def __post_init__(self) -> None:
        object.__setattr__(self, "kp", nonnegative_scalar("kp", self.kp))
        object.__setattr__(self, "kd", nonnegative_scalar("kd", self.kd))

    def kernel_params(self, *, sample_period: float = 0.0) -> np.ndarray:
        return np.array([*_model_vector(self.nominal), self.kp, self.kd])

    def memory_shape(self, n_samples: int, partition: Partition) -> tuple[int, int]:
        """No memory: (1, 1), unused."""
        return (1, 1)


@nb.njit(cache=True)
def computed_torque_step(k, t, x, reference, sigma, a, a_prev, has_prev, memory, l_g, rho_bb, params, limit,
                         limit_known, scratch, u):  # pragma: no cover - compiled
    """``u = M̂ (q̈_d + K_d ė + K_p e) + Ĉ q̇ + Ĝ + F̂``; ``params = [b̂1..b̂6, f̂_c, f̂_v, signed, K_p, K_d]``."""
    acc = np.empty(2)
    for i in range(2):
        acc[i] = reference[4 + i] + params[10] * (reference[2 + i] - x[2 + i]) + params[9] * (reference[i] - x[i])
    y = np.empty((2, 8))
    two_link_model_regressor(x, x[2:4], acc, params[8], y)
    for i in range(2):
        s = 0.0
        for j in range(8):
            s += y[i, j] * params[j]
        u[i] = s


@nb.njit(cache=True)
def no_finish(n_samples, sigma_end, x_end, reference_end, a_prev, has_prev, memory, params, limit_known,
              scratch):  # pragma: no cover - compiled
    """Nothing to close at the end of a period."""


TwoLinkComputedTorque.kernel_step = staticmethod(computed_torque_step)
TwoLinkComputedTorque.kernel_finish = staticmethod(no_finish)


@dataclass(frozen=True)
class TwoLinkAdaptive(ControllerSpec):
    """Slotine–Li adaptive control of the two-link arm.

    Attributes
    ----------
    c1 : float
        ``λ`` of ``q̇_r = q̇_d + λ e``; must equal the partition's surface coefficient (so ``s = −σ``).
    kd : float
        ``K_D``, N·m·s/rad.
    adaptation_gain : float
        ``Γ = adaptation_gain · I``.
    initial : TwoLinkParameters or None
        θ̂ at the first iteration from this model; zeros if None.
    friction : {"paper", "stribeck"}
        Friction structure of ``Y``.
    """

    c1: float = 2.0
    kd: float = 10.0
    adaptation_gain: float = 5.0
    initial: TwoLinkParameters | None = None
    friction: str = "paper"
    name: ClassVar[str] = "adaptive"

    def __post_init__(self) -> None:
        object.__setattr__(self, "c1", positive_scalar("c1", self.c1))
        object.__setattr__(self, "kd", nonnegative_scalar("kd", self.kd))
        object.__setattr__(self, "adaptation_gain", nonnegative_scalar("adaptation_gain", self.adaptation_gain))
        if self.friction not in FRICTION_MODELS:
            raise InvalidParameterError(f"friction must be one of {FRICTION_MODELS}, got {self.friction!r}")

    def kernel_params(self, *, sample_period: float = 0.0) -> np.ndarray:
        signed = float(FRICTION_MODELS.index(self.friction))
        return np.array([self.c1, self.kd, self.adaptation_gain, sample_period, signed])

    def memory_shape(self, n_samples: int, partition: Partition) -> tuple[int, int]:
        """θ̂ = [b1..b6, f_c, f_v]: (1, 8)."""
        if abs(partition.surface.coefficients[0] - self.c1) > 1e-12:
            raise InvalidParameterError(
                f"adaptive c1 ({self.c1}) must equal the sliding-surface coefficient ({partition.surface.coefficients[0]})"
            )
        return (1, 8)

    def initial_memory(self, n_samples: int, partition: Partition) -> np.ndarray:
        memory = np.zeros(self.memory_shape(n_samples, partition))
        if self.initial is not None:
            memory[0] = _model_vector(self.initial)[:8]
        return memory


@nb.njit(cache=True)
def adaptive_step(k, t, x, reference, sigma, a, a_prev, has_prev, memory, l_g, rho_bb, params, limit,
                  limit_known, scratch, u):  # pragma: no cover - compiled
    """``u = Y θ̂ + K_D σ``; ``θ̂ += T_s Γ Yᵀ σ`` (skipped on a known saturation)."""
    c1, kd, gamma, ts, signed = params[0], params[1], params[2], params[3], params[4]
    v = np.empty(2)
    acc = np.empty(2)
    for i in range(2):
        v[i] = reference[2 + i] + c1 * (reference[i] - x[i])
        acc[i] = reference[4 + i] + c1 * (reference[2 + i] - x[2 + i])
    y = np.empty((2, 8))
    two_link_model_regressor(x, v, acc, signed, y)
    for i in range(2):
        s = 0.0
        for j in range(8):
            s += y[i, j] * memory[0, j]
        u[i] = s + kd * sigma[i]
    if limit_known and saturates(u, limit):
        return
    for j in range(8):
        memory[0, j] += ts * gamma * (y[0, j] * sigma[0] + y[1, j] * sigma[1])


TwoLinkAdaptive.kernel_step = staticmethod(adaptive_step)
TwoLinkAdaptive.kernel_finish = staticmethod(no_finish)
