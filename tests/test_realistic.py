"""Learning that survives a real arm's sensing and actuation.

The numbers asserted here are the claims of the README ("Sensors and actuators").
"""

from __future__ import annotations

import numpy as np
import pytest

from caserun import run
from rlc import simulate
from rlc.experiments.build import build_case
from rlc.experiments.compare import load_comparison
from rlc.sim.keep import KEEP_NONE


def test_two_link_with_a_real_arms_chain_over_1000_iterations():
    """Q-filtered learning stays bounded (worst of the last 100 ≤ 2× the best) at a floor ~14× the noise-free one
    with the same law; unfiltered learning drifts and diverges."""
    filtered, memory, diverged = run("examples/paper_realistic.toml", "filtered")
    assert diverged is None and len(filtered) == 1000
    assert filtered[-100:].max() <= 2.0 * filtered.min()
    assert filtered[-1] < 0.02 * filtered[0]
    clean, _, _ = run("examples/paper_realistic.toml", "noise-free")
    assert clean[-1] < 0.2 * np.median(filtered[-100:])  # the chain, not the Q-filter, sets the floor
    assert abs(memory[-1] - memory[-100]) < 0.1 * memory[-100]  # no drift of the memory
    unfiltered, _, diverged = run("examples/paper_realistic.toml", "unfiltered")
    assert diverged is not None or unfiltered[-1] > 10.0 * filtered[-1]


@pytest.mark.slow
def test_panda_with_a_real_arms_chain_over_200_periods():
    worst, memory, diverged = run("examples/panda_realistic.toml", "filtered")
    assert diverged is None and len(worst) == 200
    assert worst[-1] <= worst[0] / 10.0
    assert worst[-50:].max() <= 2.0 * worst.min()  # no drift of the error ...
    last = memory[-50:]
    assert (last.max() - last.min()) < 0.1 * last.min()  # ... nor of the memory
    unfiltered, _, diverged_plain = run("examples/panda_realistic.toml", "unfiltered")
    assert diverged_plain is not None or unfiltered[-1] > 10.0 * worst[-1]


def test_the_comparison_shows_learning_needs_the_q_filter_on_a_real_chain():
    comparison = load_comparison()
    results = {}
    for controller in ("rlc", "rlc-q"):
        name = comparison.case("realistic", controller)
        setup = build_case(name, comparison.config.cases[name], seed=comparison.config.seed)
        kwargs = {**setup.simulate_kwargs(), "keep": KEEP_NONE, "truth": None}
        results[controller] = simulate(setup.plant, setup.partition, setup.trajectory, iterations=50,
                                       **kwargs).max_abs_e.max(axis=1)
    assert results["rlc-q"][-1] < 2e-3
    assert results["rlc-q"][-1] < 0.1 * results["rlc"][-1]
