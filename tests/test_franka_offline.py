"""What the Franka bridge checks and writes without a robot: configs refused before anything is sent, the
approach, checkpoints under a kill and a full disk, memories between simulation and the online controller."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from rlc.cli import app
from rlc.control.memory_file import identity, read_memory, write_memory
from rlc.experiments.build import build_case
from rlc.experiments.memory_transfer import online_controller
from rlc.experiments.schema import ConfigError, load
from rlc.experiments.storage import read_case
from rlc.robots.franka import config as robot_config
from rlc.robots.franka.approach import plan
from rlc.robots.franka.checkpoint import Checkpointer
from rlc.robots.franka.limits import FR3

ROOT = Path(__file__).resolve().parent.parent
EXAMPLE = ROOT / "examples" / "franka.toml"


# ---------------------------------------------------------------- configs refused before the robot is touched

@pytest.mark.parametrize(("override", "words"), [
    ("trajectory.offset=[0.0, 0.0]", "trajectory: offset must have shape (7), got (2,)"),
    ("trajectory.offset=[0.0, -0.2, 0.0, -0.1, 0.0, 1.8, 0.785]", "joint 4 goes to"),
    ("trajectory.cosine_rad=[[-2.5], [-0.15], [-0.25], [-0.2], [-0.3], [-0.25], [-0.3]]", "joint 1"),
    ("run.sample_period_s=0.002", "run.sample_period_s: a Franka arm is controlled at 1 kHz"),
    ("safety.torque_rate=1200.0", "safety.torque_rate: 1200.0 N·m/s is above the arm's reflex"),
    ("safety.torque=[100.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0]", "safety.torque"),
    ("approach.kp=[1.0, 2.0]", "approach.kp: needs 7 entries"),
    ("controller.kind=\"computed_torque\"", "controller"),
    ("trajectory.duration_s=2.0005", "not a whole number of samples"),
])
def test_a_robot_config_that_cannot_run_is_refused_naming_the_key(override, words):
    with pytest.raises(ConfigError) as error:
        robot_config.prepare(robot_config.load(EXAMPLE, overrides=[override]))
    assert words in str(error.value), str(error.value)


def test_a_task_that_does_not_fit_the_mode_is_refused(tmp_path):
    config = tmp_path / "c.toml"
    config.write_text(textwrap.dedent("""
        [trajectory]
        kind = "sine_cubed"
        amplitude = [0.1, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1]
        offset = [0.0, -0.2, 0.0, -1.9, 0.0, 1.8, 0.785]
        duration_s = 2.0
        [run]
        mode = "repetitive"
    """))
    with pytest.raises(ConfigError, match="run.mode"):
        robot_config.prepare(robot_config.load(config))


def test_unknown_robot_config_keys_are_named_with_a_suggestion(tmp_path):
    with pytest.raises(ConfigError, match="safety.torque_rat: unknown key; did you mean 'torque_rate'"):
        robot_config.load(EXAMPLE, overrides=["safety.torque_rat=1.0"])


def test_rlc_robot_run_exits_2_on_bad_input_before_connecting():
    result = CliRunner().invoke(app, ["robot", "run", str(EXAMPLE), "--host", "192.0.2.1",
                                      "--set", "safety.torque_rate=5000"])
    assert result.exit_code == 2
    assert "safety.torque_rate" in result.output


def test_the_example_config_is_valid_and_inside_the_fr3_limits():
    task = robot_config.prepare(robot_config.load(EXAMPLE))
    q, qdot = task.reference[:, :7], task.reference[:, 7:14]
    assert np.all(q > np.array(FR3.position_low)) and np.all(q < np.array(FR3.position_high))
    assert np.all(np.abs(qdot) < 0.8 * np.array(FR3.velocity))
    assert task.n_samples == 2000 and task.spec.name == "rlc"


# ---------------------------------------------------------------- the approach

def test_the_approach_meets_the_task_in_position_velocity_and_acceleration_within_the_speed_limit(rng):
    q0 = np.array([0.0, 0.0, 0.0, -1.57, 0.0, 1.57, 0.785])
    target = np.concatenate([q0 + rng.uniform(-0.5, 0.5, 7), rng.uniform(-0.2, 0.2, 7), rng.uniform(-1, 1, 7)])
    limit = np.asarray(FR3.velocity)
    approach = plan(q0, target, velocity_limit=limit, velocity_fraction=0.2, min_duration=1.0)
    q, qdot = approach.at(0.0)
    np.testing.assert_allclose(q, q0, atol=1e-12)
    np.testing.assert_allclose(qdot, 0.0, atol=1e-12)
    q, qdot = approach.at(approach.duration)
    np.testing.assert_allclose(q, target[:7], atol=1e-9)
    np.testing.assert_allclose(qdot, target[7:14], atol=1e-9)
    h = 1e-5   # acceleration at the end by a central difference of the velocity
    acceleration = (approach.at(approach.duration - h)[1] - approach.at(approach.duration - 2 * h)[1]) / h
    np.testing.assert_allclose(acceleration, target[14:], atol=1e-3 * (1 + np.abs(target[14:]).max()))
    times = np.linspace(0.0, approach.duration, 2001)
    speeds = np.array([np.abs(approach.at(t)[1]) for t in times])
    assert np.all(speeds <= 0.2 * limit + 1e-9)
    assert abs(approach.duration * 1000 - round(approach.duration * 1000)) < 1e-6     # whole milliseconds


def test_an_approach_to_a_task_that_starts_too_fast_is_refused():
    q0 = np.zeros(7)
    target = np.concatenate([q0, np.full(7, 1.0), np.zeros(7)])
    with pytest.raises(ValueError, match="starts with joint 1 at 1.000 rad/s"):
        plan(q0, target, velocity_limit=np.asarray(FR3.velocity), velocity_fraction=0.2, min_duration=1.0)


# ---------------------------------------------------------------- checkpoints: kill, full disk

def _record(shape, iteration):
    return identity(law="rlc", gains={"beta_ff": 1.0}, partition="p", shape=shape, n_samples=shape[0],
                    sample_period=1e-3, task="t", iteration=iteration)


def test_checkpoints_are_written_by_the_child_and_read_back_exactly(tmp_path):
    checkpointer = Checkpointer(tmp_path / "memory.npz", (50, 7))
    try:
        for iteration in (1, 2, 3):
            checkpointer.buffer[...] = iteration * np.arange(350.0).reshape(50, 7)
            checkpointer.request(_record((50, 7), iteration))
    finally:
        checkpointer.close()
        checkpointer.release()
    memory, record = read_memory(tmp_path / "memory.npz")
    assert record["iteration"] == 3 and checkpointer.written[-1] == 3
    np.testing.assert_array_equal(memory, 3 * np.arange(350.0).reshape(50, 7))


def test_a_dead_checkpoint_process_is_reported_once_and_never_stops_the_loop(tmp_path):
    checkpointer = Checkpointer(tmp_path / "memory.npz", (50, 7))
    try:
        checkpointer.request(_record((50, 7), 1))
        deadline = time.monotonic() + 30
        while not checkpointer.written and time.monotonic() < deadline:
            checkpointer.poll()
            time.sleep(0.01)
        checkpointer._process.kill()           # as when the child dies (a script without a main guard, the OOM killer)
        checkpointer._process.join(10)
        for iteration in (2, 3, 4):            # the loop goes on asking: nothing raises
            checkpointer.request(_record((50, 7), iteration))
            checkpointer.poll()
        checkpointer.close()
        checkpointer.close()                   # twice, as the session's error paths may
    finally:
        checkpointer.release()
    assert checkpointer.written == [1]
    assert len(checkpointer.failures) == 1 and "the checkpoint process ended (exit code -9)" in checkpointer.failures[0]
    assert read_memory(tmp_path / "memory.npz")[1]["iteration"] == 1


def test_a_normal_close_reports_no_failure(tmp_path):
    checkpointer = Checkpointer(tmp_path / "memory.npz", (50, 7))
    checkpointer.close()
    checkpointer.close()
    checkpointer.release()
    assert checkpointer.failures == [] and checkpointer.written == []


@pytest.fixture
def small_disk(tmp_path):
    """A 160 KiB tmpfs: a full disk on demand (mounted and unmounted here; needs root, as CI has)."""
    mount = tmp_path / "disk"
    mount.mkdir()
    subprocess.run(["mount", "-t", "tmpfs", "-o", "size=160k", "tmpfs", str(mount)], check=True, timeout=30)
    try:
        yield mount
    finally:
        subprocess.run(["umount", "-l", str(mount)], check=True, timeout=30)


def test_a_full_disk_fails_the_checkpoint_loudly_and_keeps_the_last_one(small_disk):
    path = small_disk / "memory.npz"
    checkpointer = Checkpointer(path, (100, 50))                      # 40 kB per checkpoint
    try:
        checkpointer.buffer[...] = 1.0
        checkpointer.request(_record((100, 50), 1))
        checkpointer.close()
        assert checkpointer.written == [1] and not checkpointer.failures
    finally:
        checkpointer.release()
    filler = small_disk / "filler"
    descriptor = os.open(filler, os.O_WRONLY | os.O_CREAT)   # fill what is left
    try:
        while True:
            os.write(descriptor, b"\0" * 4096)
    except OSError:
        pass
    finally:
        os.close(descriptor)
    checkpointer = Checkpointer(path, (100, 50))
    try:
        checkpointer.buffer[...] = 2.0
        checkpointer.request(_record((100, 50), 2))
        checkpointer.close()
    finally:
        checkpointer.release()
    assert checkpointer.written == [] and len(checkpointer.failures) == 1
    assert "after period 2 failed" in checkpointer.failures[0] and "No space left" in checkpointer.failures[0]
    memory, record = read_memory(path)
    assert record["iteration"] == 1 and np.all(memory == 1.0)
    assert sorted(p.name for p in small_disk.iterdir()) == ["filler", "memory.npz"]   # no temporary left


WRITER = """
import sys, numpy as np
from rlc.control.memory_file import identity, write_memory
path = sys.argv[1]
memory = np.zeros((2000, 326))
i = 0
print("writing", flush=True)
while True:
    i += 1
    memory[...] = i
    write_memory(path, memory, identity(law="rlc", gains={}, partition="p", shape=memory.shape, n_samples=2000,
                                        sample_period=1e-3, task="t", iteration=i))
