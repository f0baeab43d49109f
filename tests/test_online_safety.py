"""The online controller refuses what would poison its memory or hurt a robot, and says why.

Every misuse measured on the unhardened controller is here: wrong-length state or reference, NaN measurements,
tampered or foreign memory files, first-call latency, a missed sample shifting the memory, no fault state, no
watchdog, no rate limit, no clip.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from rlc import OnlineController, RLCGains
from rlc.control.baselines import ILCGains
from rlc.control.memory_file import MemoryFileError, read_memory
from rlc.control.online import online_kernels
from rlc.control.safety import SafetyLimits
from rlc.errors import InvalidParameterError, ShapeError

TS = 1e-3


def controller(partition, trajectory, spec=None, **options):
    return OnlineController(spec or RLCGains(), partition, n_samples=1000, sample_period=TS, trajectory=trajectory,
                            **options)


def run_samples(plant, online, count, *, x=None, t0=0.0):
    """Drive ``count`` samples of the open period; returns the state and the commands (count, n)."""
    x = online.reference[0, :4].copy() if x is None else x
    commands = []
    for k in range(count):
        t = t0 + k * TS
        u = online.step(t, x)
        commands.append(u)
        x = plant.advance(t, x, u, sample_period=TS, substeps=2)
    return x, np.array(commands)


# ---------------------------------------------------------------- shapes: refused before any kernel runs

@pytest.mark.parametrize("length", [0, 3, 5, 8])
def test_a_state_of_the_wrong_length_is_refused_before_anything_is_computed(paper_partition, periodic_trajectory,
                                                                             length):
    online = controller(paper_partition, periodic_trajectory)
    online.begin_period()
    before = online.memory.copy()
    with pytest.raises(ShapeError, match=r"measured state must have shape \(4,\)"):
        online.step(0.0, np.zeros(length))
    np.testing.assert_array_equal(online.memory, before)
    assert online.fault is None


@pytest.mark.parametrize("length", [2, 4, 7])
def test_a_reference_of_the_wrong_length_is_refused(paper_partition, periodic_trajectory, length):
    online = controller(paper_partition, periodic_trajectory)
    online.begin_period()
    with pytest.raises(ShapeError, match=r"reference must have shape \(6,\)"):
        online.step(0.0, online.reference[0, :4], np.zeros(length))


def test_a_multidimensional_state_is_refused(paper_partition, periodic_trajectory):
    online = controller(paper_partition, periodic_trajectory)
    online.begin_period()
    with pytest.raises(ShapeError):
        online.step(0.0, np.zeros((2, 2)))


# ---------------------------------------------------------------- non-finite and out-of-bounds samples fault

@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_a_non_finite_measurement_faults_leaves_the_memory_and_commands_a_finite_ramp(
        paper_plant, paper_partition, periodic_trajectory, bad):
    online = controller(paper_partition, periodic_trajectory)
    online.begin_period()
    x, _ = run_samples(paper_plant, online, 300)
    memory = online.memory.copy()
    assert np.any(memory != 0.0)          # it did learn from the valid samples
    poisoned = x.copy()
    poisoned[2] = bad
    u = online.step(300 * TS, poisoned)
    assert online.fault is not None and "not finite" in online.fault.reason
    assert online.fault.sample == 300
    assert np.all(np.isfinite(u))
    for k in range(301, 400):             # later valid samples do not learn either: the fault is latched
        u = online.step(k * TS, x)
        assert np.all(np.isfinite(u))
    np.testing.assert_array_equal(online.memory, memory)
    assert np.all(online.last_output == 0.0) and online.at_rest


def test_a_non_finite_reference_faults(paper_partition, periodic_trajectory):
    online = controller(paper_partition, periodic_trajectory)
    online.begin_period()
    reference = online.reference[0].copy()
    reference[4] = np.nan
    online.step(0.0, online.reference[0, :4], reference)
    assert online.fault is not None and "reference" in online.fault.reason


def test_bounds_on_the_error_sigma_and_state_fault_with_the_channel_named(paper_partition, periodic_trajectory):
    start = None
    for limits, offset, words in [
        (SafetyLimits(error=0.05), np.array([0.0, 0.1, 0.0, 0.0]), "tracking error"),
        (SafetyLimits(sigma=0.5), np.array([0.0, 0.0, 0.0, 1.0]), "|σ|"),
        (SafetyLimits(state_low=(-4, -4, -1, -1), state_high=(4, 4, 1, 1)), np.array([0, 0, 2.0, 0]), "entry 2"),
    ]:
        online = controller(paper_partition, periodic_trajectory, safety=limits)
        online.begin_period()
        start = online.reference[0, :4]
        online.step(0.0, start)
        assert online.fault is None
        online.step(TS, start + offset)
        assert online.fault is not None and words in online.fault.reason, online.fault


def test_a_non_finite_command_faults(paper_partition, periodic_trajectory):
    huge = np.full((1000, paper_partition.n_learned), 1e308)
    online = controller(paper_partition, periodic_trajectory, memory=huge)
    online.begin_period()
    u = online.step(0.0, online.reference[0, :4] + 0.01)
    assert online.fault is not None and "command" in online.fault.reason
    assert np.all(np.isfinite(u))


def test_save_refuses_a_non_finite_memory_and_load_refuses_one(tmp_path, paper_partition, periodic_trajectory):
    online = controller(paper_partition, periodic_trajectory)
    online.memory[3, 2] = np.nan
    with pytest.raises(MemoryFileError, match="non-finite"):
        online.save(tmp_path / "memory.npz")
    assert not (tmp_path / "memory.npz").exists()
    clean = controller(paper_partition, periodic_trajectory)
    clean.save(tmp_path / "memory.npz")
    memory, identity = read_memory(tmp_path / "memory.npz")
    memory[0, 0] = np.inf
    np.savez(tmp_path / "memory.npz", memory=memory, identity=json.dumps(identity))
    with pytest.raises(MemoryFileError, match="non-finite"):
        clean.load(tmp_path / "memory.npz")


# ---------------------------------------------------------------- the memory file carries what it belongs to

def _tamper(path, **changes):
    memory, identity = read_memory(path)
    memory = changes.pop("memory", memory)
    identity.update(changes)
    np.savez(path, memory=memory, identity=json.dumps(identity))


@pytest.mark.parametrize("memory", [np.array(1.5), np.zeros((1, 15)), np.zeros((1000,)), np.zeros((1000, 14))])
def test_a_tampered_memory_of_another_shape_is_refused_not_broadcast(tmp_path, paper_partition, periodic_trajectory,
                                                                     memory):
    online = controller(paper_partition, periodic_trajectory)
    online.save(tmp_path / "memory.npz")
    _tamper(tmp_path / "memory.npz", memory=memory)
    with pytest.raises(MemoryFileError, match="shape"):
        online.load(tmp_path / "memory.npz")
    np.testing.assert_array_equal(online.memory, 0.0)


def test_a_memory_learned_with_another_law_or_other_gains_is_refused_naming_it(tmp_path, paper_partition,
                                                                               periodic_trajectory):
    rlc = controller(paper_partition, periodic_trajectory)
    other_gains = controller(paper_partition, periodic_trajectory, spec=RLCGains(beta_ff=4.0))
    other_gains.save(tmp_path / "gains.npz")
    with pytest.raises(MemoryFileError, match=r"other gains: beta_ff = 4\.0"):
        rlc.load(tmp_path / "gains.npz")
    # ILC's memory happens to have another width here; make it the same shape to show the law alone is refused
    rlc.save(tmp_path / "law.npz")
    _tamper(tmp_path / "law.npz", law="ilc")
    with pytest.raises(MemoryFileError, match="law is 'ilc'"):
        rlc.load(tmp_path / "law.npz")
    ilc = controller(paper_partition, periodic_trajectory, spec=ILCGains())
    ilc.save(tmp_path / "ilc.npz")
    with pytest.raises(MemoryFileError, match="ilc"):
        rlc.load(tmp_path / "ilc.npz")


@pytest.mark.parametrize("key, value", [("rlc_version", "0.0.1"), ("sample_period", 2e-3), ("task", "0" * 16),
                                        ("partition", "other"), ("format", 99)])
def test_any_identity_difference_is_refused_naming_the_entry(tmp_path, paper_partition, periodic_trajectory, key,
                                                             value):
    online = controller(paper_partition, periodic_trajectory)
    online.save(tmp_path / "memory.npz")
    _tamper(tmp_path / "memory.npz", **{key: value})
    with pytest.raises(MemoryFileError, match=key):
        online.load(tmp_path / "memory.npz")


def test_the_file_carries_the_iteration_and_a_load_takes_it_over(tmp_path, paper_plant, paper_partition,
                                                                 periodic_trajectory):
    online = controller(paper_partition, periodic_trajectory)
    x = online.reference[0, :4].copy()
    for _ in range(2):
        online.begin_period()
        x, _ = run_samples(paper_plant, online, 1000, x=x, t0=online.iteration * 1.0)
        online.close_period(x)
    online.save(tmp_path / "memory.npz")
    _, identity = read_memory(tmp_path / "memory.npz")
    assert identity["iteration"] == 2 and identity["law"] == "rlc" and identity["gains"]["beta_ff"] == 10.0
    resumed = controller(paper_partition, periodic_trajectory)
    resumed.load(tmp_path / "memory.npz")
    assert resumed.iteration == 2
    np.testing.assert_array_equal(resumed.memory, online.memory)


@pytest.mark.parametrize("content", [b"", b"not a zip file", b"PK\x03\x04 truncated"])
def test_an_unreadable_memory_file_is_refused(tmp_path, paper_partition, periodic_trajectory, content):
    (tmp_path / "memory.npz").write_bytes(content)
    with pytest.raises(MemoryFileError, match="cannot read|not an rlc memory"):
        controller(paper_partition, periodic_trajectory).load(tmp_path / "memory.npz")


def test_a_wrong_initial_memory_is_refused(paper_partition, periodic_trajectory):
    with pytest.raises(ShapeError):
        controller(paper_partition, periodic_trajectory, memory=np.zeros((1, 15)))
    with pytest.raises(InvalidParameterError):
        controller(paper_partition, periodic_trajectory, memory=np.full((1000, 15), np.nan))


# ---------------------------------------------------------------- warm-up before the motors are enabled

def test_warmup_compiles_every_kernel_and_changes_nothing(paper_partition, periodic_trajectory):
    spec = RLCGains(q_filter_hz=20.0)
    online = controller(paper_partition, periodic_trajectory, spec=spec, memory=np.ones((1000, 15)))
    state = [np.array(field, copy=True) for field in online.state]
    online.warmup()
    step, finish = online_kernels(paper_partition, spec)
    assert step.signatures and finish.signatures
    assert online._step._entry is not None and online._finish._entry is not None   # later calls skip dispatch
    for before, after in zip(state, online.state):
        np.testing.assert_array_equal(before, after)
    assert np.all(online.last_output == 0.0) and online.fault is None


# ---------------------------------------------------------------- the sample index follows the robot's clock

def test_a_missed_sample_leaves_its_row_instead_of_shifting_the_memory(paper_plant, paper_partition,
                                                                       periodic_trajectory):
    spec = RLCGains(learning_law="literal")
    tolerant = SafetyLimits(deadline=np.inf)
    skipping = controller(paper_partition, periodic_trajectory, spec=spec, safety=tolerant)
    exact = controller(paper_partition, periodic_trajectory, spec=spec, safety=tolerant)
    x = skipping.reference[0, :4].copy()
    for online in (skipping, exact):
        online.begin_period()
    for k in range(12):
        if k != 5:                        # the robot's clock says sample 5 never reached the controller
            u = skipping.step(k * TS, x)
        exact.step(k * TS, x)
        x = paper_plant.advance(k * TS, x, u, sample_period=TS, substeps=2)
    assert np.all(skipping.memory[5] == 0.0) and np.any(exact.memory[5] != 0.0)
    for k in (4, 6, 7):
        assert np.any(skipping.memory[k] != 0.0)
    assert np.all(skipping.memory[12:] == 0.0)


def test_a_missed_deadline_faults_on_the_robots_clock(paper_partition, periodic_trajectory):
    online = controller(paper_partition, periodic_trajectory)
    online.begin_period()
    y = online.reference[0, :4]
    online.step(0.0, y)
    online.step(TS, y)
    assert online.fault is None
    online.step(3 * TS, y)                # two samples late: 2 ms since the last one, limit 1.5 ms
    assert online.fault is not None and "missed deadline" in online.fault.reason and online.fault.sample == 3


@pytest.mark.parametrize("second", [0.0, -TS])
def test_a_clock_that_repeats_or_goes_back_faults(paper_partition, periodic_trajectory, second):
    online = controller(paper_partition, periodic_trajectory)
    online.begin_period(start_time=-TS)
    y = online.reference[0, :4]
    online.step(0.0, y)
    online.step(second, y)
    assert online.fault is not None and "backwards" in online.fault.reason


def test_a_sample_outside_the_period_or_without_a_period_is_a_usage_error(paper_partition, periodic_trajectory):
    online = controller(paper_partition, periodic_trajectory)
    y = online.reference[0, :4]
    online.step(0.0, y)                   # the first period opens by itself
    with pytest.raises(InvalidParameterError, match="outside the period"):
        online.step(1.0, y)
    online.close_period(y)
    with pytest.raises(InvalidParameterError, match="begin_period"):
        online.step(1.0, y)


def test_command_on_the_robots_clock_equals_explicit_periods(paper_plant, paper_partition, periodic_trajectory):
    clocked = controller(paper_partition, periodic_trajectory, periodic=True)
    explicit = controller(paper_partition, periodic_trajectory, periodic=True)
    x_clocked = x_explicit = clocked.reference[0, :4].copy()
    for period in range(3):
        explicit.begin_period()
        for k in range(1000):
            t = period * 1.0 + k * TS
            u = clocked.command(t, x_clocked)
            x_clocked = paper_plant.advance(t, x_clocked, u, sample_period=TS, substeps=2)
            v = explicit.step(t, x_explicit)
            x_explicit = paper_plant.advance(t, x_explicit, v, sample_period=TS, substeps=2)
        explicit.close_period(x_explicit)
    clocked.command(3.0, x_clocked)       # the first sample of period 3 closes period 2
    np.testing.assert_array_equal(clocked.memory, explicit.memory)
    assert clocked.iteration == explicit.iteration == 3


# ---------------------------------------------------------------- the output: clipped, rate-limited, ramped

def test_the_output_is_clipped_and_rate_limited_per_joint(paper_plant, paper_partition, periodic_trajectory):
    limits = SafetyLimits(torque=(20.0, 5.0), rate=2000.0)
    online = controller(paper_partition, periodic_trajectory, safety=limits)
    online.begin_period()
    _, commands = run_samples(paper_plant, online, 1000, x=online.reference[0, :4] + np.array([0.2, -0.2, 0, 0]))
    assert np.all(np.abs(commands[:, 0]) <= 20.0) and np.all(np.abs(commands[:, 1]) <= 5.0)
    assert np.max(np.abs(commands[:, 1])) == 5.0                      # the clip was active
    steps = np.abs(np.diff(np.vstack([np.zeros(2), commands]), axis=0))
    assert np.max(steps) <= 2000.0 * TS + 1e-12
    assert np.isclose(np.max(steps), 2.0)                              # and the rate limit too


def test_a_fault_ramps_to_zero_within_the_ramp_time_without_exceeding_the_rate(paper_plant, paper_partition,
                                                                              periodic_trajectory):
    limits = SafetyLimits(rate=1000.0, ramp_time=0.04)
    online = controller(paper_partition, periodic_trajectory, safety=limits)
    online.begin_period()
    x, commands = run_samples(paper_plant, online, 200)
    at_fault = online.last_output
    assert np.max(np.abs(at_fault)) > 1.0
    online.trip("operator stop", time_s=0.2)
    ramp = [online.step((200 + k) * TS, x) for k in range(60)]
    ramp = np.vstack([at_fault, ramp])
    reached = int(np.argmax(np.all(ramp == 0.0, axis=1)))
    assert 0 < reached <= 40 and online.at_rest
    assert np.max(np.abs(np.diff(ramp, axis=0))) <= 1000.0 * TS + 1e-12
    assert np.all(np.diff(np.abs(ramp), axis=0) <= 1e-12)              # |u| only decreases


def test_the_damping_fault_command_opposes_the_velocity(paper_partition, periodic_trajectory):
    limits = SafetyLimits(fault_command="damping", damping=(2.0, 3.0))
    online = controller(paper_partition, periodic_trajectory, safety=limits)
    online.begin_period()
    online.trip("test")
    y = np.array([0.0, 0.0, 0.5, -0.5])
    for k in range(100):
        u = online.step(k * TS, y)
    np.testing.assert_allclose(u, [-1.0, 1.5])


def test_clear_fault_starts_afresh(paper_plant, paper_partition, periodic_trajectory):
    online = controller(paper_partition, periodic_trajectory)
    online.begin_period()
    online.step(0.0, np.full(4, np.nan))
    assert online.fault is not None
    online.clear_fault()
    assert online.fault is None
    with pytest.raises(InvalidParameterError, match="begin_period"):
        online.step(TS, online.reference[0, :4])
    online.begin_period(start_time=0.0)
    run_samples(paper_plant, online, 10)
    assert online.fault is None and np.any(online.memory[:10] != 0.0)


@pytest.mark.parametrize("limits", [dict(deadline=1.0), dict(ramp_time=0.0), dict(error=-1.0),
                                    dict(fault_command="brake"), dict(torque=(1.0, 2.0, 3.0)), dict(rate=0.0)])
def test_bad_safety_limits_are_refused(paper_partition, periodic_trajectory, limits):
    with pytest.raises((InvalidParameterError, ShapeError)):
        controller(paper_partition, periodic_trajectory, safety=SafetyLimits(**limits))
