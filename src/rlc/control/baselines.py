"""Baseline controllers to compare RLC against, on the same plant, trajectory, sampling and integrator.

* :class:`ILCGains` — classical iterative learning control: PD feedback ``u = u_ff + K_p e + K_d ė`` plus a
  learned feed-forward ``u_ff,i+1[k] = Q(u_ff,i[k] + L_p e_i[k+1] + L_d ė_i[k+1])`` (Arimoto P-type with
  ``L_d = 0``, PD-type with both), with an optional zero-phase Q-filter applied between iterations.
* :class:`TwoLinkComputedTorque` — ``u = M̂(q)(q̈_d + K_d ė + K_p e) + Ĉ(q, q̇) q̇ + Ĝ(q) + F̂(q̇)`` with a
  nominal model (its parameters may be off).
* :class:`TwoLinkAdaptive` — Slotine–Li adaptive control: ``q̇_r = q̇_d + c1 e``, ``s = q̇ − q̇_r = −σ``,
  ``u = Y(q, q̇, q̇_r, q̈_r) θ̂ − K_D s``, ``θ̂̇ = −Γ Yᵀ s`` (Euler at the sampling period), with the constant
  parameters ``θ = [b1..b6, f_c, f_v]`` of :mod:`rlc.models.two_link`; θ̂ carries over from iteration to
  iteration.

None of them uses the partition's ``A`` or bounds. Robust control alone and learning alone are RLC variants:
``RLCGains(learning_law="none")`` and ``RLCGains(robust_part="linear")``. e = q_d − q throughout.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar, NamedTuple

import numpy as np

from rlc.control.base import ControllerSpec, LawContext, Needs, saturates
from rlc.control.qfilter import zero_phase_lowpass
from rlc.errors import InvalidParameterError
from rlc.jit import nb
from rlc.models.two_link import FRICTION_MODELS, TwoLinkParameters, regressor_entries
from rlc.partitions.base import Partition
from rlc.validation import nonnegative_scalar, positive_scalar

NOTHING = Needs(regressor=False, bounds=False)


class MemoryOnly(NamedTuple):
    """State of a law whose only state is its memory."""

    memory: np.ndarray


class ILCParams(NamedTuple):
    """Typed parameters of :func:`ilc_step`: feedback and learning gains, the known actuator limit (n,)."""

    kp: float
    kd: float
    learn_p: float
    learn_d: float
    known_limit: np.ndarray


class ILCState(NamedTuple):
    """State of the ILC law.

    Attributes
    ----------
    memory : ndarray, shape (N, n)
        The learned feed-forward input.
    previous_row : ndarray, shape (1,), int64
        The sample stepped before this one in the period (−1 at the start).
    previous_saturated : ndarray, shape (1,), bool
        Whether its command saturated a known limit (then it is not learned).
    """

    memory: np.ndarray
    previous_row: np.ndarray
    previous_saturated: np.ndarray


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

    def needs(self) -> Needs:
        return NOTHING

    def kernel_params(self, context: LawContext, partition: Partition) -> ILCParams:
        return ILCParams(self.kp, self.kd, self.learn_p, self.learn_d,
                         np.ascontiguousarray(context.known_limit, dtype=float))

    def memory_shape(self, n_samples: int, partition: Partition) -> tuple[int, int]:
        """The feed-forward input per sample: (N, n)."""
        return (n_samples, partition.n_channels)

    def init_state(self, memory: np.ndarray, partition: Partition, context: LawContext) -> ILCState:
        return ILCState(memory, np.full(1, -1, dtype=np.int64), np.zeros(1, dtype=np.bool_))

    def begin_period(self, state: ILCState, *, continuing: bool) -> None:
        state.previous_row[0] = -1

    def at_sample(self, state: ILCState, *, sample: int, absolute: int) -> None:
        """A row learns from the next sample's errors only: after a skipped sample it learns nothing."""
        if state.previous_row[0] != sample - 1:
            state.previous_row[0] = -1

    def after_period(self, state: ILCState, *, context: LawContext, periodic: bool) -> None:
        """Zero-phase Q-filter of the feed-forward along time (if configured; :mod:`rlc.control.qfilter`)."""
        if self.q_filter_hz is not None:
            state.memory[:] = zero_phase_lowpass(state.memory, cutoff_hz=self.q_filter_hz,
                                                 sample_period=context.sample_period, periodic=periodic)


@nb.njit(cache=True, inline="always")
def ilc_learn(row, y, reference, memory, params, n):  # pragma: no cover - compiled
    """``u_ff[row] += L_p e + L_d ė`` with the errors of the measurement ``y`` (n channels)."""
    for i in range(n):
        memory[row, i] += params.learn_p * (reference[i] - y[i]) + params.learn_d * (reference[n + i] - y[n + i])


