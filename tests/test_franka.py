"""The Franka bridge over the real libfranka protocol, against the simulated arm (started and stopped here).

Every test that drives the arm runs the bridge as a user does (a Session, or ``rlc robot run`` in a subprocess) and
reads what the arm did back from the bridge's results and from the robot's own refusals: the simulated arm
enforces the FR3's motion limits, so a torque rate above 1000 N·m/s, a torque beyond the limits or a joint too fast
would abort the motion with a reflex.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from franka_sim import ROOT, SimulatedArm, client_cpu
from rlc.control.memory_file import read_memory
from rlc.robots.franka import config as robot_config
from rlc.robots.franka.connection import FrankaConnection
from rlc.robots.franka.protocol import fetch_urdf
from rlc.robots.franka.session import Session, build_partition

pytestmark = pytest.mark.arm
EXAMPLE = ROOT / "examples" / "franka.toml"
HOST = "127.0.0.1"
RLC = str(Path(sys.executable).parent / "rlc")
RATE_LIMIT = 300.0     # the example's safety.torque_rate, N·m/s (the arm's reflex: 1000)


@pytest.fixture(scope="module")
def arm(tmp_path_factory):
    simulated = SimulatedArm(tmp_path_factory.mktemp("franka") / "server.log")
    try:
        simulated.wait_ready()
        yield simulated
    finally:
        simulated.stop()


@pytest.fixture(scope="module")
def partition(arm):
    task = robot_config.prepare(robot_config.load(EXAMPLE))
    return build_partition(task, fetch_urdf(HOST))


TOLERANT = "safety.deadline_samples=200"
"""This VM stalls for 20 ms and more now and then (seen once in six periods while other jobs ran): the tests that
are not about the deadline allow 200 ms, the deadline test keeps the example's 20."""


def task_of(*overrides: str):
    return robot_config.prepare(robot_config.load(EXAMPLE, overrides=[f"robot.cpu={client_cpu()}", *overrides]))


def session(task, partition, memory: Path, periods: int, **options) -> Session:
    lines: list[str] = []
    run = Session(task, partition, host=HOST, periods=periods, memory_path=memory, print_line=lines.append,
                  **options)
    run.lines = lines
    return run


def test_the_served_urdf_is_the_fr3(arm):
    urdf = fetch_urdf(HOST)
    assert "<robot" in urdf and all(f'name="joint{j}"' in urdf for j in range(1, 8))


def test_zero_torque_holds_the_pose_gravity_is_the_robots(arm):
    robot = FrankaConnection(HOST)
    try:
        start = robot.joint_state()
        robot.start()
        drift = 0.0
        for k in range(1000):
            state, _ = robot.read()
            drift = max(drift, float(np.max(np.abs(state[:7] - start[:7]))))
            robot.write(np.zeros(7), finished=k == 999)
    finally:
        robot.close()
    assert drift < 1e-6


def robot_run(*options: str, periods: int, out: Path) -> subprocess.CompletedProcess:
    """``rlc robot run`` on the example task in a process of its own, as a user runs it."""
    command = [RLC, "robot", "run", str(EXAMPLE), "--host", HOST, "--periods", str(periods), "--out", str(out),
               "--set", f"robot.cpu={client_cpu()}", "--set", TOLERANT, *options]
    return subprocess.run(command, capture_output=True, text=True, timeout=300, cwd=ROOT)


def metrics(out: Path) -> dict[str, np.ndarray]:
    """The columns of a run's metrics.csv."""
    table = np.genfromtxt(out / "metrics.csv", delimiter=",", names=True)
    return {name: np.atleast_1d(table[name]) for name in table.dtype.names}


