"""Run every case of an experiment as one transaction, save its results, draw the figures, write the report.

A case that diverges is saved with the iterations it completed and marked ``diverged``; the other cases still
run. Ctrl-C saves the iterations completed so far, marks the case ``interrupted`` and stops. How the output
folder is protected (lock, staging, renames, ``summary.json`` last) is :mod:`rlc.experiments.rundir`; what
``--resume`` continues is :func:`plan_cases`.
"""

from __future__ import annotations

import shutil
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from rlc.atomic import deferred_interrupts, write_text
from rlc.errors import DivergenceError, FiguresFailed, RecordError
from rlc.experiments.build import CaseSetup, build_case, system_file
from rlc.experiments.rundir import RunFolder, check_output_path
from rlc.experiments.schema import CaseConfig, ConfigError, ExperimentConfig
from rlc.experiments.storage import CaseMeta, case_config_of, read_case, records_remembered, write_case
from rlc.experiments.summary import case_summary, read_summary, source_revision, utc_now, write_summary
from rlc.sim.results import RunResult
from rlc.sim.runner import RunInterrupted, RunStart, simulate
from rlc.trajectory import fingerprint, reference_samples

Progress = Callable[[str, int, int, float], None]
"""``progress(case, done, total, current_max_error)``: called with ``done = 0`` when a case starts, then after
each iteration."""
Finish = Callable[[Path, list[str]], None]
"""``finish(folder, case_names)``: figures and report of the saved cases, drawn before the run is committed."""
RESUMED_SECTIONS = ("plant", "partition", "controller")
"""What a resumed case must share with the saved one (unless ``--resume-anyway``)."""


class WriteFailed(RecordError):
    """The run could not write its results (full disk, permissions, ...); ``str`` names the file and reason,
    ``state`` says what the output folder holds now."""

    def __init__(self, message: str, *, state: str) -> None:
        super().__init__(message)
        self.state = state


@dataclass
class Outcome:
    """What an experiment did: status per case (``completed``, ``diverged``, ``interrupted``), messages, and
    where the results are (``folder``) with a line saying what that folder holds (``state``)."""

    statuses: dict[str, str] = field(default_factory=dict)
    messages: list[str] = field(default_factory=list)
    folder: Path | None = None
    state: str = ""
    stopped: bool = False
    figures_interrupted: bool = False
    figure_failures: list[str] = field(default_factory=list)

    @property
    def diverged(self) -> bool:
        return "diverged" in self.statuses.values()

    @property
    def cases_interrupted(self) -> bool:
        """Ctrl-C stopped the cases (a case is interrupted or did not run)."""
        return self.stopped or "interrupted" in self.statuses.values()

    @property
    def interrupted(self) -> bool:
        """Ctrl-C stopped the run, in its cases or while it drew the figures."""
        return self.cases_interrupted or self.figures_interrupted


@dataclass(frozen=True)
class Resume:
    """What a saved case continues from: its memory, end state, next iteration and whole saved record."""

    memory: np.ndarray
    state: np.ndarray
    next_iteration: int
    history: dict | None = None


@dataclass(frozen=True)
class CasePlan:
    """What this run does with one case: ``run`` it (from ``resume`` if given) for ``iterations``, or ``keep``
    the saved record in ``source`` as it is."""

    action: str
    iterations: int
    resume: Resume | None = None
    source: Path | None = None


def validate(config: ExperimentConfig) -> dict[str, CaseSetup]:
    """Build every case (checking every combination and the size estimates) before anything runs."""
    return {name: build_case(name, case, seed=config.seed) for name, case in config.cases.items()}


def _fingerprint(setup: CaseSetup) -> str:
    times = np.arange(setup.n_samples + 1) * setup.options.sample_period
    reference = reference_samples(setup.trajectory, times, setup.plant.order)
    return fingerprint(reference, setup.options.sample_period, setup.partition.n_learned)


