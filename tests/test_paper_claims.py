"""The paper's claims on its Section 6 example, and its inequality (19), measured."""

from __future__ import annotations

from rlc.sim.keep import KEEP_NONE

import numpy as np
import pytest

from rlc import Align, RLCGains, Reset, simulate, two_link_truth

EPSILON = 0.05  # rad (docs/paper_notes.md, item 5)


@pytest.fixture(scope="module")
def paper_reset_run():
    from rlc import SineCubedTrajectory, TwoLinkArm, TwoLinkPartition

    plant, partition, trajectory = TwoLinkArm(), TwoLinkPartition.paper(), SineCubedTrajectory.paper()
    return simulate(
        plant, partition, trajectory, controller=RLCGains.paper(), mode="reset", iterations=20,
        truth=two_link_truth(plant, partition, trajectory), keep=KEEP_NONE,
    )


def test_error_below_epsilon_within_two_iterations(paper_reset_run):
    first = paper_reset_run.first_below(EPSILON)
    assert first is not None and first <= 1
    assert np.all(paper_reset_run.max_abs_e[1:] < EPSILON)


def test_error_keeps_falling_over_the_first_20_iterations(paper_reset_run):
    """Per joint, the worst error in each block of 5 iterations is below the worst of the block before."""
    blocks = paper_reset_run.max_abs_e.reshape(4, 5, 2).max(axis=1)
    assert np.all(np.diff(blocks, axis=0) < 0.0)
    assert np.all(paper_reset_run.max_abs_e[-1] < 0.05 * paper_reset_run.max_abs_e[0])


def test_inequality_19_holds_in_the_early_iterations(paper_reset_run):
    """ΔE_i ≤ −β_ff σᵀ(T)Mσ(T) + β_ff σᵀ(0)Mσ(0) − 2β_ffβ_fb∫‖σ‖² for i = 0..9.

    Tolerance: 1e-9 · E_0, for rounding in E_{i+1} − E_i (E ≈ 900, ΔE down to 0.1). The proof is continuous
    time; with the literal law at 1 ms the inequality holds with margin (≥ 4 % of the bound) for the first 12
    iterations and then fails: see test_literal_law_breaks_inequality_19_before_it_diverges.
    """
    m = paper_reset_run.metrics
    tolerance = 1e-9 * m["E"][0]
    assert np.all(m["dE"][:10] <= m["dE_bound"][:10] + tolerance)
    assert np.all(m["dE"][:10] < 0.0)
    assert np.all(np.diff(m["E"][:10]) < 0.0)


def test_literal_law_breaks_inequality_19_before_it_diverges(paper_reset_run):
    m = paper_reset_run.metrics
    assert np.any(m["dE"][12:] > m["dE_bound"][12:])


def test_inequality_19_holds_for_the_default_law(paper_plant, paper_partition, paper_trajectory):
    truth = two_link_truth(paper_plant, paper_partition, paper_trajectory)
    for switching in ("sgn", "sat"):
        run = simulate(paper_plant, paper_partition, paper_trajectory, controller=RLCGains(switching=switching),
                       mode="reset", iterations=20, truth=truth, keep=KEEP_NONE)
        m = run.metrics
        assert np.all(m["dE"] <= m["dE_bound"] + 1e-9 * m["E"][0])


def test_robust_control_alone_does_not_improve(paper_plant, paper_partition, paper_trajectory):
    run = simulate(paper_plant, paper_partition, paper_trajectory, controller=RLCGains(learning_law="none"),
                   mode="reset", iterations=5, keep=KEEP_NONE)
    np.testing.assert_allclose(run.max_abs_e, np.broadcast_to(run.max_abs_e[0], run.max_abs_e.shape), rtol=1e-12)
    assert np.all(run.max_abs_e[-1] > EPSILON * 1.0)  # and it stays where it started, above ε for joint 1
    np.testing.assert_array_equal(run.memory, 0.0)


@pytest.mark.parametrize("law", ["literal", "shifted"])
def test_alignment_and_repetitive_modes_agree(paper_plant, paper_partition, paper_trajectory, periodic_trajectory, law):
    """Appendix C: repetitive mode is the alignment mode segmented into periods (first trial on x̄_d(0))."""
    gains = RLCGains(learning_law=law)
    align = simulate(paper_plant, paper_partition, paper_trajectory, controller=gains, mode="align", iterations=20)
    repetitive = simulate(paper_plant, paper_partition, periodic_trajectory, controller=gains, mode="repetitive",
                          iterations=20)
    np.testing.assert_allclose(align.max_abs_e, repetitive.max_abs_e, rtol=1e-9)
    assert repetitive.trials[-1].time[0] == pytest.approx(19.0)  # the clock ran on
    assert align.trials[-1].time[0] == 0.0


def test_alignment_mode_carries_the_state_over(paper_plant, paper_partition, paper_trajectory):
    run = simulate(paper_plant, paper_partition, paper_trajectory, controller=RLCGains(),
                   mode=Align(initial_error=np.array([0.02, -0.01, 0.0, 0.0])), iterations=3)
    for before, after in zip(run.trials[:-1], run.trials[1:]):
        np.testing.assert_array_equal(after.x[0], before.x[-1])
    assert run.trials[0].x[0][0] == pytest.approx(-np.pi / 2 + 0.02)


def test_reset_mode_restarts_each_trial(paper_plant, paper_partition, paper_trajectory):
    error = np.array([0.01, 0.0, 0.0, 0.02])
    run = simulate(paper_plant, paper_partition, paper_trajectory, controller=RLCGains(),
                   mode=Reset(initial_error=error), iterations=3)
    for trial in run.trials:
        np.testing.assert_allclose(trial.x[0], trial.x_desired[0] + error)
