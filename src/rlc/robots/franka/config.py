"""Configs of a learning run on a Franka arm: TOML validated before the robot is touched.

A robot config has the sections ``[robot]`` (which arm, its URDF or the one it serves, rotor inertia, real-time
priority), ``[partition]`` (surface and bounds of the regressor partition, gravity left to the robot),
``[trajectory]`` and ``[controller]`` (as in experiment configs), ``[run]`` (mode, periods), ``[approach]`` (the
move to the task's start) and ``[safety]`` (what faults the controller, how it ramps down). Everything that can be
checked without the robot is checked by :func:`load` and :func:`prepare`: the task against the arm's joint and
velocity limits, the trajectory's category against the mode, the gains, the safety bounds against the arm's.
"""

from __future__ import annotations

import difflib
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pydantic import BaseModel, ValidationError

from rlc.control.base import ControllerSpec
from rlc.control.safety import SafetyLimits
from rlc.errors import RLCError
from rlc.experiments.schema import ConfigError, apply_overrides, read_toml
from rlc.robots.franka.limits import ARMS, JointLimits
from rlc.robots.franka.schema import RobotConfig
from rlc.trajectory import Trajectory, reference_samples, require_category


def _error(error: ValidationError) -> ConfigError:
    first = error.errors()[0]
    loc = [str(part) for part in first["loc"]]
    path = ".".join(loc)
    if first["type"] == "extra_forbidden":
        model: type[BaseModel] = RobotConfig
        for part in loc[:-1]:
            annotation = model.model_fields[part].annotation if part in model.model_fields else None
            model = annotation if isinstance(annotation, type) and issubclass(annotation, BaseModel) else None
            if model is None:
                break
        names = sorted(model.model_fields) if model is not None else []
        close = difflib.get_close_matches(loc[-1], names, n=1)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        return ConfigError(path, f"unknown key{hint}" + (f"; valid keys here: {', '.join(names)}" if names else ""))
    reason = first["msg"]
    if "input" in first and not isinstance(first["input"], dict):
        reason += f" (got {first['input']!r})"
    return ConfigError(path, reason)


def load(path: str | Path, *, overrides: list[str] | None = None) -> RobotConfig:
    """Read, override (``key.path=value``) and validate a robot config.

    Raises
    ------
    ConfigError
        Naming the key path of the first problem.
    """
    raw = apply_overrides(read_toml(path), overrides or [])
    for name in ("trajectory", "controller"):
        raw.setdefault(name, {})
    try:
        return RobotConfig.model_validate(raw)
    except ValidationError as error:
        raise _error(error) from None


@dataclass(frozen=True)
class RobotTask:
    """A robot config resolved into what the session needs (the partition is built once the URDF is known).

    Attributes
    ----------
    config : RobotConfig
    limits : JointLimits
        The arm's limits.
    trajectory : Trajectory
    spec : ControllerSpec
        The law (its gain analysis runs once the partition exists).
    n_samples : int
        Samples per period.
    reference : ndarray, shape (N + 1, 3 n)
        ``[q_d, q̇_d, q̈_d]`` at the period's samples.
    safety : SafetyLimits
    """

    config: RobotConfig
    limits: JointLimits
    trajectory: Trajectory
    spec: ControllerSpec
    n_samples: int
    reference: np.ndarray
    safety: SafetyLimits

    @property
    def sample_period(self) -> float:
        return self.config.run.sample_period_s

    @property
    def start(self) -> np.ndarray:
        """``[q_d(0), q̇_d(0), q̈_d(0)]`` (3 n,): where the approach must end."""
        return self.reference[0]


def _joints(name: str, value: float | list[float] | None, n: int) -> tuple[float, ...] | None:
    if value is None:
        return None
    values = value if isinstance(value, list) else [value] * n
    if len(values) != n:
        raise ConfigError(name, f"needs {n} entries (one per joint), got {len(values)}")
    return tuple(float(v) for v in values)


def prepare(config: RobotConfig) -> RobotTask:
    """Check a robot config against the arm and build its task (no robot needed).

    Raises
    ------
    ConfigError
        Naming the key: a task outside the joint or velocity limits (with a 0.05 rad margin), a trajectory whose
        category does not fit the mode, a sampling period other than the robot's, gains or bounds that do not fit.
    """
    from rlc.experiments.build import build_controller, build_trajectory

    limits = ARMS[config.robot.arm]
    n = limits.n_joints
    run = config.run
    if not math.isclose(run.sample_period_s, 1e-3, rel_tol=1e-9):
        raise ConfigError("run.sample_period_s", f"a Franka arm is controlled at 1 kHz: 0.001, got {run.sample_period_s}")
    try:
        trajectory = build_trajectory(config)
    except (RLCError, ValueError) as error:
        raise ConfigError("trajectory", str(error)) from None
    if trajectory.n_channels != n:
        raise ConfigError("trajectory", f"the {config.robot.arm} has {n} joints, the trajectory {trajectory.n_channels}")
    try:
        require_category(trajectory, mode=run.mode, order=2)
    except (RLCError, ValueError) as error:
        raise ConfigError("run.mode", str(error)) from None
    ratio = trajectory.duration / run.sample_period_s
    if abs(ratio - round(ratio)) > 1e-6:
        raise ConfigError("trajectory.duration_s", f"T_f = {trajectory.duration} s is not a whole number of samples")
    n_samples = int(round(ratio))
    reference = reference_samples(trajectory, np.arange(n_samples + 1) * run.sample_period_s, 2)
    try:
        limits.check_task(reference[:, :n], reference[:, n:2 * n], velocity_fraction=0.8)
    except RLCError as error:
        raise ConfigError("trajectory", f"{error} (limits of the {config.robot.arm})") from None
    for name in ("kp", "kd"):
        _joints(f"approach.{name}", getattr(config.approach, name), n)
    _joints("robot.armature", config.robot.armature, n)
    _joints("partition.torque_bound", config.partition.torque_bound, n)
    s = config.safety
    if s.torque_rate > limits.torque_rate:
        raise ConfigError("safety.torque_rate", f"{s.torque_rate} N·m/s is above the arm's reflex at "
                                                f"{limits.torque_rate} N·m/s")
    torque = _joints("safety.torque", s.torque, n) or limits.torque
    if any(t > limit for t, limit in zip(torque, limits.torque)):
        raise ConfigError("safety.torque", f"{list(torque)} exceeds the arm's limits {list(limits.torque)} N·m")
    try:
        safety = SafetyLimits(torque=torque, rate=s.torque_rate, error=s.error_rad, sigma=s.sigma,
                              deadline=s.deadline_samples, ramp_time=s.ramp_time_s, fault_command=s.fault_command,
                              damping=_joints("safety.damping", s.damping, n))
    except RLCError as error:
        raise ConfigError("safety", str(error)) from None
    try:
        spec = build_controller(config, None, None)
    except ConfigError as error:
        raise ConfigError(f"controller.{error.path}".rstrip("."), error.reason) from None
    except (RLCError, ValueError) as error:
        raise ConfigError("controller", str(error)) from None
    return RobotTask(config, limits, trajectory, spec, n_samples, reference, safety)
