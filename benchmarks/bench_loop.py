"""Speed of the compiled loop against the Python reference loop and a hand-written loop, in one invocation.

Writes ``benchmarks/results.json`` with ``compiled_samples_per_s`` (the compiled period loop alone, the
paper's plant and law, default sub-steps), ``simulate_samples_per_s`` (the same through ``simulate``, with its
per-iteration bookkeeping), ``reference_samples_per_s``, their ratio ``speedup``,
``simulate_one_iteration_over_loop`` (``simulate(iterations=1)`` against one call of the period loop: the
overhead around the loop; target ≤ 1.2), ``loop_over_handwritten`` (the generic compiled loop against the same
law in a minimal hand-written Numba loop, :mod:`handwritten`; target ≤ 1.2), ``paper_three_modes_s`` (the
paper's three 50-iteration runs, compiled), ``jit_compile_s`` (a fresh process with an empty Numba cache) and
``cached_start_s`` (a fresh process with the cache warm: import plus the first one-trial run).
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
from handwritten import handwritten_period

from rlc import Actuator, PerfectSensor, RLCGains, SimulationOptions, SineCubedTrajectory, TwoLinkArm, TwoLinkPartition, simulate
from rlc.atomic import write_text
from rlc.control.base import LawContext
from rlc.sim.keep import KEEP_NONE
from rlc.sim.loop import Limits, Logs, Part, Timing, period_loop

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
    return best_interleaved(repeats, function)[0]


def best_interleaved(repeats: int, *functions) -> list[float]:
    """Smallest wall time of each of ``functions`` over ``repeats`` rounds that call each once in turn, s: what the
    machine's other work does to one, it does to the others in the same round (the ratios of these are stable
    where best-of-N of one function and then of the other was not: 1.18 to 1.65 in three runs)."""
    times = [[] for _ in functions]
    for _ in range(repeats):
        for function, taken in zip(functions, times):
            start = time.perf_counter()
            function()
            taken.append(time.perf_counter() - start)
    return [min(taken) for taken in times]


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
    law, sensor, actuator = RLCGains(), PerfectSensor(), Actuator()
    loop = period_loop(plant, partition, sensor, law, actuator)
    context = LawContext(options.sample_period, n, np.full(2, np.inf))
    logs = Logs(np.zeros((n + 1, 4)), np.zeros((n, 2)), np.zeros((n + 1, 2)))
    sensor_part = Part(sensor.kernel_params(state_dim=4, n_channels=2, sample_period=options.sample_period),
                       sensor.init_state(state_dim=4, n_channels=2, n_samples=n))
    actuator_part = Part(actuator.kernel_params(n_channels=2, sample_period=options.sample_period),
                         actuator.init_state(n_channels=2))
    fixed = (Timing(options.sample_period, options.substeps, n), partition.n_learned, reference,
             partition.surface.full_coefficients(), plant.kernel_params(), partition.kernel_params(), sensor_part)
    limits = Limits(options.state_limit, options.input_limit)
    periods = 200

    def kernel_run(count=periods):
        memory = np.zeros((n, partition.n_learned))
        law_part = Part(law.kernel_params(context, partition), law.init_state(memory, partition, context))
        for _ in range(count):
            law.begin_period(law_part.state, continuing=False)
            loop(reference[0, :4].copy(), 0.0, *fixed, law_part, actuator_part, limits, logs)
        return memory

    kernel_run()

    # the same law written out by hand, checked to give the same trial
    model = plant.parameters
    friction = np.array([model.f_c, model.friction_bound, model.theta_s, model.delta_s, model.f_v])
    hand_logs = (np.zeros((n + 1, 4)), np.zeros((n, 2)), np.zeros((n + 1, 2)))

    def hand_run(count=periods):
        memory = np.zeros((n, partition.n_learned))
        for _ in range(count):
            handwritten_period(reference[0, :4].copy(), reference, memory, model.lumped(), friction, 2.0, 1.2,
                               partition.l_g, law.beta_ff, law.beta_fb, law.boundary_layer, options.sample_period,
                               options.substeps, *hand_logs)
        return memory

    np.testing.assert_allclose(hand_run(3), kernel_run(3), rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(hand_logs[0], logs.x, rtol=0, atol=1e-10)
    compiled_s, hand_s = best_interleaved(7, kernel_run, hand_run)
    compiled_samples_per_s = periods * n / compiled_s
    handwritten_samples_per_s = periods * n / hand_s

    def simulate_run():
        simulate(plant, partition, trajectory, controller=RLCGains(), mode="reset", iterations=periods, keep=KEEP_NONE)

    simulate_samples_per_s = periods * n / best_of(3, simulate_run)
    memory = np.zeros((n, partition.n_learned))
    law_part = Part(law.kernel_params(context, partition), law.init_state(memory, partition, context))
    one_loop, one_simulate = best_interleaved(
        30, lambda: loop(reference[0, :4].copy(), 0.0, *fixed, law_part, actuator_part, limits, logs),
        lambda: simulate(plant, partition, trajectory, controller=RLCGains(), mode="reset", iterations=1))

    def reference_run():
        simulate(plant, partition, trajectory, controller=RLCGains(), mode="reset", iterations=1, engine="reference")

    reference_samples_per_s = n / best_of(2, reference_run)

    def paper_three_modes():
        for mode, traj in (("reset", trajectory), ("align", trajectory), ("repetitive", periodic)):
            simulate(plant, partition, traj, controller=gains, mode=mode, iterations=50)

    paper_three_modes_s = best_of(3, paper_three_modes)

    path = HERE / "results.json"
    previous = json.loads(path.read_text()) if path.exists() else {}
    results = {
        "compiled_samples_per_s": compiled_samples_per_s,
        "simulate_samples_per_s": simulate_samples_per_s,
        "reference_samples_per_s": reference_samples_per_s,
        "speedup": compiled_samples_per_s / reference_samples_per_s,
        "handwritten_samples_per_s": handwritten_samples_per_s,
        "loop_over_handwritten": handwritten_samples_per_s / compiled_samples_per_s,
        "simulate_one_iteration_over_loop": one_simulate / one_loop,
        "paper_three_modes_s": paper_three_modes_s,
        "jit_compile_s": jit_compile_s,
        "cached_start_s": warm[3],
        "cached_import_s": warm[0],
        "substeps": options.substeps,
        "sample_period_s": options.sample_period,
        "machine": {"python": platform.python_version(), "processor": platform.machine(), "cpus": os.cpu_count()},
        "date": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
    }
    write_text(path, json.dumps({**previous, **results}, indent=2) + "\n")
    for key, value in results.items():
        print(f"{key:26s} {value}")


if __name__ == "__main__":
    main()
