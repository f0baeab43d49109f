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

:func:`rlc_step` is the law. The compiled loop calls it every sample; :class:`RLCController` calls it from
Python one sample at a time, as a robot driver would.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba as nb
import numpy as np

from rlc.control.robust import SWITCHING_FUNCTIONS, switching
from rlc.errors import InvalidParameterError, ShapeError
from rlc.partitions.base import Partition
from rlc.validation import finite_array, nonnegative_scalar, positive_scalar

LEARNING_LAWS = ("literal", "shifted", "none")
"""Learning-law variants, in the order of their kernel codes."""

_BETA_FF, _BETA_FB, _DELTA, _SWITCH, _LAW = range(5)


@dataclass(frozen=True)
class RLCGains:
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
    """

    beta_ff: float = 10.0
    beta_fb: float = 10.0
    switching: str = "sat"
    boundary_layer: float = 0.1
    learning_law: str = "shifted"

    def __post_init__(self) -> None:
        object.__setattr__(self, "beta_ff", nonnegative_scalar("beta_ff", self.beta_ff))
        object.__setattr__(self, "beta_fb", nonnegative_scalar("beta_fb", self.beta_fb))
        object.__setattr__(self, "boundary_layer", positive_scalar("boundary_layer", self.boundary_layer))
        if self.switching not in SWITCHING_FUNCTIONS:
            raise InvalidParameterError(f"switching must be one of {SWITCHING_FUNCTIONS}, got {self.switching!r}")
        if self.learning_law not in LEARNING_LAWS:
            raise InvalidParameterError(f"learning_law must be one of {LEARNING_LAWS}, got {self.learning_law!r}")

    @classmethod
    def paper(cls) -> "RLCGains":
        """The paper's Section 6 law taken literally: β_ff = β_fb = 10, sat with δ = 0.1."""
        return cls(10.0, 10.0, "sat", 0.1, "literal")

    def kernel_params(self) -> np.ndarray:
        """Gain vector of :func:`rlc_step`, shape (5,)."""
        return np.array(
            [
                self.beta_ff,
                self.beta_fb,
                self.boundary_layer,
                float(SWITCHING_FUNCTIONS.index(self.switching)),
                float(LEARNING_LAWS.index(self.learning_law)),
            ]
        )


@nb.njit(cache=True)
def rlc_step(k, sigma, a, a_prev, has_prev, memory, l_g, rho_bb, gains, u):  # pragma: no cover - compiled
    """One sample of the RLC law: write ``u`` and update the learning memory in place.

    Parameters
    ----------
    k : int
        Sample index within the period, ``0 <= k < N``.
    sigma : ndarray, shape (n,)
        σ at this sample.
    a : ndarray, shape (n, p)
        ``A(x̄, t)`` at this sample.
    a_prev : ndarray, shape (n, p)
        ``A`` of the previous sample (used by the shifted law); overwritten with ``a``.
    has_prev : bool
        True if sample ``k − 1`` of this period was controlled by this call sequence.
    memory : ndarray, shape (N, p)
        Learning memory ``v``; row ``k`` is read, and a row is updated according to the law.
    l_g, rho_bb : float
        Robust bounds at this sample.
    gains : ndarray, shape (5,)
        :meth:`RLCGains.kernel_params`.
    u : ndarray, shape (n,)
        Output, the control input.
    """
    n, p = a.shape
    beta_ff = gains[_BETA_FF]
    feedback = 0.5 * rho_bb + gains[_BETA_FB]
    code = int(gains[_SWITCH])
    law = int(gains[_LAW])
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
        if law == 0:
            memory[k, j] += beta_ff * at_sigma
    if law == 1 and has_prev:
        learn_shifted(k - 1, sigma, a_prev, memory, beta_ff)
    a_prev[:, :] = a


