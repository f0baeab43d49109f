"""The ``rlc`` command.

``rlc run [CONFIG] [--out DIR] [--set key=value ...] [--resume DIR] [--overwrite] [--figures SET]`` runs an
experiment (the embedded paper experiment without CONFIG); ``rlc plot DIR`` redraws figures and report from
saved results; ``rlc compare`` runs the controller comparison; ``rlc sweep CONFIG --out DIR [--workers K |
--scheduler ADDRESS] [--resume DIR]`` runs a parameter sweep or Monte Carlo study on Dask; ``rlc robot run CONFIG
--host HOST`` runs RLC on a Franka arm; ``rlc memory export|import`` moves learning memories between simulation
and an online controller; ``rlc config show`` prints a resolved config,
``rlc config check CONFIG`` validates one, ``rlc config schema`` lists every key. Exit status: 0 success, 1 a run
diverged (its completed iterations are saved), its results could not be written (the message names the file
and says what the output folder holds) or a figure could not be drawn (the results are complete; the message
says which figure and why), 2 bad input, 130 interrupted (completed iterations saved).

Imports are lazy: ``rlc --version`` and ``rlc config ...`` load neither the compiled kernels nor matplotlib.
"""

from __future__ import annotations

import contextlib
import functools
import math
import time
from collections.abc import Iterator
from pathlib import Path

import typer

from rlc import __version__
from rlc.cli_robot import memory_app, robot_app
from rlc.startup import command_started, release_collection

app = typer.Typer(add_completion=False, no_args_is_help=True, pretty_exceptions_enable=False,
                  help="Robust learning control (Xu, Viswanathan & Qu 2000): run experiments, plot results.")
config_app = typer.Typer(add_completion=False, no_args_is_help=True, help="Show, check or list experiment configs.")
app.add_typer(config_app, name="config")
app.add_typer(robot_app, name="robot")
app.add_typer(memory_app, name="memory")


@functools.lru_cache(maxsize=1)
def _console():
    """The console on stderr (rich is imported on first use: ``rlc --version`` does without it)."""
    from rich.console import Console

    return Console(stderr=True)


class _LazyConsole:
    """``console``: the stderr console, created (and rich imported) on first use."""

    def __getattr__(self, name: str):
        return getattr(_console(), name)


console = _LazyConsole()


def escape(text: str) -> str:
    """``text`` with rich markup escaped."""
    from rich.markup import escape as rich_escape

    return rich_escape(text)

EXIT_DIVERGED, EXIT_WRITE_FAILED, EXIT_FIGURES_FAILED, EXIT_BAD_INPUT, EXIT_INTERRUPTED = 1, 1, 1, 2, 130
FIGURES_HELP = "Figures to draw: 'default' (summary and each case's max error), 'all' (also tracking, memory, " \
               "evaluation) or 'none'."


INTERRUPTED = {"reported": False}
"""Whether a command already said that Ctrl-C stopped it (the entry point says it otherwise)."""


def _interruptible(command):
    """A command that, on a Ctrl-C it does not handle itself, says so and exits 130 (no traceback)."""

    @functools.wraps(command)
    def wrapper(*args, **kwargs):
        try:
            return command(*args, **kwargs)
        except KeyboardInterrupt:
            _interrupted("interrupted (Ctrl-C) before anything was written")
            raise typer.Exit(EXIT_INTERRUPTED) from None

    return wrapper


def _interrupted(message: str) -> None:
    INTERRUPTED["reported"] = True
    _say(message)


def _say(message: str, *, style: str = "") -> None:
    """One message on stderr, never wrapped inside a path (the terminal wraps long lines itself)."""
    text = f"[{style}]{escape(message)}[/]" if style else escape(message)
    _console().print(text, highlight=False, soft_wrap=True)


def _fail(message: str, code: int = EXIT_BAD_INPUT) -> typer.Exit:
    _console().print(f"[bold red]error:[/] {escape(message)}", highlight=False, soft_wrap=True)
    return typer.Exit(code)


def _bad_input_errors() -> tuple[type[BaseException], ...]:
    """The exceptions that mean bad input (exit 2)."""
    from rlc.errors import RLCError
    from rlc.experiments.schema import ConfigError

    return ConfigError, RLCError


@contextlib.contextmanager
def _bad_input() -> Iterator[None]:
    """Bad input (a config error, say) raised in the block becomes its one-line message and exit 2."""
    try:
        yield
    except _bad_input_errors() as error:
        raise _fail(str(error)) from None


def _version(value: bool) -> None:
    if value:
        typer.echo(f"rlc {__version__}")
        raise typer.Exit(0)


