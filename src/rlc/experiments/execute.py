"""Run every case of an experiment, save its results, then draw the figures and write the report.

A case that diverges is saved with the iterations it completed and marked ``diverged``; the other cases still
run. Ctrl-C saves the iterations completed so far, marks the case ``interrupted`` and stops.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from rlc.atomic import write_text
from rlc.errors import DivergenceError
from rlc.experiments.build import CaseSetup, build_case
from rlc.experiments.plots import plot_results
from rlc.experiments.report import write_report
from rlc.experiments.schema import CaseConfig, ConfigError, ExperimentConfig
from rlc.experiments.storage import CaseMeta, read_case, write_case
from rlc.sim.results import RunResult
from rlc.sim.runner import RunInterrupted, RunStart, simulate
from rlc.trajectory import fingerprint, reference_samples

Progress = Callable[[str, int, int, float], None]
"""``progress(case, done, total, current_max_error)``: called with ``done = 0`` when a case starts, then after
each iteration."""


@dataclass
class Outcome:
    """What an experiment did: status per case (``completed``, ``diverged``, ``interrupted``) and messages."""

    statuses: dict[str, str] = field(default_factory=dict)
    messages: list[str] = field(default_factory=list)

    @property
    def diverged(self) -> bool:
        return "diverged" in self.statuses.values()

    @property
    def interrupted(self) -> bool:
        return "interrupted" in self.statuses.values()


@dataclass(frozen=True)
class Resume:
    """What a saved case continues from."""

    memory: np.ndarray
    state: np.ndarray
    next_iteration: int


def validate(config: ExperimentConfig) -> dict[str, CaseSetup]:
    """Build every case (checking every combination) before anything runs."""
    return {name: build_case(name, case, seed=config.seed) for name, case in config.cases.items()}


def _fingerprint(setup: CaseSetup) -> str:
    times = np.arange(setup.n_samples + 1) * setup.options.sample_period
    reference = reference_samples(setup.trajectory, times, setup.plant.order)
    return fingerprint(reference, setup.options.sample_period, setup.partition.n_learned)


def load_resume(resume_dir: Path, name: str, setup: CaseSetup) -> Resume:
    """The saved memory and state of case ``name``, checked against this case's shapes and trajectory."""
    path = resume_dir / name / "trials.h5"
    if not path.exists():
        raise ConfigError(f"--resume {resume_dir}", f"no saved case {name!r} ({path} does not exist)")
    saved = read_case(path)
    shape = setup.controller.memory_shape(setup.n_samples, setup.partition)
    memory = saved["memory_final"]
    if memory.shape != shape:
        raise ConfigError(f"--resume {resume_dir}",
                          f"case {name!r}: saved memory has shape {memory.shape}, this case needs {shape}")
    if saved["attrs"]["trajectory_fingerprint"] != _fingerprint(setup):
        raise ConfigError(f"--resume {resume_dir}",
                          f"case {name!r}: the saved memory was learned on another trajectory or sampling period")
    return Resume(memory, saved["final_state"], int(saved["attrs"]["next_iteration"]))


def run_case(name: str, case: CaseConfig, setup: CaseSetup, out_dir: Path, *, resume: Resume | None,
             progress: Progress | None) -> tuple[str, str]:
    """Simulate one case and save it; returns (status, message)."""
    total = case.run.iterations

    def report(i: int, metrics: dict) -> None:
        if progress is not None:
            start = resume.next_iteration if resume else 0
            progress(name, i - start + 1, total, float(np.max(metrics["max_abs_e"])))

    if progress is not None:
        progress(name, 0, total, float("nan"))
    started = time.perf_counter()
    status, message = "completed", f"{name}: completed {total} iteration(s)"
    try:
        start = RunStart(resume.memory, resume.state if case.run.mode != "reset" else None,
                         resume.next_iteration) if resume else None
        result: RunResult = simulate(setup.plant, setup.partition, setup.trajectory, iterations=total, start=start,
                                     on_iteration=report, **setup.simulate_kwargs())
    except DivergenceError as error:
        result, status, message = error.result, "diverged", f"{name}: {error}"
    except RunInterrupted as error:
        result, status, message = error.result, "interrupted", f"{name}: {error}"
    elapsed = time.perf_counter() - started
    names = setup.partition.parameter_names() if hasattr(setup.partition, "parameter_names") else ()
    meta = CaseMeta(name, case.run.mode, status, setup.trajectory.duration, _fingerprint(setup),
                    setup.plant.signals, case.run.epsilon, elapsed,
                    names if setup.controller.learns_over_time(setup.n_samples, setup.partition) else ())
    gamma = setup.truth.gamma(np.arange(setup.n_samples) * setup.options.sample_period) if setup.truth else None
    write_case(out_dir / name, result, meta, gamma_true=gamma)
    return status, message


def run_experiment(config: ExperimentConfig, out_dir: str | Path, *, resume_dir: str | Path | None = None,
                   progress: Progress | None = None, setups: dict[str, CaseSetup] | None = None) -> Outcome:
    """Validate, run and save every case, then draw figures and write ``report.md`` and ``config.toml``.
    ``setups`` are the cases already built by :func:`validate` (built here otherwise)."""
    outcome = run_cases(config, out_dir, resume_dir=resume_dir, progress=progress, setups=setups)
    finish(Path(out_dir), list(outcome.statuses), config)
    return outcome


def run_cases(config: ExperimentConfig, out_dir: str | Path, *, resume_dir: str | Path | None = None,
              progress: Progress | None = None, setups: dict[str, CaseSetup] | None = None) -> Outcome:
    """Validate, run and save every case (``config.toml`` and the case folders), without figures or report."""
    out_dir = Path(out_dir)
    setups = validate(config) if setups is None else setups
    resumes = {name: load_resume(Path(resume_dir), name, setup) for name, setup in setups.items()} if resume_dir \
        else {}
    out_dir.mkdir(parents=True, exist_ok=True)
    write_text(out_dir / "config.toml", config.to_toml())
    outcome = Outcome()
    for name, case in config.cases.items():
        status, message = run_case(name, case, setups[name], out_dir, resume=resumes.get(name), progress=progress)
        outcome.statuses[name] = status
        outcome.messages.append(message)
        if status == "interrupted":
            break
    return outcome


def finish(out_dir: Path, case_names: list[str], config: ExperimentConfig) -> None:
    """Figures and report of the saved cases."""
    plot_results(out_dir, case_names)
    write_report(out_dir, case_names, title=f"rlc experiment: {config.name}", description=config.description)
