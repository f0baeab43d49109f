"""Baseline controllers: their physics and their mechanics."""

from __future__ import annotations

from rlc.sim.keep import KEEP_NONE

import numpy as np
import pytest

from conftest import random_states
from rlc import Actuator, RLCGains, TwoLinkArm, TwoLinkParameters, simulate
from rlc.control.base import LawContext
from rlc.control.baselines import ILCGains, ILCState, TwoLinkAdaptive, TwoLinkComputedTorque
from rlc.models.two_link import regressor_into
from rlc.errors import DivergenceError, InvalidParameterError


@pytest.mark.parametrize("friction", ["paper", "stribeck"])
def test_slotine_li_regressor_identity(rng, friction):
    """Y(q, q̇, v, a) θ = M(q) a + C(q, q̇) v + G(q) + structured friction, θ = [b1..b6, f_c, f_v]."""
    params = TwoLinkParameters(friction=friction, m2=3.3)
    plant = TwoLinkArm(params)
    theta = np.array([*params.lumped(), params.f_c, params.f_v])
    y = np.zeros((2, 8))
    for x in random_states(rng, 100):
        v, a = rng.normal(size=2), rng.normal(size=2)
        regressor_into(x, v, a, friction == "stribeck", y)
        q, qdot = x[:2], x[2:]
        expected = (plant.mass_matrix(q) @ a + plant.coriolis_matrix(q, qdot) @ v + plant.gravity_torque(q)
                    + plant.friction_torque(qdot)[0])
        np.testing.assert_allclose(y @ theta, expected, rtol=1e-12, atol=1e-12)


def test_computed_torque_with_the_exact_model_is_left_with_the_stribeck_floor(paper_plant, paper_partition,
                                                                             paper_trajectory):
    exact = simulate(paper_plant, paper_partition, paper_trajectory, controller=TwoLinkComputedTorque(),
                     mode="reset", iterations=3, keep=KEEP_NONE).max_abs_e
    off = simulate(paper_plant, paper_partition, paper_trajectory,
                   controller=TwoLinkComputedTorque(TwoLinkParameters().with_changes(m2=4.5)),
                   mode="reset", iterations=3, keep=KEEP_NONE).max_abs_e
    np.testing.assert_allclose(exact, np.broadcast_to(exact[0], exact.shape), rtol=1e-12)  # no learning
    assert exact.max() < 5e-3  # only the unmodelled Stribeck term (≤ 0.15 N·m) remains
    assert off.max() > 2 * exact.max()


def test_adaptive_parameters_carry_over_and_improve(paper_plant, paper_partition, paper_trajectory):
    guess = TwoLinkParameters().with_changes(m2=2.0, f_c=2.0)
    run = simulate(paper_plant, paper_partition, paper_trajectory, controller=TwoLinkAdaptive(initial=guess),
                   mode="reset", iterations=10)
    worst = run.max_abs_e.max(axis=1)
    assert worst[-1] < 0.5 * worst[0]
    assert not np.allclose(run.trials[1].memory, run.trials[0].memory)  # θ̂ moved during iteration 0


def test_adaptive_needs_the_surface_coefficient(paper_plant, paper_partition, paper_trajectory):
    with pytest.raises(InvalidParameterError, match="c1"):
        simulate(paper_plant, paper_partition, paper_trajectory, controller=TwoLinkAdaptive(c1=3.0),
                 mode="reset", iterations=1)


def _filter(gains, memory):
    """Apply the ILC law's between-period Q-filter to ``memory`` in place."""
    context = LawContext(1e-3, memory.shape[0], np.full(2, np.inf))
    gains.after_period(ILCState(memory, np.zeros(1, dtype=np.int64), np.zeros(1, dtype=bool)), context=context,
                       periodic=False)


def test_ilc_q_filter_is_zero_phase():
    t = np.arange(1000) * 1e-3
    memory = np.stack([np.sin(2 * np.pi * 3 * t), np.cos(2 * np.pi * 3 * t)], axis=1)
    filtered = memory.copy()
    _filter(ILCGains(q_filter_hz=50.0), filtered)
    interior = slice(100, 900)
    np.testing.assert_allclose(filtered[interior], memory[interior], atol=2e-3)  # 3 Hz passes, no lag
    noisy = memory + 0.2 * np.sin(2 * np.pi * 300 * t)[:, None]
    _filter(ILCGains(q_filter_hz=50.0), noisy)
    assert np.abs(noisy[interior] - memory[interior]).max() < 0.01  # 300 Hz removed
    with pytest.raises(InvalidParameterError, match="Nyquist"):
        _filter(ILCGains(q_filter_hz=600.0), memory.copy())


def test_pd_type_ilc_converges_and_p_type_does_not(paper_plant, paper_partition, paper_trajectory):
    pd = simulate(paper_plant, paper_partition, paper_trajectory, controller=ILCGains(), mode="reset",
                  iterations=30, keep=KEEP_NONE).max_abs_e.max(axis=1)
    p = simulate(paper_plant, paper_partition, paper_trajectory, controller=ILCGains(learn_d=0.0), mode="reset",
                 iterations=30, keep=KEEP_NONE).max_abs_e.max(axis=1)
    assert pd[-1] < 0.05 * pd[0]
    assert p[-1] > p[0]  # P-type learning on a relative-degree-2 error grows here


def test_torque_limit_clips_the_applied_input(paper_plant, paper_partition, paper_trajectory):
    run = simulate(paper_plant, paper_partition, paper_trajectory, controller=RLCGains(), mode="reset",
                   iterations=2, actuator=Actuator(torque_limit=(12.0, 5.0)))
    peaks = np.array([np.abs(trial.u).max(axis=0) for trial in run.trials])
    assert np.all(peaks <= [12.0, 5.0])
    np.testing.assert_allclose(peaks.max(axis=0), [12.0, 5.0])  # both joints reach their limit


def test_learning_alone_with_rlc_gain_diverges_but_rlc_does_not(paper_plant, paper_partition, paper_trajectory):
    """The ½ β_ff A Aᵀ σ term of eq. (17) is what makes β_ff = 10 safe (ΔE of eq. 15 has +β_ff² σᵀAAᵀσ)."""
    with pytest.raises(DivergenceError):
        simulate(paper_plant, paper_partition, paper_trajectory, controller=RLCGains(robust_part="linear"),
                 mode="reset", iterations=10, keep=KEEP_NONE)
    run = simulate(paper_plant, paper_partition, paper_trajectory, controller=RLCGains(), mode="reset",
                   iterations=10, keep=KEEP_NONE)
    assert run.max_abs_e[-1].max() < 0.1 * run.max_abs_e[0].max()