@app.callback()
def main(
    version: bool = typer.Option(False, "--version", callback=_version, is_eager=True, help="Print the version."),
) -> None:
    """Robust learning control for robot manipulators and a class of nonlinear systems."""


def _load(config: Path | None, assignments: list[str]):
    from rlc.experiments.schema import load

    with _bad_input():
        return load(config, overrides=assignments)


def _config_kind(config: Path | None) -> str:
    """Which command a config is for, by its tables: ``robot`` (``[robot]``: ``rlc robot run``), ``sweep``
    (``[sweep]``: ``rlc sweep``) or ``experiment`` (``rlc run``; also the embedded paper experiment)."""
    if config is None:
        return "experiment"
    from rlc.experiments.schema import read_toml

    with _bad_input():
        raw = read_toml(config)
    return "robot" if "robot" in raw else "sweep" if "sweep" in raw else "experiment"


def _validate(experiment):
    from rlc.experiments.execute import validate

    with _bad_input():
        return validate(experiment)


def _progress_bar(quiet: bool):
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    return Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                    TextColumn("max|e| {task.fields[error]}"), TimeElapsedColumn(),
                    console=_console(), disable=quiet, transient=False)


def _run_with_progress(work, quiet: bool, units: dict[str, str]):
    """Run ``work(progress, phase)`` under a progress bar per case (errors in ``units[case]``); bad input exits
    2, a failed write exits 1 naming the file and what the output folder holds."""
    from rlc.experiments.execute import WriteFailed
    from rlc.experiments.figures import FIGURES

    with _progress_bar(quiet) as bar:
        tasks: dict[str, int] = {}

        def progress(case: str, done: int, total: int, error: float) -> None:
            if case not in tasks:
                tasks[case] = bar.add_task(case, total=total, error="—")
                if (quiet or not _console().is_terminal) and case != FIGURES:
                    _console().print(f"running case {case}: {total} iteration(s)", highlight=False, markup=False)
            if done:
                shown = f"{error:.2e} {units.get(case, '')}".rstrip() if math.isfinite(error) else "—"
                bar.update(tasks[case], completed=done, error=shown)

        def phase(text: str) -> None:
            if quiet or not _console().is_terminal:
                _say(f"{text} ...")  # in a terminal, the progress bar of the figures says it

        try:
            return work(progress, phase)
        except WriteFailed as error:
            bar.stop()
            _say(f"error: {error}", style="bold red")
            raise _fail(error.state, EXIT_WRITE_FAILED) from None
        except _bad_input_errors() as error:
            raise _fail(str(error)) from None
        except OSError as error:
            raise _fail(f"cannot write {error.filename or ''}: {error.strerror or error}", EXIT_WRITE_FAILED) from None


def _gain_checks(setups, *, strict: bool, show: bool) -> None:
    """Print the sampled-data gain check of every case (lines if ``show``) and its warnings on stderr; with
    ``strict``, a warning is bad input (exit 2)."""
    from rlc.experiments.gaincheck import check_case

    warned = False
    for name, setup in setups.items():
        with _bad_input():
            check = check_case(name, setup)
        if show:
            typer.echo(check.line)
        for warning in check.warnings:
            warned = True
            _console().print(f"[bold yellow]warning:[/] {escape(warning)}", highlight=False, soft_wrap=True)
    if strict and warned:
        raise _fail("--strict: the gain check warned (see above)")


def _units(setups) -> dict[str, str]:
    """The tracking error's unit of each case."""
    return {name: setup.plant.signals.error_unit() for name, setup in setups.items()}


def _plan(experiment, setups, resume: Path | None, anyway: bool):
    from rlc.experiments.execute import plan_cases

    with _bad_input():
        return plan_cases(experiment, setups, resume, anyway=anyway)


def _print_plan(experiment, plans) -> None:
    """The effective iterations of every case (after --set), before anything runs."""
    for name, plan in plans.items():
        mode = experiment.cases[name].run.mode
        if plan.action == "keep":
            line = f"{name}: kept as saved"
        elif plan.resume is not None:
            line = (f"{name}: {mode}, {plan.iterations} iteration(s) from iteration {plan.resume.next_iteration} "
                    f"(resumed)")
        else:
            line = f"{name}: {mode}, {plan.iterations} iteration(s)"
        _say(line)


def _check_figures(figures: str) -> None:
    if figures not in ("default", "all", "none"):
        raise _fail(f"--figures: unknown set {figures!r}; choose 'default', 'all' or 'none'")