def load_resume(resume_dir: Path, name: str, setup: CaseSetup, case: CaseConfig | None = None, *,
                anyway: bool = False) -> Resume:
    """The saved record of case ``name``, checked against this case: the controller's memory shape, the
    trajectory and sampling, and (unless ``anyway``) the plant, partition and controller of its config."""
    path = resume_dir / name / "trials.h5"
    if not path.exists():
        raise ConfigError(f"--resume {resume_dir}", f"no saved case {name!r} ({path} does not exist)")
    try:
        saved = read_case(path)
    except RecordError as error:
        raise ConfigError(f"--resume {resume_dir}", str(error)) from None
    shape = setup.controller.memory_shape(setup.n_samples, setup.partition)
    memory = saved["memory_final"]
    if memory.shape != shape:
        raise ConfigError(f"--resume {resume_dir}",
                          f"case {name!r}: saved memory has shape {memory.shape}, this case's controller needs "
                          f"{shape}")
    if saved["attrs"]["trajectory_fingerprint"] != _fingerprint(setup):
        raise ConfigError(f"--resume {resume_dir}",
                          f"case {name!r}: the saved memory was learned on another trajectory or sampling period")
    if case is not None and not anyway:
        difference = config_difference(case_config_of(saved), case.model_dump(mode="json"), RESUMED_SECTIONS)
        if difference is not None:
            key, old, new = difference
            raise ConfigError(f"cases.{name}.{key}", f"is {new!r} now but {old!r} in the run saved in {resume_dir}: "
                                                     "a memory learned on another plant, partition or controller; "
                                                     "pass --resume-anyway to continue it all the same")
    return Resume(memory, saved["final_state"], int(saved["attrs"]["next_iteration"]), saved)


def config_difference(old: dict, new: dict, sections: tuple[str, ...]) -> tuple[str, object, object] | None:
    """The first key path within ``sections`` whose value differs between two dumped case configs, with the
    old and new values; None if they agree (a record without a saved config agrees with anything)."""
    if not old:
        return None

    def walk(a: object, b: object, path: str) -> tuple[str, object, object] | None:
        if isinstance(a, dict) and isinstance(b, dict):
            for key in sorted(set(a) | set(b)):
                found = walk(a.get(key), b.get(key), f"{path}.{key}" if path else key)
                if found is not None:
                    return found
            return None
        return None if a == b else (path, a, b)

    for section in sections:
        found = walk(old.get(section), new.get(section), section)
        if found is not None:
            return found
    return None


def plan_cases(config: ExperimentConfig, setups: dict[str, CaseSetup], resume_dir: Path | None, *,
               anyway: bool = False) -> dict[str, CasePlan]:
    """What to do with each case.

    Without ``resume_dir`` every case runs its ``run.iterations``. With it:

    * the saved run ended (``summary.json``): every case continues learning for ``run.iterations`` more;
    * the saved run was interrupted (or killed): a case that finished is kept as it is, an interrupted case
      continues up to the iterations its run planned, a case that never started runs from scratch.
    """
    if resume_dir is None:
        return {name: CasePlan("run", case.run.iterations) for name, case in config.cases.items()}
    if not (resume_dir / "config.toml").is_file():
        raise ConfigError(f"--resume {resume_dir}", "not an rlc output folder (no config.toml)")
    try:
        summary = read_summary(resume_dir)
    except RecordError as error:
        raise ConfigError(f"--resume {resume_dir}", str(error)) from None
    finished_run = summary is not None and summary["status"] != "interrupted"
    plans = {}
    for name, case in config.cases.items():
        folder = resume_dir / name
        if not (folder / "trials.h5").exists():
            if finished_run:
                raise ConfigError(f"--resume {resume_dir}", f"no saved case {name!r} ({folder / 'trials.h5'} does "
                                                            "not exist)")
            plans[name] = CasePlan("run", case.run.iterations)
            continue
        resume = load_resume(resume_dir, name, setups[name], case, anyway=anyway)
        attrs = resume.history["attrs"]
        if finished_run:
            plans[name] = CasePlan("run", case.run.iterations, resume)
        elif attrs["status"] == "interrupted" and int(attrs.get("planned_iterations", 0)) > resume.next_iteration:
            plans[name] = CasePlan("run", int(attrs["planned_iterations"]) - resume.next_iteration, resume)
        else:
            plans[name] = CasePlan("keep", 0, None, folder)
    return plans


