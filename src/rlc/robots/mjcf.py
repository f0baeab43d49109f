"""An inertial-only MuJoCo model (MJCF) generated from a Pinocchio model of a serial arm.

Each Pinocchio joint becomes a MuJoCo body with the joint's placement, one hinge (revolute) or slide
(prismatic) joint on the joint's axis, and the body's inertial (mass, centre of mass, full inertia tensor about
it) — no geometry, so URDF meshes never matter. Joint ``damping``, ``armature`` and ``frictionloss`` can be
added: effects a partition built from the Pinocchio model does not know. Joint torques are applied through
``qfrc_applied``.
"""

from __future__ import annotations

from xml.sax.saxutils import quoteattr

import numpy as np
import pinocchio as pin

from rlc.errors import InvalidParameterError

_AXES = {"X": (1.0, 0.0, 0.0), "Y": (0.0, 1.0, 0.0), "Z": (0.0, 0.0, 1.0)}


def _joint_axis(joint: pin.JointModel) -> tuple[str, np.ndarray]:
    """(``"hinge"`` or ``"slide"``, unit axis) of a 1-DoF Pinocchio joint."""
    name = joint.shortname()
    for prefix, kind in (("JointModelR", "hinge"), ("JointModelP", "slide")):
        if name.startswith(prefix):
            rest = name[len(prefix):]
            if rest in _AXES:
                return kind, np.array(_AXES[rest])
            if rest in ("evoluteUnaligned", "rismaticUnaligned", "UBX", "UBY", "UBZ"):
                if rest.startswith("UB"):
                    return kind, np.array(_AXES[rest[-1]])
                return kind, np.asarray(joint.extract().axis, dtype=float)
    raise InvalidParameterError(f"joint type {name} has no MuJoCo counterpart here")


def _numbers(values) -> str:
    return " ".join(repr(float(v)) for v in values)


def mjcf_from_pinocchio(model: pin.Model, *, timestep: float, integrator: str = "RK4", damping=None,
                        armature=None, frictionloss=None) -> str:
    """MJCF text of ``model``.

    Parameters
    ----------
    model : pinocchio.Model
        A serial arm (see :func:`rlc.robots.library.check_serial`).
    timestep : float
        MuJoCo's step, s (the sampling period divided by the sub-steps).
    integrator : str
        MuJoCo integrator ("RK4", "Euler", "implicit", "implicitfast").
    damping, armature, frictionloss : array_like, optional
        Per joint (nv,): N·m·s/rad, kg·m², N·m. Zero by default.
    """
    nv = model.nv
    extras = {}
    for key, value in (("damping", damping), ("armature", armature), ("frictionloss", frictionloss)):
        array = np.zeros(nv) if value is None else np.broadcast_to(np.asarray(value, dtype=float), (nv,))
        if np.any(array < 0) or not np.all(np.isfinite(array)):
            raise InvalidParameterError(f"{key} must be finite and >= 0, got {array}")
        extras[key] = array
    gravity = model.gravity.linear
    lines = [f"<mujoco model={quoteattr(model.name or 'arm')}>",
             '  <compiler angle="radian" autolimits="true"/>',
             f'  <option timestep="{timestep!r}" integrator="{integrator}" gravity="{_numbers(gravity)}"/>',
             "  <worldbody>"]
    depth = 2
    for joint in range(1, model.njoints):
        placement = model.jointPlacements[joint]
        quaternion = pin.Quaternion(placement.rotation)
        indent = "  " * depth
        lines.append(f"{indent}<body name={quoteattr('body_' + model.names[joint])} pos=\"{_numbers(placement.translation)}\" "
                     f"quat=\"{_numbers([quaternion.w, quaternion.x, quaternion.y, quaternion.z])}\">")
        kind, axis = _joint_axis(model.joints[joint])
        index = joint - 1
        lines.append(f"{indent}  <joint name={quoteattr(model.names[joint])} type=\"{kind}\" axis=\"{_numbers(axis)}\" "
                     f"damping=\"{float(extras['damping'][index])!r}\" armature=\"{float(extras['armature'][index])!r}\" "
                     f"frictionloss=\"{float(extras['frictionloss'][index])!r}\"/>")
        inertia = model.inertias[joint]
        i = inertia.inertia
        if inertia.mass > 0.0:
            lines.append(f"{indent}  <inertial pos=\"{_numbers(inertia.lever)}\" mass=\"{float(inertia.mass)!r}\" "
                         f"fullinertia=\"{_numbers([i[0, 0], i[1, 1], i[2, 2], i[0, 1], i[0, 2], i[1, 2]])}\"/>")
        depth += 1
    for level in range(depth - 1, 1, -1):
        lines.append("  " * level + "</body>")
    lines += ["  </worldbody>", "</mujoco>"]
    return "\n".join(lines)
