"""Run one case of a shipped config to its end (or its divergence): the tests of the README's long-run claims."""

from __future__ import annotations

from rlc import simulate
from rlc.errors import DivergenceError
from rlc.experiments.build import build_case
from rlc.experiments.schema import load
from rlc.sim.keep import KEEP_NONE


def run(config: str, case: str, *, iterations: int | None = None, overrides: tuple[str, ...] = ()):
    """(worst-channel max error per iteration, memory RMS per iteration, diverged at) of one case."""
    experiment = load(config, overrides=list(overrides))
    setup = build_case(case, experiment.cases[case], seed=experiment.seed)
    kwargs = {**setup.simulate_kwargs(), "keep": KEEP_NONE, "truth": None}
    count = iterations or experiment.cases[case].run.iterations
    try:
        result = simulate(setup.plant, setup.partition, setup.trajectory, iterations=count, **kwargs)
        diverged = None
    except DivergenceError as error:
        result, diverged = error.result, error.iteration
    return result.max_abs_e.max(axis=1), result.metrics["memory_rms"], diverged


def stays_bounded(*args, **kwargs) -> bool:
    """Whether ``simulate(*args, **kwargs)`` runs to its end without a divergence."""
    try:
        simulate(*args, **kwargs)
    except DivergenceError:
        return False
    return True
