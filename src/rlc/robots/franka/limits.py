"""The FR3's published joint limits, and the checks a task must pass before it is sent to the arm.

Joint ranges, maximum joint velocities and torques per joint and the torque-rate limit are the values Franka
publishes for the FR3 (the robot checks the same: a torque rising faster than 1000 N·m/s, or beyond 87/12 N·m,
aborts the motion with a reflex). rlc keeps a margin from each (``JointLimits.checked``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rlc.errors import InvalidParameterError


@dataclass(frozen=True)
class JointLimits:
    """Per-joint limits of an arm.

    Attributes
    ----------
    position_low, position_high : tuple of float
        Joint range, rad.
    velocity : tuple of float
        Largest joint speed, rad/s.
    torque : tuple of float
        Largest joint torque, N·m.
    torque_rate : float
        Largest change of a commanded torque, N·m/s.
    """

    position_low: tuple[float, ...]
    position_high: tuple[float, ...]
    velocity: tuple[float, ...]
    torque: tuple[float, ...]
    torque_rate: float

    @property
    def n_joints(self) -> int:
        return len(self.velocity)

    def check_task(self, q: np.ndarray, qdot: np.ndarray, *, margin: float = 0.05,
                   velocity_fraction: float = 1.0) -> None:
        """Raise :class:`InvalidParameterError` naming the joint and time sample if the joint path ``q`` (T, n)
        comes within ``margin`` rad of a joint limit or ``qdot`` (T, n) exceeds ``velocity_fraction`` of the
        velocity limit."""
        low = np.asarray(self.position_low) + margin
        high = np.asarray(self.position_high) - margin
        for name, bad in (("below", q < low), ("above", q > high)):
            if np.any(bad):
                k, j = np.argwhere(bad)[0]
                bound = low[j] if name == "below" else high[j]
                raise InvalidParameterError(f"joint {j + 1} goes to {q[k, j]:.4f} rad at sample {k}, {name} its range "
                                            f"less the {margin} rad margin ({bound:.4f} rad)")
        speed = np.asarray(self.velocity) * velocity_fraction
        if np.any(np.abs(qdot) > speed):
            k, j = np.argwhere(np.abs(qdot) > speed)[0]
            raise InvalidParameterError(f"joint {j + 1} moves at {qdot[k, j]:.3f} rad/s at sample {k}, above "
                                        f"{velocity_fraction:g} × its limit {self.velocity[j]} rad/s")


FR3 = JointLimits(
    position_low=(-2.7437, -1.7837, -2.9007, -3.0421, -2.8065, 0.5445, -3.0159),
    position_high=(2.7437, 1.7837, 2.9007, -0.1518, 2.8065, 4.5169, 3.0159),
    velocity=(2.62, 2.62, 2.62, 2.62, 5.26, 4.18, 5.26),
    torque=(87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0),
    torque_rate=1000.0,
)
"""The Franka Research 3."""

ARMS = {"fr3": FR3}
