"""Robot models that work offline: the Panda, the UR5 and a double pendulum shipped by ``example-robot-data``,
any URDF by path, and the paper's two-link arm built in Pinocchio from its parameters.

Every model is checked to be a serial chain of 1-DoF revolute or prismatic joints on a fixed base: joint k's
parent is joint k − 1. The Panda's two finger joints branch off its hand; the ``"panda"`` entry locks them (the
7-DoF arm). A URDF given by path must be serial as it is, or name the joints to lock.
"""

from __future__ import annotations

from importlib import metadata
from pathlib import Path

import numpy as np
import pinocchio as pin

from rlc.errors import InvalidParameterError
from rlc.models.two_link import TwoLinkParameters

ROBOTS = {
    "panda": ("panda_description/urdf/panda.urdf", ("panda_finger_joint1", "panda_finger_joint2")),
    "ur5": ("ur_description/urdf/ur5_robot.urdf", ()),
    "double_pendulum": ("double_pendulum_description/urdf/double_pendulum.urdf", ()),
}
"""Shipped robots: URDF inside example-robot-data, and the joints locked to make a serial arm."""


def robots_folder() -> Path:
    """The ``robots/`` folder of the installed ``example-robot-data`` wheel."""
    try:
        files = metadata.files("example-robot-data") or []
    except metadata.PackageNotFoundError as error:
        raise InvalidParameterError("example-robot-data is not installed (pip install 'rlc[robots]')") from error
    for file in files:
        text = str(file)
        if text.endswith("panda_description/urdf/panda.urdf"):
            return Path(file.locate()).parents[2]
    raise InvalidParameterError("example-robot-data is installed but ships no robots folder")


def robot_urdf(name: str) -> Path:
    """Path of a shipped robot's URDF."""
    if name not in ROBOTS:
        raise InvalidParameterError(f"unknown robot {name!r}; shipped robots are {sorted(ROBOTS)}, or give a URDF path")
    return robots_folder() / ROBOTS[name][0]


def check_serial(model: pin.Model) -> None:
    """Raise unless ``model`` is a serial chain of 1-DoF joints on a fixed base."""
    for joint in range(1, model.njoints):
        if model.nqs[joint] != 1 or model.nvs[joint] != 1:
            raise InvalidParameterError(
                f"joint {model.names[joint]!r} has {model.nvs[joint]} degrees of freedom; rlc's serial arms need "
                f"1-DoF revolute or prismatic joints on a fixed base")
        if model.parents[joint] != joint - 1:
            siblings = [model.names[j] for j in range(1, model.njoints) if model.parents[j] == model.parents[joint]]
            raise InvalidParameterError(
                f"not a serial chain: joint {model.names[joint]!r} hangs from {model.names[model.parents[joint]]!r}, "
                f"which also carries {[s for s in siblings if s != model.names[joint]]}; lock the joints of the "
                f"branches you do not control (e.g. a gripper's fingers)")


def load_robot(name_or_path: str, *, lock: tuple[str, ...] | None = None) -> pin.Model:
    """A Pinocchio model of a shipped robot (by name) or of a URDF (by path), checked to be serial.

    Parameters
    ----------
    name_or_path : str
        ``"panda"``, ``"ur5"``, ``"double_pendulum"`` or a path to a ``.urdf`` file.
    lock : tuple of str, optional
        Joints to lock at their neutral position (default: the shipped robot's; none for a path).
    """
    if name_or_path in ROBOTS:
        path, default_lock = robot_urdf(name_or_path), ROBOTS[name_or_path][1]
    else:
        path, default_lock = Path(name_or_path), ()
        if path.suffix != ".urdf" or not path.is_file():
            raise InvalidParameterError(
                f"unknown robot {name_or_path!r}: not one of {sorted(ROBOTS)} and not an existing .urdf file")
    model = pin.buildModelFromUrdf(str(path))
    locked = default_lock if lock is None else lock
    if locked:
        ids = []
        for joint in locked:
            if not model.existJointName(joint):
                raise InvalidParameterError(f"cannot lock {joint!r}: no such joint in {path.name}")
            ids.append(model.getJointId(joint))
        model = pin.buildReducedModel(model, ids, pin.neutral(model))
    check_serial(model)
    return model


def two_link_model(parameters: TwoLinkParameters) -> pin.Model:
    """The paper's two-link arm as a Pinocchio model: planar, joints about z, gravity along −y (so that
    ``G_1 = b5 cos q1 + b6 cos(q1 + q2)`` as in Section 6); no friction (Pinocchio has none)."""
    model = pin.Model()
    model.name = "two_link"
    model.gravity = pin.Motion(np.array([0.0, -parameters.gravity, 0.0]), np.zeros(3))
    parent = 0
    placements = (pin.SE3.Identity(), pin.SE3(np.eye(3), np.array([parameters.l1, 0.0, 0.0])))
    links = ((parameters.m1, parameters.lc1, parameters.inertia1), (parameters.m2, parameters.lc2, parameters.inertia2))
    for index, (placement, (mass, lc, inertia)) in enumerate(zip(placements, links)):
        joint = model.addJoint(parent, pin.JointModelRZ(), placement, f"joint{index + 1}")
        rotational = np.diag([inertia, inertia, inertia])
        model.appendBodyToJoint(joint, pin.Inertia(mass, np.array([lc, 0.0, 0.0]), rotational), pin.SE3.Identity())
        parent = joint
    return model
