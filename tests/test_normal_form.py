"""Section 5: the normal form (22), its partition (24)–(28), the assumption checks and the two shipped systems."""

from __future__ import annotations

from rlc.sim.keep import KEEP_NONE

import dataclasses
import math

import numba as nb
import numpy as np
import pytest
from typer.testing import CliRunner

from rlc import FourierTrajectory, RLCGains, SineCubedTrajectory, SlidingSurface, simulate
from rlc.cli import app
from rlc.errors import SlowPathWarning
from rlc.systems.assumptions import AssumptionError, check_assumptions, require_assumptions
from rlc.systems.coupled_stage import system as stage
from rlc.systems.motor_link import system as motor
from rlc.systems.system import NormalFormSystem

MOTOR_SURFACE = SlidingSurface((16.0, 8.0))
MOTOR_GAINS = RLCGains(beta_ff=0.5, beta_fb=2.0, boundary_layer=2.0)
MOTOR_TRAJECTORY = SineCubedTrajectory((0.5,), (0.0,), 2.0)
STAGE_SURFACE = SlidingSurface((3.0,))
STAGE_GAINS = RLCGains(beta_ff=2.0, beta_fb=2.0, boundary_layer=0.1)
STAGE_TRAJECTORY = FourierTrajectory(((0.3, 0.1), (0.0, 0.2)), ((0.2, 0.0), (0.4, -0.1)), (0.0, 0.0), 2.0)


@pytest.mark.parametrize(("system", "surface"), [(motor, MOTOR_SURFACE), (stage, STAGE_SURFACE)],
                         ids=["motor_link", "coupled_stage"])
def test_partition_identity_24(rng, system, surface):
    """A(x̄,t) γ(t) + g − B⁻¹ σ̇ equals the input u that produced the motion, on random states and references."""
    plant, partition = system.plant(), system.partition(surface)
    n, m = system.n_channels, system.order
    c = surface.full_coefficients()
    low, high = np.array(system.box_low), np.array(system.box_high)
    for _ in range(200):
        x = rng.uniform(low, high)
        desired = rng.uniform(low, high)  # x̄_d = [x_d, ..., x_d^{(m-1)}]
        top = rng.uniform(-5, 5, size=n)  # x_d^{(m)}
        t = rng.uniform(0.0, 2.0)
        iteration = int(rng.integers(0, 10))
        u = rng.normal(size=n)
        xdot = plant.dynamics(t, x, u, iteration)
        blocks_d = [desired[j * n:(j + 1) * n] for j in range(m)] + [top]
        # σ̇ = Σ_j c_j (x_d^{(j)} − x^{(j)}) with x^{(j)} the derivative of block j−1
        sigma_dot = sum(c[j] * (blocks_d[j + 1] - xdot[j * n:(j + 1) * n]) for j in range(m))
        kappa = sum(c[j] * blocks_d[j + 1] for j in range(m)) - np.asarray(system.f(desired, t))
        gamma = partition.true_gamma(kappa, np.asarray(system.phi(t)), np.asarray(system.theta(t)))
        inverse = np.linalg.inv(np.asarray(system.B(x, t)))
        g = inverse @ (np.asarray(system.f(desired, t)) - np.asarray(system.f(x, t))
                       - np.asarray(system.d(x, t, iteration)))
        reconstructed = partition.regressor(t, x) @ gamma + g - inverse @ sigma_dot
        np.testing.assert_allclose(reconstructed, u, rtol=1e-9, atol=1e-9)


def _run(system, surface, trajectory, gains, mode, iterations):
    partition = system.partition(surface)
    return simulate(system.plant(), partition, trajectory, controller=gains, mode=mode, iterations=iterations,
                    truth=system.truth(partition, trajectory), keep=KEEP_NONE)