@pytest.mark.slow
def test_rlc_learns_the_example_task_and_the_saved_memory_resumes(arm, tmp_path):
    first = robot_run(periods=20, out=tmp_path / "first")
    assert first.returncode == 0, first.stdout + first.stderr      # no reflex, no fault
    run = metrics(tmp_path / "first")
    worst = run["worst_error_rad"]
    # Learning: the error at the end at most a fifth of the first period's (16x from the first to the last period
    # on an idle machine). On this VM a burst of stalls now and then (up to 443 late and dozens of lost samples in
    # one period, seen in a fresh-clone `make test`) costs one period a jump back to the first period's error, so
    # the end is the best of the last three periods.
    assert len(worst) == 20 and worst[0] / worst[-3:].min() >= 5.0, (worst, run["lost_samples"], run["late_samples"])
    assert run["max_torque_rate_Nm_s"].max() <= RATE_LIMIT + 1e-6
    _, identity = read_memory(tmp_path / "first" / "memory.npz")
    assert identity["iteration"] == 20 and identity["partition"] == "serial_fr3_nogravity"
    names = {f.name for f in (tmp_path / "first").iterdir()}
    assert names >= {"metrics.csv", "trace.npz", "loop_period_histogram.png", "report.md"}, names

    resumed = robot_run("--memory", str(tmp_path / "first" / "memory.npz"), periods=2, out=tmp_path / "resumed")
    assert resumed.returncode == 0, resumed.stdout + resumed.stderr
    again = metrics(tmp_path / "resumed")
    assert list(again["period"]) == [21, 22]                      # counted on from where the first run stopped
    assert again["worst_error_rad"].min() < 0.5 * worst[0], (again["worst_error_rad"], worst)
    assert read_memory(tmp_path / "first" / "memory.npz")[1]["iteration"] == 22


def test_a_nan_in_the_measured_state_stops_safely_and_leaves_the_memory(arm, partition, tmp_path):
    memory = tmp_path / "memory.npz"
    snapshot = {}
    holder = {}

    def inject(sample: int, state: np.ndarray) -> np.ndarray:
        if sample == holder["at"]:
            snapshot["memory"] = holder["run"].controller.memory.copy()
            state = state.copy()
            state[9] = np.nan
        return state

    run = session(task_of(TOLERANT), partition, memory, periods=3, tamper=inject)
    holder["run"] = run
    holder["at"] = 2600          # ~ 0.6 s into the task, after the ~2 s approach
    result = run.run()
    assert result.status == "fault" and "not finite" in result.fault, result.fault
    assert 0 < result.ramp_samples <= 41                          # at zero within 40 ms (+ the finishing write)
    assert result.ramp_max_rate <= RATE_LIMIT + 1e-6
    saved, _ = read_memory(memory)
    assert "memory" in snapshot and np.any(snapshot["memory"] != 0.0)
    np.testing.assert_array_equal(saved, snapshot["memory"])      # not one entry learned from the NaN or after it


def test_a_stalled_loop_faults_on_the_robots_clock(arm, partition, tmp_path):
    def stall(sample: int, state: np.ndarray) -> np.ndarray:
        if sample == 2600:
            time.sleep(0.08)     # 80 ms without a command: the robot's clock skips ~ 75 samples
        return state

    result = session(task_of(), partition, tmp_path / "memory.npz", periods=2, tamper=stall).run()
    assert result.status == "fault" and "missed deadline" in result.fault, result.fault
    assert result.lost_samples.max() > 20


def test_garbage_in_the_state_faults_before_it_reaches_the_controller(arm, partition, tmp_path):
    def garbage(sample: int, state: np.ndarray) -> np.ndarray:
        if sample == 2600:
            state = state.copy()
            state[3] = 1e9       # a joint angle no arm has
        return state

    result = session(task_of(TOLERANT), partition, tmp_path / "memory.npz", periods=2, tamper=garbage).run()
    assert result.status == "fault" and "tracking error" in result.fault, result.fault
    assert result.ramp_max_rate <= RATE_LIMIT + 1e-6


def test_sigint_to_rlc_robot_run_ramps_down_saves_and_exits_130(arm, tmp_path):
    out = tmp_path / "out"
    command = [RLC, "robot", "run", str(EXAMPLE), "--host", HOST, "--periods", "10",
               "--out", str(out), "--set", f"robot.cpu={client_cpu()}", "--set", TOLERANT]
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                               start_new_session=True, cwd=ROOT)
    lines = []
    try:
        deadline = time.monotonic() + 120.0
        for line in process.stdout:
            lines.append(line)
            if line.startswith("period    1/"):
                break
            assert time.monotonic() < deadline, "".join(lines)
        time.sleep(0.7)
        os.kill(process.pid, signal.SIGINT)
        rest, _ = process.communicate(timeout=60)
    finally:
        if process.poll() is None:
            os.killpg(process.pid, signal.SIGKILL)
    output = "".join(lines) + rest
    assert process.returncode == 130, output
    assert "interrupted by SIGINT" in output
    _, identity = read_memory(out / "memory.npz")
    assert identity["iteration"] == 1
    report = (out / "report.md").read_text()
    assert "Status: **interrupted**" in report
    ramp = int(report.split("Ramp down: ")[1].split(" samples")[0])
    assert 0 < ramp <= 50
    trace = np.load(out / "trace.npz")
    assert trace["loop_period_s"].size > 2000
