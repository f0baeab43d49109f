"""The law interface: a control law is a frozen dataclass of parameters that owns a typed state.

A law (:class:`ControllerSpec`) provides

* ``needs()`` — which partition outputs it uses (:class:`Needs`: the regressor ``A``, the bounds ``l_g``,
  ``ρ_BB``); the loop computes only those;
* ``kernel_params(context, partition)`` — its typed parameters (a NamedTuple of named fields, no indexed floats), built from
  what it is told about the loop (:class:`LawContext`: sampling, known torque limit, known delay);
* ``init_state(memory, partition, context)`` — its typed state (a NamedTuple of arrays, first field ``memory``):
  the learning memory and whatever the law must remember between samples;
* two kernel templates, compiled per shape family (:meth:`ControllerSpec.kernels`: the channels n and the
  learned entries p are compile-time constants ``N_CHANNELS``, ``N_LEARNED`` of the template, so small loops
  unroll), inlined by the simulation loop and called one sample at a time by
  :class:`rlc.control.online.OnlineController`::

      step_template(k, t, y, reference, sigma, a, l_g, rho_bb, params, state, u)
      finish_template(n_samples, t, y, reference, sigma, params, state)

  ``k`` is the sample within the period, ``y`` the measured state (m n,), ``reference`` the desired
  ``[x̄_d, x_d^{(m)}]`` at the sample ((m+1) n,), ``sigma`` σ of eq. (5)/(23) from ``y`` (n,), ``a`` the partition's
  ``A`` (n, p) and ``l_g``, ``rho_bb`` its bounds (only filled when the law needs them), ``u`` the command (n,).
  ``kernel_finish`` closes a period with the measurement at ``t = T_f``;
* ``kernel_constants()`` — its compile-time options (which learning law, which robust part): constants of the
  templates, so the compiled step never branches on them;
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

import numpy as np

from rlc.jit import nb
from rlc.kernels import shaped
from rlc.partitions.base import Partition
from rlc.truth import Truth


@nb.njit(cache=True, inline="always")
def sigma_of(x, reference, coefficients, out, n, order):  # pragma: no cover - compiled
    """σ = Σ_j c_j (x_{j,d} − x_j) (eq. 23) into ``out`` (n,) for a system of ``order`` m; inlined, so a caller's
    constant n and m unroll it."""
    for i in range(n):
        s = 0.0
        for j in range(order):
            s += coefficients[j] * (reference[j * n + i] - x[j * n + i])
        out[i] = s


@nb.njit(cache=True)
def sigma_into(x, reference, coefficients, out):  # pragma: no cover - compiled
    """σ = Σ_j c_j (x_{j,d} − x_j) (eq. 23) into ``out`` (n,), from the first m blocks of ``reference``."""
    sigma_of(x, reference, coefficients, out, out.shape[0], coefficients.shape[0])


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
        Samples of delay (command plus measurement) the law knows (its learning lead is 1 + this).
    analysis : rlc.control.gains.GainAnalysis, optional
        The sampled-data gain analysis of the task, for laws whose gains come from it.
    """

    sample_period: float
    n_samples: int
    known_limit: np.ndarray
    known_delay: int = 0
    analysis: object | None = None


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
    step_template: ClassVar[Callable[..., None]]
    finish_template: ClassVar[Callable[..., None]]

    def kernels(self, partition: Partition) -> tuple[Callable[..., None], Callable[..., None]]:
        """The compiled (step, finish) kernels for the partition's shape and this law's compile-time options
        (built once per family, options and shape)."""
        return law_kernels(type(self), partition.n_channels, partition.n_learned, **self.kernel_constants())

    def kernel_constants(self) -> dict[str, int]:
        """Compile-time options of the kernels: choices fixed for a whole run (which learning law, which robust
        part) compiled in as constants of the templates, so the step has no run-time branch on them. None by
        default.

        A run-time branch costs more than its test: Numba counts references to the arrays a kernel reads, and
        its pass that removes the counting where it is not needed gives up on a branchy step, which then pays
        atomic increments and decrements of every array's count on every sample (12-15 % of the paper's loop
        before these options were constants)."""
        return {}

    def kernel_family(self) -> str:
        """The law's name and the values of its compile-time options in the order of their names (``rlc_1x1x1x1``:
        short, as it is part of the compiled loops' cache file names); names the compiled loops."""
        constants = self.kernel_constants()
        values = "x".join(str(int(value)) for _, value in sorted(constants.items()))
        return f"{self.name}_{values}" if values else self.name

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

    def at_sample(self, state: NamedTuple, *, sample: int, absolute: int) -> None:
        """Tell the law which sample comes next when the loop may skip samples (an online loop on a robot's
        clock): ``sample`` within the period and ``absolute`` counted over periods that continue each other. A
        law that learns from a later sample than the one it stored (the shifted RLC law, ILC) must not learn
        across a skipped sample. The compiled simulation loop never skips and does not call this."""

    needs_analysis: ClassVar[bool] = False
    """Whether the law's parameters need the sampled-data gain analysis of the task (:meth:`gain_analysis`)."""

    def gain_analysis(self, partition: Partition, reference: np.ndarray, *, sample_period: float,
                      delay: float = 0.0):
        """The sampled-data gain check of this law on a task (:mod:`rlc.control.gains`), or None if the law has
        no such check or the partition knows no nominal inertia."""
        return None

    def evaluator(self, truth: Truth, *, sample_times: np.ndarray, context: LawContext) -> Evaluator | None:
        """This law's evaluation per iteration, or None if it has none."""
        return None


def law_kernels(law: type, n_channels: int, n_learned: int,
                **options: int) -> tuple[Callable[..., None], Callable[..., None]]:
    """A law's (step, finish) kernels compiled with ``N_CHANNELS``, ``N_LEARNED`` and the law's ``options``
    (:meth:`ControllerSpec.kernel_constants`) as constants (cached)."""
    return (shaped(law.step_template, law.name, N_CHANNELS=n_channels, N_LEARNED=n_learned, **options),
            shaped(law.finish_template, law.name, N_CHANNELS=n_channels, N_LEARNED=n_learned, **options))