@pytest.mark.parametrize(("system", "surface", "trajectory", "gains", "mode"), [
    (motor, MOTOR_SURFACE, MOTOR_TRAJECTORY, MOTOR_GAINS, "reset"),
    (stage, STAGE_SURFACE, STAGE_TRAJECTORY, STAGE_GAINS, "repetitive"),
], ids=["motor_link", "coupled_stage"])
def test_inequality_27_in_the_early_iterations(system, surface, trajectory, gains, mode):
    """ΔE_i ≤ −β_ff σᵀ(T)B⁻¹σ(T) + β_ff σᵀ(0)B⁻¹σ(0) − 2β_ffβ_fb∫‖σ‖², with the same 1e-9·E_0 rounding slack
    as for (19); it holds with margin in the first iterations (sampled-data effects grow later)."""
    m = _run(system, surface, trajectory, gains, mode, 8).metrics
    assert np.all(m["dE"] <= m["dE_bound"] + 1e-9 * m["E"][0])
    assert np.all(m["dE"] < 0)


@pytest.mark.parametrize(("system", "surface", "trajectory", "gains", "mode", "epsilon", "iterations"), [
    (motor, MOTOR_SURFACE, MOTOR_TRAJECTORY, MOTOR_GAINS, "reset", 1e-3, 40),
    (motor, MOTOR_SURFACE, MOTOR_TRAJECTORY, MOTOR_GAINS, "align", 1e-3, 40),
    (stage, STAGE_SURFACE, STAGE_TRAJECTORY, STAGE_GAINS, "repetitive", 0.02, 20),
], ids=["motor_link-reset", "motor_link-align", "coupled_stage-repetitive"])
def test_error_falls_below_epsilon_and_keeps_falling(system, surface, trajectory, gains, mode, epsilon, iterations):
    worst = _run(system, surface, trajectory, gains, mode, iterations).max_abs_e.max(axis=1)
    assert worst[0] > epsilon
    assert np.all(worst[-iterations // 4:] < epsilon)
    blocks = worst.reshape(4, -1).max(axis=1)
    assert np.all(np.diff(blocks) < 0)


@pytest.mark.parametrize(("system", "mode"), [(motor, "reset"), (motor, "align"), (stage, "repetitive")])
def test_shipped_systems_satisfy_their_assumptions(system, mode):
    checks = check_assumptions(system, mode=mode, period=2.0)
    assert all(check.holds for check in checks), [c.worst for c in checks if not c.holds]
    require_assumptions(system, mode=mode, period=2.0)


@nb.njit(cache=True)
def _negative_gain(x, t):
    out = np.empty((1, 1))
    out[0, 0] = -4.0 * (1.0 + 0.3 * math.cos(x[0]))
    return out


@nb.njit(cache=True)
def _slow_theta(t):
    out = np.empty(4)
    out[0] = -1.5 * (1.0 + 0.3 * math.sin(2.0 * math.pi * t / 3.0))  # period 3 s, task period 2 s
    out[1] = -0.8
    out[2] = -1.0
    out[3] = 0.5
    return out


@nb.njit(cache=True)
def _slow_h(x, t):
    theta = _slow_theta(t)
    out = np.empty(2)
    out[0] = theta[0] * x[2] * abs(x[2]) + theta[1] * x[0] ** 3
    out[1] = theta[2] * x[3] * abs(x[3]) + theta[3] * x[0] * x[1]
    return out


@nb.njit(cache=True)
def _time_varying_gain(x, t):
    out = np.empty((1, 1))
    out[0, 0] = 4.0 * (1.0 + 0.3 * math.cos(x[0])) * (1.0 + 0.1 * t)
    return out


@pytest.mark.parametrize(("broken", "mode", "message"), [
    (dataclasses.replace(motor, B=_negative_gain), "reset", "Assumption 4 (B ≥ λ_min): smallest eigenvalue of B is -"),
    (dataclasses.replace(motor, lambda_min=10.0), "reset", "< λ_min = 10"),
    (dataclasses.replace(motor, lambda_max=(0.5, 0.0)), "reset", "‖∂B/∂z_1‖ = "),
    (dataclasses.replace(motor, lipschitz=2.0), "reset", "Assumption 1 (Lipschitz bound of f): ‖Δf‖/‖Δx̄‖ ="),
    (dataclasses.replace(motor, d_max=(0.1,)), "reset", "Assumption 3 (bounds of d): outside"),
    (dataclasses.replace(motor, B=_time_varying_gain), "align", "Assumption 5 (B(z, 0) = B(z, T_f))"),
    (dataclasses.replace(stage, h=_slow_h, theta=_slow_theta), "repetitive", "Assumption 6 (h periodic"),
])
def test_assumption_checks_catch_broken_systems(broken, mode, message):
    with pytest.raises(AssumptionError) as caught:
        require_assumptions(broken, mode=mode, period=2.0)
    assert message in str(caught.value)
    assert "x = [" in str(caught.value) or "by" in str(caught.value)  # the worst point is named


def test_a_first_order_system_in_a_few_lines():
    """m = 1, n = 1: ẋ = −x³ + θ(t) sin x + 0.1 sin(3t) + (2 + cos t) u, learned in repetitive mode."""

    @nb.njit
    def f(x, t):
        return -x[:1] ** 3

    @nb.njit
    def h(x, t):
        return np.array([(1.0 + 0.5 * math.sin(math.pi * t)) * math.sin(x[0])])

    @nb.njit
    def d(x, t, iteration):
        return np.array([0.1 * math.sin(3.0 * t)])

    @nb.njit
    def gain(x, t):
        return np.array([[2.0 + math.cos(math.pi * t)]])

    @nb.njit
    def xi(x, t):
        return np.array([math.sin(x[0])])

    @nb.njit
    def eta(x, t):
        return np.array([1.0 / (2.0 + math.cos(math.pi * t))])

    system = NormalFormSystem("first_order", 1, 1, f, h, d, gain, xi, (1,), eta, ((1,),), lipschitz=3.0,
                              d_min=(-0.1,), d_max=(0.1,), lambda_min=1.0, lambda_max=(), box_low=(-1.0,),
                              box_high=(1.0,))
    require_assumptions(system, mode="repetitive", period=2.0)
    surface = SlidingSurface.first_order()
    trajectory = FourierTrajectory(((0.5,),), ((0.3,),), (0.0,), 2.0)
    run = simulate(system.plant(), system.partition(surface), trajectory, controller=RLCGains(beta_ff=20.0),
                   mode="repetitive", iterations=15, keep=KEEP_NONE)
    worst = run.max_abs_e.max(axis=1)
    assert worst[-1] < 0.2 * worst[0]


def test_plain_python_functions_work_with_a_warning():
    plain = dataclasses.replace(stage, f=stage.f.py_func, name="plain_stage")
    partition = plain.partition(STAGE_SURFACE)
    with pytest.warns(SlowPathWarning, match="f is plain Python.*@numba.njit"):
        slow = simulate(plain.plant(), partition, STAGE_TRAJECTORY, controller=STAGE_GAINS, mode="repetitive",
                        iterations=1)
    fast = simulate(stage.plant(), stage.partition(STAGE_SURFACE), STAGE_TRAJECTORY, controller=STAGE_GAINS,
                    mode="repetitive", iterations=1)
    np.testing.assert_allclose(slow.trials[0].x, fast.trials[0].x, rtol=0, atol=1e-12)


def test_shipped_configs_run_through_the_command(tmp_path):
    for name in ("motor_link", "coupled_stage"):
        result = CliRunner().invoke(app, ["run", f"examples/{name}.toml", "--out", str(tmp_path / name), "--quiet",
                                          "--set", "run.iterations=3"])
        assert result.exit_code == 0, result.output
        assert (tmp_path / name / "report.md").exists()


def test_a_user_system_from_a_file(tmp_path):
    source = tmp_path / "my_system.py"
    source.write_text("from rlc.systems.motor_link import system\nmine = system\n")
    config = tmp_path / "mine.toml"
    config.write_text(f'[plant]\nkind = "normal_form"\nsystem = "{source}:mine"\n[partition]\ncoefficients = [16.0, 8.0]\n'
                      '[trajectory]\namplitude = [0.5]\noffset = [0.0]\nduration_s = 2.0\n'
                      '[controller]\nbeta_ff = 0.5\nbeta_fb = 2.0\nboundary_layer = 2.0\n[run]\niterations = 2\n')
    result = CliRunner().invoke(app, ["run", str(config), "--out", str(tmp_path / "out"), "--quiet"])
    assert result.exit_code == 0, result.output
    result = CliRunner().invoke(app, ["config", "check", str(config), "--set", "disturbance.torque_amplitude=[1.0, 1.0]"])
    assert result.exit_code == 2
    assert "cases.main.disturbance.torque_amplitude: a normal-form system carries its disturbance" in result.output
