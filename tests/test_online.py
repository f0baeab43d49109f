"""The online controller API, used exactly as a robot driver would use it."""

from __future__ import annotations

from rlc.sim.keep import KEEP_NONE

import numpy as np
import pytest

from rlc import OnlineController, RLCGains, SineCubedTrajectory, simulate
from rlc.control.memory_file import MemoryFileError


def drive(plant, controller, x, periods, *, sample_period=1e-3, substeps=2, t0=0.0):
    """A robot driver: read the state, ask for u, hold it for one sample, repeat; close each period."""
    errors = []
    t = t0
    for _ in range(periods):
        controller.begin_period()
        worst = 0.0
        for k in range(controller.n_samples):
            worst = max(worst, float(np.max(np.abs(controller.reference[k, :2] - x[:2]))))
            u = controller.step(t, x)
            x = plant.advance(t, x, u, sample_period=sample_period, substeps=substeps)
            t += sample_period
        controller.end_period(x)
        errors.append(max(worst, float(np.max(np.abs(controller.reference[-1, :2] - x[:2])))))
    return x, np.array(errors)


def test_online_api_equals_the_compiled_runner(paper_plant, paper_partition, periodic_trajectory):
    controller = OnlineController(RLCGains(), paper_partition, n_samples=1000, sample_period=1e-3,
                                  trajectory=periodic_trajectory)
    _, errors = drive(paper_plant, controller, controller.reference[0, :4].copy(), 3)
    compiled = simulate(paper_plant, paper_partition, periodic_trajectory, controller=RLCGains(),
                        mode="repetitive", iterations=3, keep=KEEP_NONE)
    np.testing.assert_allclose(errors, compiled.max_abs_e.max(axis=1), rtol=1e-12)
    np.testing.assert_allclose(controller.memory, compiled.memory, rtol=1e-12, atol=1e-12)


def test_saved_and_reloaded_memory_continues_learning_exactly(tmp_path, paper_plant, paper_partition,
                                                              periodic_trajectory):
    def fresh():
        return OnlineController(RLCGains(), paper_partition, n_samples=1000, sample_period=1e-3,
                                trajectory=periodic_trajectory)

    whole = fresh()
    _, continuous = drive(paper_plant, whole, whole.reference[0, :4].copy(), 4)
    first = fresh()
    x, head = drive(paper_plant, first, first.reference[0, :4].copy(), 2)
    first.save(tmp_path / "memory.npz")
    second = fresh()  # a new session: the robot restarts, the memory comes from disk
    second.load(tmp_path / "memory.npz")
    _, tail = drive(paper_plant, second, x, 2, t0=2.0)
    np.testing.assert_array_equal(np.concatenate([head, tail]), continuous)
    np.testing.assert_array_equal(second.memory, whole.memory)
    assert not list(tmp_path.glob("*.tmp"))


def test_a_memory_of_another_task_is_refused(tmp_path, paper_partition, periodic_trajectory):
    saved = OnlineController(RLCGains(), paper_partition, n_samples=1000, sample_period=1e-3,
                             trajectory=periodic_trajectory)
    saved.save(tmp_path / "memory.npz")
    other_task = SineCubedTrajectory((0.1, 0.1), (-1.5, 0.0), 1.0, True)
    other = OnlineController(RLCGains(), paper_partition, n_samples=1000, sample_period=1e-3, trajectory=other_task)
    with pytest.raises(MemoryFileError, match="task"):
        other.load(tmp_path / "memory.npz")
    finer = OnlineController(RLCGains(), paper_partition, n_samples=2000, sample_period=5e-4,
                             trajectory=periodic_trajectory)
    with pytest.raises(MemoryFileError, match="shape"):
        finer.load(tmp_path / "memory.npz")
