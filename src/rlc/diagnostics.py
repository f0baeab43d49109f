"""The truth of the paper's two-link arm: the true γ(t) and ``M(q)``, for eqs. (13) and (19).

The controller never sees these; the RLC law's evaluation uses them per iteration (:mod:`rlc.truth`).
"""

from __future__ import annotations

import numpy as np

from rlc.errors import InvalidParameterError
from rlc.partitions.two_link import TwoLinkPartition
from rlc.plants.two_link import TwoLinkArm
from rlc.trajectory import Trajectory
from rlc.truth import Truth

__all__ = ["Truth", "two_link_truth"]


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
