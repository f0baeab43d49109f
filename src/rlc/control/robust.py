"""Switching functions of the robust term ``l_g s(σ)`` of eq. (17).

* ``"sgn"`` — the discontinuous ``sgn(σ_j)`` of eq. (17);
* ``"sat"`` — the boundary layer ``sat(σ_j / δ)`` of eq. (34);
* ``"tanh"`` — a smooth ``tanh(σ_j / δ)``.

All act element-wise, so ``σᵀ s(σ) ≥ 0`` and, for ``sgn``, ``σᵀ sgn(σ) = ‖σ‖₁ ≥ ‖σ‖₂`` as the proof of (18) needs.
"""

from __future__ import annotations

import math

from rlc.jit import nb

SWITCHING_FUNCTIONS = ("sgn", "sat", "tanh")
"""Names of the switching functions, in the order of their kernel codes."""


@nb.njit(cache=True, inline="always")
def switching(value, boundary_layer, code):  # pragma: no cover - compiled
    """Switching function ``code`` (index into SWITCHING_FUNCTIONS) of a scalar σ_j."""
    if code == 0:
        if value > 0.0:
            return 1.0
        if value < 0.0:
            return -1.0
        return 0.0
    if code == 1:
        ratio = value / boundary_layer
        if ratio > 1.0:
            return 1.0
        if ratio < -1.0:
            return -1.0
        return ratio
    return math.tanh(value / boundary_layer)
