"""The comparison: each claim the shipped comparison supports, checked on numbers computed here."""

from __future__ import annotations

from rlc.sim.keep import KEEP_NONE

import numpy as np
import pytest
from typer.testing import CliRunner

from rlc import simulate
from rlc.cli import app
from rlc.experiments.build import build_case
from rlc.experiments.compare import load_comparison


@pytest.fixture(scope="module")
def comparison():
    return load_comparison()


def run_case(comparison, scenario, controller, iterations=None):
    """Simulate one case of the shipped comparison directly with the library; worst-joint error per iteration."""
    name = comparison.case(scenario, controller)
    case = comparison.config.cases[name]
    setup = build_case(name, case, seed=comparison.config.seed)
    result = simulate(setup.plant, setup.partition, setup.trajectory, iterations=iterations or case.run.iterations,
                      **{**setup.simulate_kwargs(), "keep": KEEP_NONE, "truth": None})
    return result


def test_shipped_comparison_has_every_scenario_and_controller(comparison):
    assert set(comparison.scenarios) >= {"nominal", "disturbed", "reset-error", "align-error", "payload", "fast"}
    assert set(comparison.controllers) >= {"rlc", "rlc-literal", "robust", "learning", "ilc-p", "ilc-pd",
                                           "ilc-pd-q", "computed-torque", "adaptive"}
    assert len(comparison.config.cases) == len(comparison.scenarios) * len(comparison.controllers)


def test_robust_alone_shows_no_improvement(comparison):
    worst = run_case(comparison, "nominal", "robust", 10).max_abs_e.max(axis=1)
    np.testing.assert_allclose(worst, worst[0], rtol=1e-12)
    assert worst[0] > 0.05


def test_non_repeatable_disturbance_learning_alone_against_rlc(comparison):
    """Measured: learning alone gets below ε only after 20+ iterations and ends ~8× above RLC, which is below
    ε from the first iteration. The paper's stronger claim (learning alone never reaches ε) does not hold for
    this disturbance (|τ| ≤ 20 N·m at 2 Hz): learning alone does get there, slowly."""
    rlc = run_case(comparison, "disturbed", "rlc").max_abs_e.max(axis=1)
    learning = run_case(comparison, "disturbed", "learning").max_abs_e.max(axis=1)
    assert np.all(rlc < 0.05)
    assert np.argmax(learning < 0.05) >= 15
    assert learning[-10:].mean() > 4.0 * rlc[-10:].mean()


def test_alignment_copes_with_the_initial_state_error_that_breaks_resetting(comparison):
    reset = run_case(comparison, "reset-error", "rlc").max_abs_e.max(axis=1)
    align = run_case(comparison, "align-error", "rlc").max_abs_e.max(axis=1)
    assert reset[-20:].min() > 3e-3  # the reset mode's error stays at the level of the initial errors
    assert align[-1] < 0.05 * reset[-20:].mean()


def test_feedback_alone_saturates_on_the_fast_trajectory_while_rlc_learns(comparison):
    robust = run_case(comparison, "fast", "robust", 5)
    limit = comparison.config.cases[comparison.case("fast", "robust")].actuator.torque_limit
    assert np.isclose(robust.metrics["max_abs_u"].max(), max(limit))
    assert np.all(robust.max_abs_e.max(axis=1) > 0.05)
    rlc = run_case(comparison, "fast-known", "rlc", 20).max_abs_e.max(axis=1)
    assert np.all(rlc[5:] < 0.05)


def test_rlc_beats_model_based_control_under_the_payload_change(comparison):
    rlc = run_case(comparison, "payload", "rlc").max_abs_e.max(axis=1)
    computed = run_case(comparison, "payload", "computed-torque").max_abs_e.max(axis=1)
    adaptive = run_case(comparison, "payload", "adaptive").max_abs_e.max(axis=1)
    assert rlc[-1] < 0.2 * min(computed[-1], adaptive[-1])
    assert computed[0] < rlc[0]  # but the model-based laws start far better


SMALL = """
name = "small-compare"
[run]
iterations = 3
keep_every = 0
[scenarios.nominal]
[scenarios.disturbed]
disturbance = { torque_amplitude = [5.0, 5.0] }
partition.extra_disturbance_bound = [5.0, 5.0]
[controllers.rlc]
kind = "rlc"
[controllers.robust]
kind = "rlc"
learning_law = "none"
[controllers.ilc]
kind = "ilc"
q_filter_hz = 40.0
"""


def test_compare_command_writes_table_figure_and_report(tmp_path):
    config = tmp_path / "c.toml"
    config.write_text(SMALL)
    result = CliRunner().invoke(app, ["compare", str(config), "--out", str(tmp_path / "out"), "--quiet"])
    assert result.exit_code == 0, result.output
    lines = (tmp_path / "out" / "comparison.csv").read_text().splitlines()
    assert lines[0] == ("scenario,controller,final_max_abs_e1,final_max_abs_e2,first_below_epsilon,max_abs_u,"
                        "chattering,diverged")
    assert len(lines) == 1 + 2 * 3
    report = (tmp_path / "out" / "report.md").read_text()
    assert "| disturbed | ilc |" in report and "figures/comparison.png" in report
    assert "Robust control alone does not improve over iterations (holds)" in report
    assert (tmp_path / "out" / "figures" / "comparison.png").stat().st_size > 10_000
    (tmp_path / "out" / "report.md").unlink()
    assert CliRunner().invoke(app, ["plot", str(tmp_path / "out")]).exit_code == 0
    assert (tmp_path / "out" / "report.md").read_text() == report  # redrawn as a comparison


@pytest.mark.parametrize(("text", "expected"), [
    ("[controllers.x]\nkind = \"rlc\"\nkp = 3.0", "controllers.x: Value error, 'kp' is not a key of controller kind"),
    ("[controllers.x]\nkind = \"pid\"", "controllers.x.kind"),
    ("[scenarios.s]\ncontroller = { kind = \"rlc\" }", "scenarios.s.controller: a scenario may not change"),
    ("[scenarios.s]\nrun.iterations = 0", "scenarios.s.run.iterations"),
    ("[controllers.x]\nkind = \"ilc\"\nq_filter_hz = -1.0", "controllers.x.q_filter_hz"),
])
def test_bad_comparison_configs_exit_2(tmp_path, text, expected):
    base = "[scenarios.nominal]\n[controllers.rlc]\nkind = \"rlc\"\n"
    config = tmp_path / "c.toml"
    config.write_text(base + text + "\n")
    result = CliRunner().invoke(app, ["compare", str(config), "--out", str(tmp_path / "o"), "--quiet"])
    assert result.exit_code == 2, result.output
    assert expected in " ".join(result.output.split())