@app.command()
@_interruptible
def run(
    config: Path = typer.Argument(None, help="Experiment config (TOML); if omitted, the config.toml of the run "
                                             "--resume continues, else the paper's experiment."),
    out: Path = typer.Option(None, "--out", help="Output folder (default runs/<config name>; --resume's folder "
                                                 "when resuming)."),
    assignments: list[str] = typer.Option([], "--set", help="Override a key: --set run.iterations=10 (every "
                                                            "case), --set cases.reset.run.iterations=10 (one)."),
    resume: Path = typer.Option(None, "--resume", help="Continue the run saved in this folder (its memory, state "
                                                       "and history)."),
    resume_anyway: bool = typer.Option(False, "--resume-anyway", help="Resume even if the plant, partition or "
                                                                      "controller differ from the saved run's."),
    overwrite: bool = typer.Option(False, "--overwrite", help="Replace the run in --out once this one is complete."),
    figures: str = typer.Option("default", "--figures", help=FIGURES_HELP),
    quiet: bool = typer.Option(False, "--quiet", help="No progress bar."),
    strict: bool = typer.Option(False, "--strict", help="Refuse (exit 2) a config the gain check warns about."),
) -> None:
    """Run every case of an experiment; write config.toml, <case>/, figures/, report.md and summary.json."""
    _check_figures(figures)
    from rlc.experiments.figures import FigureDrawer

    drawer = FigureDrawer(figures)
    drawer.start()  # the worker's imports overlap the checks of the config
    try:
        _run_command(config, out, assignments, resume, resume_anyway, overwrite, drawer, quiet, strict)
    finally:
        drawer.close()


def _run_command(config, out, assignments, resume, resume_anyway, overwrite, drawer, quiet, strict) -> None:
    if config is None and resume is not None and (resume / "config.toml").is_file():
        config = resume / "config.toml"  # the resumed run's own experiment, not the paper's
    experiment = _load(config, assignments)
    setups = _validate(experiment)
    _gain_checks(setups, strict=strict, show=False)  # Numba's first use: the start-up is over
    release_collection()
    folder = out if out is not None else resume if resume is not None else Path("runs") / experiment.name
    plans = _plan(experiment, setups, resume, resume_anyway)
    _print_plan(experiment, plans)
    outcome = _run_experiment(experiment, setups, folder, resume=resume, anyway=resume_anyway, overwrite=overwrite,
                              drawer=drawer, quiet=quiet)
    _report_outcome(outcome, folder)


def _run_experiment(experiment, setups, folder: Path, *, resume, anyway, overwrite, drawer, quiet):
    from rlc.experiments.execute import run_experiment

    started = time.perf_counter()

    def work(progress, phase):
        return run_experiment(experiment, folder, resume_dir=resume, progress=progress, setups=setups,
                              overwrite=overwrite, resume_anyway=anyway, figures=drawer.which, on_phase=phase,
                              drawer=drawer)

    outcome = _run_with_progress(work, quiet, _units(setups))
    now, command = time.perf_counter(), command_started()
    since = f" ({now - command:.1f} s since the command started)" if command is not None else ""
    _say(f"finished in {now - started:.1f} s{since}")
    return outcome


def _figures_failed(failures: list[str]) -> None:
    for failure in failures:
        _warn(f"figure not drawn: {failure}")


def _report_outcome(outcome, folder: Path) -> None:
    for message in outcome.messages:
        _say(message)
    _say(f"results in {folder}/")
    _say(f"report:    {folder / 'report.md'}")
    _figures_failed(outcome.figure_failures)
    if outcome.state:
        _say(outcome.state)
    if outcome.interrupted:
        _interrupted("interrupted (Ctrl-C): " + ("the iterations completed before it are saved"
                                                 if outcome.cases_interrupted else "the figures were not all drawn"))
        raise typer.Exit(EXIT_INTERRUPTED)
    if outcome.diverged:
        raise typer.Exit(EXIT_DIVERGED)
    if outcome.figure_failures:
        raise typer.Exit(EXIT_FIGURES_FAILED)


