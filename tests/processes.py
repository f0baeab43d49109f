"""Process helpers for the tests that check what a stopped or killed run leaves behind."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path


def alive(pid: int) -> bool:
    """Whether ``pid`` runs (a zombie, dead but not yet reaped, counts as gone)."""
    try:
        with open(f"/proc/{pid}/stat") as stat:
            return stat.read().rsplit(")", 1)[1].split()[0] != "Z"
    except FileNotFoundError:
        return False
    except OSError:
        os.kill(pid, 0)
        return True


def survivors_of_a_kill(script: str, pid_file: Path, *, starting: str, start_timeout: float = 120.0,
                        death_timeout: float = 10.0) -> list[int]:
    """Run ``script`` (``python -c``), wait until it has written into ``pid_file`` the PIDs of the processes it
    started (``starting`` says what they are, for the failure message), SIGKILL it, and return those of them still
    alive ``death_timeout`` seconds later."""
    process = subprocess.Popen([sys.executable, "-c", script])
    try:
        deadline = time.monotonic() + start_timeout
        while not pid_file.exists() or not pid_file.read_text():
            assert time.monotonic() < deadline and process.poll() is None, f"{starting} never started"
            time.sleep(0.05)
        pids = [int(pid) for pid in pid_file.read_text().split()]
    finally:
        process.kill()
        process.wait(timeout=30)
    deadline = time.monotonic() + death_timeout
    while any(alive(pid) for pid in pids) and time.monotonic() < deadline:
        time.sleep(0.05)
    return [pid for pid in pids if alive(pid)]
