"""The keys of a robot config (``rlc robot run``): its sections as pydantic models, with units and descriptions.

Kept apart from :mod:`rlc.robots.franka.config` (which checks a config against the arm and prepares the task) so
that ``rlc config schema`` lists these keys without importing NumPy or the compiled kernels.
"""

from __future__ import annotations

import math
from typing import Literal

from pydantic import BaseModel, ConfigDict, field_validator

from rlc.experiments.schema import ControllerConfig, TrajectoryConfig, key

Finite = {"allow_inf_nan": False}


class _Section(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


def _per_joint(value: float | list[float], *, positive: bool = False) -> float | list[float]:
    values = value if isinstance(value, list) else [value]
    if not values or not all(math.isfinite(v) and (v > 0.0 if positive else v >= 0.0) and v <= 1e6 for v in values):
        raise ValueError(f"entries must be finite, {'> 0' if positive else '>= 0'} and <= 1e6, got {value}")
    return value


class RobotSection(_Section):
    """The arm and what is known of it."""

    arm: Literal["fr3"] = key("fr3", "which Franka arm (its joint, velocity and torque limits)")
    urdf: str = key("", "URDF file of the arm for the partition; empty: the URDF the robot serves")
    armature: float | list[float] = key(0.0, "rotor inertia per joint the designer knows of (in the gain check)",
                                        "kg·m²")
    command_delay_samples: int = key(1, "samples between a state and the torque computed from it reaching the "
                                        "joints (1 on a Franka: the torque acts from the next cycle); known to "
                                        "the learning law and the gain check", ge=0, le=100)
    realtime_priority: int = key(0, "SCHED_FIFO priority of the control loop where the system allows it (0: off)",
                                 ge=0, le=99)
    cpu: int = key(-1, "CPU to pin the control loop to (-1: any)", ge=-1, le=4095)

    _check = field_validator("armature")(classmethod(lambda cls, v: _per_joint(v)))


class RobotPartitionSection(_Section):
    """The regressor partition of the arm without its gravity columns (the robot compensates gravity)."""

    c1: float = key(10.0, "sliding-surface coefficient of σ = c1 e + ė", "1/s", gt=0.0, le=1e4, **Finite)
    torque_bound: float | list[float] = key(1.0, "bound on the torque the partition does not model, per joint "
                                                 "(friction, unmodelled dynamics)", "N·m")
    lambda_max: list[float] | Literal["model"] = key("model", "bounds on ‖∂M/∂q_l‖ per joint, or 'model'",
                                                     "kg·m²/rad")
    safety: float = key(1.2, "factor on the sampled max ‖∂M/∂q_l‖", gt=0.0, le=100.0, **Finite)

    _check = field_validator("torque_bound")(classmethod(lambda cls, v: _per_joint(v)))


class RobotRunSection(_Section):
    """How the task repeats on the arm."""

    mode: Literal["repetitive", "align"] = key("repetitive", "periods follow each other without a reset: "
                                                             "'repetitive' (periodic memory) or 'align'")
    periods: int = key(20, "periods of the task to run", ge=1, le=1_000_000)
    sample_period_s: float = key(1e-3, "the robot's control period (1 ms for a Franka)", "s", gt=0.0, **Finite)
    epsilon_rad: float = key(0.01, "tracking accuracy reported against", "rad", gt=0.0, **Finite)


class ApproachSection(_Section):
    """The move from wherever the arm is to the task's start: a quintic in joint space, joint PD in torque."""

    velocity_fraction: float = key(0.2, "peak joint speed of the approach, as a fraction of each joint's limit",
                                   gt=0.0, le=1.0, **Finite)
    min_duration_s: float = key(1.0, "shortest approach", "s", gt=0.0, le=600.0, **Finite)
    kp: list[float] = key([600.0, 600.0, 600.0, 600.0, 250.0, 150.0, 50.0], "joint stiffness", "N·m/rad")
    kd: list[float] = key([50.0, 50.0, 50.0, 50.0, 30.0, 25.0, 15.0], "joint damping", "N·m·s/rad")
    tolerance_rad: float = key(0.05, "the task starts only if the approach ends this close", "rad", gt=0.0,
                               **Finite)

    _check = field_validator("kp", "kd")(classmethod(lambda cls, v: _per_joint(v)))


class SafetySection(_Section):
    """What faults the controller and how it stops (the online controller's safety limits)."""

    torque_rate: float = key(300.0, "largest change of the commanded torque (the arm's reflex is at 1000; a robot "
                                    "that misses commands sees several steps as one)", "N·m/s", gt=0.0, **Finite)
    torque: list[float] | None = key(None, "output clip per joint (default: the arm's torque limits)", "N·m")
    error_rad: float = key(0.3, "largest joint tracking error before the controller faults", "rad", gt=0.0,
                           **Finite)
    sigma: float | None = key(None, "largest |σ| before the controller faults (none if unset)", "rad/s", gt=0.0,
                              **Finite)
    deadline_samples: float = key(1.5, "largest gap between two samples on the robot's clock, in samples "
                                       "(inf: none)", gt=1.0)
    ramp_time_s: float = key(0.04, "time in which a fault or Ctrl-C ramps the torque to zero (unless the rate "
                                   "limit is slower)", "s", gt=0.0, le=1.0, **Finite)
    fault_command: Literal["zero", "damping"] = key("zero", "what a faulted controller commands")
    damping: float | list[float] = key(0.0, "D of the damping fault command −D q̇", "N·m·s/rad")

    _check = field_validator("damping")(classmethod(lambda cls, v: _per_joint(v)))


class RobotConfig(_Section):
    """A learning run on a real (or simulated) Franka arm."""

    name: str = key("franka", "name of the run")
    description: str = key("", "what the run is for")
    robot: RobotSection = RobotSection()
    partition: RobotPartitionSection = RobotPartitionSection()
    trajectory: TrajectoryConfig = key(None, "the task (a periodic joint-space trajectory for repetitive mode)")
    controller: ControllerConfig = key(None, "the control law (rlc, or ilc as a baseline)")
    run: RobotRunSection = RobotRunSection()
    approach: ApproachSection = ApproachSection()
    safety: SafetySection = SafetySection()


SECTIONS = tuple(name for name in RobotConfig.model_fields if name not in ("name", "description"))
