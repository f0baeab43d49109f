"""The sampled-data gain check against the real divergence boundary, found by bisection; per-parameter gains."""

from __future__ import annotations

import numpy as np
import pytest
from typer.testing import CliRunner

from caserun import run, stays_bounded
from rlc import RLCGains, SimulationOptions, SineCubedTrajectory, TwoLinkArm, TwoLinkPartition, simulate, two_link_truth
from rlc.cli import app
from rlc.control.gains import delay_factor
from rlc.experiments.build import build_case
from rlc.experiments.schema import load
from rlc.sim.keep import KEEP_NONE
from rlc.trajectory import reference_samples


def boundary(stable, low: float, high: float, steps: int) -> tuple[float, float]:
    """Bisect (geometrically) the largest stable gain between a stable ``low`` and an unstable ``high``."""
    assert stable(low), f"the lower end {low} of the bracket is not stable"
    assert not stable(high), f"the upper end {high} of the bracket is stable"
    for _ in range(steps):
        middle = np.sqrt(low * high)
        low, high = (middle, high) if stable(middle) else (low, middle)
    return low, high


@pytest.mark.parametrize("sample_period", [1e-3, 2e-3])
def test_two_link_prediction_agrees_with_the_bisected_boundary(sample_period):
    plant, partition, trajectory = TwoLinkArm(), TwoLinkPartition.paper(), SineCubedTrajectory.paper()
    n = int(round(trajectory.duration / sample_period))
    reference = reference_samples(trajectory, np.arange(n + 1) * sample_period, 2)
    predicted = RLCGains().gain_analysis(partition, reference, sample_period=sample_period).beta_ff_limit()

    def stable(beta_ff: float) -> bool:
        return stays_bounded(plant, partition, trajectory, controller=RLCGains(beta_ff=beta_ff), mode="reset",
                             iterations=40, options=SimulationOptions(sample_period=sample_period), keep=KEEP_NONE)

    low, high = boundary(stable, predicted / 4.0, predicted * 4.0, 6)
    measured = np.sqrt(low * high)
    assert predicted / 3.0 <= measured <= 3.0 * predicted, (predicted, low, high)


@pytest.mark.slow
@pytest.mark.parametrize("engine", ["mujoco", "pinocchio"])
def test_panda_prediction_agrees_with_the_bisected_boundary_on_both_engines(engine):
    """The shipped Panda task (rotor inertia 0.01 kg·m² in the plant, known to the designer) on MuJoCo and on
    Pinocchio's ABA with rlc's RK4: the same robot, two integrators."""
    experiment = load("examples/panda_mujoco.toml", overrides=[f'plant.engine="{engine}"'])
    setup = build_case("rlc", experiment.cases["rlc"], seed=0)
    ts = setup.options.sample_period
    reference = reference_samples(setup.trajectory, np.arange(setup.n_samples + 1) * ts, 2)
    predicted = setup.controller.gain_analysis(setup.partition, reference, sample_period=ts).beta_ff_limit()
    assert 0.1 < predicted < 1.0

    def stable(beta_ff: float) -> bool:
        kwargs = {**setup.simulate_kwargs(), "keep": KEEP_NONE, "truth": None,
                  "controller": RLCGains(beta_ff=beta_ff, beta_fb=5.0, boundary_layer=0.1)}
        return stays_bounded(setup.plant, setup.partition, setup.trajectory, iterations=4, **kwargs)

    low, high = boundary(stable, predicted / 3.0, predicted * 3.0, 4)
    measured = np.sqrt(low * high)
    assert predicted / 3.0 <= measured <= 3.0 * predicted, (predicted, low, high)


def test_delay_factor_is_the_stability_limit_of_a_delayed_loop():
    """x[k+1] = x[k] − g x[k−d] is stable exactly for g < 2 sin(π/(2(2d+1))): check the roots on both sides."""
    for delay in (0, 1, 2, 3):
        limit = delay_factor(delay)
        for gain, inside in ((0.99 * limit, True), (1.01 * limit, False)):
            polynomial = np.zeros(delay + 2)  # z^(d+1) − z^d + g
            polynomial[0] = 1.0
            polynomial[1] -= 1.0
            polynomial[-1] += gain
            assert (np.max(np.abs(np.roots(polynomial))) < 1.0) == inside, (delay, gain)


