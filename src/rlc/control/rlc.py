"""The robust learning control law — written once, compiled, callable per sample.

Control (eq. 11): ``u = A(x̄, t) v(t) + w``. Robust part (eq. 17/21, with eq. 34)::

    w = ½ β_ff A Aᵀ σ + (½ ρ_BB + β_fb) σ + l_g s(σ)

Learning memory, one row per sample of the period (eq. 12 for iterations, eq. 20 for periods, which in
sampled data are the same recursion over the sample index ``k``):

* ``"literal"`` — the paper's law: ``v_{i+1}[k] = v_i[k] + β_ff A_i[k]ᵀ σ_i[k]``;
* ``"shifted"`` (library default) — ``v_{i+1}[k] = v_i[k] + β_ff A_i[k]ᵀ σ_i[k+1]``: the sampled-data form.
  Under a zero-order hold the input held over ``[t_k, t_{k+1})`` first shows in ``σ`` at ``t_{k+1}``; the
  literal law pairs it with ``σ[k]``, which it could not have affected, and that one-sample misalignment makes
  the learning gain exceed one at high frequencies (see README, "The long run");
* ``"none"`` — no learning (``v`` stays as given): robust control alone when ``v = 0``.

:func:`rlc_step` is the law. The compiled loop calls it every sample; :class:`rlc.control.base.OnlineController`
calls it from Python one sample at a time, as a robot driver would. When the actuator limit is known to the
law (``limit_known``), a sample whose command saturates is not learned from (no memory update for it).

``robust_part="linear"`` replaces ``w`` by ``β_fb σ`` alone (no ``A Aᵀ`` term, no ``ρ_BB``, no switching): the
"learning alone" baseline.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numba as nb
import numpy as np

from rlc.control.base import ControllerSpec
from rlc.control.robust import SWITCHING_FUNCTIONS, switching
from rlc.errors import InvalidParameterError
from rlc.partitions.base import Partition
from rlc.validation import nonnegative_scalar, positive_scalar

LEARNING_LAWS = ("literal", "shifted", "none")
"""Learning-law variants, in the order of their kernel codes."""
ROBUST_PARTS = ("eq17", "linear")
"""Robust parts: eq. (17) in full, or the linear feedback ``β_fb σ`` alone."""

_BETA_FF, _BETA_FB, _DELTA, _SWITCH, _LAW, _ROBUST = range(6)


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

    def kernel_params(self, *, sample_period: float = 0.0) -> np.ndarray:
        """Gain vector of :func:`rlc_step`, shape (6,)."""
        return np.array(
            [
                self.beta_ff,
                self.beta_fb,
                self.boundary_layer,
                float(SWITCHING_FUNCTIONS.index(self.switching)),
                float(LEARNING_LAWS.index(self.learning_law)),
                float(ROBUST_PARTS.index(self.robust_part)),
            ]
        )

    def memory_shape(self, n_samples: int, partition: Partition) -> tuple[int, int]:
        """One row of ``v`` per sample: (N, p)."""
        return (n_samples, partition.n_learned)


@nb.njit(cache=True)
def saturates(u, limit):  # pragma: no cover - compiled
    """True if any ``|u_j| > limit_j``."""
    for i in range(u.shape[0]):
        if abs(u[i]) > limit[i]:
            return True
    return False


@nb.njit(cache=True)
def rlc_step(k, t, x, reference, sigma, a, a_prev, has_prev, memory, l_g, rho_bb, gains, limit, limit_known,
             scratch, u):  # pragma: no cover - compiled
    """One sample of the RLC law: write ``u`` and update the learning memory in place.

    See :mod:`rlc.control.base` for the arguments; ``memory`` is ``v`` of shape (N, p), row ``k`` is read.
    ``scratch[0]`` remembers whether the previous sample's command saturated.
    """
    n, p = a.shape
    beta_ff = gains[_BETA_FF]
    full = gains[_ROBUST] == 0.0
    law = int(gains[_LAW])
    if full:
        feedback = 0.5 * rho_bb + gains[_BETA_FB]
        code = int(gains[_SWITCH])
        for i in range(n):
            acc = 0.0
            for j in range(p):
                acc += a[i, j] * memory[k, j]
            u[i] = acc + feedback * sigma[i] + l_g * switching(sigma[i], gains[_DELTA], code)
        for j in range(p):
            at_sigma = 0.0
            for i in range(n):
                at_sigma += a[i, j] * sigma[i]
            for i in range(n):
                u[i] += 0.5 * beta_ff * a[i, j] * at_sigma
    else:
        for i in range(n):
            acc = 0.0
            for j in range(p):
                acc += a[i, j] * memory[k, j]
            u[i] = acc + gains[_BETA_FB] * sigma[i]
    saturated = limit_known and saturates(u, limit)
    if law == 0 and not saturated:
        learn(k, sigma, a, memory, beta_ff)
    if law == 1 and has_prev and scratch[0] == 0.0:
        learn(k - 1, sigma, a_prev, memory, beta_ff)
    scratch[0] = 1.0 if saturated else 0.0
    a_prev[:, :] = a


@nb.njit(cache=True)
def learn(row, sigma, a, memory, beta_ff):  # pragma: no cover - compiled
    """``memory[row] += β_ff Aᵀ σ``."""
    n, p = a.shape
    for j in range(p):
        at_sigma = 0.0
        for i in range(n):
            at_sigma += a[i, j] * sigma[i]
        memory[row, j] += beta_ff * at_sigma


@nb.njit(cache=True)
def rlc_finish(n_samples, sigma_end, x_end, reference_end, a_prev, has_prev, memory, gains, limit_known,
               scratch):  # pragma: no cover - compiled
    """Close a period: with the shifted law, update the last row with σ at ``t = T_f``."""
    if int(gains[_LAW]) == 1 and has_prev and scratch[0] == 0.0:
        learn(n_samples - 1, sigma_end, a_prev, memory, gains[_BETA_FF])


RLCGains.kernel_step = staticmethod(rlc_step)
RLCGains.kernel_finish = staticmethod(rlc_finish)
