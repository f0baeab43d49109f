"""Throughput of ``rlc sweep`` on local Dask clusters of one and two workers, and ``rlc compare`` on the engine.

Merges into ``benchmarks/results.json`` (the other keys are kept):

* ``sweep_points_per_s_1_worker``, ``sweep_points_per_s_2_workers`` — points delivered per second from the first
  submission to the last delivery (cluster start-up and warm-up excluded; recorded as ``sweep_start_s``), on
  :data:`POINTS` Monte Carlo points of the two-link arm (100 iterations each, about 0.1 s); best of
  :data:`REPEATS`;
* ``sweep_points_per_s_ratio`` — their ratio (target ≥ 1.7 on 2 cores);
* ``compare_serial_s``, ``compare_parallel_s`` — the shipped comparison's cases run on the engine in this process
  and on a local cluster of two workers (its start-up included: what ``rlc compare`` costs), and their ratio
  ``compare_parallel_speedup``;
* ``bench_foreign_load_cores`` — the mean CPU other processes used during a run (cores, the largest over the
  runs): two cores shared with another job cannot show two cores' speed-up, so each run waits (up to 10 min)
  for the machine to be quiet, and a value above ~0.2 marks the ratios as measured under load.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
import threading
import time
import tomllib
from pathlib import Path

import psutil

from rlc.atomic import write_text
from rlc.experiments.casework import run_cases_on_engine
from rlc.experiments.compare import load_comparison
from rlc.experiments.engine import EngineOptions
from rlc.experiments.pointtable import read_table
from rlc.experiments.sweep import run_sweep
from rlc.experiments.sweepconfig import resolve_sweep

HERE = Path(__file__).resolve().parent
POINTS = 48
REPEATS = 3
STUDY = f"""
name = "bench"
[run]
iterations = 100
keep_every = 0
[sweep]
samples = {POINTS}
random."plant.true_scale.m2" = {{ distribution = "uniform", low = 0.5, high = 1.5 }}
"""


class ForeignLoad:
    """The mean CPU, in cores, that processes other than this one and its children used while the block ran
    (the machine's busy time from ``/proc/stat``, the hypervisor's steal excluded, less this process tree's,
    sampled by a thread so that workers which end before the block does are counted)."""

    def __init__(self, interval_s: float = 0.2) -> None:
        self.interval_s = interval_s
        self.cores = 0.0
        self._seen: dict[int, float] = {}
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._sample, daemon=True)

    @staticmethod
    def _machine_busy_s() -> float:
        user, nice, system, idle, iowait, irq, softirq = (float(v) for v in
                                                          Path("/proc/stat").read_text().split()[1:8])
        return (user + nice + system + irq + softirq) / os.sysconf("SC_CLK_TCK")

    def _ours_s(self) -> float:
        me = psutil.Process()
        for process in [me, *me.children(recursive=True)]:
            try:
                times = process.cpu_times()
                self._seen[process.pid] = times.user + times.system
            except psutil.Error:
                pass
        return sum(self._seen.values())

    def _sample(self) -> None:
        while not self._stop.wait(self.interval_s):
            self._ours_s()

    def __enter__(self) -> "ForeignLoad":
        self._busy, self._ours, self._at = self._machine_busy_s(), self._ours_s(), time.monotonic()
        self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self._stop.set()
        self._thread.join()
        busy, ours, elapsed = self._machine_busy_s(), self._ours_s(), time.monotonic() - self._at
        self.cores = max(0.0, (busy - self._busy) - (ours - self._ours)) / elapsed


def wait_for_quiet(*, limit_cores: float = 0.2, patience_s: float = 600.0) -> float:
    """Wait (up to ``patience_s``) until other processes use less than ``limit_cores`` over 2 s; their load then."""
    deadline = time.monotonic() + patience_s
    while True:
        with ForeignLoad() as load:
            time.sleep(2.0)
        if load.cores < limit_cores or time.monotonic() > deadline:
            return load.cores
        time.sleep(5.0)


def sweep_rate(workers: int, folder: Path) -> tuple[float, float]:
    """(points per second, start-up s) of the study on ``workers`` local workers."""
    shutil.rmtree(folder, ignore_errors=True)
    outcome = run_sweep(resolve_sweep(tomllib.loads(STUDY)), folder, options=EngineOptions(workers=workers))
    assert len(read_table(folder)) == POINTS and outcome.counts["ok"] == POINTS
    return POINTS / outcome.stats.run_s, outcome.stats.start_s


def compare_time(workers: int, folder: Path) -> float:
    """Wall time of the shipped comparison's cases (start-up included) on ``workers`` (0: this process)."""
    shutil.rmtree(folder, ignore_errors=True)
    comparison = load_comparison()
    started = time.perf_counter()
    outcome = run_cases_on_engine(comparison.config, folder, options=EngineOptions(workers=workers))
    elapsed = time.perf_counter() - started
    assert len(outcome.statuses) == len(comparison.config.cases)
    return elapsed


def main() -> None:
    rates: dict[int, float] = {1: 0.0, 2: 0.0}
    starts: list[float] = []
    compare: dict[int, float] = {0: float("inf"), 2: float("inf")}
    loads: list[float] = []
    with tempfile.TemporaryDirectory() as scratch:
        root = Path(scratch)
        sweep_rate(2, root / "warm")  # compiled caches on disk, the page cache warm
        for _ in range(REPEATS):
            for workers in (1, 2):
                wait_for_quiet()
                with ForeignLoad() as load:
                    rate, start = sweep_rate(workers, root / f"sweep{workers}")
                loads.append(load.cores)
                rates[workers] = max(rates[workers], rate)
                starts.append(start)
        for _ in range(2):
            for workers in (0, 2):
                wait_for_quiet()
                with ForeignLoad() as load:
                    compare[workers] = min(compare[workers], compare_time(workers, root / f"compare{workers}"))
                loads.append(load.cores)
    results = {
        "sweep_points_per_s_1_worker": rates[1],
        "sweep_points_per_s_2_workers": rates[2],
        "sweep_points_per_s_ratio": rates[2] / rates[1],
        "sweep_start_s": min(starts),
        "compare_serial_s": compare[0],
        "compare_parallel_s": compare[2],
        "compare_parallel_speedup": compare[0] / compare[2],
        "bench_foreign_load_cores": max(loads),
    }
    path = HERE / "results.json"
    previous = json.loads(path.read_text()) if path.exists() else {}
    write_text(path, json.dumps({**previous, **results}, indent=2) + "\n")
    for key, value in results.items():
        print(f"{key:30s} {value:.3f}")
    if max(loads) > 0.2:
        print(f"warning: other processes used up to {max(loads):.2f} cores meanwhile: the ratios are low bounds")


if __name__ == "__main__":
    main()
