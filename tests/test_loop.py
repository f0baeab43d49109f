"""The compiled ZOH/RK4 loop against the Python reference loop and against SciPy's solve_ivp."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from rlc import RLCGains, SimulationOptions, TwoLinkArm, TwoLinkParameters, TwoLinkPartition, simulate


@pytest.mark.parametrize("law", ["literal", "shifted"])
@pytest.mark.parametrize("mode", ["reset", "repetitive"])
def test_compiled_loop_equals_reference_loop(paper_plant, paper_partition, paper_trajectory, periodic_trajectory, law, mode):
    trajectory = periodic_trajectory if mode == "repetitive" else paper_trajectory
    kwargs = dict(controller=RLCGains(learning_law=law), mode=mode, iterations=2)
    compiled = simulate(paper_plant, paper_partition, trajectory, engine="compiled", **kwargs)
    reference = simulate(paper_plant, paper_partition, trajectory, engine="reference", **kwargs)
    for fast, slow in zip(compiled.trials, reference.trials, strict=True):
        np.testing.assert_allclose(fast.x, slow.x, rtol=0, atol=1e-12)
        np.testing.assert_allclose(fast.u, slow.u, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(fast.sigma, slow.sigma, rtol=0, atol=1e-12)
        np.testing.assert_allclose(fast.memory, slow.memory, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(compiled.memory, reference.memory, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("options", [dict(switching="tanh"), dict(robust_part="linear"),
                                     dict(learning_law="none", robust_part="linear")])
def test_each_compile_time_option_of_the_law_gets_its_own_loop(paper_plant, paper_partition, paper_trajectory,
                                                               options):
    """The law's options are constants of the compiled loop: a loop built for one set must never run another.
    The default law's loop is built first in this process; the variant's compiled run must still match the
    reference loop and differ from the default law's."""
    default = simulate(paper_plant, paper_partition, paper_trajectory, controller=RLCGains(), mode="reset",
                       iterations=1)
    kwargs = dict(controller=RLCGains(**options), mode="reset", iterations=1)
    compiled = simulate(paper_plant, paper_partition, paper_trajectory, engine="compiled", **kwargs)
    reference = simulate(paper_plant, paper_partition, paper_trajectory, engine="reference", **kwargs)
    np.testing.assert_allclose(compiled.trials[0].u, reference.trials[0].u, rtol=1e-12, atol=1e-12)
    assert np.max(np.abs(compiled.trials[0].u - default.trials[0].u)) > 1e-6


def _replay_with_solve_ivp(plant, trial, sample_period):
    """Integrate the plant with the trial's held inputs, one sample at a time, at tight tolerance."""
    x = trial.x[0].copy()
    states = [x]
    for k, u in enumerate(trial.u):
        t0 = trial.time[k]
        sol = solve_ivp(lambda t, y: plant.dynamics(t, y, u), (t0, t0 + sample_period), x,
                        method="DOP853", rtol=1e-12, atol=1e-13)
        x = sol.y[:, -1]
        states.append(x)
    return np.array(states)


def test_rk4_agrees_with_solve_ivp_on_a_smooth_plant(paper_trajectory):
    """Without the Stribeck term the dynamics are smooth: RK4 (T_s/2 steps) matches to 1e-10."""
    params = TwoLinkParameters(f_s=3.5)  # f_s = f_c: d ≡ 0, friction f_c + f_v q̇ is smooth
    plant = TwoLinkArm(params)
    partition = TwoLinkPartition.from_model(params, lambda_max=(0.0, 1.2))
    result = simulate(plant, partition, paper_trajectory, controller=RLCGains(), mode="reset", iterations=2)
    trial = result.trials[1]
    replay = _replay_with_solve_ivp(plant, trial, 1e-3)
    assert np.abs(replay - trial.x).max() < 1e-10


def test_rk4_agrees_with_solve_ivp_on_the_paper_plant(paper_plant, paper_partition, paper_trajectory):
    """With the paper's friction, exp(−|q̇/θ_s|^0.05) is not Lipschitz at q̇ = 0, so RK4 loses accuracy in the
    few steps where a joint velocity starts at or crosses zero. Farther than 0.01 rad/s from zero the per-sample error is < 1e-10;
    over the whole trial the state stays within 1e-4 (rad, rad/s) of solve_ivp."""
    result = simulate(paper_plant, paper_partition, paper_trajectory, controller=RLCGains(), mode="reset", iterations=2)
    trial = result.trials[1]
    replay = _replay_with_solve_ivp(paper_plant, trial, 1e-3)
    assert np.abs(replay - trial.x).max() < 1e-4
    # Step by step from the same state: the error is tiny except near zero velocity.
    local = []
    for k in range(len(trial.u)):
        sol = solve_ivp(lambda t, y: paper_plant.dynamics(t, y, trial.u[k]), (0.0, 1e-3), trial.x[k],
                        method="DOP853", rtol=1e-12, atol=1e-13)
        local.append(np.abs(sol.y[:, -1] - trial.x[k + 1]).max())
    local = np.array(local)
    velocity = trial.x[:, 2:]
    crossing = np.any(velocity[:-1] * velocity[1:] <= 0.0, axis=1)
    near_zero_velocity = crossing | (np.min(np.minimum(np.abs(velocity[:-1]), np.abs(velocity[1:])), axis=1) < 1e-2)
    assert local[~near_zero_velocity].max() < 1e-10
    assert near_zero_velocity.mean() < 0.1
    assert local[near_zero_velocity].max() > 1e-8  # the cusp is real, not an artefact of the test


def test_substeps_converge(paper_plant, paper_partition, paper_trajectory):
    """Finer RK4 sub-steps change the first trial by little: the hold, not the integrator, sets the response."""
    runs = [
        simulate(paper_plant, paper_partition, paper_trajectory, controller=RLCGains(), mode="reset", iterations=1,
                 options=SimulationOptions(substeps=s)).trials[0].x
        for s in (1, 2, 8)
    ]
    assert np.abs(runs[0] - runs[2]).max() < 1e-3
    assert np.abs(runs[1] - runs[2]).max() <= np.abs(runs[0] - runs[2]).max()


def test_compiled_loop_equals_a_hand_written_loop_of_the_same_law(paper_plant, paper_partition, paper_trajectory):
    """The generic loop (plant, partition, sensor, law, actuator as separate kernels) against the paper's case written
    out in one function (benchmarks/handwritten.py): the same three trials."""
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
    from handwritten import handwritten_period

    run = simulate(paper_plant, paper_partition, paper_trajectory, controller=RLCGains(), mode="reset", iterations=3)
    model = paper_plant.parameters
    friction = np.array([model.f_c, model.friction_bound, model.theta_s, model.delta_s, model.f_v])
    memory = np.zeros((1000, 15))
    for trial in run.trials:
        np.testing.assert_allclose(memory, trial.memory, rtol=1e-10, atol=1e-10)
        logs = (np.zeros((1001, 4)), np.zeros((1000, 2)), np.zeros((1001, 2)))
        handwritten_period(trial.x_desired[0].copy(), trial.reference, memory, model.lumped(), friction, 2.0, 1.2,
                           paper_partition.l_g, 10.0, 10.0, 0.1, 1e-3, 2, *logs)
        np.testing.assert_allclose(logs[0], trial.x, rtol=0, atol=1e-10)
        np.testing.assert_allclose(logs[1], trial.u, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(logs[2], trial.sigma, rtol=0, atol=1e-10)
    np.testing.assert_allclose(memory, run.memory, rtol=1e-10, atol=1e-10)
