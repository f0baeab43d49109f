"""The shipped Panda-on-MuJoCo experiment: RLC learns what PD feedback with the same gains cannot."""

from __future__ import annotations

import pytest

from rlc import simulate
from rlc.experiments.build import build_case
from rlc.experiments.schema import load
from rlc.sim.keep import KEEP_NONE


@pytest.mark.slow
def test_panda_on_mujoco_rlc_beats_pd_by_far():
    experiment = load("examples/panda_mujoco.toml")
    worst = {}
    for name in ("rlc", "pd"):
        case = experiment.cases[name]
        setup = build_case(name, case, seed=experiment.seed)
        run = simulate(setup.plant, setup.partition, setup.trajectory, iterations=case.run.iterations,
                       **{**setup.simulate_kwargs(), "keep": KEEP_NONE})
        worst[name] = run.max_abs_e.max(axis=1)
    assert len(worst["rlc"]) == 30
    assert worst["rlc"][-1] <= worst["rlc"][0] / 10.0  # at least 10× down from the first period
    assert worst["rlc"][-1] < worst["pd"].min()  # and below what PD with the same gains reaches
