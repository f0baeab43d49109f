"""Shared fixtures: the paper's plant, partition and trajectories."""

from __future__ import annotations

import numpy as np
import pytest

from rlc import SineCubedTrajectory, TwoLinkArm, TwoLinkParameters, TwoLinkPartition


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20001014)


@pytest.fixture
def paper_plant() -> TwoLinkArm:
    return TwoLinkArm(TwoLinkParameters())


@pytest.fixture
def paper_partition() -> TwoLinkPartition:
    return TwoLinkPartition.paper()


@pytest.fixture
def paper_trajectory() -> SineCubedTrajectory:
    return SineCubedTrajectory.paper()


@pytest.fixture
def periodic_trajectory() -> SineCubedTrajectory:
    return SineCubedTrajectory.paper(periodic_extension=True)


def random_states(rng: np.random.Generator, count: int) -> np.ndarray:
    """Random arm states [q1, q2, q̇1, q̇2] over a wide range, shape (count, 4)."""
    q = rng.uniform(-np.pi, np.pi, size=(count, 2))
    qdot = rng.uniform(-3.0, 3.0, size=(count, 2))
    return np.hstack([q, qdot])