def ilc_step(k, t, y, reference, sigma, a, l_g, rho_bb, params, state, u):  # pragma: no cover - compiled
    """PD feedback plus learned feed-forward; learns the previous row from the errors at sample k (a template:
    ``N_CHANNELS`` is a constant of the specialisation)."""
    n = N_CHANNELS  # noqa: F821
    for i in range(n):
        u[i] = state.memory[k, i] + params.kp * (reference[i] - y[i]) + params.kd * (reference[n + i] - y[n + i])
    previous = state.previous_row[0]
    if previous >= 0 and not state.previous_saturated[0]:
        ilc_learn(previous, y, reference, state.memory, params, n)
    state.previous_row[0] = k
    state.previous_saturated[0] = saturates(u, params.known_limit)


def ilc_finish(n_samples, t, y, reference, sigma, params, state):  # pragma: no cover - compiled
    """Learn the last row from the errors at ``t = T_f``."""
    previous = state.previous_row[0]
    if previous >= 0 and not state.previous_saturated[0]:
        ilc_learn(previous, y, reference, state.memory, params, N_CHANNELS)  # noqa: F821
    state.previous_row[0] = -1


ILCGains.step_template = staticmethod(ilc_step)
ILCGains.finish_template = staticmethod(ilc_finish)


class ComputedTorqueParams(NamedTuple):
    """Typed parameters of :func:`computed_torque_step`: the nominal θ̂ (8,), its friction model and the gains."""

    theta: np.ndarray
    signed: bool
    kp: float
    kd: float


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

    def needs(self) -> Needs:
        return NOTHING

    def kernel_params(self, context: LawContext, partition: Partition) -> ComputedTorqueParams:
        return ComputedTorqueParams(self.nominal.theta(), self.nominal.friction == "stribeck", self.kp, self.kd)

    def memory_shape(self, n_samples: int, partition: Partition) -> tuple[int, int]:
        """No memory: (0, 0)."""
        return (0, 0)

    def init_state(self, memory: np.ndarray, partition: Partition, context: LawContext) -> MemoryOnly:
        return MemoryOnly(memory)


def computed_torque_step(k, t, y, reference, sigma, a, l_g, rho_bb, params, state, u):  # pragma: no cover
    """``u = M̂ (q̈_d + K_d ė + K_p e) + Ĉ q̇ + Ĝ + F̂ = Y(q, q̇, q̇, acc) θ̂``."""
    acc0 = reference[4] + params.kd * (reference[2] - y[2]) + params.kp * (reference[0] - y[0])
    acc1 = reference[5] + params.kd * (reference[3] - y[3]) + params.kp * (reference[1] - y[1])
    entries = regressor_entries(y, y[2], y[3], acc0, acc1, params.signed)
    for i in range(2):
        s = 0.0
        for j in range(8):
            s += entries[8 * i + j] * params.theta[j]
        u[i] = s


def no_finish(n_samples, t, y, reference, sigma, params, state):  # pragma: no cover - compiled
    """Nothing to close at the end of a period."""


TwoLinkComputedTorque.step_template = staticmethod(computed_torque_step)
TwoLinkComputedTorque.finish_template = staticmethod(no_finish)


class AdaptiveParams(NamedTuple):
    """Typed parameters of :func:`adaptive_step`."""

    c1: float
    kd: float
    adaptation_gain: float
    sample_period: float
    signed: bool
    known_limit: np.ndarray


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

    def needs(self) -> Needs:
        return NOTHING

    def kernel_params(self, context: LawContext, partition: Partition) -> AdaptiveParams:
        return AdaptiveParams(self.c1, self.kd, self.adaptation_gain, context.sample_period,
                              self.friction == "stribeck", np.ascontiguousarray(context.known_limit, dtype=float))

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
            memory[0] = self.initial.theta()
        return memory

    def init_state(self, memory: np.ndarray, partition: Partition, context: LawContext) -> MemoryOnly:
        return MemoryOnly(memory)


def adaptive_step(k, t, y, reference, sigma, a, l_g, rho_bb, params, state, u):  # pragma: no cover - compiled
    """``u = Y θ̂ + K_D σ``; ``θ̂ += T_s Γ Yᵀ σ`` (skipped on a known saturation)."""
    c1 = params.c1
    theta = state.memory[0]
    v0 = reference[2] + c1 * (reference[0] - y[0])
    v1 = reference[3] + c1 * (reference[1] - y[1])
    acc0 = reference[4] + c1 * (reference[2] - y[2])
    acc1 = reference[5] + c1 * (reference[3] - y[3])
    entries = regressor_entries(y, v0, v1, acc0, acc1, params.signed)
    for i in range(2):
        s = 0.0
        for j in range(8):
            s += entries[8 * i + j] * theta[j]
        u[i] = s + params.kd * sigma[i]
    if saturates(u, params.known_limit):
        return
    step = params.sample_period * params.adaptation_gain
    for j in range(8):
        theta[j] += step * (entries[j] * sigma[0] + entries[8 + j] * sigma[1])


TwoLinkAdaptive.step_template = staticmethod(adaptive_step)
TwoLinkAdaptive.finish_template = staticmethod(no_finish)