def run_case(name: str, case: CaseConfig, setup: CaseSetup, folder: RunFolder, plan: CasePlan, *,
             progress: Progress | None) -> tuple[str, str]:
    """Simulate one case and save its record into ``folder``; returns (status, message)."""
    total = plan.iterations
    resume = plan.resume
    first = resume.next_iteration if resume else 0

    def report(i: int, metrics: dict) -> None:
        if progress is not None:
            progress(name, i - first + 1, total, float(np.max(metrics["max_abs_e"])))

    if progress is not None:
        progress(name, 0, total, float("nan"))
    started = time.perf_counter()
    status, message = "completed", f"{name}: completed {total} iteration(s)"
    try:
        start = RunStart(resume.memory, resume.state if case.run.mode != "reset" else None, first) if resume \
            else None
        result: RunResult = simulate(setup.plant, setup.partition, setup.trajectory, iterations=total, start=start,
                                     on_iteration=report, **setup.simulate_kwargs())
    except DivergenceError as error:
        result, status, message = error.result, "diverged", f"{name}: {error}"
    except RunInterrupted as error:
        result, status, message = error.result, "interrupted", f"{name}: {error}"
    elapsed = time.perf_counter() - started
    learns = setup.controller.learns_over_time(setup.n_samples, setup.partition)
    names = setup.partition.parameter_names() if learns and hasattr(setup.partition, "parameter_names") else ()
    meta = CaseMeta(name, case.run.mode, status, setup.trajectory.duration, _fingerprint(setup),
                    setup.plant.signals, case.run.epsilon, elapsed, tuple(names), learns, first, first + total,
                    case.controller.kind, case.model_dump_json())
    gamma = setup.truth.gamma(np.arange(setup.n_samples) * setup.options.sample_period) \
        if setup.truth and learns else None
    source = system_file(case)

    def writer(staging: Path) -> None:
        write_case(staging, result, meta, gamma_true=gamma, history=resume.history if resume else None)
        if source is not None:
            shutil.copyfile(source, staging / "system.py")

    folder.write_case(name, writer)
    return status, message


def run_experiment(config: ExperimentConfig, out_dir: str | Path, *, resume_dir: str | Path | None = None,
                   progress: Progress | None = None, setups: dict[str, CaseSetup] | None = None,
                   overwrite: bool = False, resume_anyway: bool = False, figures: str = "default",
                   on_phase: Callable[[str], None] | None = None, drawer=None) -> Outcome:
    """Validate, run and save every case, then draw figures and write ``report.md`` and ``summary.json``.
    ``setups`` are the cases already built by :func:`validate` (built here otherwise); ``figures`` is
    ``default``, ``all`` or ``none`` (:data:`rlc.experiments.figures.FIGURE_SETS`), drawn in this process unless
    ``drawer`` is a :class:`~rlc.experiments.figures.FigureDrawer` with a worker (as the CLI passes: a worker
    process re-imports the main module, which a script without an ``if __name__ == "__main__"`` guard would
    run again)."""
    from rlc.experiments.figures import FigureDrawer

    drawer = FigureDrawer(figures, parallel=False) if drawer is None else drawer
    drawer.start()

    def finish_run(folder: Path, names: list[str]) -> None:
        if on_phase is not None and drawer.count(len(names)):
            on_phase(f"drawing {drawer.count(len(names))} figure(s)")
        try:
            _figures_then_report(drawer, folder, names, config, progress=progress)
        except KeyboardInterrupt:  # stop the worker and drop its unfinished figures before the run is put in place
            drawer.close()
            raise

    order = list(config.cases)

    def after_case(folder: Path, name: str) -> None:  # the last case's figures come with the summary page
        drawer.submit(folder, name, summary_of=order if name == order[-1] else None)

    try:
        return run_cases(config, out_dir, resume_dir=resume_dir, progress=progress, setups=setups,
                         overwrite=overwrite, resume_anyway=resume_anyway, finish=finish_run,
                         after_case=after_case, report=lambda folder, names: finish_report(folder, names, config))
    finally:
        drawer.close()


