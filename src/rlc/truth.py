"""What only a simulation knows about its plant: the true γ(t) and the matrix that weights σ in eq. (19)/(27).

The controller never sees a :class:`Truth`; a control law uses it to evaluate itself per iteration (for RLC:
``E_i`` of eq. 13, ``ΔE_i`` and the right-hand side of inequality 19, or 27 for the normal form).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Truth:
    """What is known about the simulated plant only.

    Attributes
    ----------
    gamma : callable
        ``gamma(t)``: true γ at times ``t`` (T,), returns shape (T, p).
    inertia : callable
        ``inertia(x, t)``: the matrix weighting σ in eq. (19) — ``M(q)`` for a robot, ``B⁻¹`` for eq. (27) —
        at state ``x`` (m n,) and time ``t`` (s, within the period), returns shape (n, n).
    """

    gamma: Callable[[np.ndarray], np.ndarray]
    inertia: Callable[[np.ndarray, float], np.ndarray]
