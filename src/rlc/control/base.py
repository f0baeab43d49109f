"""The law interface: a control law is a frozen dataclass of parameters that owns a typed state.

A law (:class:`ControllerSpec`) provides

* ``needs()`` — which partition outputs it uses (:class:`Needs`: the regressor ``A``, the bounds ``l_g``,
  ``ρ_BB``); the loop computes only those;
* ``kernel_params(context, partition)`` — its typed parameters (a NamedTuple of named fields, no indexed floats), built from
  what it is told about the loop (:class:`LawContext`: sampling, known torque limit, known delay);
* ``init_state(memory, partition, context)`` — its typed state (a NamedTuple of arrays, first field ``memory``):
  the learning memory and whatever the law must remember between samples;
* two compiled kernels, inlined by the simulation loop and called one sample at a time by
  :class:`rlc.control.online.OnlineController`::

      kernel_step(k, t, y, reference, sigma, a, l_g, rho_bb, params, state, u)
      kernel_finish(n_samples, t, y, reference, sigma, params, state)

  ``k`` is the sample within the period, ``y`` the measured state (m n,), ``reference`` the desired
  ``[x̄_d, x_d^{(m)}]`` at the sample ((m+1) n,), ``sigma`` σ of eq. (5)/(23) from ``y`` (n,), ``a`` the partition's
  ``A`` (n, p) and ``l_g``, ``rho_bb`` its bounds (only filled when the law needs them), ``u`` the command (n,).
  ``kernel_finish`` closes a period with the measurement at ``t = T_f``;
* ``begin_period(state, continuing=...)`` and ``after_period(state, ...)`` — Python-side work at a period's
  boundaries (resetting per-trial fields, a zero-phase Q-filter);
* ``evaluator(truth, ...)`` — its own per-iteration evaluation (for RLC eqs. 13 and 19, or 27), so the runner
  knows no law.
"""

from __future__ import annotations

import abc
from collections.abc import Callable
from dataclasses import dataclass
from typing import ClassVar, NamedTuple

import numba as nb
import numpy as np

from rlc.partitions.base import Partition
from rlc.truth import Truth


@nb.njit(cache=True)
def sigma_into(x, reference, coefficients, out):  # pragma: no cover - compiled
    """σ = Σ_j c_j (x_{j,d} − x_j) (eq. 23) into ``out`` (n,), from the first m blocks of ``reference``."""
    n = out.shape[0]
    order = coefficients.shape[0]
    for i in range(n):
        s = 0.0
        for j in range(order):
            s += coefficients[j] * (reference[j * n + i] - x[j * n + i])
        out[i] = s


@nb.njit(cache=True, inline="always")
def saturates(u, limit):  # pragma: no cover - compiled
    """True if any ``|u_j| > limit_j``."""
    for i in range(u.shape[0]):
        if abs(u[i]) > limit[i]:
            return True
    return False


@dataclass(frozen=True)
class Needs:
    """Which partition outputs a law uses: the loop computes only these.

    Attributes
    ----------
    regressor : bool
        ``A(x̄, t)``.
    bounds : bool
        ``l_g`` and ``ρ_BB``.
    """

    regressor: bool = True
    bounds: bool = True


@dataclass(frozen=True, eq=False)
class LawContext:
    """What a law is told about the loop it runs in.

    Attributes
    ----------
    sample_period : float
        ``T_s``, s.
    n_samples : int
        Samples per period ``N``.
    known_limit : ndarray, shape (n,)
        The actuator limit the law knows (``inf`` where it knows none), in the input's unit.
    known_delay : int
        Samples of command delay the law knows (its learning lead is 1 + this).
    """

    sample_period: float
    n_samples: int
    known_limit: np.ndarray
    known_delay: int = 0


Evaluator = Callable[[np.ndarray, np.ndarray, np.ndarray, np.ndarray], dict[str, float]]
"""``evaluate(memory_before, memory_after, x_log, sigma_log) -> metrics`` of one iteration."""


class ControllerSpec(abc.ABC):
    """Parameters, state and kernels of one control law (see the module docstring).

    Attributes
    ----------
    name : str
        Family name; names the compiled loop specialisation.
    """

    name: ClassVar[str]
    kernel_step: ClassVar[Callable[..., None]]
    kernel_finish: ClassVar[Callable[..., None]]

    def needs(self) -> Needs:
        """The partition outputs this law uses (all of them unless a law says otherwise)."""
        return Needs()

    @abc.abstractmethod
    def kernel_params(self, context: LawContext, partition: Partition) -> NamedTuple:
        """Typed parameters of the kernels."""

    @abc.abstractmethod
    def memory_shape(self, n_samples: int, partition: Partition) -> tuple[int, int]:
        """Shape of the persistent memory for ``n_samples`` samples per period ((0, 0): the law has none)."""

    def initial_memory(self, n_samples: int, partition: Partition) -> np.ndarray:
        """Memory at the first iteration (zeros unless the law starts from prior knowledge)."""
        return np.zeros(self.memory_shape(n_samples, partition))

    def learns_over_time(self, n_samples: int, partition: Partition) -> bool:
        """True if the memory has one row per sample of the partition's width (a learned ``v(t)``)."""
        return self.memory_shape(n_samples, partition) == (n_samples, partition.n_learned)

    @abc.abstractmethod
    def init_state(self, memory: np.ndarray, partition: Partition, context: LawContext) -> NamedTuple:
        """The law's state around ``memory`` (which it keeps, not copies)."""

    def begin_period(self, state: NamedTuple, *, continuing: bool) -> None:
        """Reset what belongs to one period; ``continuing`` when the state carries over from the last one."""

    def after_period(self, state: NamedTuple, *, context: LawContext, periodic: bool) -> None:
        """Python-side processing of the memory between periods (e.g. a zero-phase filter); in place.
        ``periodic`` when the memory is periodic (repetitive mode)."""

    def evaluator(self, truth: Truth, *, sample_times: np.ndarray, context: LawContext) -> Evaluator | None:
        """This law's evaluation per iteration, or None if it has none."""
        return None