"""


def test_a_memory_file_survives_a_kill_at_any_moment(tmp_path):
    """SIGKILL a process that rewrites a 5 MB memory file in a loop, at 8 moments: the file always reads back as a
    complete memory of one iteration (old or new), never a torn one."""
    path = tmp_path / "memory.npz"
    rng = np.random.default_rng(7)
    for attempt in range(8):
        process = subprocess.Popen([sys.executable, "-c", WRITER, str(path)], stdout=subprocess.PIPE, text=True)
        try:
            assert process.stdout.readline().strip() == "writing"
            deadline = 0.3 + rng.uniform(0.0, 0.4)
            try:
                process.wait(deadline)
            except subprocess.TimeoutExpired:
                os.kill(process.pid, signal.SIGKILL)
            process.wait(10)
        finally:
            if process.poll() is None:
                process.kill()
        if path.exists():
            memory, record = read_memory(path)
            assert np.all(memory == record["iteration"])


# ---------------------------------------------------------------- memories between simulation and the online loop

CONFIG = """
name = "transfer"
[trajectory]
kind = "sine_cubed"
periodic_extension = true
[run]
mode = "repetitive"
iterations = 3
"""


def test_learning_starts_in_simulation_continues_online_and_comes_back(tmp_path, paper_plant):
    config = tmp_path / "c.toml"
    config.write_text(CONFIG)
    runner = CliRunner()
    run = tmp_path / "run"
    assert runner.invoke(app, ["run", str(config), "--out", str(run), "--quiet"]).exit_code == 0
    result = runner.invoke(app, ["memory", "export", str(run / "main"), "--to", str(tmp_path / "sim.npz")])
    assert result.exit_code == 0, result.output
    memory, record = read_memory(tmp_path / "sim.npz")
    saved = read_case(run / "main" / "trials.h5")
    np.testing.assert_array_equal(memory, saved["memory_final"])
    assert record["iteration"] == 3

    # the robot: an online controller of the same case continues for 2 periods from where simulation stopped
    experiment = load(config)
    setup = build_case("main", experiment.cases["main"], seed=0)
    online = online_controller(setup)
    online.load(tmp_path / "sim.npz")
    x, ts = saved["final_state"].copy(), 1e-3
    for _ in range(2):
        online.begin_period()
        for k in range(online.n_samples):
            t = online.iteration * 1.0 + k * ts
            u = online.step(t, x)
            x = paper_plant.advance(t, x, u, sample_period=ts, substeps=2)
        online.close_period(x)
    online.save(tmp_path / "robot.npz")
    result = runner.invoke(app, ["memory", "import", str(tmp_path / "robot.npz"), "--to", str(run / "main")])
    assert result.exit_code == 0, result.output

    whole = tmp_path / "whole"
    assert runner.invoke(app, ["run", str(config), "--out", str(whole), "--quiet", "--set",
                               "run.iterations=5"]).exit_code == 0
    imported = read_case(run / "main" / "trials.h5")
    assert imported["attrs"]["next_iteration"] == 5
    np.testing.assert_allclose(imported["memory_final"], read_case(whole / "main" / "trials.h5")["memory_final"],
                               rtol=1e-12, atol=1e-12)   # 3 simulated + 2 online periods = 5 simulated


def test_a_memory_of_another_task_is_not_imported(tmp_path):
    config = tmp_path / "c.toml"
    config.write_text(CONFIG)
    runner = CliRunner()
    assert runner.invoke(app, ["run", str(config), "--out", str(tmp_path / "a"), "--quiet"]).exit_code == 0
    assert runner.invoke(app, ["run", str(config), "--out", str(tmp_path / "b"), "--quiet",
                               "--set", "trajectory.amplitude_deg=[5.0, 5.0]"]).exit_code == 0
    assert runner.invoke(app, ["memory", "export", str(tmp_path / "a" / "main"), "--to",
                               str(tmp_path / "a.npz")]).exit_code == 0
    before = (tmp_path / "b" / "main" / "trials.h5").read_bytes()
    result = runner.invoke(app, ["memory", "import", str(tmp_path / "a.npz"), "--to", str(tmp_path / "b" / "main")])
    assert result.exit_code == 2 and "task" in result.output
    assert (tmp_path / "b" / "main" / "trials.h5").read_bytes() == before
    result = runner.invoke(app, ["memory", "export", str(tmp_path / "nowhere" / "main"), "--to", "x.npz"])
    assert result.exit_code == 2 and "config.toml" in result.output


def test_write_memory_refuses_a_memory_that_does_not_match_its_identity(tmp_path):
    with pytest.raises(ValueError, match="does not match"):
        write_memory(tmp_path / "m.npz", np.zeros((3, 2)), _record((2, 2), 0))
    assert json.loads(json.dumps(_record((2, 2), 0)))["shape"] == [2, 2]
