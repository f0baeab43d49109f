"""The robust learning control law — written once, compiled, callable per sample.

Control (eq. 11): ``u = A(x̄, t) v(t) + w``. Robust part (eq. 17/21, with eq. 34)::

    w = ½ A Γ Aᵀ σ + (½ ρ_BB + β_fb) σ + l_g s(σ)

with ``Γ = β_ff I`` (the paper; ``gain_scaling="none"``) or, beyond the paper, a diagonal Γ chosen from the
regressor along the task so that every entry of γ learns at a comparable rate within the sampled-data limit
(``gain_scaling="auto"``, :mod:`rlc.control.gains`). The proof carries over with
``E = β_ff ∫ (γ − v)ᵀ Γ⁻¹ (γ − v)`` (eq. 13 when ``Γ = β_ff I``) and the same right-hand side of (19). Learning memory, one row per sample of the period (eq. 12 for iterations,
eq. 20 for periods, which in sampled data are the same recursion over the sample index ``k``):

* ``"literal"`` — the paper's law: ``v_{i+1}[k] = v_i[k] + Γ A_i[k]ᵀ σ_i[k]``;
* ``"shifted"`` (library default) — ``v_{i+1}[k] = v_i[k] + Γ A_i[k]ᵀ σ_i[k + L]`` with the lead ``L = 1`` plus
  the command delay the law knows. Under a zero-order hold the input held over ``[t_k, t_{k+1})`` first shows
  in ``σ`` at ``t_{k+1}`` (later by any delay); the literal law pairs it with ``σ[k]``, which it could not have
  affected, and that one-sample misalignment makes the learning gain exceed one at high frequencies (see
  README, "The long run"). With ``L > 1`` the last ``L − 1`` rows of a period learn from the next period's first
  samples when the state carries over (align, repetitive); after a reset they are not learned (their commands
  take effect after the trial ends);
* ``"none"`` — no learning (``v`` stays as given): robust control alone when ``v = 0``.

``_rlc_step`` is the law. When the actuator limit is known to the law, a sample whose command saturates is
not learned from. ``robust_part="linear"`` replaces ``w`` by ``β_fb σ`` alone (no ``A Aᵀ`` term, no ``ρ_BB``, no
switching): the "learning alone" baseline; with ``learning_law="none"`` as well it is PD feedback
``β_fb σ = β_fb (c1 e + ė)``, which needs neither ``A`` nor the bounds (and takes no memory).

Between periods the memory may pass a zero-phase Q-filter and a forgetting factor (:mod:`rlc.control.qfilter`,
off by default). The law evaluates itself with the truth (:meth:`RLCGains.evaluator`): ``E_i`` of eq. (13),
``ΔE_i`` and the right-hand side of inequality (19) (or 27, with ``B⁻¹`` in place of ``M``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar, NamedTuple

import numpy as np

from rlc.control.base import ControllerSpec, Evaluator, LawContext, Needs
from rlc.control.qfilter import zero_phase_lowpass
from rlc.control.robust import SWITCHING_FUNCTIONS, switching
from rlc.errors import InvalidParameterError
from rlc.jit import nb
from rlc.partitions.base import Partition
from rlc.truth import Truth
from rlc.validation import nonnegative_scalar, positive_scalar

LEARNING_LAWS = ("literal", "shifted", "none")
"""Learning-law variants."""
ROBUST_PARTS = ("eq17", "linear")
"""Robust parts: eq. (17) in full, or the linear feedback ``β_fb σ`` alone."""
GAIN_SCALINGS = ("none", "auto")
"""Learning gains: ``Γ = β_ff I`` (the paper) or a diagonal Γ from the regressor along the task."""
NO_LEARNING = -1
"""The ``lead`` of a law that does not learn."""
LITERAL, SHIFTED = LEARNING_LAWS.index("literal"), LEARNING_LAWS.index("shifted")
"""The compile-time ``LEARNING`` codes of the literal and the shifted law."""


class RLCParams(NamedTuple):
    """Typed parameters of the RLC step (the choices of learning law, robust part and switching function are
    compile-time options: :meth:`RLCGains.kernel_constants`).

    Attributes
    ----------
    beta_fb : float
        Feedback gain β_fb.
    boundary_layer : float
        δ of the switching function, in the unit of σ.
    lead : int
        Samples from a command to the σ it is learned from: 0 literal, 1 + known delay shifted, −1 no learning.
    gains : ndarray, shape (p,)
        The diagonal of Γ (``β_ff`` in every entry for the paper's law).
    known_limit : ndarray, shape (n,)
        Actuator limit the law knows (``inf`` if none).
    """

    beta_fb: float
    boundary_layer: float
    lead: int
    gains: np.ndarray
    known_limit: np.ndarray


class RLCState(NamedTuple):
    """State of the RLC law.

    Attributes
    ----------
    memory : ndarray, shape (N, p)
        The learning memory ``v``, one row per sample of the period.
    regressors : ndarray, shape (H, n, p)
        A ring of ``A`` of the last ``H = max(lead, 1)`` samples (the shifted law learns row ``k − L`` at
        sample ``k``).
    rows : ndarray, shape (H,), int64
        The memory row of each stored ``A``.
    stamps : ndarray, shape (H,), int64
        The step count at which each ``A`` was stored (−1: nothing to learn from it).
    saturated : ndarray, shape (H,), bool
        Whether that sample's command saturated a known limit.
    clock : ndarray, shape (1,), int64
        Steps taken so far (it runs on over periods that continue each other).
    position : ndarray, shape (1,), int64
        The ring's oldest slot: the one stored ``H`` steps ago, overwritten next.
    """

    memory: np.ndarray
    regressors: np.ndarray
    rows: np.ndarray
    stamps: np.ndarray
    saturated: np.ndarray
    clock: np.ndarray
    position: np.ndarray


@dataclass(frozen=True)
class RLCGains(ControllerSpec):
    """Gains and options of the RLC law.

    Attributes
    ----------
    beta_ff : float
        Learning (feedforward) gain β_ff ≥ 0 (paper: 10).
    beta_fb : float
        Feedback gain β_fb ≥ 0 (paper: 10).
    switching : {"sgn", "sat", "tanh"}
        Switching function of the robust term.
    boundary_layer : float
        δ of ``sat(σ/δ)`` / ``tanh(σ/δ)``, in the unit of σ (rad/s for a robot); paper: ``δ = c1 ε = 0.1``.
    learning_law : {"literal", "shifted", "none"}
        See the module docstring. Default ``"shifted"``.
    robust_part : {"eq17", "linear"}
        ``"eq17"`` (default) or ``"linear"`` (``w = β_fb σ``, the learning-alone baseline).
    gain_scaling : {"none", "auto"}
        ``Γ = β_ff I`` (default, the paper) or ``"auto"``: a diagonal Γ from the regressor along the desired
        trajectory and the sampled-data limit (:mod:`rlc.control.gains`; β_ff is then not used).
    q_filter_hz : float or None
        Cut-off of the zero-phase Q-filter applied to the memory after each period, Hz; None (default): none.
    forgetting : float
        Fraction λ of the memory forgotten after each period, ``v ← (1 − λ) v``; 0 (default): none.
    """

    beta_ff: float = 10.0
    beta_fb: float = 10.0
    switching: str = "sat"
    boundary_layer: float = 0.1
    learning_law: str = "shifted"
    robust_part: str = "eq17"
    gain_scaling: str = "none"
    q_filter_hz: float | None = None
    forgetting: float = 0.0
    name: ClassVar[str] = "rlc"

    def __post_init__(self) -> None:
        object.__setattr__(self, "beta_ff", nonnegative_scalar("beta_ff", self.beta_ff))
        object.__setattr__(self, "beta_fb", nonnegative_scalar("beta_fb", self.beta_fb))
        object.__setattr__(self, "boundary_layer", positive_scalar("boundary_layer", self.boundary_layer))
        if self.switching not in SWITCHING_FUNCTIONS:
            raise InvalidParameterError(f"switching must be one of {SWITCHING_FUNCTIONS}, got {self.switching!r}")
        if self.learning_law not in LEARNING_LAWS:
            raise InvalidParameterError(f"learning_law must be one of {LEARNING_LAWS}, got {self.learning_law!r}")
        if self.robust_part not in ROBUST_PARTS:
            raise InvalidParameterError(f"robust_part must be one of {ROBUST_PARTS}, got {self.robust_part!r}")
        if self.gain_scaling not in GAIN_SCALINGS:
            raise InvalidParameterError(f"gain_scaling must be one of {GAIN_SCALINGS}, got {self.gain_scaling!r}")
        if self.q_filter_hz is not None:
            object.__setattr__(self, "q_filter_hz", positive_scalar("q_filter_hz", self.q_filter_hz))
        forgetting = nonnegative_scalar("forgetting", self.forgetting)
        if forgetting >= 1.0:
            raise InvalidParameterError(f"forgetting must be in [0, 1), got {forgetting}")
        object.__setattr__(self, "forgetting", forgetting)

    @classmethod
    def paper(cls) -> "RLCGains":
        """The paper's Section 6 law taken literally: β_ff = β_fb = 10, sat with δ = 0.1."""
        return cls(10.0, 10.0, "sat", 0.1, "literal")

    @property
    def is_pd(self) -> bool:
        """No learning and the linear robust part: ``u = β_fb σ``, PD feedback that needs no partition output."""
        return self.learning_law == "none" and self.robust_part == "linear"

    def needs(self) -> Needs:
        return Needs(regressor=not self.is_pd, bounds=self.robust_part == "eq17")

    def lead(self, context: LawContext) -> int:
        """Samples from a command to the σ it is learned from (see the module docstring)."""
        if self.learning_law == "none":
            return NO_LEARNING
        return 0 if self.learning_law == "literal" else 1 + int(context.known_delay)

    @property
    def needs_analysis(self) -> bool:  # type: ignore[override]
        """Whether the law's gains come from the sampled-data gain analysis (``gain_scaling = "auto"``)."""
        return self.gain_scaling == "auto"

    def gain_analysis(self, partition: Partition, reference: np.ndarray, *, sample_period: float,
                      delay: float = 0.0):
        """The sampled-data gain check of these gains on the task with ``delay`` samples between measurement and
        effect (:func:`rlc.control.gains.analyse`)."""
        if self.is_pd:
            return None
        from rlc.control.gains import analyse

        return analyse(partition, reference, sample_period=sample_period, beta_ff=self.beta_ff,
                       beta_fb=self.beta_fb, boundary_layer=None if self.switching == "sgn" else self.boundary_layer,
                       full_robust=self.robust_part == "eq17", delay=delay)

    def parameter_gains(self, partition: Partition, context: LawContext) -> np.ndarray:
        """The diagonal of Γ, shape (p,)."""
        return self._gains(partition.n_learned, context)

    def _gains(self, n_learned: int, context: LawContext) -> np.ndarray:
        if self.gain_scaling == "auto":
            if context.analysis is None:
                raise InvalidParameterError(
                    "gain_scaling = 'auto' needs the designer's nominal inertia (the partition gives none) and the "
                    "task's reference")
            return np.ascontiguousarray(context.analysis.auto_gains, dtype=float)
        return np.full(n_learned, self.beta_ff)

    def kernel_constants(self) -> dict[str, int]:
        """``LEARNING`` (index into :data:`LEARNING_LAWS`), ``FULL_ROBUST`` (eq. 17 in full), ``FEEDFORWARD`` (``A v``
        applied: all but PD feedback) and ``SWITCHING`` (index into :data:`SWITCHING_FUNCTIONS`)."""
        return {"LEARNING": LEARNING_LAWS.index(self.learning_law), "FULL_ROBUST": int(self.robust_part == "eq17"),
                "FEEDFORWARD": int(not self.is_pd), "SWITCHING": SWITCHING_FUNCTIONS.index(self.switching)}

    def kernel_params(self, context: LawContext, partition: Partition) -> RLCParams:
        return RLCParams(self.beta_fb, self.boundary_layer, self.lead(context),
                         self.parameter_gains(partition, context),
                         np.ascontiguousarray(context.known_limit, dtype=float))

    def memory_shape(self, n_samples: int, partition: Partition) -> tuple[int, int]:
        """One row of ``v`` per sample: (N, p); PD feedback has none: (0, 0)."""
        return (0, 0) if self.is_pd else (n_samples, partition.n_learned)

    def init_state(self, memory: np.ndarray, partition: Partition, context: LawContext) -> RLCState:
        depth = max(self.lead(context), 1)
        n, p = partition.n_channels, partition.n_learned
        return RLCState(memory, np.zeros((depth, n, p)), np.full(depth, -1, dtype=np.int64),
                        np.full(depth, -1, dtype=np.int64), np.zeros(depth, dtype=np.bool_),
                        np.zeros(1, dtype=np.int64), np.zeros(1, dtype=np.int64))

    def begin_period(self, state: RLCState, *, continuing: bool) -> None:
        if not continuing:
            state.stamps[:] = -1

    def at_sample(self, state: RLCState, *, sample: int, absolute: int) -> None:
        """The step count is the robot's sample count: a slot stored before a skipped sample is never due."""
        state.clock[0] = absolute

    def after_period(self, state: RLCState, *, context: LawContext, periodic: bool) -> None:
        """The Q-filter and forgetting of the memory, if configured (:mod:`rlc.control.qfilter`)."""
        if self.is_pd or self.learning_law == "none":
            return
        memory = state.memory
        if self.q_filter_hz is not None:
            memory[:] = zero_phase_lowpass(memory, cutoff_hz=self.q_filter_hz, sample_period=context.sample_period,
                                           periodic=periodic)
        if self.forgetting:
            memory *= 1.0 - self.forgetting

    def evaluator(self, truth: Truth, *, sample_times: np.ndarray, context: LawContext) -> Evaluator | None:
        """``E_i`` (eq. 13, rectangle rule), ``ΔE_i`` and the right-hand side of inequality (19) per iteration.

        With ``Γ = β_ff I`` these are the paper's quantities: ``E_i = ∫‖γ − v_i‖²`` and
        ``ΔE_i ≤ −β_ff σᵀ(T_f) M σ(T_f) + β_ff σᵀ(0) M σ(0) − 2 β_ff β_fb ∫‖σ‖²`` (M → B⁻¹ for eq. 27). With a
        diagonal Γ, ``E_i = β_ff ∫ (γ − v_i)ᵀ Γ⁻¹ (γ − v_i)`` and the same bound.
        """
        if self.is_pd:
            return None
        gamma = truth.gamma(sample_times[:-1])
        gains = self._gains(gamma.shape[1], context)
        weights = self.beta_ff / gains if self.beta_ff > 0.0 else np.ones_like(gains)
        ts = context.sample_period
        beta_ff, beta_fb = self.beta_ff, self.beta_fb
        period = ts * (sample_times.shape[0] - 1)

        def evaluate(memory_before: np.ndarray, memory_after: np.ndarray, x_log: np.ndarray,
                     sigma_log: np.ndarray) -> dict[str, float]:
            e_before = ts * float(np.sum((gamma - memory_before) ** 2 * weights))
            e_after = ts * float(np.sum((gamma - memory_after) ** 2 * weights))
            s0, s_end = sigma_log[0], sigma_log[-1]
            bound = (
                -beta_ff * s_end @ truth.inertia(x_log[-1], period) @ s_end
                + beta_ff * s0 @ truth.inertia(x_log[0], 0.0) @ s0
                - 2.0 * beta_ff * beta_fb * ts * float(np.sum(sigma_log[:-1] ** 2))
            )
            return {"E": e_before, "dE": e_after - e_before, "dE_bound": float(bound)}

        return evaluate


def _rlc_step(k, t, y, reference, sigma, a, l_g, rho_bb, params, state, u):  # pragma: no cover - compiled
    """One sample of the RLC law: write ``u`` and update the learning memory in place.

    A template: ``N_CHANNELS`` (n), ``N_LEARNED`` (p) and the law's options ``LEARNING``, ``FULL_ROBUST``,
    ``FEEDFORWARD``, ``SWITCHING`` are compile-time constants (see :meth:`RLCGains.kernel_constants`);
    ``state.memory`` is ``v`` of shape (N, p), row ``k`` is read. One pass over the columns of ``A`` computes
    ``A v`` and ``½ A Γ Aᵀ σ``; the shifted law then learns the row stored ``lead`` samples ago (the oldest slot
    of its ring) from this σ and stores this sample's ``A`` there. Written without early returns: Numba's
    reference-count pruning keeps up with straight branches, not with returns from the middle of a kernel.
    """
    memory = state.memory
    gains = params.gains
    for i in range(N_CHANNELS):  # noqa: F821 - a constant of the specialisation
        u[i] = 0.0
    for j in range(N_LEARNED):  # noqa: F821
        weight = memory[k, j] if FEEDFORWARD else 0.0  # noqa: F821
        if FULL_ROBUST:  # noqa: F821
            at_sigma = 0.0
            for i in range(N_CHANNELS):  # noqa: F821
                at_sigma += a[i, j] * sigma[i]
            weight += 0.5 * gains[j] * at_sigma
        for i in range(N_CHANNELS):  # noqa: F821
            u[i] += a[i, j] * weight
    saturated = False
    for i in range(N_CHANNELS):  # noqa: F821
        if FULL_ROBUST:  # noqa: F821
            u[i] += (0.5 * rho_bb + params.beta_fb) * sigma[i] + l_g * switching(sigma[i], params.boundary_layer,
                                                                                   SWITCHING)  # noqa: F821
        else:
            u[i] += params.beta_fb * sigma[i]
        if abs(u[i]) > params.known_limit[i]:
            saturated = True
    if LEARNING == LITERAL:  # noqa: F821
        if not saturated:
            for j in range(N_LEARNED):  # noqa: F821
                at_sigma = 0.0
                for i in range(N_CHANNELS):  # noqa: F821
                    at_sigma += a[i, j] * sigma[i]
                memory[k, j] += gains[j] * at_sigma
    elif LEARNING == SHIFTED:  # noqa: F821
        now = state.clock[0]
        slot = state.position[0]
        _learn_slot(slot, now - params.lead, sigma, gains, memory, state, N_CHANNELS, N_LEARNED)  # noqa: F821
        regressors = state.regressors
        for i in range(N_CHANNELS):  # noqa: F821
            for j in range(N_LEARNED):  # noqa: F821
                regressors[slot, i, j] = a[i, j]
        state.rows[slot] = k
        state.stamps[slot] = now
        state.saturated[slot] = saturated
        state.position[0] = slot + 1 if slot + 1 < state.stamps.shape[0] else 0
        state.clock[0] = now + 1


@nb.njit(cache=True, inline="always")
def _learn_slot(slot, due, sigma, gains, memory, state, n, p):  # pragma: no cover - compiled
    """``memory[row] += Γ Aᵀ σ`` with the ``A`` (n, p) and row stored in ``slot`` if it was stored at step ``due``
    (and did not saturate); the slot is consumed. Inlined: ``n`` and ``p`` are the caller's constants. No early
    return (see :func:`_rlc_step`)."""
    if due >= 0 and state.stamps[slot] == due:
        state.stamps[slot] = -1
        if not state.saturated[slot]:
            row = state.rows[slot]
            for j in range(p):
                at_sigma = 0.0
                for i in range(n):
                    at_sigma += state.regressors[slot, i, j] * sigma[i]
                memory[row, j] += gains[j] * at_sigma


def _rlc_finish(n_samples, t, y, reference, sigma, params, state):  # pragma: no cover - compiled
    """Close a period: the shifted law learns the row whose σ is due at ``t = T_f``."""
    if LEARNING == SHIFTED:  # noqa: F821
        _learn_slot(state.position[0], state.clock[0] - params.lead, sigma, params.gains, state.memory, state,
                    N_CHANNELS, N_LEARNED)  # noqa: F821


RLCGains.step_template = staticmethod(_rlc_step)
RLCGains.finish_template = staticmethod(_rlc_finish)
