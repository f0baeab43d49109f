"""A learning run on a Franka arm: approach, N periods of the task in torque control, a clean stop.

The loop (1 kHz, the robot's clock): read ``[q, q̇]`` and the robot's time step, compute a torque, write it. First
a quintic approach (:mod:`rlc.robots.franka.approach`) under joint PD, then the task under the hardened
:class:`~rlc.control.online.OnlineController` (RLC eq. 11 with the learning law 12 and the robust part 17, sample
index from the robot's clock), gravity left to the robot (the partition has no gravity columns). After every
period: one printed line, an atomic memory checkpoint (written by a child process, :mod:`.checkpoint`). On
Ctrl-C, a controller fault, a fault of the loop itself or the end of the task, the torque ramps to zero (within
``safety.ramp_time_s`` unless the torque-rate limit is slower), the motion is finished, the memory saved. A reflex
of the robot ends the motion at once (the robot has already stopped).
"""

from __future__ import annotations

import gc
import os
import signal
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from rlc.control.online import OnlineController
from rlc.control.safety import Guard
from rlc.errors import RLCError
from rlc.robots.franka.approach import Approach, plan
from rlc.robots.franka.config import RobotTask
from rlc.robots.franka.connection import FrankaConnection, RobotError

Tamper = Callable[[int, np.ndarray], np.ndarray]
"""``tamper(sample, state) -> state``: fault injection for tests (garbage, NaN, a stall), applied to every
measured state before the controller sees it; ``sample`` counts from the first read of the motion."""

EXIT_CODES = {"completed": 0, "interrupted": 130, "fault": 1, "reflex": 1, "error": 1}


@dataclass
class PeriodStats:
    """One period on the arm.

    Attributes
    ----------
    period : int
        Index, counted over sessions (the memory's iteration).
    max_abs_e : ndarray, shape (n,)
        Largest |q_d − q| per joint, rad.
    rms_sigma : float
        RMS of ‖σ‖ over the period, rad/s.
    max_torque : float
        Largest |τ| commanded, N·m.
    max_torque_rate : float
        Largest |Δτ| / T_s commanded, N·m/s.
    loop_ms : tuple of float
        Wall-clock loop period p50, p99, max, ms.
    late : int
        Samples whose wall-clock period exceeded 1.5 T_s.
    lost : int
        Samples the robot's clock skipped (states the loop never saw).
    """

    period: int
    max_abs_e: np.ndarray
    rms_sigma: float
    max_torque: float
    max_torque_rate: float
    loop_ms: tuple[float, float, float]
    late: int
    lost: int

    @property
    def worst(self) -> float:
        return float(np.max(self.max_abs_e))

    def line(self, total: int) -> str:
        joint = int(np.argmax(self.max_abs_e)) + 1
        p50, p99, worst = self.loop_ms
        return (f"period {self.period + 1:>4}/{total}: worst error {self.worst:.3e} rad (joint {joint}), "
                f"max torque {self.max_torque:6.2f} N·m, loop p50 {p50:.2f} / p99 {p99:.2f} / max {worst:.2f} ms, "
                f"deadline misses {self.late} (> 1.5 ms), lost samples {self.lost}")


@dataclass
class Trace:
    """The signals of one period: time (N,), q, q_d (N, n) in rad, τ (N, n) in N·m."""

    time: np.ndarray
    q: np.ndarray
    q_desired: np.ndarray
    torque: np.ndarray


@dataclass
class SessionResult:
    """What a run on the arm did."""

    status: str
    message: str
    periods: list[PeriodStats] = field(default_factory=list)
    approach_duration: float = 0.0
    approach_error: float = float("nan")
    loop_periods: np.ndarray = field(default_factory=lambda: np.zeros(0))
    compute_times: np.ndarray = field(default_factory=lambda: np.zeros(0))
    lost_samples: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    first: Trace | None = None
    last: Trace | None = None
    ramp_samples: int = 0
    ramp_max_rate: float = 0.0
    checkpoint_failures: list[str] = field(default_factory=list)
    fault: str = ""
    realtime: str = ""

    @property
    def exit_code(self) -> int:
        return EXIT_CODES[self.status]


