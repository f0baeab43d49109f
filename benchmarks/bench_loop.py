"""Speed of the compiled loop against the Python reference loop, in one invocation.

Writes ``benchmarks/results.json`` with ``compiled_samples_per_s`` (the compiled period loop alone, the
paper's plant and law, default sub-steps), ``simulate_samples_per_s`` (the same through ``simulate``, with its
per-iteration bookkeeping), ``reference_samples_per_s``, their ratio ``speedup``, ``paper_three_modes_s``
(the paper's three 50-iteration runs, compiled), ``jit_compile_s`` (a fresh process with an empty Numba
cache) and ``cached_start_s`` (a fresh process with the cache warm: import plus the first one-trial run).
"""

from __future__ import annotations

import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from rlc import RLCGains, SimulationOptions, SineCubedTrajectory, TwoLinkArm, TwoLinkPartition, simulate
from rlc.atomic import write_text
from rlc.sim.loop import period_loop

HERE = Path(__file__).resolve().parent

FRESH_PROCESS = """
import time
start = time.perf_counter()
from rlc import RLCGains, SineCubedTrajectory, TwoLinkArm, TwoLinkPartition, simulate
imported = time.perf_counter()
args = (TwoLinkArm(), TwoLinkPartition.paper(), SineCubedTrajectory.paper())
simulate(*args, controller=RLCGains(), mode="reset", iterations=1)
first = time.perf_counter()
simulate(*args, controller=RLCGains(), mode="reset", iterations=1)
second = time.perf_counter()
print(imported - start, first - imported, second - first, first - start)
"""


def fresh_process(cache_dir: str) -> list[float]:
    """Run FRESH_PROCESS with NUMBA_CACHE_DIR=cache_dir; returns [import, first run, second run, start-to-first]."""
    env = dict(os.environ, NUMBA_CACHE_DIR=cache_dir)
    out = subprocess.run([sys.executable, "-c", FRESH_PROCESS], env=env, check=True, capture_output=True, text=True)
    return [float(v) for v in out.stdout.split()]


def best_of(repeats: int, function) -> float:
    """Smallest wall time of ``repeats`` calls, s."""
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        function()
        times.append(time.perf_counter() - start)
    return min(times)


def main() -> None:
    plant, partition, trajectory = TwoLinkArm(), TwoLinkPartition.paper(), SineCubedTrajectory.paper()
    periodic = SineCubedTrajectory.paper(periodic_extension=True)
    options = SimulationOptions()
    gains = RLCGains.paper()

    with tempfile.TemporaryDirectory() as cache:
        cold = fresh_process(cache)
        warm = fresh_process(cache)
    jit_compile_s = cold[1] - cold[2]

    # compiled loop alone: periods of the paper run back to back, memory learning as in reset mode
    n = options.samples_per_period(trajectory.duration)
    times = np.arange(n + 1) * options.sample_period
    reference = np.ascontiguousarray(np.concatenate(list(trajectory.derivatives(times, 2)), axis=-1))
    law = RLCGains()
    loop = period_loop(plant, partition, law)
    args = [plant.kernel_params(), partition.kernel_params(), partition.surface.full_coefficients()]
    x_log, u_log, s_log = np.zeros((n + 1, 4)), np.zeros((n, 2)), np.zeros((n + 1, 2))
    no_limit = np.full(2, np.inf)
    periods = 200

    def kernel_run():
        memory = np.zeros((n, partition.n_learned))
        for _ in range(periods):
            loop(reference[0, :4].copy(), 0.0, options.sample_period, options.substeps, n, partition.n_learned,
                 *args, reference, memory, law.kernel_params(), no_limit, False, options.state_limit,
                 options.input_limit, x_log, u_log, s_log)

    kernel_run()
    compiled_samples_per_s = periods * n / best_of(3, kernel_run)

    def simulate_run():
        simulate(plant, partition, trajectory, controller=RLCGains(), mode="reset", iterations=periods, keep_every=0)

    simulate_samples_per_s = periods * n / best_of(3, simulate_run)

    def reference_run():
        simulate(plant, partition, trajectory, controller=RLCGains(), mode="reset", iterations=1, engine="reference")

    reference_samples_per_s = n / best_of(2, reference_run)

    def paper_three_modes():
        for mode, traj in (("reset", trajectory), ("align", trajectory), ("repetitive", periodic)):
            simulate(plant, partition, traj, controller=gains, mode=mode, iterations=50)

    paper_three_modes_s = best_of(3, paper_three_modes)

    results = {
        "compiled_samples_per_s": compiled_samples_per_s,
        "simulate_samples_per_s": simulate_samples_per_s,
        "reference_samples_per_s": reference_samples_per_s,
        "speedup": compiled_samples_per_s / reference_samples_per_s,
        "paper_three_modes_s": paper_three_modes_s,
        "jit_compile_s": jit_compile_s,
        "cached_start_s": warm[3],
        "cached_import_s": warm[0],
        "substeps": options.substeps,
        "sample_period_s": options.sample_period,
        "machine": {"python": platform.python_version(), "processor": platform.machine(), "cpus": os.cpu_count()},
        "date": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
    }
    write_text(HERE / "results.json", json.dumps(results, indent=2) + "\n")
    for key, value in results.items():
        print(f"{key:26s} {value}")


if __name__ == "__main__":
    main()
