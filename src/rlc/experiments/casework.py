"""Cases run as engine tasks: each simulated and saved on a worker into a scratch folder, its files sent back.

The worker builds the case from its config (:func:`~rlc.experiments.build.build_case`) and runs
:func:`~rlc.experiments.execute.run_case` into a temporary folder; the files come back in the task's result
and this process writes them, so workers on other machines need no shared file system, and a task that runs
twice (see :mod:`rlc.experiments.engine`) writes nothing twice. :func:`engine_runner` runs the cases of an
experiment this way inside :func:`~rlc.experiments.execute.run_cases` (``rlc compare``): the same transaction,
summary and Ctrl-C handling as a run in this process.
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import tempfile
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

from rlc.atomic import atomic_path
from rlc.errors import DivergenceError
from rlc.experiments.build import CaseSetup, build_case
from rlc.experiments.engine import EngineOptions, run_tasks
from rlc.experiments.execute import CasePlan, Outcome, run_case, run_cases
from rlc.experiments.rundir import RunFolder
from rlc.experiments.schema import CaseConfig, ConfigError, ExperimentConfig
from rlc.sim.keep import KEEP_NONE, KeepPolicy
from rlc.sim.runner import simulate


@dataclass(frozen=True)
class CaseTask:
    """One case to simulate and save: its name, config, the experiment's seed, and the keep policy (None: the
    case's own ``run.keep_every``)."""

    name: str
    case: CaseConfig
    seed: int
    keep: KeepPolicy | None = None


@dataclass(frozen=True)
class CaseFiles:
    """A saved case: status and message of :func:`~rlc.experiments.execute.run_case`, and its files (path
    relative to the case folder → content)."""

    status: str
    message: str
    files: dict[str, bytes]


def setup_of(task: CaseTask) -> CaseSetup:
    """The task's case built, with its keep policy."""
    setup = build_case(task.name, task.case, seed=task.seed)
    return setup if task.keep is None else dataclasses.replace(setup, keep=task.keep)


@contextlib.contextmanager
def saved_case(task: CaseTask) -> Iterator[tuple[str, str, Path]]:
    """Simulate and save a case into a scratch run folder; yield (status, message, case folder), then delete it."""
    setup = setup_of(task)
    with tempfile.TemporaryDirectory(prefix="rlc-case-") as scratch, RunFolder(Path(scratch) / "run") as folder:
        status, message = run_case(task.name, task.case, setup, folder, CasePlan("run", task.case.run.iterations),
                                   progress=None)
        yield status, message, folder.work / task.name


def folder_files(folder: Path) -> dict[str, bytes]:
    """Every file under ``folder``: path relative to it → content."""
    return {str(path.relative_to(folder)): path.read_bytes() for path in sorted(folder.rglob("*")) if path.is_file()}


def save_case(task: CaseTask) -> CaseFiles:
    """Simulate and save a case into a scratch folder (on the worker); return its files."""
    with saved_case(task) as (status, message, folder):
        return CaseFiles(status, message, folder_files(folder))


def write_files(folder: Path, files: dict[str, bytes]) -> None:
    """Write each file into ``folder`` atomically."""
    for name, content in files.items():
        with atomic_path(folder / name) as temporary:
            temporary.write_bytes(content)


def warm_up(task: CaseTask) -> None:
    """Build a case and run one iteration of it: the compiled kernels of its shapes loaded (or compiled) once
    (a divergence ends the iteration early, after the kernels ran)."""
    setup = setup_of(task)
    try:
        simulate(setup.plant, setup.partition, setup.trajectory, iterations=1,
                 **{**setup.simulate_kwargs(), "keep": KEEP_NONE, "truth": None})
    except DivergenceError:
        pass


Progress = Callable[[int, int, str], None]
"""``progress(done, total, status)``: called with ``done = 0`` first, then as each task is delivered."""


def engine_runner(options: EngineOptions, *, notice: Callable[[str], None] = lambda text: None):
    """The cases of a run on the engine, for :func:`~rlc.experiments.execute.run_cases` (``cases_runner=``): each
    case is simulated and saved on a worker, its files put in place in this process's run folder as it arrives.
    Cases that fail are named ``error``; Ctrl-C cancels what runs, the finished cases are kept."""

    def run_all(config: ExperimentConfig, setups: dict[str, CaseSetup], plans: dict[str, CasePlan],
                folder: RunFolder, outcome: Outcome, progress, after_case) -> None:
        for name, plan in plans.items():
            if plan.action != "run" or plan.resume is not None:
                raise ConfigError("--resume", f"case {name!r}: resuming runs in this process, not on the engine")
        tasks = {name: CaseTask(name, case, config.seed) for name, case in config.cases.items()}
        if progress is not None:
            for name, case in config.cases.items():
                progress(name, 0, case.run.iterations, float("nan"))

        def record(name: str, status: str, message: str) -> None:
            outcome.statuses[name] = status
            outcome.messages.append(message)
            if progress is not None:
                total = config.cases[name].run.iterations
                progress(name, total, total, float("nan"))

        def delivered(name: str, saved: CaseFiles) -> None:
            folder.write_case(name, lambda staging: write_files(staging, saved.files))
            record(name, saved.status, saved.message)
            if after_case is not None:
                after_case(folder.work, name)

        first = next(iter(tasks.values()), None)
        try:
            run_tasks(save_case, tasks, options=options, on_result=delivered,
                      on_failure=lambda name, message: record(name, "error", f"{name}: {message}"),
                      prepare=None if first is None else functools.partial(warm_up, first), notice=notice)
        except KeyboardInterrupt:
            for name in tasks:
                outcome.statuses.setdefault(name, "interrupted")
            raise
        outcome.statuses = {name: outcome.statuses[name] for name in tasks if name in outcome.statuses}

    return run_all


def run_cases_on_engine(config: ExperimentConfig, out_dir: str | Path, *, options: EngineOptions,
                        progress=None, notice: Callable[[str], None] = lambda text: None,
                        overwrite: bool = False, finish=None) -> Outcome:
    """Run every case of ``config`` on the engine as one run (``config.toml``, the case folders, ``finish``,
    ``summary.json``: :func:`~rlc.experiments.execute.run_cases` with the cases on the engine)."""
    return run_cases(config, out_dir, progress=progress, overwrite=overwrite, finish=finish,
                     cases_runner=engine_runner(options, notice=notice))