class _Interrupt:
    """SIGINT/SIGTERM set a flag (the loop ramps down) instead of raising inside the robot bindings."""

    def __init__(self) -> None:
        self.signal: int | None = None
        self._previous: dict[int, object] = {}

    def __enter__(self) -> "_Interrupt":
        for number in (signal.SIGINT, signal.SIGTERM):
            self._previous[number] = signal.signal(number, self._handle)
        return self

    def _handle(self, number: int, frame: object) -> None:
        if self.signal is None:
            self.signal = number

    def __exit__(self, *exc: object) -> None:
        for number, handler in self._previous.items():
            signal.signal(number, handler)


class _Realtime:
    """For the loop: SCHED_FIFO where the system allows it, a CPU of its own if asked, no garbage-collector
    pauses; everything restored after."""

    def __init__(self, priority: int, cpu: int) -> None:
        self.priority = priority
        self.cpu = cpu
        self.report = "off"
        self._previous: tuple[int, os.sched_param] | None = None
        self._affinity: set[int] | None = None
        self._collecting = True

    def __enter__(self) -> "_Realtime":
        gc.collect()
        self._collecting = gc.isenabled()
        gc.disable()
        parts = []
        if self.priority > 0 and hasattr(os, "sched_setscheduler"):
            try:
                previous = (os.sched_getscheduler(0), os.sched_getparam(0))
                os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(self.priority))
                self._previous = previous
                parts.append(f"SCHED_FIFO {self.priority}")
            except OSError as error:
                parts.append(f"SCHED_FIFO not allowed here ({error.strerror})")
        if self.cpu >= 0 and hasattr(os, "sched_setaffinity"):
            try:
                affinity = os.sched_getaffinity(0)
                os.sched_setaffinity(0, {self.cpu})
                self._affinity = affinity
                parts.append(f"CPU {self.cpu}")
            except OSError as error:
                parts.append(f"CPU {self.cpu} not available ({error.strerror})")
        self.report = ", ".join(parts) or "normal scheduling"
        return self

    def __exit__(self, *exc: object) -> None:
        if self._previous is not None:
            os.sched_setscheduler(0, self._previous[0], self._previous[1])
        if self._affinity is not None:
            os.sched_setaffinity(0, self._affinity)
        if self._collecting:
            gc.enable()


class _PeriodLog:
    """Per-sample signals of the running period, preallocated (no allocation in the loop)."""

    def __init__(self, n_samples: int, n: int) -> None:
        self.q = np.zeros((n_samples, n))
        self.q_desired = np.zeros((n_samples, n))
        self.torque = np.zeros((n_samples, n))
        self.sigma = np.zeros(n_samples)
        self.wall = np.full(n_samples, np.nan)
        self.seen = np.zeros(n_samples, dtype=bool)
        self.lost = 0

    def clear(self) -> None:
        self.seen[:] = False
        self.wall[:] = np.nan
        self.lost = 0

    def stats(self, period: int, sample_period: float, previous_torque: np.ndarray) -> PeriodStats:
        seen = self.seen
        e = np.abs(self.q_desired[seen] - self.q[seen])
        torque = self.torque[seen]
        steps = np.abs(np.diff(np.vstack([previous_torque, torque]), axis=0)) / sample_period
        wall = self.wall[np.isfinite(self.wall)] * 1e3
        loop = tuple(float(v) for v in np.percentile(wall, [50, 99, 100])) if wall.size else (np.nan,) * 3
        return PeriodStats(period, e.max(axis=0) if e.size else np.full(self.q.shape[1], np.nan),
                           float(np.sqrt(np.mean(self.sigma[seen] ** 2))) if seen.any() else float("nan"),
                           float(np.abs(torque).max()) if torque.size else 0.0,
                           float(steps.max()) if steps.size else 0.0, loop,
                           int(np.sum(wall > 1.5 * sample_period * 1e3)), self.lost)

    def trace(self, sample_period: float) -> Trace:
        seen = self.seen
        return Trace(np.flatnonzero(seen) * sample_period, self.q[seen].copy(), self.q_desired[seen].copy(),
                     self.torque[seen].copy())


