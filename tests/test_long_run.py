"""The long run (issue: the literal law at 1 ms loses convergence; the default law must not)."""

from __future__ import annotations

from rlc.sim.keep import KEEP_NONE

import numpy as np
import pytest

from rlc import RLCGains, simulate
from rlc.errors import DivergenceError


@pytest.mark.slow
@pytest.mark.parametrize("mode", ["reset", "align", "repetitive"])
def test_default_law_converges_over_300_iterations(paper_plant, paper_partition, paper_trajectory,
                                                    periodic_trajectory, mode):
    trajectory = periodic_trajectory if mode == "repetitive" else paper_trajectory
    run = simulate(paper_plant, paper_partition, trajectory, controller=RLCGains(), mode=mode, iterations=300,
                   keep=KEEP_NONE)
    assert np.all(run.max_abs_e[-1] < 1e-4)
    u = run.metrics["max_abs_u"]
    assert u[-1] <= 1.2 * u[0]
    # and it is still converging, not merely passing through a minimum
    assert np.all(run.max_abs_e[-50:].max(axis=0) < run.max_abs_e[100:150].min(axis=0))


def test_literal_law_diverges_after_a_few_tens_of_iterations(paper_plant, paper_partition, paper_trajectory):
    """The paper's law at 1 ms: the error falls to ~6e-4 rad, then a ~180 Hz oscillation grows until the
    state leaves its bound; the error names mode, iteration and time and keeps the completed iterations."""
    with pytest.raises(DivergenceError) as caught:
        simulate(paper_plant, paper_partition, paper_trajectory, controller=RLCGains.paper(), mode="reset",
                 iterations=80, keep=KEEP_NONE)
    error = caught.value
    assert error.mode == "reset"
    assert 30 <= error.iteration < 80
    assert 0.0 <= error.time <= 1.0
    assert f"iteration {error.iteration}" in str(error) and "'reset'" in str(error)
    kept = error.result
    assert kept.iterations == error.iteration
    best = kept.max_abs_e.max(axis=1)
    assert best.min() < 1e-3
    assert best[-1] > 1.5 * best.min()  # it lost convergence before diverging
    u = kept.metrics["max_abs_u"]
    assert u[-1] > 3.0 * u[0]  # with rising torque