def run_cases(config: ExperimentConfig, out_dir: str | Path, *, resume_dir: str | Path | None = None,
              progress: Progress | None = None, setups: dict[str, CaseSetup] | None = None,
              overwrite: bool = False, resume_anyway: bool = False, finish: Finish | None = None,
              after_case: Callable[[Path, str], None] | None = None, report: Finish | None = None,
              cases_runner: Callable[..., None] | None = None) -> Outcome:
    """Validate, plan and run every case as one transaction: ``config.toml``, the case folders, then
    ``finish(folder, names)`` (figures and report, if given) and ``summary.json``. ``after_case(folder, name)``
    is called as each case is saved; ``report(folder, names)`` writes the report alone when Ctrl-C stopped the
    run before or during ``finish``. ``cases_runner(config, setups, plans, folder, outcome, progress,
    after_case)`` runs and saves the cases (default: one after the other in this process; the engine's is
    :func:`rlc.experiments.casework.engine_runner`).

    Raises
    ------
    ConfigError, RecordError
        Bad input (the folder holds another run, a resume that does not fit), before anything ran.
    WriteFailed
        A write failed (full disk, ...); the output folder holds what :attr:`WriteFailed.state` says.
    """
    started_utc = utc_now()
    out_path = check_output_path(Path(out_dir))
    setups = validate(config) if setups is None else setups
    resume_path = check_output_path(Path(resume_dir), "--resume") if resume_dir is not None else None
    if resume_path is not None and not resume_path.is_dir():
        raise ConfigError(f"--resume {resume_dir}", "no such folder")
    plans = plan_cases(config, setups, resume_path, anyway=resume_anyway)
    folder = RunFolder(out_path, replace=overwrite, in_place=resume_path == out_path)
    folder.open()
    outcome = Outcome(folder=out_path)
    revision = _in_background(source_revision)
    try:
        try:
            write_text(folder.work / "config.toml", config.to_toml())
            (cases_runner or _run_all)(config, setups, plans, folder, outcome, progress, after_case)
        except KeyboardInterrupt:
            outcome.stopped = True  # what ran is saved; the case in progress is marked by _run_all
        names = [name for name in config.cases if (folder.work / name / "trials.h5").exists()]
        with records_remembered():  # the records are written: the report and the summary read each once
            if not outcome.interrupted and finish is not None:
                try:
                    finish(folder.work, names)
                except KeyboardInterrupt:
                    outcome.figures_interrupted = True
                except FiguresFailed as error:  # the results and the report stand; the command names the figures
                    outcome.figure_failures = error.failures
            try:
                with deferred_interrupts():
                    _close_run(config, folder, outcome, names, report, started_utc, revision())
            except KeyboardInterrupt:
                pass  # Ctrl-C while the run's last files were written: they are written; nothing is left to stop
    except KeyboardInterrupt:
        folder.discard()
        raise
    except OSError as error:
        folder.discard()
        raise WriteFailed(f"cannot write {error.filename or out_path}: {error.strerror or error}",
                          state=_failure_state(out_path, folder, config)) from None
    finally:
        folder.close()
    return outcome


def _in_background(function: Callable[[], object]) -> Callable[[], object]:
    """Start ``function()`` in a thread; the returned callable waits for its result."""
    result: list[object] = []
    thread = threading.Thread(target=lambda: result.append(function()), daemon=True)
    thread.start()

    def wait() -> object:
        thread.join()
        return result[0] if result else None

    return wait


def _close_run(config: ExperimentConfig, folder: RunFolder, outcome: Outcome, names: list[str],
               report: Finish | None, started_utc: str, revision: str | None) -> None:
    """The report of an interrupted run, ``summary.json``, and the run put in place (or kept aside)."""
    out_path = folder.path
    if outcome.interrupted and report is not None:
        report(folder.work, names)
    cases = {name: case_summary(data, _verdict(data)) for name, data in _records(folder.work, names)}
    write_summary(folder.work, start_utc=started_utc, cases=cases, revision=revision,
                  interrupted=outcome.cases_interrupted)
    if outcome.cases_interrupted and folder.replace:
        kept = folder.abandon()
        outcome.state = (f"{out_path} still holds the previous run, unchanged; this interrupted run is saved in "
                         f"{kept} (continue it with --resume {kept})")
    else:
        folder.commit()
        outcome.state = _state_line(out_path, outcome, names, config)


