"""Start and stop the simulated Franka arm (franka-sim in its own environment, ``make franka-sim`` builds it) for
the tests: bound to 127.0.0.1:1337, bounded in time, real-time scheduling on CPU 0 where the system allows it;
stopped with SIGINT (then SIGKILL), killing only the process group it started."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SIM_PYTHON = ROOT / ".venv-franka-sim" / "bin" / "python"
MODEL = ROOT / ".venv-franka-sim" / "model" / "fr3_arm.xml"
SERVE = ROOT / "tools" / "franka_sim" / "serve.py"


def realtime_prefix() -> list[str]:
    """``chrt -f 50 taskset -c 0`` if this system lets us use it (2 or more CPUs), else nothing."""
    if os.cpu_count() is None or os.cpu_count() < 2 or shutil.which("chrt") is None or shutil.which("taskset") is None:
        return []
    probe = subprocess.run(["chrt", "-f", "50", "true"], capture_output=True, timeout=10)
    return ["chrt", "-f", "50", "taskset", "-c", "0"] if probe.returncode == 0 else []


class SimulatedArm:
    """The simulated FR3 as a child process; ``log`` is its output file."""

    def __init__(self, log: Path, *, max_seconds: float = 900.0) -> None:
        if not SIM_PYTHON.exists() or not MODEL.exists():
            raise RuntimeError(f"the simulated arm's environment is missing ({SIM_PYTHON}): run `make test` (or "
                               "`make .venv-franka-sim/.installed`), which builds it")
        self.log = log
        self.prefix = realtime_prefix()
        self._stream = open(log, "wb")
        command = [*self.prefix, str(SIM_PYTHON), str(SERVE), "--model", str(MODEL), "--host", "127.0.0.1",
                   "--max-seconds", str(max_seconds)]
        self.process = subprocess.Popen(command, stdout=self._stream, stderr=subprocess.STDOUT,
                                        start_new_session=True, cwd=ROOT)

    def wait_ready(self, timeout: float = 60.0) -> float:
        """Seconds until the arm answers a real Connect (and serves its URDF)."""
        from rlc.robots.franka.protocol import RobotProtocolError, fetch_urdf

        started = time.monotonic()
        while True:
            if self.process.poll() is not None:
                raise RuntimeError(f"the simulated arm exited with {self.process.returncode}:\n"
                                   f"{self.log.read_text(errors='replace')[-3000:]}")
            try:
                fetch_urdf("127.0.0.1", timeout=1.0)
                return time.monotonic() - started
            except RobotProtocolError:
                if time.monotonic() - started > timeout:
                    raise
                time.sleep(0.1)

    def stop(self) -> int:
        """SIGINT to its process group, SIGKILL after 20 s; returns the exit status."""
        if self.process.poll() is None:
            os.killpg(self.process.pid, signal.SIGINT)
            try:
                self.process.wait(20.0)
            except subprocess.TimeoutExpired:
                os.killpg(self.process.pid, signal.SIGKILL)
                self.process.wait(10.0)
        self._stream.close()
        return self.process.returncode


def client_cpu() -> int:
    """The CPU the control loop is pinned to in the tests (the arm has CPU 0 where it runs real-time)."""
    return 1 if (os.cpu_count() or 1) >= 2 else -1

