"""Runner mechanics: continuing a run, interruption, non-repeatable disturbances."""

from __future__ import annotations

from rlc.sim.keep import KEEP_NONE

import numpy as np
import pytest

from rlc import RLCGains, RunStart, TwoLinkArm, TwoLinkPartition, simulate
from rlc.sim.modes import MODES
from rlc.plants.two_link import TorqueDisturbance, two_link_dynamics
from rlc.sim.results import Trial
from rlc.sim.runner import RunInterrupted


@pytest.mark.parametrize("mode", ["reset", "align", "repetitive"])
def test_continuing_a_run_equals_running_on(paper_plant, paper_partition, paper_trajectory, periodic_trajectory, mode):
    trajectory = periodic_trajectory if mode == "repetitive" else paper_trajectory
    error = lambda i: np.array([0.01 * np.sin(i), 0.0, 0.0, 0.0])  # noqa: E731 - differs per iteration
    common = dict(controller=RLCGains(), mode=MODES[mode](initial_error=error), keep=KEEP_NONE)
    whole = simulate(paper_plant, paper_partition, trajectory, iterations=8, **common)
    head = simulate(paper_plant, paper_partition, trajectory, iterations=5, **common)
    tail = simulate(paper_plant, paper_partition, trajectory, iterations=3, **common, start=RunStart(
        memory=head.memory, state=head.final_state if mode != "reset" else None, iteration=5))
    np.testing.assert_array_equal(tail.metrics["iteration"], [5, 6, 7])
    np.testing.assert_allclose(tail.max_abs_e, whole.max_abs_e[5:], rtol=1e-12)
    np.testing.assert_allclose(tail.memory, whole.memory, rtol=1e-12, atol=1e-13)


def test_a_resumed_run_keeps_what_one_run_of_its_whole_history_would(paper_plant, paper_partition,
                                                                       paper_trajectory):
    """Resuming a 20-iteration run for 3 more keeps the signals the 23-iteration run's policy keeps among
    iterations 20–22 (its last), not all three: repeated short resumes, as on a robot, stay within the budget."""
    from rlc.sim.keep import KeepEvery, KeepLogSpaced

    for keep in (KeepLogSpaced(8), KeepEvery(4)):
        common = dict(controller=RLCGains(), mode="reset", keep=keep)
        head = simulate(paper_plant, paper_partition, paper_trajectory, iterations=20, **common)
        tail = simulate(paper_plant, paper_partition, paper_trajectory, iterations=3, **common,
                        start=RunStart(memory=head.memory, iteration=20))
        whole = simulate(paper_plant, paper_partition, paper_trajectory, iterations=23, **common)
        assert tail.kept == [i for i in whole.kept if i >= 20] and 22 in tail.kept and len(tail.kept) < 3, keep


def test_interruption_keeps_completed_iterations(paper_plant, paper_partition, paper_trajectory):
    def stop_after_three(i, metrics):
        if i == 2:
            raise KeyboardInterrupt

    with pytest.raises(RunInterrupted, match="3 completed iteration") as caught:
        simulate(paper_plant, paper_partition, paper_trajectory, controller=RLCGains(), mode="reset", iterations=10,
                 on_iteration=stop_after_three)
    kept = caught.value.result
    assert kept.iterations == 3
    reference = simulate(paper_plant, paper_partition, paper_trajectory, controller=RLCGains(), mode="reset",
                         iterations=3)
    np.testing.assert_array_equal(kept.memory, reference.memory)


@pytest.mark.parametrize("mode", ["reset", "align"])
def test_ctrl_c_inside_an_iterations_bookkeeping_never_counts_it_half(paper_plant, paper_partition,
                                                                      paper_trajectory, monkeypatch, mode):
    """Ctrl-C while iteration 2 is being kept (its memory and end state already copied, its metrics row not yet
    appended): the result is that of 2 iterations, memory, end state, metrics and trials alike, so a resume
    from it learns no iteration twice."""
    import rlc.sim.runner as runner

    made = []

    def trial_then_ctrl_c(*args):
        made.append(args)
        if len(made) == 3:
            raise KeyboardInterrupt
        return Trial(*args)

    common = dict(controller=RLCGains(), mode=mode)
    monkeypatch.setattr(runner, "Trial", trial_then_ctrl_c)
    with pytest.raises(RunInterrupted, match="2 completed iteration") as caught:
        simulate(paper_plant, paper_partition, paper_trajectory, iterations=5, **common)
    monkeypatch.undo()
    kept = caught.value.result
    two = simulate(paper_plant, paper_partition, paper_trajectory, iterations=2, **common)
    assert kept.iterations == 2 and kept.kept == [0, 1] and len(kept.trials) == 2
    np.testing.assert_array_equal(kept.memory, two.memory)
    np.testing.assert_array_equal(kept.final_state, two.final_state)
    np.testing.assert_array_equal(kept.trials[1].x, two.trials[1].x)


def test_disturbance_phases_repeat_only_when_asked():
    fresh = TorqueDisturbance((1.0, 2.0), 3.0, repeatable=False, seed=4)
    same = TorqueDisturbance((1.0, 2.0), 3.0, repeatable=True, seed=4)
    assert not np.allclose(fresh.phases(0, 2), fresh.phases(1, 2))
    np.testing.assert_array_equal(same.phases(0, 2), same.phases(7, 2))
    np.testing.assert_array_equal(fresh.phases(5, 2), TorqueDisturbance((1.0, 2.0), 3.0, seed=4).phases(5, 2))
    torques = np.array([fresh.torque(t, i) for t in np.linspace(0, 1, 50) for i in range(5)])
    assert np.all(np.abs(torques) <= [1.0, 2.0])


def test_compiled_dynamics_include_the_disturbance(rng):
    plant = TwoLinkArm(disturbance=TorqueDisturbance((1.5, 0.7), 2.0, seed=1))
    dx = np.zeros(4)
    for iteration in range(3):
        params = plant.kernel_params(iteration)
        for t in (0.0, 0.13, 0.71):
            x = rng.normal(size=4)
            u = rng.normal(size=2)
            two_link_dynamics(t, x, u, params, dx)
            np.testing.assert_allclose(dx, plant.dynamics(t, x, u, iteration), rtol=1e-12, atol=1e-12)


def test_non_repeatable_disturbance_is_not_learned_away(paper_trajectory):
    """Remark 5: what does not repeat stays for the robust part; the error stops improving at a floor."""
    disturbance = TorqueDisturbance((2.0, 1.0), 3.0, repeatable=False, seed=2)
    plant = TwoLinkArm(disturbance=disturbance)
    narrow = TwoLinkPartition.paper()
    repeatable = TwoLinkArm(disturbance=TorqueDisturbance((2.0, 1.0), 3.0, repeatable=True, seed=2))
    kwargs = dict(controller=RLCGains(), mode="reset", iterations=40, keep=KEEP_NONE)
    fresh = simulate(plant, narrow, paper_trajectory, **kwargs).max_abs_e
    learned = simulate(repeatable, narrow, paper_trajectory, **kwargs).max_abs_e
    assert np.all(learned[-1] < 0.2 * fresh[-1])
