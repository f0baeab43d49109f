"""The [sweep] table: grid and random points, their ids, and bad input refused before anything runs."""

from __future__ import annotations

import math
import tomllib

import numpy as np
import pytest
from typer.testing import CliRunner

from rlc.cli import app
from rlc.experiments.schema import ConfigError
from rlc.experiments.sweepconfig import resolve_sweep

BASE = """
name = "s"
[run]
iterations = 3
keep_every = 0
"""


def sweep_of(text: str, *, build: bool = False):
    return resolve_sweep(tomllib.loads(BASE + text), build=build)


def test_a_grid_is_every_combination_with_the_values_applied():
    sweep = sweep_of("""
[sweep]
grid."controller.beta_ff" = [1.0, 2.0, 4.0]
grid.run.sample_period_s = [0.001, 0.002]
""", build=True)
    combos = [(p.values["controller.beta_ff"], p.values["run.sample_period_s"]) for p in sweep.points]
    assert combos == [(b, t) for b in (1.0, 2.0, 4.0) for t in (0.001, 0.002)]
    assert sweep.keys == ("controller.beta_ff", "run.sample_period_s")
    for point in sweep.points:
        case = sweep.cases[point.id]
        assert case.controller.beta_ff == point.values["controller.beta_ff"]
        assert case.run.sample_period_s == point.values["run.sample_period_s"]
        assert case.run.iterations == 3  # the base still applies
    assert len({p.id for p in sweep.points}) == 6


def test_random_draws_stay_in_their_distribution_and_extend_without_changing():
    text = """
[sweep]
samples = {n}
seed = 5
[sweep.random]
"plant.true_scale.m2" = {{ distribution = "uniform", low = 0.5, high = 1.5 }}
"controller.beta_ff" = {{ distribution = "log-uniform", low = 1.0, high = 100.0 }}
"controller.beta_fb" = {{ distribution = "normal", mean = 10.0, std = 1.0 }}
"controller.switching" = {{ distribution = "choice", values = ["sat", "tanh"] }}
"""
    sweep = sweep_of(text.format(n=2000))
    m2 = np.array([p.values["plant.true_scale.m2"] for p in sweep.points])
    beta = np.array([p.values["controller.beta_ff"] for p in sweep.points])
    fb = np.array([p.values["controller.beta_fb"] for p in sweep.points])
    switching = [p.values["controller.switching"] for p in sweep.points]
    assert m2.min() >= 0.5 and m2.max() < 1.5 and abs(m2.mean() - 1.0) < 0.03
    assert beta.min() >= 1.0 and beta.max() < 100.0
    assert abs(np.mean(np.log10(beta) < 1.0) - 0.5) < 0.05  # log-uniform: each decade equally likely
    assert abs(fb.mean() - 10.0) < 0.1 and abs(fb.std() - 1.0) < 0.1
    assert set(switching) == {"sat", "tanh"} and abs(switching.count("sat") / 2000 - 0.5) < 0.05
    assert {p.id for p in sweep_of(text.format(n=10)).points} <= {p.id for p in sweep.points}
    assert [p.values for p in sweep_of(text.format(n=10)).points] == [p.values for p in sweep.points[:10]]


def test_also_keys_take_the_same_draw_and_cells_share_the_draws():
    sweep = sweep_of("""
[sweep]
samples = 3
grid."controller.beta_ff" = [5.0, 10.0]
random."plant.true_scale.f_c" = { distribution = "uniform", low = 0.5, high = 1.5, also = ["plant.true_scale.f_s"] }
""")
    assert len(sweep.points) == 6
    for point in sweep.points:
        scale = sweep.cases[point.id].plant.true_scale
        assert scale["f_c"] == scale["f_s"] == point.values["plant.true_scale.f_c"]
    draws = [p.values["plant.true_scale.f_c"] for p in sweep.points]
    assert draws[:3] == draws[3:]  # common random numbers across the grid's cells


def test_repeated_values_get_distinct_ids():
    sweep = sweep_of('[sweep]\ngrid."controller.beta_ff" = [5.0, 5.0]\n')
    first, second = (p.id for p in sweep.points)
    assert second == f"{first}-1"


@pytest.mark.parametrize(("text", "path", "reason"), [
    ('[sweep]\ngrid."controller.beta_fff" = [1.0]', "sweep.grid.controller.beta_fff", "did you mean 'beta_ff'"),
    ('[sweep]\ngrid."controlr.beta_ff" = [1.0]', "sweep.grid.controlr.beta_ff", "did you mean 'controller'"),
    ('[sweep]\ngrid."controller.beta_ff" = [1.0, -2.0]', "sweep.grid.controller.beta_ff", "value -2.0"),
    ('[sweep]\ngrid."controller.beta_ff" = []', "sweep.grid.controller.beta_ff", "at least one value"),
    ('[sweep]\ngrid."controller.beta_ff" = [1.0, "x"]', "sweep.grid.controller.beta_ff", "all be numbers"),
    ('[sweep]\ngrid."controller.beta_ff" = [1.0, nan]', "sweep.grid.controller.beta_ff", "finite"),
    ("[sweep]\nseed = 3", "sweep", "a grid"),
    ('[sweep]\ngrid."controller.beta_ff" = [1.0]\nsamples = 3', "sweep.samples", "give random keys"),
    ('[sweep]\nrandom."controller.beta_ff" = { distribution = "uniform", low = 1, high = 2 }', "sweep.samples",
     "need samples"),
    ('[sweep]\nsamples = 2\nrandom."controller.beta_ff" = { distribution = "gamma", low = 1 }',
     "sweep.random.controller.beta_ff", "unknown distribution 'gamma'"),
    ('[sweep]\nsamples = 2\nrandom."controller.beta_ff" = { distribution = "uniform", low = 2, high = 1 }',
     "sweep.random.controller.beta_ff", "low < high"),
    ('[sweep]\nsamples = 2\nrandom."controller.beta_ff" = { distribution = "log-uniform", low = 0, high = 1 }',
     "sweep.random.controller.beta_ff.low", "greater than 0"),
    ('[sweep]\nsamples = 2\nrandom."controller.beta_ff" = { distribution = "normal", mean = 1, sd = 1 }',
     "sweep.random.controller.beta_ff.sd", "unknown key (did you mean 'std'?)"),
    ('[sweep]\nsamples = 50\nrandom."plant.true_scale.m2" = { distribution = "normal", mean = 0.1, std = 1 }',
     "sweep.random.plant.true_scale.m2", "must be finite, > 0"),
    ('[sweep]\ngrid."run.sample_period_s" = [0.001, 0.0007]', "sweep.grid.run.sample_period_s",
     "whole multiple"),
    ('[sweep]\ngird."controller.beta_ff" = [1.0]', "sweep.gird", "unknown key (did you mean 'grid'?)"),
    ('[sweep]\nkeep = "everything"\ngrid."controller.beta_ff" = [1.0]', "sweep.keep", "summary"),
])
def test_bad_sweeps_are_refused_naming_the_key(text, path, reason):
    with pytest.raises(ConfigError) as caught:
        sweep_of(text, build=True)
    assert caught.value.path == path, str(caught.value)
    assert reason in caught.value.reason