@app.command()
@_interruptible
def compare(
    config: Path = typer.Argument(None, help="Comparison config (TOML); the embedded one if omitted."),
    out: Path = typer.Option(None, "--out", help="Output folder (default runs/<config name>)."),
    assignments: list[str] = typer.Option([], "--set", help="Override a key: --set run.iterations=10"),
    overwrite: bool = typer.Option(False, "--overwrite", help="Replace the comparison in --out once this one is "
                                                              "complete."),
    quiet: bool = typer.Option(False, "--quiet", help="No progress bar."),
    workers: int = typer.Option(None, "--workers", help="Local worker processes (default: one per core; 0: this "
                                                         "process)."),
    scheduler: str = typer.Option(None, "--scheduler", help="Run on the Dask cluster at this address "
                                                             "(tcp://host:port)."),
) -> None:
    """Run every controller on every scenario; write comparison.csv, figures/comparison.png and report.md."""
    from rlc.experiments.casework import engine_runner
    from rlc.experiments.compare import load_comparison, write_comparison
    from rlc.experiments.engine import EngineError, EngineOptions
    from rlc.experiments.execute import run_cases

    with _bad_input():
        comparison = load_comparison(config, overrides=assignments)
        options = EngineOptions(workers=workers, scheduler=scheduler)
    setups = _validate(comparison.config)
    release_collection()
    folder = out if out is not None else Path("runs") / comparison.config.name

    def work(progress, phase):
        return run_cases(comparison.config, folder, progress=progress, setups=setups, overwrite=overwrite,
                         finish=lambda work_folder, names: write_comparison(work_folder, comparison),
                         cases_runner=engine_runner(options, notice=_warn))

    try:
        outcome = _run_with_progress(work, quiet, _units(setups))
    except EngineError as error:
        raise _fail(str(error)) from None
    for name, status in outcome.statuses.items():
        if status == "error":
            _warn(next(message for message in outcome.messages if message.startswith(f"{name}: ")))
    _say(f"comparison in {folder / 'comparison.csv'}")
    _say(f"report:       {folder / 'report.md'}")
    _figures_failed(outcome.figure_failures)
    if outcome.state:
        _say(outcome.state)
    if outcome.interrupted:
        _interrupted("interrupted (Ctrl-C): the cases completed before it are saved")
        raise typer.Exit(EXIT_INTERRUPTED)
    if outcome.figure_failures:
        raise typer.Exit(EXIT_FIGURES_FAILED)


def _warn(message: str) -> None:
    console.print(f"[bold yellow]warning:[/] {escape(message)}", highlight=False, soft_wrap=True)


@app.command()
def sweep(
    config: Path = typer.Argument(..., help="A sweep config: an experiment config with a [sweep] table."),
    out: Path = typer.Option(None, "--out", help="Output folder (default runs/<config name>)."),
    workers: int = typer.Option(None, "--workers", help="Local worker processes (default: one per core; 0: this "
                                                         "process)."),
    scheduler: str = typer.Option(None, "--scheduler", help="Run on the Dask cluster at this address "
                                                             "(tcp://host:port)."),
    resume: Path = typer.Option(None, "--resume", help="Continue the sweep in this folder: run only the points "
                                                        "not yet in its table."),
    assignments: list[str] = typer.Option([], "--set", help="Override a key: --set run.iterations=10"),
    quiet: bool = typer.Option(False, "--quiet", help="No progress bar."),
) -> None:
    """Run every point of a parameter sweep or Monte Carlo study; write points.parquet, points.csv, figures and
    report.md. Exit 0 when every point is in the table (diverged and failed points included), 130 on Ctrl-C."""
    from rlc.experiments.engine import EngineError, EngineOptions
    from rlc.experiments.pointtable import TableWriteError
    from rlc.experiments.progressbar import progress_bar
    from rlc.experiments.sweep import run_sweep
    from rlc.experiments.sweepconfig import load_sweep

    if resume is not None and out is not None and out.resolve() != resume.resolve():
        raise _fail(f"--resume {resume} continues that folder: drop --out {out} or give the same folder")
    with _bad_input():
        study = load_sweep(config, overrides=assignments)
        options = EngineOptions(workers=workers, scheduler=scheduler)
    folder = resume if resume is not None else out if out is not None else Path("runs") / study.experiment.name
    release_collection()
    try:
        with progress_bar(_console(), label="points", quiet=quiet) as update:
            outcome = run_sweep(study, folder, options=options, resume=resume is not None, notice=_warn,
                                progress=lambda done, total, row: update(done, total, row["status"] if row else ""))
    except TableWriteError as error:  # an RLCError, but not bad input: caught first
        console.print(f"[bold red]error:[/] {escape(str(error))}; the points written before are kept: continue "
                      f"with --resume {folder}", highlight=False, soft_wrap=True)
        raise typer.Exit(EXIT_WRITE_FAILED) from None
    except (*_bad_input_errors(), EngineError) as error:
        raise _fail(str(error)) from None
    except KeyboardInterrupt:  # a second Ctrl-C, while the figures were drawn: the table is saved already
        console.print(f"interrupted: the finished points are kept; continue with --resume {folder}",
                      highlight=False, markup=False)
        raise typer.Exit(EXIT_INTERRUPTED) from None
    counts = outcome.counts
    console.print(f"{outcome.ran} point(s) run" + (f", {outcome.skipped} already in the table" if outcome.skipped
                                                   else "") +
                  f": {counts['ok']} ok, {counts['diverged']} diverged, {counts['error']} failed; table "
                  f"{folder / 'points.parquet'}, report {folder / 'report.md'}", highlight=False, markup=False,
                  soft_wrap=True)
    if outcome.interrupted:
        console.print(f"interrupted: the finished points are kept; continue with --resume {folder}",
                      highlight=False, markup=False)
        raise typer.Exit(EXIT_INTERRUPTED)


