"""Outcomes flag rising torque or error whatever the error says; every learned entry has a name."""

from __future__ import annotations

import numpy as np
import pytest

from rlc import SlidingSurface
from rlc.experiments.report import verdict


def _case(errors, torques, *, epsilon=0.05, status="completed"):
    errors = np.asarray(errors, dtype=float)
    return {"attrs": {"status": status, "epsilon": epsilon},
            "metrics": {"iteration": np.arange(len(errors)), "max_abs_e": np.stack([errors, errors / 2], axis=1),
                        "max_abs_u": np.asarray(torques, dtype=float)}}


@pytest.mark.parametrize(("errors", "torques", "expected"), [
    ([0.09, 0.01, 1e-3, 5e-4, 1.7e-3], [16.8, 29, 19, 18, 226], "losing convergence (error and torque rising)"),
    ([0.09, 0.01, 1e-3, 5e-4, 4e-4], [16.8, 29, 19, 18, 152], "losing convergence (torque rising)"),
    ([0.09, 0.01, 1e-3, 5e-4, 1.5e-3], [16.8, 17, 17, 17, 17], "losing convergence (error rising)"),
    ([0.09, 0.01, 1e-5, 1e-6, 2.5e-6], [16.8, 17, 17, 17, 16.4], "converging"),  # below the noise floor
    ([0.09, 0.08, 0.07, 0.07, 0.07], [16.8, 17, 17, 17, 17], "not below ε"),
    ([0.09, 0.08], [16.8, 17], "not below ε"),
    ([0.0899, 0.0315, 0.0302], [16.8, 29, 30], "converging"),  # a short healthy run: the memory fills at first
    ([0.09, 0.03], [16.8, 29], "converging"),
    ([0.09, 0.03, 0.02, 0.02, 0.02, 0.02], [16.8, 29, 30, 30, 31, 30], "converging"),
    ([0.09, 0.03, 0.02, 0.02], [16.8, 29, 30, 400], "losing convergence (torque rising)"),  # short, but 13x
    ([0.134, 0.092, 0.066, 0.0477], [10.69, 17.2, 23.9, 27.83], "converging"),  # a slow learner, error at best
    ([0.09, 0.03, 0.02, 0.03], [16.8, 20, 21, 35], "losing convergence (torque rising)"),  # 1.75x, error off best
])
def test_verdict(errors, torques, expected):
    assert verdict(_case(errors, torques)) == expected


def test_verdict_of_runs_that_did_not_complete():
    assert verdict(_case([0.1], [1.0], status="diverged")) == "diverged"
    assert verdict(_case([0.1], [1.0], status="interrupted")) == "interrupted"


def test_every_partition_names_every_learned_entry():
    from rlc import TwoLinkPartition
    from rlc.partitions.serial import SerialArmPartition
    from rlc.robots.library import load_robot
    from rlc.systems.coupled_stage import system as stage
    from rlc.systems.motor_link import system as motor

    partitions = [TwoLinkPartition.paper(), stage.partition(SlidingSurface((3.0,))),
                  motor.partition(SlidingSurface((16.0, 8.0))),
                  SerialArmPartition(load_robot("double_pendulum"), surface=SlidingSurface((2.0,)),
                                     disturbance_bounds=1.0)]
    for partition in partitions:
        names = partition.parameter_names()
        assert len(names) == partition.n_learned == len(set(names)), type(partition).__name__
    stage_names = stage.partition(SlidingSurface((3.0,))).parameter_names()
    assert stage_names[:2] == ("γ1: φ11·κ1", "γ1: φ11")  # eq. (25)'s layout: κ terms, then φ, then −φθ



def _plain(mathtext: str) -> str:
    """Matplotlib's ``$\\mathdefault{2\\times10^{-3}}$`` as ``2×10⁻³``."""
    body = mathtext.removeprefix("$\\mathdefault{").removesuffix("}$").replace("\\times", "×")
    base, _, exponent = body.partition("^{")
    return base + exponent.rstrip("}").translate(str.maketrans("-0123456789", "⁻⁰¹²³⁴⁵⁶⁷⁸⁹"))


