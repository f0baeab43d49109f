"""Serial arms as plants: Pinocchio's forward dynamics (ABA), and MuJoCo as an independent engine.

:class:`PinocchioArm` integrates ``q̈ = ABA(q, q̇, u − f_v q̇ − f_c sgn q̇)`` with RK4 between samples.
:class:`MuJoCoArm` hands the held input to MuJoCo (``qfrc_applied``) and lets MuJoCo step ``substeps`` times per
sampling period with its own integrator; joint damping, armature and friction loss live only in MuJoCo. Both
run in the Python loop (they are not Numba kernels); the state is ``x = [q, q̇]``.
"""

from __future__ import annotations

from typing import NamedTuple

import mujoco
import numpy as np
import pinocchio as pin

from rlc.errors import InvalidParameterError
from rlc.plants.base import Plant
from rlc.robots.mjcf import mjcf_from_pinocchio
from rlc.signals import Signals
from rlc.validation import finite_array


class EngineParams(NamedTuple):
    """Kernel parameters of an engine-driven plant (unused: the engine advances itself)."""

    iteration: int


def arm_signals(model: pin.Model) -> Signals:
    """Joint names and units of a serial arm: rad and N·m for revolute joints, m and N for prismatic ones."""
    names = tuple(model.names[j] for j in range(1, model.njoints))
    prismatic = tuple(model.joints[j].shortname().startswith("JointModelP") for j in range(1, model.njoints))
    return Signals(names, tuple("m" if p else "rad" for p in prismatic), tuple(f"tau_{name}" for name in names),
                   tuple("N" if p else "N·m" for p in prismatic), 2)


def _per_joint(name: str, value, nv: int) -> np.ndarray:
    array = np.broadcast_to(finite_array(name, value), (nv,)).copy()
    if np.any(array < 0):
        raise InvalidParameterError(f"{name} must be >= 0, got {array}")
    return array


class PinocchioArm(Plant):
    """A serial arm integrated from Pinocchio's ABA.

    Parameters
    ----------
    model : pinocchio.Model
        The arm (the truth).
    viscous, coulomb : array_like, optional
        Joint friction ``f_v q̇ + f_c sgn(q̇)`` per joint (N·m·s/rad, N·m); zero by default.
    armature : array_like, optional
        Rotor inertia per joint added to the diagonal of M (kg·m²); zero by default.
    """

    order = 2
    compiled = False
    kernel_dynamics = None

    def __init__(self, model: pin.Model, *, viscous=0.0, coulomb=0.0, armature=0.0) -> None:
        self.model = pin.Model(model)
        self.model.armature = _per_joint("armature", armature, model.nv)
        self.data = self.model.createData()
        self.n_channels = model.nv
        self.name = f"pinocchio_{model.name}"
        self.signals = arm_signals(model)
        self.viscous = _per_joint("viscous", viscous, model.nv)
        self.coulomb = _per_joint("coulomb", coulomb, model.nv)

    def kernel_params(self, iteration: int = 0) -> EngineParams:
        return EngineParams(int(iteration))

    def friction(self, qdot: np.ndarray) -> np.ndarray:
        """``f_v q̇ + f_c sgn(q̇)``, N·m."""
        return self.viscous * qdot + self.coulomb * np.sign(qdot)

    def dynamics(self, t: float, x: np.ndarray, u: np.ndarray, iteration: int = 0) -> np.ndarray:
        n = self.n_channels
        q, qdot = x[:n], x[n:]
        qddot = pin.aba(self.model, self.data, q, qdot, np.asarray(u, dtype=float) - self.friction(qdot))
        return np.concatenate([qdot, qddot])


class MuJoCoArm(Plant):
    """A serial arm simulated by MuJoCo, built from the Pinocchio model (inertial-only MJCF).

    Parameters
    ----------
    model : pinocchio.Model
    damping, armature, frictionloss : array_like, optional
        MuJoCo joint properties per joint (N·m·s/rad, kg·m², N·m) that a partition of ``model`` does not know.
    integrator : str
        MuJoCo integrator: "RK4" (default; matches rlc's own RK4 on a plant without damping), "implicitfast", ...
    """

    order = 2
    compiled = False
    kernel_dynamics = None

    def __init__(self, model: pin.Model, *, damping=0.0, armature=0.0, frictionloss=0.0,
                 integrator: str = "RK4") -> None:
        self.pinocchio_model = model
        self.n_channels = model.nv
        self.name = f"mujoco_{model.name}"
        self.signals = arm_signals(model)
        self.xml = mjcf_from_pinocchio(model, timestep=1e-3, integrator=integrator, damping=damping,
                                       armature=armature, frictionloss=frictionloss)
        self.mj_model = mujoco.MjModel.from_xml_string(self.xml)
        self.mj_data = mujoco.MjData(self.mj_model)

    def kernel_params(self, iteration: int = 0) -> EngineParams:
        return EngineParams(int(iteration))

    def _load(self, x: np.ndarray, u: np.ndarray) -> None:
        n = self.n_channels
        self.mj_data.qpos[:] = x[:n]
        self.mj_data.qvel[:] = x[n:]
        self.mj_data.qfrc_applied[:] = u

    def dynamics(self, t: float, x: np.ndarray, u: np.ndarray, iteration: int = 0) -> np.ndarray:
        """``[q̇, q̈]`` from ``mj_forward`` (damping, armature and friction loss included)."""
        self._load(x, u)
        mujoco.mj_forward(self.mj_model, self.mj_data)
        return np.concatenate([x[self.n_channels:], self.mj_data.qacc])

    def advance(self, t: float, x: np.ndarray, u: np.ndarray, *, sample_period: float, substeps: int,
                iteration: int = 0) -> np.ndarray:
        """Hold ``u`` and let MuJoCo step ``substeps`` times of ``sample_period / substeps``."""
        self.mj_model.opt.timestep = sample_period / substeps
        self._load(x, u)
        for _ in range(substeps):
            mujoco.mj_step(self.mj_model, self.mj_data)
        return np.concatenate([self.mj_data.qpos, self.mj_data.qvel])