@app.command()
@_interruptible
def plot(
    directory: Path = typer.Argument(..., help="An output folder of `rlc run` or `rlc compare`."),
    figures: str = typer.Option("all", "--figures", help=FIGURES_HELP),
) -> None:
    """Redraw the figures and the report of saved results (an experiment or a comparison), without simulating."""
    from rlc.experiments.replot import replot

    _check_figures(figures)
    experiment = _load(directory / "config.toml", []) if (directory / "config.toml").is_file() else None
    release_collection()
    from rlc.errors import FiguresFailed

    try:
        replot(directory, experiment, figures=figures)
    except FiguresFailed as error:
        _figures_failed(error.failures)
        _say(f"report:    {directory / 'report.md'}")
        raise typer.Exit(EXIT_FIGURES_FAILED) from None
    except _bad_input_errors() as error:
        raise _fail(str(error)) from None
    except OSError as error:
        raise _fail(f"cannot write {error.filename or directory}: {error.strerror or error}", EXIT_WRITE_FAILED) \
            from None
    _say(f"figures in {directory / 'figures'}/")
    _say(f"report:    {directory / 'report.md'}")


@config_app.command("show")
@_interruptible
def config_show(
    config: Path = typer.Argument(None, help="Config to resolve; the embedded paper experiment if omitted."),
    assignments: list[str] = typer.Option([], "--set", help="Override a key before resolving."),
) -> None:
    """Print a config resolved: every case complete, with every default filled in (a robot or sweep config with
    its own tables too)."""
    kind = _config_kind(config)
    if kind == "experiment":
        typer.echo(_load(config, assignments).to_toml())
        return
    import tomli_w

    with _bad_input():
        if kind == "sweep":
            from rlc.experiments.sweepconfig import load_sweep

            typer.echo(load_sweep(config, overrides=assignments, build=False).to_toml())
        else:
            from rlc.robots.franka.config import load as load_robot

            typer.echo(tomli_w.dumps(load_robot(config, overrides=assignments).model_dump(mode="json",
                                                                                          exclude_none=True)))


@config_app.command("check")
@_interruptible
def config_check(
    config: Path = typer.Argument(..., help="Config to check."),
    assignments: list[str] = typer.Option([], "--set", help="Override a key before checking."),
    strict: bool = typer.Option(False, "--strict", help="Exit 2 when the gain check warns."),
) -> None:
    """Validate a config and every combination in it, without running; predict the sampled-data gain limits.
    A config whose plant names a Python file (plant.system) runs that file's code, as an import would. A robot
    config (``rlc robot run``) is checked against the arm, a sweep config's every point is built."""
    kind = _config_kind(config)
    if kind == "robot":
        from rlc.robots.franka import config as robot_config

        with _bad_input():
            task = robot_config.prepare(robot_config.load(config, overrides=assignments))
        run = task.config.run
        typer.echo(f"{task.config.name}: ok — robot config for the {task.config.robot.arm}: {run.mode}, "
                   f"{run.periods} period(s) of {task.n_samples} samples, within the arm's joint, velocity and "
                   "torque limits")
        return
    if kind == "sweep":
        from rlc.experiments.sweepconfig import load_sweep

        with _bad_input():
            study = load_sweep(config, overrides=assignments)
        typer.echo(f"{study.case_name}: ok — sweep of {len(study.points)} point(s) over {', '.join(study.keys)}, "
                   "every point built")
        return
    experiment = _load(config, assignments)
    setups = _validate(experiment)
    for name, setup in setups.items():
        case = experiment.cases[name]
        typer.echo(f"{name}: ok — {case.run.mode}, {case.run.iterations} iterations, {setup.n_samples} samples "
                   f"per period, A is {setup.partition.n_channels}×{setup.partition.n_learned}")
    _gain_checks(setups, strict=strict, show=True)


@config_app.command("schema")
@_interruptible
def config_schema() -> None:
    """Print every config key with its type, default, unit and description (Markdown, from the schema)."""
    from rlc.experiments.reference import reference_markdown

    typer.echo(reference_markdown(), nl=False)
