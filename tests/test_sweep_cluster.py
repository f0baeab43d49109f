"""Sweeps on a real cluster: `dask scheduler` and `dask worker` processes on 127.0.0.1, and a local cluster.

The table of a sweep through ``--scheduler`` equals the same sweep run in this process (deterministic points:
identical metrics); a worker killed mid-point loses no point and counts none twice; ``--resume`` runs only the
points not in the table; a worker with another rlc version is refused with its version named; Ctrl-C on a
local cluster keeps the finished points and leaves no worker process behind.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
import tomllib
from pathlib import Path

import psutil
import pytest

from daskcluster import Cluster, die_or_square
from rlc.experiments.engine import ALLOWED_FAILURES, EngineError, EngineOptions, run_tasks
from rlc.experiments.pointtable import load_rows, read_table
from rlc.experiments.sweep import run_sweep
from rlc.experiments.sweepconfig import resolve_sweep

pytestmark = pytest.mark.slow
RLC = str(Path(sys.executable).with_name("rlc"))
DETERMINISTIC = """
name = "cluster"
seed = 4
[run]
iterations = 4
keep_every = 0
[disturbance]
initial_state_error_bound = [0.01, 0.01, 0.0, 0.0]
torque_amplitude = [2.0, 2.0]
[sweep]
grid."controller.beta_ff" = [2.0, 10.0, 400.0]
grid."run.sample_period_s" = [0.001, 0.002]
"""
SLOW_POINTS = """
name = "slow"
[run]
iterations = {iterations}
keep_every = 0
[sweep]
samples = {samples}
random."plant.true_scale.m2" = {{ distribution = "uniform", low = 0.5, high = 1.5 }}
"""
COMPARED = ("point", "controller.beta_ff", "run.sample_period_s", "status", "iterations", "final_error",
            "best_error", "best_iteration", "first_below_epsilon", "max_u_first", "max_u_last", "chattering",
            "diverged_iteration", "message")


def _interrupt(number, frame):
    raise KeyboardInterrupt  # a SIGTERM to pytest still runs the fixture's teardown


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    previous = signal.signal(signal.SIGTERM, _interrupt)
    processes = Cluster(tmp_path_factory.mktemp("cluster"))
    try:
        processes.start_scheduler()
        for name in ("w1", "w2"):
            processes.start_worker(name)
        from distributed import Client

        with Client(processes.address, timeout=30) as client:
            client.wait_for_workers(2, timeout=60)
        yield processes
    finally:
        processes.stop()
        signal.signal(signal.SIGTERM, previous)


@pytest.fixture
def observer(cluster):
    from distributed import Client

    with Client(cluster.address, timeout=30) as client:
        yield client


def sweep_command(config: Path, out: Path, *extra: str, **kwargs) -> subprocess.Popen:
    return subprocess.Popen([RLC, "sweep", str(config), "--out", str(out), "--quiet", *extra],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kwargs)


def finished(process: subprocess.Popen, timeout_s: float = 180.0) -> str:
    _, stderr = process.communicate(timeout=timeout_s)
    assert process.returncode == 0, stderr
    return " ".join(stderr.split())


def test_the_table_on_the_cluster_equals_the_serial_run(cluster, tmp_path):
    config = tmp_path / "deterministic.toml"
    config.write_text(DETERMINISTIC)
    finished(sweep_command(config, tmp_path / "cluster", "--scheduler", cluster.address))
    run_sweep(resolve_sweep(tomllib.loads(DETERMINISTIC)), tmp_path / "serial", options=EngineOptions(workers=0))
    on_cluster, serial = read_table(tmp_path / "cluster"), read_table(tmp_path / "serial")
    assert [{k: r[k] for k in COMPARED} for r in on_cluster] == [{k: r[k] for k in COMPARED} for r in serial]
    assert {r["status"] for r in serial} == {"ok", "diverged"}
    workers = {r["worker"] for r in on_cluster}
    assert len(workers) == 2 and all(w.startswith("tcp://127.0.0.1:") for w in workers)


def test_a_worker_killed_mid_point_loses_no_point_and_counts_none_twice(cluster, observer, tmp_path):
    victim = cluster.start_worker("victim", nanny=False)
    observer.wait_for_workers(3, timeout=60)
    address = next(a for a, w in observer.scheduler_info(n_workers=-1)["workers"].items() if w["name"] == "victim")
    config = tmp_path / "slow.toml"
    config.write_text(SLOW_POINTS.format(iterations=200, samples=12))
    sweep = sweep_command(config, tmp_path / "out", "--scheduler", cluster.address)
    deadline = time.monotonic() + 120
    running = ()
    while not running and time.monotonic() < deadline and sweep.poll() is None:
        running = observer.processing(workers=[address]).get(address, ())
        time.sleep(0.02)
    assert running, "the victim never ran a point"
    cluster.kill("victim")
    assert victim.returncode == -signal.SIGKILL
    finished(sweep)
    killed = running[0][1]  # the key: (task group, point, attempt)
    rows = read_table(tmp_path / "out")
    ids = [p.id for p in resolve_sweep(tomllib.loads(config.read_text())).points]
    assert sorted(r["point"] for r in rows) == sorted(ids)  # every point, once
    assert {r["status"] for r in rows} == {"ok"}
    assert next(r for r in rows if r["point"] == killed)["worker"] != address  # run again elsewhere
    journal = (tmp_path / "out" / "points.jsonl").read_text().splitlines()
    assert len(journal) == len(ids)  # delivered once each


def test_resume_runs_only_the_points_not_in_the_table(cluster, tmp_path):
    config = tmp_path / "grow.toml"
    config.write_text(SLOW_POINTS.format(iterations=5, samples=7))
    out = tmp_path / "out"
    finished(sweep_command(config, out, "--scheduler", cluster.address, "--set", "sweep.samples=4"))
    before = {r["point"]: r for r in read_table(out)}
    message = finished(sweep_command(config, out, "--scheduler", cluster.address, "--resume", str(out)))
    assert "3 point(s) run, 4 already in the table" in message
    after = {r["point"]: r for r in read_table(out)}
    assert len(after) == 7 and all(after[p] == row for p, row in before.items())


def test_a_worker_with_another_rlc_version_is_refused(cluster, observer, tmp_path):
    impostor = cluster.start_worker_with_version("impostor", "9.9.9")
    observer.wait_for_workers(3, timeout=60)
    address = next(a for a, w in observer.scheduler_info(n_workers=-1)["workers"].items() if w["name"] == "impostor")
    config = tmp_path / "points.toml"
    config.write_text(SLOW_POINTS.format(iterations=5, samples=6))
    message = finished(sweep_command(config, tmp_path / "out", "--scheduler", cluster.address))
    assert f"refused worker {address}: it runs rlc 9.9.9, this client rlc" in message
    rows = read_table(tmp_path / "out")
    assert len(rows) == 6 and address not in {r["worker"] for r in rows}
    impostor.wait(timeout=30)  # retired: its process ends


def test_a_worker_that_joins_later_with_another_version_is_refused_and_its_point_goes_elsewhere(cluster, tmp_path):
    config = tmp_path / "points.toml"
    config.write_text(SLOW_POINTS.format(iterations=100, samples=12))
    out = tmp_path / "out"
    sweep = sweep_command(config, out, "--scheduler", cluster.address)
    said: list[str] = []
    reader = threading.Thread(target=lambda: said.extend(iter(sweep.stderr.readline, "")), daemon=True)
    reader.start()
    deadline = time.monotonic() + 120
    while not (out / "points.jsonl").exists() and time.monotonic() < deadline:
        time.sleep(0.01)
    # The good workers pause, so a point still queued can only go to the worker that joins now (no race between
    # the sweep's end and the new worker's start-up); they resume once the sweep has refused it.
    for name in ("w1", "w2"):
        cluster.signal(name, signal.SIGSTOP)
    try:
        paused_at = len((out / "points.jsonl").read_text().splitlines())
        assert paused_at < 12, "every point finished before the workers paused: make the points longer"
        late = cluster.start_worker_with_version("late", "9.9.9")
        deadline = time.monotonic() + 120
        while not any("joined during the run" in line for line in said) and time.monotonic() < deadline:
            time.sleep(0.05)
    finally:
        for name in ("w1", "w2"):
            cluster.signal(name, signal.SIGCONT)
    assert sweep.wait(timeout=180) == 0
    reader.join(timeout=10)
    message = " ".join("".join(said).split())
    assert "(joined during the run): it runs rlc 9.9.9" in message
    rows = read_table(out)
    assert len(rows) == 12 and {r["status"] for r in rows} == {"ok"}
    assert len((out / "points.jsonl").read_text().splitlines()) == 12
    late.wait(timeout=30)  # retired: its process ends


@pytest.fixture
def lone_scheduler(tmp_path):
    """A scheduler with no worker (and one that cannot import rlc), stopped at the end."""
    started = []

    def start(*, without_rlc: bool = False) -> str:
        processes = Cluster(tmp_path / f"lone{len(started)}")
        processes.folder.mkdir()
        started.append(processes)
        return processes.start_scheduler(without_rlc=without_rlc)

    yield start
    for processes in started:
        processes.stop()


def test_a_scheduler_without_workers_or_without_rlc_stops_the_sweep_before_it_runs(lone_scheduler, tmp_path):
    study = resolve_sweep(tomllib.loads(DETERMINISTIC))
    address = lone_scheduler()
    with pytest.raises(EngineError, match=f"no worker joined the scheduler at {address} within 2 s"):
        run_sweep(study, tmp_path / "a", options=EngineOptions(scheduler=address, no_worker_timeout_s=2.0))
    config = tmp_path / "deterministic.toml"
    config.write_text(DETERMINISTIC)
    address = lone_scheduler(without_rlc=True)
    process = sweep_command(config, tmp_path / "b", "--scheduler", address)
    _, stderr = process.communicate(timeout=120)
    assert process.returncode == 2, stderr
    message = " ".join(stderr.split())
    assert f"the scheduler at {address} cannot run rlc's tasks" in message and "Traceback" not in stderr
    assert not (tmp_path / "b" / "points.jsonl").exists()


def test_a_point_whose_worker_dies_every_time_is_recorded_as_failed_and_the_others_finish():
    delivered, failed = {}, {}
    run_tasks(die_or_square, {"a": 3, "poison": -1, "b": 4}, options=EngineOptions(workers=2),
              on_result=delivered.__setitem__, on_failure=failed.__setitem__)
    assert delivered == {"a": 9, "b": 16}
    assert list(failed) == ["poison"] and f"died {ALLOWED_FAILURES + 1} times" in failed["poison"]


def _children(pid: int) -> list[psutil.Process]:
    return psutil.Process(pid).children(recursive=True)


def test_ctrl_c_on_a_local_cluster_keeps_the_finished_points_and_stops_every_worker(tmp_path):
    config = tmp_path / "slow.toml"
    config.write_text(SLOW_POINTS.format(iterations=100, samples=16))
    out = tmp_path / "out"
    sweep = sweep_command(config, out, "--workers", "2", start_new_session=True)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and sweep.poll() is None:
        if (out / "points.jsonl").exists() and len((out / "points.jsonl").read_text().splitlines()) >= 3:
            break
        time.sleep(0.05)
    workers = _children(sweep.pid)
    assert len([w for w in workers if "spawn_main" in " ".join(w.cmdline())]) == 2
    os.killpg(sweep.pid, signal.SIGINT)  # as a terminal's Ctrl-C: the whole process group
    _, stderr = sweep.communicate(timeout=60)
    assert sweep.returncode == 130, stderr
    assert "interrupted: the finished points are kept" in " ".join(stderr.split())
    assert "Traceback" not in stderr
    rows = read_table(out)
    assert 3 <= len(rows) < 16 and len(rows) == len(load_rows(out))
    assert len({r["point"] for r in rows}) == len(rows)
    psutil.wait_procs(workers, timeout=10)
    assert not [w for w in workers if w.is_running() and w.status() != psutil.STATUS_ZOMBIE]
    message = finished(sweep_command(config, out, "--workers", "2", "--resume", str(out)))
    assert f"{16 - len(rows)} point(s) run, {len(rows)} already in the table" in message
    assert len(read_table(out)) == 16