@pytest.mark.parametrize(("low", "high"), [(2e-4, 3e-3), (1e-7, 1e-1), (0.5, 40.0)])
def test_log_tick_labels_are_matplotlibs_in_plain_text(low, high):
    """The figures' log labels (plain text, no mathtext parse) label the same ticks as Matplotlib's own formatter,
    with the same numbers."""
    import matplotlib
    import matplotlib.ticker as ticker

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from rlc.experiments.plots import PowerOfTenFormatter

    figure, axis = plt.subplots()
    axis.set_yscale("log")
    axis.set_ylim(low, high)
    axis.yaxis.set_minor_locator(ticker.LogLocator(subs=(2.0, 5.0)))
    labels = []
    for formatter in (ticker.LogFormatterSciNotation, PowerOfTenFormatter):
        axis.yaxis.set_major_formatter(formatter())
        axis.yaxis.set_minor_formatter(formatter(labelOnlyBase=False, minor_thresholds=(1.2, 1.2)))
        figure.canvas.draw()
        labels.append([tick.get_text() for minor in (False, True) for tick in axis.get_yticklabels(minor=minor)])
    plt.close(figure)
    theirs, mine = labels
    assert PowerOfTenFormatter()(0.0) == "0"  # (Matplotlib's own gives a mathtext 0 there)
    assert any(theirs)
    assert mine == [_plain(label) if label.startswith("$") else label for label in theirs]


def _case_record(errors: np.ndarray, mode: str, epsilon: float) -> dict:
    attrs = {"output_names": ["q1", "q2"], "output_units": ["rad", "rad"], "epsilon": epsilon, "mode": mode}
    return {"metrics": {"max_abs_e": errors, "iteration": np.arange(len(errors))}, "attrs": attrs}


def test_a_redrawn_max_error_page_is_the_page_drawn_afresh(tmp_path):
    """The max-error page is built once per process and redrawn per case: nothing of the case drawn before (its
    range, labels, legend, title) may show in the next one's image."""
    from PIL import Image

    from rlc.experiments.plots import MaxErrorPage

    first = _case_record(np.geomspace([5.0, 2.0], [1e-7, 1e-6], 300), "reset", 0.05)
    second = _case_record(np.geomspace([0.08, 0.05], [3e-4, 1e-4], 50), "repetitive", 0.01)
    reused = MaxErrorPage(2)
    reused.draw("first", first, tmp_path / "first.png")
    reused.draw("second", second, tmp_path / "reused.png")
    MaxErrorPage(2).draw("second", second, tmp_path / "fresh.png")
    images = [np.asarray(Image.open(tmp_path / name).convert("RGB")) for name in ("reused.png", "fresh.png",
                                                                                  "first.png")]
    np.testing.assert_array_equal(images[0], images[1])
    assert np.any(images[0] != images[2])
    for j, axis in enumerate(reused.axes):  # the second case's curve and ε, all of them in view
        low, high = axis.get_ylim()
        values = second["metrics"]["max_abs_e"][:, j]
        assert low <= min(values.min(), 0.01) and high >= max(values.max(), 0.01)
        assert axis.get_xlim()[0] <= 0 and axis.get_xlim()[1] >= 49


def test_the_memory_plot_reads_why_v_differs_from_gamma():
    from rlc.experiments.plots import memory_reading

    t = np.linspace(0.0, 1.0, 1000, endpoint=False)
    gamma, zero = 5.0 * np.sin(2 * np.pi * t), np.zeros_like(t)
    assert memory_reading(gamma, 1.05 * gamma, zero, literal=False) == "v within 5% of γ (RMS)"
    assert "barely learned" in memory_reading(gamma, 0.02 * gamma, zero, literal=False)  # A hardly excites it
    shared = 0.4 * gamma + 2.0  # learned, smooth, but not γ: another entry took the rest
    assert "nearly proportional columns" in memory_reading(gamma, shared, zero, literal=False)
    rough = gamma + 3.0 * np.sign(np.sin(2 * np.pi * 200 * t))  # a 200 Hz square wave γ lacks
    reading = memory_reading(gamma, rough, zero, literal=True)
    assert "the literal law's high-frequency growth" in reading
    smoothed = int(reading.split(", ")[1].split("%")[0])
    assert smoothed <= 15, reading  # smoothed, v is nearly γ again: the roughness is most of the difference
    assert "high-frequency content γ lacks" in memory_reading(gamma, rough, zero, literal=False)
    both = 0.4 * gamma + 2.0 + 3.0 * np.sign(np.sin(2 * np.pi * 200 * t))  # off at low frequency too
    reading = memory_reading(gamma, both, zero, literal=True)
    assert int(reading.split(", ")[1].split("%")[0]) > 50 and "possibly shared" in reading, reading
    assert reading.endswith("the literal law's high-frequency growth on top")


def test_the_inequality_is_named_by_the_plant_the_case_ran():
    import json

    from rlc.experiments.report import inequality

    assert inequality({"case_config": json.dumps({"plant": {"kind": "normal_form"}})}) == "27"  # eq. (27), Sec. 5
    assert inequality({"case_config": json.dumps({"plant": {"kind": "two_link"}})}) == "19"
    assert inequality({}) == "19"  # a record saved without its config: the manipulator's
