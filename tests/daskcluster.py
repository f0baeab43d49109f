"""A real Dask cluster for tests: ``dask scheduler`` and ``dask worker`` processes on 127.0.0.1, free ports.

The scheduler binds port 0 and writes its address to a scheduler file; each process runs in its own session, so
that stopping it (SIGTERM to its group, then SIGKILL) stops the nanny and its worker child too. Every process
has a safety net (``--idle-timeout`` of the scheduler, ``--death-timeout`` of the workers) in case a test run is
killed before its teardown.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

DASK = str(Path(sys.executable).with_name("dask"))
ENVIRONMENT = {"DASK_DISTRIBUTED__SCHEDULER__WORKER_SATURATION": "1.0", "DASK_LOGGING__DISTRIBUTED": "warning"}
SCHEDULER_WITHOUT_RLC = """
import sys
sys.modules["rlc"] = None  # as where rlc is not installed
from distributed.cli.dask_scheduler import main
sys.argv = ["dask-scheduler", *sys.argv[1:]]
main()
"""
FAKE_VERSION_WORKER = """
import sys
import rlc
rlc.__version__ = sys.argv[1]
from distributed.cli.dask_worker import main
sys.argv = ["dask-worker", *sys.argv[2:]]
main()
"""


class Cluster:
    """The processes of a test cluster; :meth:`stop` ends every one of them."""

    def __init__(self, folder: Path) -> None:
        self.folder = folder
        self.file = folder / "scheduler.json"
        self.processes: dict[str, subprocess.Popen] = {}
        self.address = ""

    def _start(self, name: str, command: list[str]) -> subprocess.Popen:
        log = open(self.folder / f"{name}.log", "w")
        process = subprocess.Popen(command, stdout=log, stderr=subprocess.STDOUT, start_new_session=True,
                                   env={**os.environ, **ENVIRONMENT}, cwd=self.folder)
        log.close()
        self.processes[name] = process
        return process

    def start_scheduler(self, *, timeout_s: float = 30.0, without_rlc: bool = False) -> str:
        """Start the scheduler (``without_rlc``: in a process that cannot import rlc); its address."""
        command = [sys.executable, "-c", SCHEDULER_WITHOUT_RLC] if without_rlc else [DASK, "scheduler"]
        self._start("scheduler", [*command, "--host", "127.0.0.1", "--port", "0", "--scheduler-file", str(self.file),
                                  "--dashboard-address", "127.0.0.1:0", "--idle-timeout", "600"])
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if self.file.exists():
                try:
                    self.address = json.loads(self.file.read_text())["address"]
                    return self.address
                except (json.JSONDecodeError, KeyError):
                    pass
            time.sleep(0.1)
        raise RuntimeError(f"no scheduler file after {timeout_s} s: {(self.folder / 'scheduler.log').read_text()}")

    def worker_command(self, name: str, *, nanny: bool) -> list[str]:
        return ["--scheduler-file", str(self.file), "--host", "127.0.0.1", "--nthreads", "1", "--nworkers", "1",
                "--nanny" if nanny else "--no-nanny", "--death-timeout", "30", "--dashboard-address", "127.0.0.1:0",
                "--name", name, "--local-directory", str(self.folder / name)]

    def start_worker(self, name: str, *, nanny: bool = True) -> subprocess.Popen:
        return self._start(name, [DASK, "worker", *self.worker_command(name, nanny=nanny)])

    def start_worker_with_version(self, name: str, version: str) -> subprocess.Popen:
        """A worker (no nanny) whose rlc claims another version."""
        return self._start(name, [sys.executable, "-c", FAKE_VERSION_WORKER, version,
                                  *self.worker_command(name, nanny=False)])

    def signal(self, name: str, number: int) -> None:
        """Send a signal to a process's group (SIGSTOP / SIGCONT: a worker paused and resumed, nanny and all)."""
        try:
            os.killpg(self.processes[name].pid, number)
        except ProcessLookupError:
            pass

    def kill(self, name: str) -> None:
        """SIGKILL a process and its group at once (a machine that dies)."""
        process = self.processes[name]
        try:
            os.killpg(process.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        process.wait(timeout=10)

    def stop(self) -> None:
        """SIGTERM every process group this cluster started, then SIGKILL what is left after 10 s."""
        for process in self.processes.values():
            if process.poll() is None:
                try:
                    os.killpg(process.pid, signal.SIGTERM)
                except ProcessLookupError:
                    pass
        deadline = time.monotonic() + 10.0
        for process in self.processes.values():
            try:
                process.wait(timeout=max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                try:
                    os.killpg(process.pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
                process.wait(timeout=10)


def die_or_square(value: int) -> int:
    """A task for the engine: the square of ``value``, or, for a negative one, the death of its worker process."""
    if value < 0:
        os._exit(1)
    return value * value