def test_a_config_of_several_cases_names_the_swept_one(tmp_path):
    text = '[cases.a]\n[cases.b]\nrun.iterations = 7\n[sweep]\ngrid."controller.beta_ff" = [1.0]\n'
    with pytest.raises(ConfigError, match="name the one to sweep"):
        sweep_of(text)
    sweep = sweep_of(text + 'case = "b"\n')
    assert sweep.cases[sweep.points[0].id].run.iterations == 7


def test_the_command_refuses_bad_input_with_exit_2_and_no_traceback(tmp_path):
    config = tmp_path / "bad.toml"
    config.write_text(BASE + '[sweep]\ngrid."controller.beta_ff" = [1.0, -2.0]\n')
    result = CliRunner().invoke(app, ["sweep", str(config), "--out", str(tmp_path / "o"), "--quiet"])
    assert result.exit_code == 2
    assert "sweep.grid.controller.beta_ff: value -2.0" in " ".join(result.output.split())
    assert "Traceback" not in result.output and not (tmp_path / "o").exists()
    both = CliRunner().invoke(app, ["sweep", "examples/sweep_gains.toml", "--out", str(tmp_path / "o"), "--workers",
                                    "2", "--scheduler", "tcp://127.0.0.1:1"])
    assert both.exit_code == 2 and "not both" in both.output
    unreachable = CliRunner().invoke(app, ["sweep", "examples/sweep_gains.toml", "--out", str(tmp_path / "o"),
                                           "--scheduler", "tcp://127.0.0.1:1", "--quiet"])
    assert unreachable.exit_code == 2 and "cannot reach a Dask scheduler" in unreachable.output


def test_the_shipped_studies_have_the_promised_size():
    from rlc.experiments.sweepconfig import load_sweep

    gains = load_sweep("examples/sweep_gains.toml")
    assert set(gains.section.grid) == {"controller.beta_ff", "run.sample_period_s"}
    assert len(gains.section.grid["controller.beta_ff"]) >= 8 and len(gains.section.grid["run.sample_period_s"]) >= 6
    assert gains.base.plant.kind == "two_link" and gains.base.run.iterations == 50
    payload = load_sweep("examples/montecarlo_payload.toml")
    assert len(payload.points) >= 200 and payload.base.run.iterations == 100
    assert payload.base.controller == type(payload.base.controller)()  # the default law
    for point in payload.points:
        scale = payload.cases[point.id].plant.true_scale
        assert set(scale) >= {"m2", "f_c", "f_v"}
        assert all(0.5 <= factor <= 1.5 for factor in scale.values())
    assert math.isclose(min(p.values["plant.true_scale.m2"] for p in payload.points), 0.5, abs_tol=0.02)


SWEPT_CASE = """
name = "s"
[run]
iterations = 3
[cases.a.run]
iterations = 4
[sweep]
case = "a"
[sweep.grid]
controller.beta_ff = [1.0, 2.0]
"""


def test_a_base_set_reaches_every_point_and_a_swept_key_or_an_unknown_case_is_refused(tmp_path):
    """As in ``rlc run``: ``--set run.iterations=2`` wins over the case's own 4 in every point."""
    from rlc.experiments.sweepconfig import load_sweep

    path = tmp_path / "s.toml"
    path.write_text(SWEPT_CASE)
    study = load_sweep(path, overrides=["run.iterations=2"], build=False)
    assert [case.run.iterations for case in study.cases.values()] == [2, 2]
    assert sorted(case.controller.beta_ff for case in study.cases.values()) == [1.0, 2.0]
    assert [case.run.iterations for case in load_sweep(path, build=False).cases.values()] == [4, 4]
    with pytest.raises(ConfigError, match=r"^--set controller\.beta_ff: sets 'controller\.beta_ff', which the sweep"):
        load_sweep(path, overrides=["controller.beta_ff=3"], build=False)
    with pytest.raises(ConfigError, match=r"^cases\.b: no such case"):
        load_sweep(path, overrides=["cases.b.run.iterations=2"], build=False)
    path.write_text(SWEPT_CASE.replace("[cases.a.run]", "[cases.b]\n[cases.a.run]"))  # b is not swept
    study = load_sweep(path, overrides=["cases.b.controller.beta_ff=3"], build=False)
    assert study.experiment.cases["b"].controller.beta_ff == 3.0
