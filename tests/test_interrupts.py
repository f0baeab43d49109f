"""Ctrl-C at random moments (and a second one soon after) leaves a consistent record that resumes exactly.

Each trial starts the real ``rlc run`` of a three-case experiment, sends SIGINT after a random delay (seeded,
within the time an uninterrupted run took),
sometimes a second SIGINT shortly after, and checks: exit 0 or 130 with no traceback; every case folder whole
(``metrics.csv`` and ``trials.h5`` agree); no temporary folder or file left; then ``--resume`` (if the run was
cut) finishes it, and every case's metrics equal those of an uninterrupted run.
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from rlc.experiments.storage import read_case, read_metrics

RLC = str(Path(sys.executable).with_name("rlc"))
CONFIG = """
name = "three"
[run]
iterations = 150
[cases.one]
run.mode = "reset"
[cases.two]
run.mode = "align"
[cases.three]
trajectory.periodic_extension = true
run.mode = "repetitive"
"""
TRIALS = 6


def _check_record(out: Path) -> None:
    assert not [p for p in out.rglob("*") if ".partial-" in p.name or p.name.endswith(".tmp")]
    assert not list(out.parent.glob(f".{out.name}.staging-*"))
    for case in ("one", "two", "three"):
        if (out / case).exists():
            saved = read_case(out / case / "trials.h5")
            completed = saved["attrs"]["completed"]
            assert len(read_metrics(out / case / "metrics.csv").get("iteration", [])) == completed
            np.testing.assert_array_equal(saved["metrics"]["iteration"], np.arange(completed))


@pytest.mark.slow
def test_sigint_at_random_moments_leaves_a_resumable_record(tmp_path):
    config = tmp_path / "three.toml"
    config.write_text(CONFIG)
    reference = tmp_path / "reference"
    started = time.perf_counter()
    done = subprocess.run([RLC, "run", str(config), "--out", str(reference), "--quiet"], capture_output=True, text=True)
    duration = time.perf_counter() - started  # the random moments span a whole run, however fast this machine is
    assert done.returncode == 0, done.stderr
    rng = np.random.default_rng(14)
    outcomes = []
    for trial in range(TRIALS):
        out = tmp_path / f"out{trial}"
        process = subprocess.Popen([RLC, "run", str(config), "--out", str(out), "--quiet"], stderr=subprocess.PIPE,
                                   stdout=subprocess.DEVNULL, text=True)
        time.sleep(rng.uniform(0.15, duration))
        process.send_signal(signal.SIGINT)
        if rng.uniform() < 0.5:
            time.sleep(rng.uniform(0.0, 0.3))
            if process.poll() is None:
                process.send_signal(signal.SIGINT)
        _, stderr = process.communicate(timeout=120)
        outcomes.append(process.returncode)
        assert process.returncode in (0, 130), stderr
        assert "Traceback" not in stderr, stderr
        if process.returncode == 130:
            assert "interrupted" in stderr
        if not out.exists():
            continue  # stopped before the run took its folder
        _check_record(out)
        summary = json.loads((out / "summary.json").read_text()) if (out / "summary.json").exists() else None
        if summary is None or summary["status"] == "interrupted":
            done = subprocess.run([RLC, "run", str(config), "--resume", str(out), "--quiet", "--figures", "none"],
                                  capture_output=True, text=True, timeout=120)
            assert done.returncode == 0, done.stderr
            _check_record(out)
        for case in ("one", "two", "three"):
            resumed = read_metrics(out / case / "metrics.csv")
            expected = read_metrics(reference / case / "metrics.csv")
            np.testing.assert_array_equal(resumed["iteration"], expected["iteration"])
            np.testing.assert_allclose(resumed["max_abs_e"], expected["max_abs_e"], rtol=1e-12)
    assert 130 in outcomes  # at least one trial really was cut
