"""Cases run as engine tasks: each simulated and saved on a worker into a scratch folder, its files sent back.

The worker builds the case from its config (:func:`~rlc.experiments.build.build_case`) and runs
:func:`~rlc.experiments.execute.run_case` into a temporary folder; the files come back in the task's result
and this process writes them, so workers on other machines need no shared file system, and a task that runs
twice (see :mod:`rlc.experiments.engine`) writes nothing twice. :func:`run_cases_on_engine` runs the cases of an
experiment this way (``rlc compare``).
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import tempfile
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

from rlc.atomic import atomic_path, write_text
from rlc.errors import DivergenceError
from rlc.experiments.build import CaseSetup, build_case
from rlc.experiments.engine import EngineOptions, EngineStats, run_tasks
from rlc.experiments.execute import Outcome, run_case
from rlc.experiments.schema import CaseConfig, ExperimentConfig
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
    """Simulate and save a case into a scratch folder; yield (status, message, folder), then delete it."""
    setup = setup_of(task)
    with tempfile.TemporaryDirectory(prefix="rlc-case-") as scratch:
        status, message = run_case(task.name, task.case, setup, Path(scratch), resume=None, progress=None)
        yield status, message, Path(scratch) / task.name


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


def run_cases_on_engine(config: ExperimentConfig, out_dir: str | Path, *, options: EngineOptions,
                        progress: Progress | None = None, notice: Callable[[str], None] = lambda text: None
                        ) -> tuple[Outcome, EngineStats | None]:
    """Run every case of ``config`` on the engine and save it in ``out_dir/<case>/`` (with ``config.toml``), as
    :func:`~rlc.experiments.execute.run_cases` does in this process. Ctrl-C cancels what runs and marks the
    cases not finished ``interrupted``; the finished ones are saved."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    write_text(out_dir / "config.toml", config.to_toml())
    tasks = {name: CaseTask(name, case, config.seed) for name, case in config.cases.items()}
    outcome = Outcome()
    total = len(tasks)
    if progress is not None:
        progress(0, total, "")

    def record(name: str, status: str, message: str) -> None:
        outcome.statuses[name] = status
        outcome.messages.append(message)
        if progress is not None:
            progress(len(outcome.statuses), total, status)

    def delivered(name: str, saved: CaseFiles) -> None:
        write_files(out_dir / name, saved.files)
        record(name, saved.status, saved.message)

    first = next(iter(tasks.values()), None)
    stats = None
    try:
        stats = run_tasks(save_case, tasks, options=options, on_result=delivered,
                          on_failure=lambda name, message: record(name, "error", f"{name}: {message}"),
                          prepare=None if first is None else functools.partial(warm_up, first), notice=notice)
    except KeyboardInterrupt:
        for name in tasks:
            outcome.statuses.setdefault(name, "interrupted")
    ordered = {name: outcome.statuses[name] for name in tasks if name in outcome.statuses}
    outcome.statuses = ordered
    return outcome, stats