def build_partition(task: RobotTask, urdf: str):
    """The arm's regressor partition without gravity columns, from a URDF text."""
    import pinocchio as pin

    from rlc.partitions.serial import SerialArmPartition
    from rlc.surface import SlidingSurface

    model = pin.buildModelFromXML(urdf)
    n = task.limits.n_joints
    if model.nv != n:
        raise RobotError(f"the URDF describes {model.nv} joints, the {task.config.robot.arm} has {n}")
    p = task.config.partition
    lam = None if p.lambda_max == "model" else p.lambda_max
    return SerialArmPartition(model, surface=SlidingSurface((p.c1,)), disturbance_bounds=p.torque_bound,
                              lambda_max=lam, safety=p.safety, armature=task.config.robot.armature, gravity=False)


class Session:
    """One run of a robot task on one arm (see the module docstring).

    Parameters
    ----------
    task : RobotTask
    partition : Partition
        From :func:`build_partition`.
    host : str
    periods : int
        Periods to run.
    memory_path : path
        The memory to continue from (if the file exists) and to checkpoint and save to.
    print_line : callable
        Receives each line of progress.
    tamper : Tamper, optional
        Fault injection (tests).
    """

    def __init__(self, task: RobotTask, partition, *, host: str, periods: int, memory_path: Path,
                 print_line: Callable[[str], None] = print, tamper: Tamper | None = None) -> None:
        from rlc.robots.franka.checkpoint import Checkpointer

        self.task = task
        self.partition = partition
        self.host = host
        self.periods = int(periods)
        self.memory_path = Path(memory_path)
        self.print = print_line
        self.tamper = tamper
        spec = task.spec
        shape = spec.memory_shape(task.n_samples, partition)
        self.checkpointer = Checkpointer(self.memory_path, shape)
        try:
            self.controller = OnlineController(
                spec, partition, n_samples=task.n_samples, sample_period=task.sample_period,
                reference=task.reference, periodic=task.config.run.mode == "repetitive", safety=task.safety,
                torque_limit=np.asarray(task.limits.torque), known_delay=task.config.robot.command_delay_samples,
                memory_buffer=self.checkpointer.buffer)
            if self.memory_path.exists():
                self.controller.load(self.memory_path)
                self.print(f"memory: continuing from {self.memory_path} after {self.controller.iteration} period(s)")
        except Exception:
            self.checkpointer.close()
            self.checkpointer.release()
            raise
        self.start_iteration = self.controller.iteration

    def run(self) -> SessionResult:
        """Connect, approach, run the periods, stop; save the memory. Reports what the robot did, never raises
        for it."""
        result = SessionResult("completed", "")
        try:
            compile_s = self.controller.warmup()
            self.print(f"controller ready: {self.task.spec.name} on {self.partition.name} "
                       f"({self.partition.n_learned} learned entries), kernels warmed up in {compile_s:.2f} s")
            try:
                robot = FrankaConnection(self.host)
            except RobotError as error:
                result.status, result.message = "error", str(error)
                return result
            try:
                with _Interrupt() as interrupt, _Realtime(self.task.config.robot.realtime_priority,
                                                                       self.task.config.robot.cpu) as realtime:
                    result.realtime = realtime.report
                    self._loop(robot, interrupt, result)
            finally:
                robot.close()
            self.checkpointer.close()
            self._save(result)
        finally:
            self.checkpointer.close()
            result.checkpoint_failures = list(self.checkpointer.failures) + result.checkpoint_failures
            state = self.controller.state   # off the shared memory before it is freed
            self.controller.state = state._replace(memory=np.array(state.memory, copy=True))
            del state
            self.checkpointer.release()
        return result

    def _save(self, result: SessionResult) -> None:
        try:
            self.controller.save(self.memory_path)
        except (RLCError, OSError) as error:
            result.checkpoint_failures.append(f"saving the memory failed: {error}")
            if result.status == "completed":
                result.status, result.message = "error", f"saving the memory failed: {error}"

    # ------------------------------------------------------------------ the 1 kHz loop

    def _loop(self, robot: FrankaConnection, interrupt: _Interrupt, result: SessionResult) -> None:
        task = self.task
        config = task.config
        n = task.limits.n_joints
        start_state = robot.joint_state()
        if not np.all(np.isfinite(start_state)):
            result.status, result.message = "error", f"the robot reports a non-finite state {start_state}"
            return
        try:
            approach = plan(start_state[:n], task.start, velocity_limit=np.asarray(task.limits.velocity),
                            velocity_fraction=config.approach.velocity_fraction,
                            min_duration=config.approach.min_duration_s, qdot0=start_state[n:])
        except RLCError as error:
            result.status, result.message = "error", f"no approach to the task's start: {error}"
            return
        result.approach_duration = approach.duration
        self.print(f"approach: {approach.duration:.3f} s to the task's start (peak "
                   f"{np.max(approach.peak_speed() / np.asarray(task.limits.velocity)):.0%} of a joint's velocity "
                   f"limit); real-time scheduling: {result.realtime}")
        loop = _Loop(self, approach, result)
        robot.start()
        while True:
            try:
                state, step = robot.read()
            except RobotError as error:
                result.status, result.message = "reflex", f"the robot aborted the motion: {error}"
                result.fault = str(error)
                break
            state = loop.clock(state, step)
            if loop.stop is None and interrupt.signal is not None:
                loop.begin_stop("interrupted", f"interrupted by {signal.Signals(interrupt.signal).name}")
            try:
                torque = loop.command(state)
            except _Stop as stop:
                loop.begin_stop(stop.status, stop.message)
                torque = loop.command(state)
            except Exception as error:  # noqa: BLE001 - a bug in the loop must still bring the arm to rest
                loop.begin_stop("error", f"{type(error).__name__} in the control loop: {error}")
                torque = loop.command(state)
            finished = loop.stop is not None and bool(np.all(torque == 0.0))
            try:
                robot.write(torque, finished=finished)
            except RobotError as error:
                result.status, result.message = "error", str(error)
                break
            loop.written(torque)
            loop.computes.append(time.perf_counter() - loop.read_at)
            if finished:
                break
        if loop.stop is not None and result.status == "completed":
            result.status, result.message = loop.stop
        result.loop_periods = np.array(loop.walls[1:])
        result.compute_times = np.array(loop.computes)
        result.lost_samples = np.array(loop.losses, dtype=np.int64)
        self.checkpointer.poll()