def _run_all(config: ExperimentConfig, setups: dict[str, CaseSetup], plans: dict[str, CasePlan],
             folder: RunFolder, outcome: Outcome, progress: Progress | None,
             after_case: Callable[[Path, str], None] | None) -> None:
    for name, case in config.cases.items():
        plan = plans[name]
        try:
            if plan.action == "keep":
                if plan.source.resolve() != (folder.work / name).resolve():
                    folder.write_case(name, lambda staging, source=plan.source: _copy_case(source, staging))
                status, message = read_case(folder.work / name / "trials.h5", signals=False)["attrs"]["status"], \
                    f"{name}: kept as saved (finished before the interruption)"
            else:
                status, message = run_case(name, case, setups[name], folder, plan, progress=progress)
        except KeyboardInterrupt:
            saved = folder.work / name / "trials.h5"
            if saved.exists() and plan.action == "run":  # held until its record was in place
                status = read_case(saved, signals=False)["attrs"]["status"]
                outcome.statuses[name] = status
                outcome.messages.append(f"{name}: {status}, saved; Ctrl-C came while it was saved")
            else:
                outcome.statuses.setdefault(name, "interrupted")
                outcome.messages.append(f"{name}: interrupted before its iterations were saved")
            raise
        outcome.statuses[name] = status
        outcome.messages.append(message)
        if after_case is not None:
            after_case(folder.work, name)
        if status == "interrupted":
            raise KeyboardInterrupt


def _copy_case(source: Path, staging: Path) -> None:
    for entry in source.iterdir():
        if entry.is_file():
            shutil.copyfile(entry, staging / entry.name)


def _records(folder: Path, names: list[str]):
    for name in names:
        yield name, read_case(folder / name / "trials.h5", signals=False)


def _verdict(data: dict) -> str:
    from rlc.experiments.report import verdict

    return verdict(data)


def _state_line(out_path: Path, outcome: Outcome, names: list[str], config: ExperimentConfig) -> str:
    if outcome.cases_interrupted:
        missing = [name for name in config.cases if name not in names]
        rest = f"; not started: {', '.join(missing)}" if missing else ""
        return (f"{out_path} holds a complete, resumable record of the iterations finished{rest}: continue with "
                f"`rlc run <config> --resume {out_path}`")
    if outcome.figure_failures:
        return (f"{out_path} holds the complete results, but not every figure: `rlc plot {out_path}` draws them "
                "again")
    if outcome.figures_interrupted:
        return (f"{out_path} holds the complete results; the figures were interrupted: `rlc plot {out_path}` "
                "draws them")
    return f"{out_path} holds this run, complete"


def _failure_state(out_path: Path, folder: RunFolder, config: ExperimentConfig) -> str:
    if folder.replace:
        return f"{out_path} still holds the previous run, unchanged"
    saved = [name for name in config.cases if (out_path / name / "trials.h5").exists()]
    if not saved:
        return f"{out_path} holds no complete case"
    return (f"{out_path} holds the complete records of {', '.join(saved)}; once there is room, continue with "
            f"`rlc run <config> --resume {out_path}`")


def finish_report(out_dir: Path, case_names: list[str], config: ExperimentConfig) -> None:
    """The report of the saved cases (the figures drawn next to them)."""
    from rlc.experiments.report import write_report

    write_report(out_dir, case_names, title=f"rlc experiment: {config.name}", description=config.description)


def finish(out_dir: Path, case_names: list[str], config: ExperimentConfig, *, figures: str = "default",
           workers: int = 0) -> None:
    """Figures and report of the saved cases (what ``rlc plot`` redraws): in this process, or in ``workers``
    worker processes (see :func:`run_experiment` on the main module). Raises :class:`~rlc.errors.FiguresFailed`
    after the report if some figures could not be drawn."""
    from rlc.experiments.figures import FigureDrawer

    drawer = FigureDrawer(figures, parallel=workers > 0, workers=max(workers, 1))
    try:
        for name in case_names:
            drawer.submit(out_dir, name)
        _figures_then_report(drawer, out_dir, case_names, config)
    finally:
        drawer.close()


def _figures_then_report(drawer, out_dir: Path, case_names: list[str], config: ExperimentConfig, *,
                         progress: Progress | None = None) -> None:
    """The drawer's figures, then the report; if some figures failed, the report all the same, then
    :class:`~rlc.errors.FiguresFailed`."""
    try:
        drawer.finish(out_dir, case_names, progress=progress)
    except FiguresFailed:
        finish_report(out_dir, case_names, config)
        raise
    finish_report(out_dir, case_names, config)