@nb.njit(cache=True)
def learn_shifted(k, sigma, a_prev, memory, beta_ff):  # pragma: no cover - compiled
    """Shifted-law update of row ``k``: ``memory[k] += β_ff A[k]ᵀ σ[k+1]`` (σ of the following sample)."""
    n, p = a_prev.shape
    for j in range(p):
        at_sigma = 0.0
        for i in range(n):
            at_sigma += a_prev[i, j] * sigma[i]
        memory[k, j] += beta_ff * at_sigma


@nb.njit(cache=True)
def rlc_finish(n_samples, sigma_end, a_prev, has_prev, memory, gains):  # pragma: no cover - compiled
    """Close a period: with the shifted law, update the last row with σ at ``t = T_f``."""
    if int(gains[_LAW]) == 1 and has_prev:
        learn_shifted(n_samples - 1, sigma_end, a_prev, memory, gains[_BETA_FF])


class RLCController:
    """The RLC law for an online loop: one call per sample, as a robot driver uses it.

    Parameters
    ----------
    partition : Partition
        What the controller knows (``A``, ``l_g``, ``ρ_BB``, σ).
    gains : RLCGains
    n_samples : int
        Samples per period ``N = T_f / T_s``.
    memory : ndarray, shape (N, p), optional
        Initial learning memory; zeros (``v_0 = 0``) by default. Copied.
    """

    def __init__(
        self, partition: Partition, gains: RLCGains, *, n_samples: int, memory: np.ndarray | None = None
    ) -> None:
        if n_samples < 1:
            raise InvalidParameterError(f"n_samples must be >= 1, got {n_samples}")
        self.partition = partition
        self.gains = gains
        self.n_samples = int(n_samples)
        shape = (self.n_samples, partition.n_learned)
        if memory is None:
            self.memory = np.zeros(shape)
        else:
            memory = finite_array("memory", memory)
            if memory.shape != shape:
                raise ShapeError(f"memory must have shape {shape}, got {memory.shape}")
            self.memory = memory.copy()
        self._gains = gains.kernel_params()
        self._params = partition.kernel_params()
        self._coefficients = partition.surface.full_coefficients()
        self._a = np.zeros((partition.n_channels, partition.n_learned))
        self._a_prev = np.zeros_like(self._a)
        self._has_prev = False
        self._next_sample = 0

    def begin_period(self) -> None:
        """Start a trial (or period): the next :meth:`step` is sample 0."""
        self._has_prev = False
        self._next_sample = 0

    def sigma(self, x: np.ndarray, x_desired: np.ndarray) -> np.ndarray:
        """σ (eq. 5/23) at one sample, shape (n,)."""
        return self.partition.surface.sigma(x, x_desired)

    def step(self, t: float, x: np.ndarray, x_desired: np.ndarray) -> np.ndarray:
        """Control input for the next sample of the period.

        Parameters
        ----------
        t : float
            Time, s (passed to ``A(x̄, t)``).
        x, x_desired : ndarray, shape (m n,)
            Measured and desired state.

        Returns
        -------
        ndarray, shape (n,)
        """
        k = self._next_sample
        if k >= self.n_samples:
            raise InvalidParameterError(f"period has {self.n_samples} samples; call end_period() first")
        x = np.ascontiguousarray(x, dtype=float)
        x_desired = np.ascontiguousarray(x_desired, dtype=float)
        sigma = self.sigma(x, x_desired)
        self.partition.kernel_regressor(float(t), x, self._params, self._a)
        l_g, rho_bb = self.partition.kernel_bounds(float(t), x, x_desired, self._params)
        u = np.zeros(self.partition.n_channels)
        rlc_step(k, sigma, self._a, self._a_prev, self._has_prev, self.memory, l_g, rho_bb, self._gains, u)
        self._has_prev = True
        self._next_sample = k + 1
        return u

    def end_period(self, x_end: np.ndarray, x_desired_end: np.ndarray) -> None:
        """Close the period with the state at ``t = T_f`` (the shifted law learns from it)."""
        sigma_end = self.sigma(np.asarray(x_end, dtype=float), np.asarray(x_desired_end, dtype=float))
        rlc_finish(self.n_samples, sigma_end, self._a_prev, self._has_prev, self.memory, self._gains)
        self.begin_period()
