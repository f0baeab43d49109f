"""``--set``: a base key applies to every case over the case's own value, a case's key to that case; the run
says the effective iterations; an unknown key gets the closest valid one."""

from __future__ import annotations

import pytest
from typer.testing import CliRunner

from rlc.cli import app
from rlc.experiments.schema import ConfigError, load


def test_a_base_set_applies_to_every_case_of_the_paper_config():
    paper = load()
    assert {case.run.iterations for case in paper.cases.values()} == {50, 300}  # each case sets its own
    assert {case.run.iterations for case in load(overrides=["run.iterations=2"]).cases.values()} == {2}


def test_a_case_set_wins_over_a_base_set_in_either_order():
    for overrides in (["run.iterations=2", "cases.reset.run.iterations=3"],
                      ["cases.reset.run.iterations=3", "run.iterations=2"]):
        cases = load(overrides=overrides).cases
        assert cases["reset"].run.iterations == 3 and cases["align"].run.iterations == 2


def test_a_base_set_skips_a_case_that_replaced_the_section_with_another_kind(tmp_path):
    config = tmp_path / "c.toml"
    config.write_text('[cases.rlc]\n[cases.ilc]\ncontroller = { kind = "ilc" }\n')
    cases = load(config, overrides=["controller.beta_ff=3.0"]).cases
    assert cases["rlc"].controller.beta_ff == 3.0 and cases["ilc"].controller.kind == "ilc"


def test_the_run_prints_the_effective_iterations_before_running(tmp_path):
    result = CliRunner().invoke(app, ["run", "--out", str(tmp_path / "o"), "--quiet", "--figures", "none",
                                      "--set", "run.iterations=1", "--set", "cases.reset.run.iterations=2"])
    assert result.exit_code == 0, result.output
    lines = result.output.splitlines()
    assert lines[:6] == ["paper-reset: reset, 1 iteration(s)", "paper-align: align, 1 iteration(s)",
                         "paper-repetitive: repetitive, 1 iteration(s)", "reset: reset, 2 iteration(s)",
                         "align: align, 1 iteration(s)", "repetitive: repetitive, 1 iteration(s)"]


def test_an_unknown_key_gets_the_closest_valid_one(tmp_path):
    config = tmp_path / "c.toml"
    for text, expected in (("[run]\niterationz = 5", "cases.main.run.iterationz: unknown key (did you mean 'iterations'?)"),
                           ("[plant.parameters]\nmm2 = 5.0", "(did you mean 'm2'?)"),
                           ("[controler]\nbeta_ff = 1.0", "controler: unknown key (did you mean 'controller'?)"),
                           ('[plant]\nkind = "serial"\nrobot = "panda"\nengin = "mujoco"', "(did you mean 'engine'?)")):
        config.write_text(text + "\n")
        result = CliRunner().invoke(app, ["config", "check", str(config)])
        assert result.exit_code == 2 and expected in " ".join(result.output.split()), result.output


def test_a_set_to_a_case_the_config_lacks_is_refused_with_the_closest_case():
    """A mistyped case name would otherwise add a case of defaults and run it silently."""
    with pytest.raises(ConfigError, match=r"cases\.paper-rest: no such case \(did you mean 'paper-reset'\?\)"):
        load(None, overrides=["cases.paper-rest.run.iterations=2"])
    assert load(None, overrides=["cases.paper-reset.run.iterations=2"]).cases["paper-reset"].run.iterations == 2


def test_an_error_from_a_base_set_names_the_key_as_typed():
    with pytest.raises(ConfigError) as caught:
        load(None, overrides=["run.iteration=2"])
    assert caught.value.path == "--set run.iteration (every case; first refused in 'paper-reset')"
    assert caught.value.reason.startswith("unknown key (did you mean 'iterations'?)")
    with pytest.raises(ConfigError, match=r"^cases\.reset\.run\.iterations: "):  # typed for one case: its path
        load(None, overrides=["cases.reset.run.iterations=-2"])


def test_an_error_from_a_case_set_is_not_blamed_on_a_valid_base_set():
    with pytest.raises(ConfigError, match=r"^cases\.reset\.run\.iterations: "):
        load(None, overrides=["run.iterations=2", "cases.reset.run.iterations=-1"])
    with pytest.raises(ConfigError, match=r"^cases\.nope: no such case"):  # a whole case table given on the line
        load(None, overrides=["cases.nope={ run = { iterations = 2 } }"])
