"""Build a serial-arm case (Pinocchio or MuJoCo plant, regressor partition) from its config."""

from __future__ import annotations

import numpy as np

from rlc.experiments.schema import CaseConfig, ConfigError
from rlc.partitions.serial import SerialArmPartition
from rlc.plants.serial import MuJoCoArm, PinocchioArm
from rlc.robots.library import load_robot
from rlc.surface import SlidingSurface
from rlc.trajectory import Trajectory
from rlc.truth import Truth


def serial_truth(plant: PinocchioArm, partition: SerialArmPartition, trajectory: Trajectory) -> Truth:
    """True γ(t) and M(q) of a Pinocchio-simulated arm (for E_i and inequality 19)."""
    c1 = partition.surface.coefficients[0]

    def gamma(t: np.ndarray) -> np.ndarray:
        d = trajectory.derivatives(np.asarray(t, dtype=float), 2)
        return partition.true_gamma(plant.model, d[2] + c1 * d[1], viscous=plant.viscous, coulomb=plant.coulomb)

    def inertia(x: np.ndarray, t: float) -> np.ndarray:
        import pinocchio as pin

        m = pin.crba(plant.model, plant.data, np.asarray(x)[: plant.n_channels])
        return np.triu(m) + np.triu(m, 1).T

    return Truth(gamma=gamma, inertia=inertia)


def build_serial(prefix: str, case: CaseConfig, surface: SlidingSurface, trajectory: Trajectory, *, at, controller):
    """(plant, partition, truth, controller) of a ``kind = "serial"`` case."""
    p = case.plant
    with at(f"{prefix}.plant.robot"):
        model = load_robot(p.robot, lock=None if p.lock is None else tuple(p.lock))
    with at(f"{prefix}.plant"):
        if p.engine == "mujoco":
            plant = MuJoCoArm(model, damping=p.joint_damping, armature=p.joint_armature,
                              frictionloss=p.joint_frictionloss, integrator=p.integrator)
        else:
            plant = PinocchioArm(model, viscous=p.joint_damping, coulomb=p.joint_frictionloss,
                                 armature=p.joint_armature)
    with at(f"{prefix}.partition"):
        lam = None if case.partition.lambda_max == "model" else case.partition.lambda_max
        if lam is not None and len(lam) != model.nv:
            raise ConfigError("lambda_max", f"needs {model.nv} entries for {p.robot}, got {len(lam)}")
        partition = SerialArmPartition(model, surface=surface, disturbance_bounds=case.partition.torque_bound,
                                       lambda_max=lam, safety=case.partition.safety,
                                       armature=case.partition.armature)
    with at(f"{prefix}.controller"):
        law = controller(partition)
    truth = serial_truth(plant, partition, trajectory) if isinstance(plant, PinocchioArm) else None
    return plant, partition, truth, law
