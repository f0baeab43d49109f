"""The Franka arm through libfranka's Python bindings (``pylibfranka``, the ``franka`` extra), reduced to what
a torque loop needs: read the joint state with the robot's time step, write a torque.

The robot compensates gravity itself; the torque written is what the controller adds. libfranka reports a reflex
(the robot stopped the motion: torque rate above 1000 N·m/s, torque beyond the limits, a collision) as an exception
on the *next* read; the bindings refuse a NaN torque with a ``ValueError`` before sending anything.
"""

from __future__ import annotations

import time

import numpy as np

from rlc.errors import RLCError


class RobotError(RLCError, RuntimeError):
    """The robot refused or stopped the motion (a reflex, a network failure), or cannot be reached."""


def _bindings():
    try:
        import pylibfranka
    except ImportError as error:  # pragma: no cover - the franka extra is installed by make test
        raise RobotError("the Franka bridge needs the 'franka' extra: pip install 'rlc[franka]'") from error
    return pylibfranka


class FrankaConnection:
    """One connection to a Franka controller, for one torque-controlled motion.

    Parameters
    ----------
    host : str
        The robot's address.
    connect_timeout : float
        Seconds to keep retrying while the robot (or the simulated robot) is starting.
    """

    def __init__(self, host: str, *, connect_timeout: float = 10.0) -> None:
        franka = _bindings()
        self._franka = franka
        started = time.monotonic()
        while True:
            try:
                self.robot = franka.Robot(host, franka.RealtimeConfig.kIgnore)
                break
            except franka.NetworkException as error:
                if time.monotonic() - started > connect_timeout:
                    raise RobotError(f"cannot connect to the Franka controller at {host}: {error}") from None
                time.sleep(0.1)
        self._control = None
        self._finished = False

    def joint_state(self) -> np.ndarray:
        """``[q, q̇]`` (2 n,) read outside a motion (rad, rad/s)."""
        state = self.robot.read_once()
        return np.concatenate([np.asarray(state.q, dtype=float), np.asarray(state.dq, dtype=float)])

    def start(self) -> None:
        """Start torque control."""
        self._control = self.robot.start_torque_control()
        self._finished = False

    def read(self) -> tuple[np.ndarray, float]:
        """The state ``[q, q̇]`` (2 n,) and the robot time since the last read, s (a multiple of 1 ms: more
        than 1 ms when states were missed).

        Raises
        ------
        RobotError
            The robot aborted the motion (the message names the reflex).
        """
        try:
            state, duration = self._control.readOnce()
        except RuntimeError as error:          # libfranka's ControlException, NetworkException, ...
            self._finished = True              # nothing may be written or read after an abort
            raise RobotError(str(error)) from None
        return np.concatenate([np.asarray(state.q, dtype=float), np.asarray(state.dq, dtype=float)]), \
            duration.to_sec()

    def write(self, torque: np.ndarray, *, finished: bool = False) -> None:
        """Command ``torque`` (n,), N·m, until the next read; ``finished`` ends the motion (torque must be 0)."""
        command = self._franka.Torques([float(v) for v in torque])
        if finished:
            command.motion_finished = True
        try:
            self._control.writeOnce(command)
        except (RuntimeError, ValueError) as error:
            raise RobotError(f"the robot refused the command {np.array2string(torque, precision=3)}: {error}") \
                from None
        if finished:
            self._finished = True

    @property
    def finished(self) -> bool:
        """Whether the motion has ended (normally or by an abort): then neither read nor write."""
        return self._finished

    def close(self) -> None:
        """Stop the motion if it is still running and release the control handle."""
        if self._control is not None and not self._finished:
            try:
                self.robot.stop()
            except RuntimeError:
                pass
        self._control = None
