"""Serial arms: robot models, engines cross-checked, the regressor partition's identity."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from typer.testing import CliRunner

from rlc import RLCGains, SineCubedTrajectory, SlidingSurface, TwoLinkArm, TwoLinkParameters, TwoLinkPartition, simulate
from rlc.cli import app
from rlc.errors import InvalidParameterError
from rlc.partitions.serial import SerialArmPartition, joint_range
from rlc.plants.serial import MuJoCoArm, PinocchioArm
from rlc.robots.library import ROBOTS, load_robot, robot_urdf, two_link_model

FRICTIONLESS = TwoLinkParameters(f_c=0.0, f_s=0.0, f_v=0.0)


@pytest.mark.parametrize(("name", "dof"), [("panda", 7), ("ur5", 6), ("double_pendulum", 2)])
def test_shipped_robots_load_offline_as_serial_chains(name, dof):
    model = load_robot(name)
    assert model.nv == dof
    assert [model.parents[j] for j in range(1, model.njoints)] == list(range(dof))


def test_a_urdf_that_is_not_a_serial_chain_is_refused():
    with pytest.raises(InvalidParameterError, match="not a serial chain: joint 'panda_finger_joint2' hangs from "
                                                    "'panda_joint7'"):
        load_robot(str(robot_urdf("panda")))  # the full Panda: two fingers branch off the hand


def test_an_unknown_robot_is_refused(tmp_path):
    with pytest.raises(InvalidParameterError, match="unknown robot 'kuka'"):
        load_robot("kuka")
    config = tmp_path / "c.toml"
    config.write_text('[plant]\nkind = "serial"\nrobot = "kuka"\n[trajectory]\nkind = "fourier"\n'
                      'cosine_rad = [[0.0], [0.0]]\nsine_rad = [[0.1], [0.1]]\noffset = [0.0, 0.0]\n')
    result = CliRunner().invoke(app, ["config", "check", str(config)])
    assert result.exit_code == 2
    assert "cases.main.plant.robot: unknown robot 'kuka'" in " ".join(result.output.split())


def test_analytic_pinocchio_and_mujoco_forward_dynamics_agree(rng):
    analytic = TwoLinkArm(FRICTIONLESS)
    model = two_link_model(FRICTIONLESS)
    pinocchio_arm, mujoco_arm = PinocchioArm(model), MuJoCoArm(model)
    for _ in range(100):
        x = np.concatenate([rng.uniform(-np.pi, np.pi, 2), rng.normal(scale=2.0, size=2)])
        u = rng.normal(scale=10.0, size=2)
        reference = analytic.dynamics(0.0, x, u)
        for engine in (pinocchio_arm, mujoco_arm):
            np.testing.assert_allclose(engine.dynamics(0.0, x, u), reference, rtol=1e-9, atol=1e-9 * np.abs(reference).max())


@pytest.mark.parametrize("name", sorted(ROBOTS))
def test_mujoco_model_matches_pinocchio_for_every_shipped_robot(rng, name):
    model = load_robot(name)
    pinocchio_arm, mujoco_arm = PinocchioArm(model), MuJoCoArm(model)
    low, high = joint_range(model)
    for _ in range(30):
        x = np.concatenate([rng.uniform(low, high), rng.normal(size=model.nv)])
        u = rng.normal(scale=5.0, size=model.nv)
        expected = pinocchio_arm.dynamics(0.0, x, u)
        np.testing.assert_allclose(mujoco_arm.dynamics(0.0, x, u), expected, rtol=1e-9,
                                   atol=1e-9 * np.abs(expected).max())


def test_the_same_rlc_controller_gives_the_same_first_iteration_on_every_engine():
    """Analytic arm (compiled loop), Pinocchio arm and MuJoCo arm (RK4), each driven by the same RLC law."""
    trajectory = SineCubedTrajectory.paper()
    partition = TwoLinkPartition.from_model(FRICTIONLESS, lambda_max=(0.0, 1.2))
    model = two_link_model(FRICTIONLESS)
    runs = [simulate(plant, partition, trajectory, controller=RLCGains(), mode="reset", iterations=1).trials[0]
            for plant in (TwoLinkArm(FRICTIONLESS), PinocchioArm(model), MuJoCoArm(model, integrator="RK4"))]
    for other in runs[1:]:
        np.testing.assert_allclose(other.x, runs[0].x, rtol=0, atol=1e-9)
        np.testing.assert_allclose(other.u, runs[0].u, rtol=1e-9, atol=1e-9)


def _assert_identity(rng, model, partition, expected) -> None:
    """A γ = expected(q, q̇, κ) on 50 random states (true γ of a plant with viscous 0.4, Coulomb 0.3)."""
    low, high = joint_range(model)
    n = model.nv
    a = np.zeros((n, partition.n_learned))
    for _ in range(50):
        x = np.concatenate([rng.uniform(low, high), rng.normal(size=n)])
        kappa = rng.normal(size=n)
        partition.kernel_regressor(0.0, x, partition.kernel_params(), a)
        gamma = partition.true_gamma(model, kappa[None], viscous=0.4, coulomb=0.3)[0]
        value = expected(x[:n], x[n:], kappa)
        np.testing.assert_allclose(a @ gamma, value, rtol=1e-9, atol=1e-9 * np.abs(value).max())


@pytest.mark.parametrize("name", sorted(ROBOTS))
def test_urdf_partition_identity_for_every_shipped_robot(rng, name):
    """A γ + g = M(κ + π) + C q̇ + g(q) + f_v q̇ + f_c sgn q̇ on random states (g = 0: nothing unmodelled)."""
    model = load_robot(name)
    partition = SerialArmPartition(model, surface=SlidingSurface((2.5,)), disturbance_bounds=0.5)
    plant = PinocchioArm(model, viscous=0.4, coulomb=0.3)

    def expected(q, qdot, kappa):
        mass = pin.crba(model, plant.data, q)
        mass = np.triu(mass) + np.triu(mass, 1).T
        return mass @ (kappa - 2.5 * qdot) + pin.nonLinearEffects(model, plant.data, q, qdot) + plant.friction(qdot)

    _assert_identity(rng, model, partition, expected)
    n = model.nv
    full = n * 10 * n + 10 * n + 2 * n
    assert partition.n_learned < full  # base parameters shrink A


@pytest.mark.parametrize("name", sorted(ROBOTS))
def test_a_partition_without_gravity_is_the_identity_of_the_gravity_free_dynamics(rng, name):
    """For a robot that compensates gravity itself: A γ = M(κ + π) + C q̇ + f(q̇), no g(q) (the arm's gravity
    vector switched off in an independent Pinocchio model)."""
    model = load_robot(name)
    partition = SerialArmPartition(model, surface=SlidingSurface((2.5,)), disturbance_bounds=0.5, gravity=False)
    with_gravity = SerialArmPartition(model, surface=SlidingSurface((2.5,)), disturbance_bounds=0.5)
    weightless = pin.Model(model)
    weightless.gravity = pin.Motion.Zero()
    data = weightless.createData()
    plant = PinocchioArm(model, viscous=0.4, coulomb=0.3)
    _assert_identity(rng, model, partition,
                     lambda q, qdot, kappa: pin.rnea(weightless, data, q, qdot, kappa - 2.5 * qdot)
                     + plant.friction(qdot))
    assert partition.name == with_gravity.name + "_nogravity"
    assert partition.n_learned <= with_gravity.n_learned


def test_lambda_estimate_bounds_the_mass_derivative(rng):
    model = load_robot("ur5")
    partition = SerialArmPartition(model, surface=SlidingSurface((2.0,)), disturbance_bounds=0.1, safety=1.0)
    data = model.createData()
    low, high = joint_range(model)
    for _ in range(50):
        q = rng.uniform(low, high)
        for l in range(model.nv):
            step = np.zeros(model.nv)
            step[l] = 1e-6
            derivative = (pin.crba(model, data, q + step) - pin.crba(model, data, q - step)) / 2e-6
            derivative = np.triu(derivative) + np.triu(derivative, 1).T
            assert np.linalg.norm(derivative, 2) <= 1.05 * partition.lambda_max[l] + 1e-9