def test_config_check_warns_with_the_predicted_limit_and_strict_refuses():
    runner = CliRunner()
    result = runner.invoke(app, ["config", "check", "examples/panda_mujoco.toml", "--set", "controller.beta_ff=0.3"])
    assert result.exit_code == 0, result.output
    text = " ".join(result.output.split())
    assert "warning: cases.rlc.controller.beta_ff = 0.3 exceeds the predicted sampled-data limit 0.268" in text
    strict = runner.invoke(app, ["config", "check", "examples/panda_mujoco.toml", "--set", "controller.beta_ff=0.3",
                                 "--strict"])
    assert strict.exit_code == 2
    run = runner.invoke(app, ["run", "examples/panda_mujoco.toml", "--set", "controller.beta_ff=0.3", "--strict",
                              "--out", "/nonexistent/never-written"])
    assert run.exit_code == 2 and "warning:" in run.output


@pytest.mark.parametrize("example", ["minimal", "motor_link", "coupled_stage", "panda_mujoco", "ur5_mujoco",
                                     "panda_realistic", "paper_realistic"])
def test_shipped_examples_pass_the_gain_check(example):
    result = CliRunner().invoke(app, ["config", "check", f"examples/{example}.toml", "--strict"])
    assert result.exit_code == 0, result.output
    assert "warning" not in result.output and "predicted largest stable beta_ff" in result.output


def test_the_panda_without_rotor_inertia_is_beyond_the_limit_in_its_feedback_alone():
    """No armature (plant and designer): β_fb + ½ρ_BB + l_g/δ on the 6 g·m² wrist exceeds what 1 ms supports; the
    check says so (on this engine β_ff = 0.1 diverges within 20 ms, measured)."""
    result = CliRunner().invoke(app, ["config", "check", "examples/panda_mujoco.toml", "--set", 'plant.engine="pinocchio"',
                                      "--set", "plant.joint_armature=0.0", "--set", "partition.armature=0.0"])
    assert "warning: cases.rlc.controller.beta_fb: the feedback alone" in " ".join(result.output.split())


def test_auto_gains_keep_inequality_19_in_its_weighted_form(paper_plant, paper_partition, paper_trajectory):
    """Γ diagonal from the regressor: ΔE_i ≤ β_ff[−σᵀMσ|₀ᵀ − 2β_fb∫‖σ‖²] with E_i = β_ff∫(γ−v)ᵀΓ⁻¹(γ−v), every
    iteration; E falls every iteration and the tracking error with it."""
    truth = two_link_truth(paper_plant, paper_partition, paper_trajectory)
    run = simulate(paper_plant, paper_partition, paper_trajectory, controller=RLCGains(gain_scaling="auto"),
                   mode="reset", iterations=20, truth=truth, keep=KEEP_NONE)
    m = run.metrics
    assert np.all(m["dE"] <= m["dE_bound"] + 1e-9 * m["E"][0])
    assert np.all(m["dE"] < 0.0)
    assert run.max_abs_e[-1].max() < 0.05 * run.max_abs_e[0].max()


@pytest.mark.slow
@pytest.mark.parametrize("robot", ["panda", "ur5"])
def test_auto_gains_learn_the_robot_tasks_fast_and_stay_bounded(robot):
    """gain_scaling = "auto": below 1e-2 rad by period 8 (the paper's Γ = β_ff I: period 22 on the Panda, 12 on the
    UR5), bounded over 200 periods."""
    worst, _, diverged = run(f"examples/{robot}_mujoco.toml", "rlc", iterations=200,
                             overrides=('controller.gain_scaling="auto"',))
    assert diverged is None
    assert int(np.argmax(worst < 1e-2)) <= 8 and worst[8] < 1e-2
    assert worst[-100:].max() < 2e-3
    assert worst[-1] <= 2.0 * worst[100:].min()
