"""The robust learning control law — written once, compiled, callable per sample.

Control (eq. 11): ``u = A(x̄, t) v(t) + w``. Robust part (eq. 17/21, with eq. 34)::

    w = ½ A Γ Aᵀ σ + (½ ρ_BB + β_fb) σ + l_g s(σ)

with ``Γ = β_ff I`` (the paper). Learning memory, one row per sample of the period (eq. 12 for iterations,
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

:func:`rlc_step` is the law. When the actuator limit is known to the law, a sample whose command saturates is
not learned from. ``robust_part="linear"`` replaces ``w`` by ``β_fb σ`` alone (no ``A Aᵀ`` term, no ``ρ_BB``, no
switching): the "learning alone" baseline; with ``learning_law="none"`` as well it is PD feedback
``β_fb σ = β_fb (c1 e + ė)``, which needs neither ``A`` nor the bounds (and takes no memory).

The law evaluates itself with the truth (:meth:`RLCGains.evaluator`): ``E_i`` of eq. (13), ``ΔE_i`` and the
right-hand side of inequality (19) (or 27, with ``B⁻¹`` in place of ``M``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar, NamedTuple

import numba as nb
import numpy as np

from rlc.control.base import ControllerSpec, Evaluator, LawContext, Needs, saturates
from rlc.control.robust import SWITCHING_FUNCTIONS, switching
from rlc.errors import InvalidParameterError
from rlc.partitions.base import Partition
from rlc.truth import Truth
from rlc.validation import nonnegative_scalar, positive_scalar

LEARNING_LAWS = ("literal", "shifted", "none")
"""Learning-law variants."""
ROBUST_PARTS = ("eq17", "linear")
"""Robust parts: eq. (17) in full, or the linear feedback ``β_fb σ`` alone."""
NO_LEARNING = -1
"""The ``lead`` of a law that does not learn."""


class RLCParams(NamedTuple):
    """Typed parameters of :func:`rlc_step`.

    Attributes
    ----------
    beta_fb : float
        Feedback gain β_fb.
    boundary_layer : float
        δ of the switching function, in the unit of σ.
    switching : int
        Index into :data:`rlc.control.robust.SWITCHING_FUNCTIONS`.
    lead : int
        Samples from a command to the σ it is learned from: 0 literal, 1 + known delay shifted, −1 no learning.
    full_robust : bool
        eq. (17) in full (True) or ``β_fb σ`` alone.
    feedforward : bool
        Whether ``A v`` is applied (False only for PD feedback).
    gains : ndarray, shape (p,)
        The diagonal of Γ (``β_ff`` in every entry for the paper's law).
    known_limit : ndarray, shape (n,)
        Actuator limit the law knows (``inf`` if none).
    """

    beta_fb: float
    boundary_layer: float
    switching: int
    lead: int
    full_robust: bool
    feedforward: bool
    gains: np.ndarray
    known_limit: np.ndarray


class RLCState(NamedTuple):
    """State of the RLC law.

    Attributes
    ----------
    memory : ndarray, shape (N, p)
        The learning memory ``v``, one row per sample of the period.
    regressors : ndarray, shape (H, n, p)
        ``A`` of the last ``H = max(lead, 1)`` samples (the shifted law learns row ``k − L`` at sample ``k``).
    rows : ndarray, shape (H,), int64
        The memory row of each stored ``A``.
    stamps : ndarray, shape (H,), int64
        The step count at which each ``A`` was stored (−1: nothing to learn from it).
    saturated : ndarray, shape (H,), bool
        Whether that sample's command saturated a known limit.
    clock : ndarray, shape (1,), int64
        Steps taken so far (it runs on over periods that continue each other).
    """

    memory: np.ndarray
    regressors: np.ndarray
    rows: np.ndarray
    stamps: np.ndarray
    saturated: np.ndarray
    clock: np.ndarray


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
    """

    beta_ff: float = 10.0
    beta_fb: float = 10.0
    switching: str = "sat"
    boundary_layer: float = 0.1
    learning_law: str = "shifted"
    robust_part: str = "eq17"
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

    def parameter_gains(self, partition: Partition) -> np.ndarray:
        """The diagonal of Γ, shape (p,)."""
        return np.full(partition.n_learned, self.beta_ff)

    def kernel_params(self, context: LawContext, partition: Partition) -> RLCParams:
        return RLCParams(self.beta_fb, self.boundary_layer, SWITCHING_FUNCTIONS.index(self.switching),
                         self.lead(context), self.robust_part == "eq17", not self.is_pd,
                         self.parameter_gains(partition), np.ascontiguousarray(context.known_limit, dtype=float))

    def memory_shape(self, n_samples: int, partition: Partition) -> tuple[int, int]:
        """One row of ``v`` per sample: (N, p); PD feedback has none: (0, 0)."""
        return (0, 0) if self.is_pd else (n_samples, partition.n_learned)

    def init_state(self, memory: np.ndarray, partition: Partition, context: LawContext) -> RLCState:
        depth = max(self.lead(context), 1)
        n, p = partition.n_channels, partition.n_learned
        return RLCState(memory, np.zeros((depth, n, p)), np.full(depth, -1, dtype=np.int64),
                        np.full(depth, -1, dtype=np.int64), np.zeros(depth, dtype=np.bool_),
                        np.zeros(1, dtype=np.int64))

    def begin_period(self, state: RLCState, *, continuing: bool) -> None:
        if not continuing:
            state.stamps[:] = -1

    def evaluator(self, truth: Truth, *, sample_times: np.ndarray, context: LawContext) -> Evaluator | None:
        """``E_i`` (eq. 13, rectangle rule), ``ΔE_i`` and the right-hand side of inequality (19) per iteration.

        With ``Γ = β_ff I`` these are the paper's quantities: ``E_i = ∫‖γ − v_i‖²`` and
        ``ΔE_i ≤ −β_ff σᵀ(T_f) M σ(T_f) + β_ff σᵀ(0) M σ(0) − 2 β_ff β_fb ∫‖σ‖²`` (M → B⁻¹ for eq. 27).
        """
        if self.is_pd:
            return None
        gamma = truth.gamma(sample_times[:-1])
        ts = context.sample_period
        beta_ff, beta_fb = self.beta_ff, self.beta_fb
        period = ts * (sample_times.shape[0] - 1)

        def evaluate(memory_before: np.ndarray, memory_after: np.ndarray, x_log: np.ndarray,
                     sigma_log: np.ndarray) -> dict[str, float]:
            e_before = ts * float(np.sum((gamma - memory_before) ** 2))
            e_after = ts * float(np.sum((gamma - memory_after) ** 2))
            s0, s_end = sigma_log[0], sigma_log[-1]
            bound = (
                -beta_ff * s_end @ truth.inertia(x_log[-1], period) @ s_end
                + beta_ff * s0 @ truth.inertia(x_log[0], 0.0) @ s0
                - 2.0 * beta_ff * beta_fb * ts * float(np.sum(sigma_log[:-1] ** 2))
            )
            return {"E": e_before, "dE": e_after - e_before, "dE_bound": float(bound)}

        return evaluate


@nb.njit(cache=True, inline="always")
def learn(row, sigma, a, memory, gains):  # pragma: no cover - compiled
    """``memory[row] += Γ Aᵀ σ``."""
    n, p = a.shape
    for j in range(p):
        at_sigma = 0.0
        for i in range(n):
            at_sigma += a[i, j] * sigma[i]
        memory[row, j] += gains[j] * at_sigma


@nb.njit(cache=True, inline="always")
def learn_due(sigma, lead, gains, memory, regressors, rows, stamps, saturated, clock):  # pragma: no cover
    """Learn the stored sample whose σ is due now (the one stored ``lead`` steps ago), and consume it."""
    due = clock[0] - lead
    if due < 0:
        return
    slot = due % stamps.shape[0]
    if stamps[slot] == due:
        if not saturated[slot]:
            learn(rows[slot], sigma, regressors[slot], memory, gains)
        stamps[slot] = -1


@nb.njit(cache=True, inline="always")
def rlc_step(k, t, y, reference, sigma, a, l_g, rho_bb, params, state, u):  # pragma: no cover - compiled
    """One sample of the RLC law: write ``u`` and update the learning memory in place.

    See :mod:`rlc.control.base` for the arguments; ``state.memory`` is ``v`` of shape (N, p), row ``k`` is read.
    """
    n, p = a.shape
    memory = state.memory
    gains = params.gains
    for i in range(n):
        acc = 0.0
        if params.feedforward:
            for j in range(p):
                acc += a[i, j] * memory[k, j]
        u[i] = acc
    if params.full_robust:
        feedback = 0.5 * rho_bb + params.beta_fb
        for i in range(n):
            u[i] += feedback * sigma[i] + l_g * switching(sigma[i], params.boundary_layer, params.switching)
        for j in range(p):
            at_sigma = 0.0
            for i in range(n):
                at_sigma += a[i, j] * sigma[i]
            scaled = 0.5 * gains[j] * at_sigma
            for i in range(n):
                u[i] += a[i, j] * scaled
    else:
        for i in range(n):
            u[i] += params.beta_fb * sigma[i]
    lead = params.lead
    if lead < 0:
        return
    saturated = saturates(u, params.known_limit)
    if lead == 0:
        if not saturated:
            learn(k, sigma, a, memory, gains)
        return
    regressors, rows, stamps, flags, clock = state.regressors, state.rows, state.stamps, state.saturated, state.clock
    learn_due(sigma, lead, gains, memory, regressors, rows, stamps, flags, clock)
    now = clock[0]
    slot = now % stamps.shape[0]
    for i in range(n):
        for j in range(p):
            regressors[slot, i, j] = a[i, j]
    rows[slot] = k
    stamps[slot] = now
    flags[slot] = saturated
    clock[0] = now + 1


@nb.njit(cache=True)
def rlc_finish(n_samples, t, y, reference, sigma, params, state):  # pragma: no cover - compiled
    """Close a period: the shifted law learns the row whose σ is due at ``t = T_f``."""
    if params.lead > 0:
        learn_due(sigma, params.lead, params.gains, state.memory, state.regressors, state.rows, state.stamps,
                  state.saturated, state.clock)


RLCGains.kernel_step = staticmethod(rlc_step)
RLCGains.kernel_finish = staticmethod(rlc_finish)
