"""The move to the task's start: a quintic in joint space within the arm's velocity limits.

The arm starts wherever it is (moving or not). The learning task starts at ``q_d(0)`` with velocity ``q̇_d(0)`` and
acceleration ``q̈_d(0)`` (a periodic task is not at rest at t = 0). The approach is the quintic polynomial per joint
that meets both ends in position, velocity and acceleration, as slow as ``min_duration`` and slow enough that no
joint exceeds ``velocity_fraction`` of its limit; a joint PD law in torque tracks it (gravity is the robot's).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rlc.errors import InvalidParameterError


def _quintic(start: np.ndarray, end: np.ndarray, duration: float) -> np.ndarray:
    """Coefficients (6, n) of q(s) = Σ c_i s^i, s in [0, T], with position, velocity, acceleration at both ends.

    ``start`` and ``end`` are (3, n): rows q, q̇, q̈.
    """
    T = duration
    q0, v0, a0 = start
    q1, v1, a1 = end
    c0, c1, c2 = q0, v0, a0 / 2.0
    h = q1 - (c0 + c1 * T + c2 * T**2)
    hv = v1 - (c1 + 2 * c2 * T)
    ha = a1 - 2 * c2
    c3 = (10 * h - 4 * hv * T + 0.5 * ha * T**2) / T**3
    c4 = (-15 * h + 7 * hv * T - ha * T**2) / T**4
    c5 = (6 * h - 3 * hv * T + 0.5 * ha * T**2) / T**5
    return np.array([c0, c1, c2, c3, c4, c5])


@dataclass(frozen=True)
class Approach:
    """A joint-space quintic from rest at ``q0`` to the task's start.

    Attributes
    ----------
    coefficients : ndarray, shape (6, n)
    duration : float
        s.
    """

    coefficients: np.ndarray
    duration: float

    def at(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Desired ``(q, q̇)`` at ``t`` (held at the end after ``duration``), each (n,)."""
        s = min(max(t, 0.0), self.duration)
        c = self.coefficients
        powers = s ** np.arange(6)
        q = powers @ c
        qdot = (np.arange(1, 6) * powers[:5]) @ c[1:]
        if t > self.duration:   # beyond the end: continue at the end velocity (the task takes over there)
            q = q + qdot * (t - self.duration)
        return q, qdot

    def peak_speed(self, samples: int = 400) -> np.ndarray:
        """Largest |q̇| per joint along the approach, rad/s."""
        s = np.linspace(0.0, self.duration, samples)
        c = self.coefficients
        qdot = sum(i * np.outer(s ** (i - 1), c[i]) for i in range(1, 6))
        return np.max(np.abs(qdot), axis=0)


def plan(q0: np.ndarray, target: np.ndarray, *, velocity_limit: np.ndarray, velocity_fraction: float,
         min_duration: float, max_duration: float = 120.0, step: float = 1e-3,
         qdot0: np.ndarray | None = None) -> Approach:
    """The shortest of the durations ``min_duration × 1.25^k`` (rounded up to whole ``step`` s) whose approach keeps
    every joint below ``velocity_fraction × velocity_limit``.

    Parameters
    ----------
    q0 : ndarray, shape (n,)
        Where the arm is, rad.
    target : ndarray, shape (3 n,)
        ``[q_d(0), q̇_d(0), q̈_d(0)]`` of the task.
    velocity_limit : ndarray, shape (n,)
        rad/s.
    qdot0 : ndarray, shape (n,), optional
        How fast it moves now (at rest if omitted), rad/s: the approach starts from it, so the first torque is
        small even if the arm still drifts.

    Raises
    ------
    InvalidParameterError
        If the task's own start velocity is above the allowed speed, or no approach up to ``max_duration`` fits.
    """
    n = q0.shape[0]
    start = np.vstack([q0, np.zeros(n) if qdot0 is None else np.asarray(qdot0, dtype=float), np.zeros(n)])
    end = np.asarray(target, dtype=float).reshape(3, n)
    allowed = velocity_fraction * np.asarray(velocity_limit, dtype=float)
    if np.any(np.abs(end[1]) > allowed):
        j = int(np.argmax(np.abs(end[1]) / allowed))
        raise InvalidParameterError(f"the task starts with joint {j + 1} at {end[1, j]:.3f} rad/s, above the "
                                    f"approach's {allowed[j]:.3f} rad/s")
    scale = min_duration
    while scale <= max_duration:
        duration = math.ceil(scale / step - 1e-9) * step
        approach = Approach(_quintic(start, end, duration), duration)
        if np.all(approach.peak_speed() <= allowed):
            return approach
        scale *= 1.25
    raise InvalidParameterError(f"no approach up to {max_duration} s keeps the joints below {velocity_fraction} of "
                                "their velocity limits")
