"""Truth-side diagnostics: the true γ(t) and inertia of a simulated plant, for eqs. (13) and (19).

The controller never sees these; the runner uses them to evaluate ``E_i`` (eq. 13), ``ΔE_i`` and the
right-hand side of inequality (19) per iteration.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from rlc.errors import InvalidParameterError
from rlc.partitions.two_link import TwoLinkPartition
from rlc.plants.two_link import TwoLinkArm
from rlc.trajectory import Trajectory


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


def two_link_truth(plant: TwoLinkArm, partition: TwoLinkPartition, trajectory: Trajectory) -> Truth:
    """Truth of the two-link arm: ``γ(t)`` from the plant's parameters and ``κ = q̈_d + c1 q̇_d``."""
    if plant.parameters.friction != partition.friction:
        raise InvalidParameterError(
            f"true γ is defined only when the partition's friction model ({partition.friction!r}) matches the "
            f"plant's ({plant.parameters.friction!r})"
        )
    c1 = partition.surface.coefficients[0]

    def gamma(t: np.ndarray) -> np.ndarray:
        d = trajectory.derivatives(np.asarray(t, dtype=float), 2)
        return partition.true_gamma(plant.parameters, d[2] + c1 * d[1])

    return Truth(gamma=gamma, inertia=lambda x, t: plant.mass_matrix(np.asarray(x)[:2]))