class _Loop:
    """The per-sample logic of :meth:`Session._loop`: the clock, the approach, the task, the ramp down."""

    def __init__(self, session: Session, approach: Approach, result: SessionResult) -> None:
        task = session.task
        self.session = session
        self.task = task
        self.controller = session.controller
        self.approach = approach
        self.result = result
        self.n = n = task.limits.n_joints
        self.ts = task.sample_period
        self.guard = Guard(task.safety, n_channels=n, state_dim=2 * n, sample_period=self.ts,
                           output_limit=np.asarray(task.limits.torque))
        self.kp, self.kd = np.asarray(task.config.approach.kp), np.asarray(task.config.approach.kd)
        self.log = _PeriodLog(task.n_samples, n)
        self.walls: list[float] = []
        self.computes: list[float] = []
        self.read_at = 0.0
        self.losses: list[int] = []
        self.period = session.start_iteration
        self.last_period = session.start_iteration + session.periods
        self.offset = session.start_iteration * task.n_samples * self.ts   # the controller's clock
        self.phase = "approach"
        self.stop: tuple[str, str] | None = None
        self.stop_time = 0.0
        self.robot_time = 0.0
        self.sample = 0
        self.previous_wall: float | None = None
        self.last_written = np.zeros(n)
        self.period_start_torque = np.zeros(n)
        self.lost = 0
        self.wall = float("nan")

    def clock(self, state: np.ndarray, step: float) -> np.ndarray:
        """Book-keeping of one read: robot time, wall-clock period, lost samples; the (tampered) state."""
        now = time.perf_counter()
        self.read_at = now
        self.wall = float("nan") if self.previous_wall is None else now - self.previous_wall
        self.previous_wall = now
        self.walls.append(self.wall)
        self.lost = max(0, int(round(step / self.ts)) - 1) if self.sample > 0 else 0
        self.losses.append(self.lost)
        if self.sample > 0:
            self.robot_time += step
        tamper = self.session.tamper
        if tamper is not None:
            state = tamper(self.sample, state)
        self.sample += 1
        return state

    def begin_stop(self, status: str, message: str) -> None:
        """Leave the approach or the task: from the last torque written, ramp to zero."""
        if self.stop is not None:
            return
        self.stop = (status, message)
        self.stop_time = self.robot_time
        if status in ("fault", "error"):
            self.result.fault = message
            self.session.print(f"{status.upper()}: {message}: ramping the torque to zero")
        elif status == "interrupted":
            self.session.print(f"{message}: ramping the torque to zero")
        if self.controller.fault is None:
            self.controller.trip(message, time_s=self.robot_time)
        self.guard.last_output = self.last_written.copy()
        self.guard.start_ramp()

    def written(self, torque: np.ndarray) -> None:
        if self.stop is not None:
            self.result.ramp_samples += 1
            self.result.ramp_max_rate = max(self.result.ramp_max_rate,
                                            float(np.max(np.abs(torque - self.last_written))) / self.ts)
        self.last_written = torque.copy()

    def command(self, state: np.ndarray) -> np.ndarray:
        """The torque for this sample (raises :class:`_Stop` to leave the approach or the task)."""
        if self.stop is not None:
            return self._ramp(state)
        if self.phase == "approach":
            torque = self._approach(state)
            if self.robot_time < self.approach.duration - 1e-9:
                return torque
            self._start_task(state)
        return self._task(state)

    def _ramp(self, state: np.ndarray) -> np.ndarray:
        n = self.n
        target = np.zeros(n)
        if self.task.safety.fault_command == "damping" and self.robot_time - self.stop_time < 2.0 \
                and np.all(np.isfinite(state)) and np.max(np.abs(state[n:])) > 0.02:
            target = self.guard.safe_command(state)
        return self.guard.ramp_output(target)

    def _approach(self, state: np.ndarray) -> np.ndarray:
        n = self.n
        limit = self.task.config.safety.error_rad
        if not np.all(np.isfinite(state)):
            raise _Stop("fault", f"the measured state is not finite during the approach: {state}")
        q_desired, qdot_desired = self.approach.at(self.robot_time)
        error = q_desired - state[:n]
        if np.max(np.abs(error)) > limit:
            raise _Stop("fault", f"approach error {np.max(np.abs(error)):.3g} rad exceeds {limit} rad")
        return self.guard.shape_output(self.kp * error + self.kd * (qdot_desired - state[n:]))

    def _start_task(self, state: np.ndarray) -> None:
        n = self.n
        self.phase = "task"
        end_error = float(np.max(np.abs(self.task.start[:n] - state[:n])))
        self.result.approach_error = end_error
        self.session.print(f"approach done: {end_error:.2e} rad from the task's start")
        tolerance = self.task.config.approach.tolerance_rad
        if end_error > tolerance:
            raise _Stop("fault", f"the approach ended {end_error:.3g} rad from the task's start (tolerance "
                                 f"{tolerance} rad)")
        self.controller.continue_output(self.last_written)
        self.period_start_torque = self.last_written.copy()
        self.task_start = self.robot_time
        self.log.clear()

    def _task(self, state: np.ndarray) -> np.ndarray:
        task, controller, log = self.task, self.controller, self.log
        n_samples = task.n_samples
        t_task = self.robot_time - self.task_start
        index = int(round(t_task / self.ts))
        running = self.session.start_iteration + index // n_samples
        boundary = running > self.period
        if boundary:
            self._close_period()
            self.period = running
            if running >= self.last_period:
                controller.close_period(state if index % n_samples == 0 else None, t=t_task + self.offset)
                self.session.checkpointer.request(controller.identity())
                raise _Stop("completed", f"completed {self.session.periods} period(s)")
        torque = controller.command(t_task + self.offset, state)
        if boundary:
            self.session.checkpointer.request(controller.identity())
            self.session.checkpointer.poll()
        if controller.fault is not None:
            raise _Stop("fault", f"controller fault: {controller.fault}")
        k = index % n_samples
        log.q[k] = state[:self.n]
        log.q_desired[k] = task.reference[k, :self.n]
        log.torque[k] = torque
        log.sigma[k] = float(np.linalg.norm(controller.last_sigma))
        log.seen[k] = True
        log.wall[k] = self.wall
        log.lost += self.lost
        return torque

    def _close_period(self) -> None:
        log = self.log
        stats = log.stats(self.period, self.ts, self.period_start_torque)
        self.result.periods.append(stats)
        self.session.print(stats.line(self.last_period))
        trace = log.trace(self.ts)
        if self.result.first is None:
            self.result.first = trace
        self.result.last = trace
        self.period_start_torque = self.last_written.copy()
        log.clear()


class _Stop(Exception):
    """Leave the task: ramp down, finish the motion, report ``status``."""

    def __init__(self, status: str, message: str) -> None:
        super().__init__(message)
        self.status = status
        self.message = message
