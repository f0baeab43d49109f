"""Run results: per-iteration metrics and (optionally) every iteration's sampled signals.

Metrics per iteration i (or period), over the samples ``t_0 .. t_N`` of that iteration:

* ``max_abs_e`` — ``max_k |x_{1,d,j}(t_k) − x_{1,j}(t_k)|`` per channel, of the true state (rad for a robot);
* ``rms_sigma`` — ``(mean_k ‖σ(t_k)‖²)^½``;
* ``max_abs_u`` — ``max_k max_j |u_j(t_k)|`` of the applied input (N·m for a robot);
* ``chattering`` — total variation of the applied input per second, ``Σ_k Σ_j |u_j[k+1] − u_j[k]| / T_f``
  (N·m/s);
* ``memory_rms`` — ``(mean v²)^½`` of the law's memory after the iteration (0 without one): a learning memory
  that drifts under noise shows here;
* with the true γ known: ``E`` = ``E_i`` of eq. (13) at ``t = T_f`` (rectangle rule over the samples),
  ``dE`` = ``E_{i+1} − E_i`` and ``dE_bound`` = the right-hand side of inequality (19).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class Trial:
    """Sampled signals of one iteration (period).

    Attributes
    ----------
    time : ndarray, shape (N + 1,)
        Sample times, s (absolute in repetitive mode).
    x : ndarray, shape (N + 1, m n)
        True state at the samples.
    sigma : ndarray, shape (N + 1, n)
        σ at the samples, as the controller computed it from its measurement.
    u : ndarray, shape (N, n)
        Applied input, held over ``[t_k, t_{k+1})``.
    memory : ndarray
        The law's memory used during this iteration (``v_i``, (N, p), for RLC).
    reference : ndarray, shape (N + 1, (m + 1) n)
        The period's reference ``[x̄_d, x_d^{(m)}]`` (shared by every trial of a run, not copied).
    """

    time: np.ndarray
    x: np.ndarray
    sigma: np.ndarray
    u: np.ndarray
    memory: np.ndarray
    reference: np.ndarray

    @property
    def x_desired(self) -> np.ndarray:
        """Desired state at the samples, shape (N + 1, m n)."""
        return self.reference[:, : self.x.shape[1]]


@dataclass
class RunResult:
    """Everything a run produced.

    Attributes
    ----------
    mode : str
    sample_period : float
        s.
    reference : ndarray, shape (N + 1, (m + 1) n)
        One period's reference ``[x̄_d, x_d^{(m)}]``.
    metrics : dict of str to ndarray
        Per-iteration metrics, each of length ``iterations`` (``max_abs_e`` has shape (iterations, n)).
    trials : list of Trial
        Kept iterations (see ``kept``).
    kept : list of int
        Iteration index of each entry of ``trials``.
    memory : ndarray, shape (N, p)
        Learning memory after the last completed iteration (what the next one would use).
    final_state : ndarray, shape (m n,)
        State at the end of the last completed iteration.
    """

    mode: str
    sample_period: float
    reference: np.ndarray | None = None
    metrics: dict[str, np.ndarray] = field(default_factory=dict)
    trials: list[Trial] = field(default_factory=list)
    kept: list[int] = field(default_factory=list)
    memory: np.ndarray | None = None
    final_state: np.ndarray | None = None

    @property
    def iterations(self) -> int:
        """Number of completed iterations."""
        return 0 if "max_abs_e" not in self.metrics else int(self.metrics["max_abs_e"].shape[0])

    @property
    def max_abs_e(self) -> np.ndarray:
        """Max tracking error per iteration and channel, shape (iterations, n)."""
        return self.metrics["max_abs_e"]

    def first_below(self, epsilon: float) -> int | None:
        """First iteration whose max error is below ``epsilon`` for every channel, or None."""
        below = np.all(self.max_abs_e < epsilon, axis=1)
        return int(np.argmax(below)) if below.any() else None
