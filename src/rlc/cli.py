"""The ``rlc`` command.

``rlc run [CONFIG] [--out DIR] [--set key=value ...] [--resume DIR]`` runs an experiment (the embedded paper
experiment without CONFIG); ``rlc sweep CONFIG --out DIR [--workers K | --scheduler ADDRESS] [--resume DIR]`` runs
a parameter sweep or Monte Carlo study on Dask; ``rlc plot DIR`` redraws figures and report from saved results;
``rlc config show`` prints a resolved config; ``rlc config check CONFIG`` validates one. Exit status: 0 success, 1 a run
diverged (its completed iterations are saved), 2 bad input, 130 interrupted (completed iterations saved).
"""

from __future__ import annotations

import tomllib
from pathlib import Path

import typer
from rich.console import Console
from rich.markup import escape
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

from rlc import __version__
from rlc.cli_robot import memory_app, robot_app
from rlc.errors import RLCError
from rlc.experiments.schema import ConfigError, load

app = typer.Typer(add_completion=False, no_args_is_help=True, pretty_exceptions_enable=False,
                  help="Robust learning control (Xu, Viswanathan & Qu 2000): run experiments, plot results.")
config_app = typer.Typer(add_completion=False, no_args_is_help=True, help="Show or check experiment configs.")
app.add_typer(config_app, name="config")
app.add_typer(robot_app, name="robot")
app.add_typer(memory_app, name="memory")
console = Console(stderr=True)

EXIT_DIVERGED, EXIT_BAD_INPUT, EXIT_INTERRUPTED = 1, 2, 130


def _fail(message: str) -> typer.Exit:
    console.print(f"[bold red]error:[/] {escape(message)}", highlight=False, soft_wrap=True)
    return typer.Exit(EXIT_BAD_INPUT)


def _version(value: bool) -> None:
    if value:
        typer.echo(f"rlc {__version__}")
        raise typer.Exit(0)


def _run_with_progress(work, quiet: bool, units: dict[str, str]):
    """Run ``work(progress)`` under a progress bar per case (errors in ``units[case]``); bad input exits 2."""
    with Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                  TextColumn("max|e| {task.fields[error]}"), TimeElapsedColumn(),
                  console=console, disable=quiet, transient=False) as bar:
        tasks: dict[str, int] = {}

        def progress(case: str, done: int, total: int, error: float) -> None:
            if case not in tasks:
                tasks[case] = bar.add_task(case, total=total, error="—")
                if quiet or not console.is_terminal:
                    console.print(f"running case {case}: {total} iteration(s)", highlight=False, markup=False)
            if done:
                bar.update(tasks[case], completed=done, error=f"{error:.2e} {units.get(case, '')}".rstrip())

        try:
            return work(progress)
        except (ConfigError, RLCError) as error:
            raise _fail(str(error)) from None


def _gain_checks(setups, *, strict: bool, show: bool) -> None:
    """Print the sampled-data gain check of every case (lines if ``show``) and its warnings on stderr; with
    ``strict``, a warning is bad input (exit 2)."""
    from rlc.experiments.gaincheck import check_case

    warned = False
    for name, setup in setups.items():
        check = check_case(name, setup)
        if show:
            typer.echo(check.line)
        for warning in check.warnings:
            warned = True
            console.print(f"[bold yellow]warning:[/] {escape(warning)}", highlight=False, soft_wrap=True)
    if strict and warned:
        raise _fail("--strict: the gain check warned (see above)")


def _units(setups) -> dict[str, str]:
    """The tracking error's unit of each case."""
    return {name: setup.plant.signals.error_unit() for name, setup in setups.items()}


@app.callback()
def main(
    version: bool = typer.Option(False, "--version", callback=_version, is_eager=True, help="Print the version."),
) -> None:
    """Robust learning control for robot manipulators and a class of nonlinear systems."""


def _load(config: Path | None, assignments: list[str]):
    try:
        return load(config, overrides=assignments)
    except (ConfigError, RLCError) as error:
        raise _fail(str(error)) from None


@app.command()
def run(
    config: Path = typer.Argument(None, help="Experiment config (TOML); the paper's experiment if omitted."),
    out: Path = typer.Option(None, "--out", help="Output folder (default runs/<config name>)."),
    assignments: list[str] = typer.Option([], "--set", help="Override a key: --set cases.reset.run.iterations=10"),
    resume: Path = typer.Option(None, "--resume", help="Continue learning from the memory saved in this folder."),
    quiet: bool = typer.Option(False, "--quiet", help="No progress bar."),
    strict: bool = typer.Option(False, "--strict", help="Refuse (exit 2) a config the gain check warns about."),
) -> None:
    """Run every case of an experiment; write config.toml, <case>/metrics.csv, <case>/trials.h5, figures, report."""
    from rlc.experiments.execute import run_experiment, validate

    experiment = _load(config, assignments)
    try:
        setups = validate(experiment)
        _gain_checks(setups, strict=strict, show=False)
    except (ConfigError, RLCError) as error:
        raise _fail(str(error)) from None
    folder = out if out is not None else Path("runs") / experiment.name
    outcome = _run_with_progress(
        lambda progress: run_experiment(experiment, folder, resume_dir=resume, progress=progress, setups=setups),
        quiet, _units(setups))
    for message in outcome.messages:
        console.print(message, highlight=False, soft_wrap=True, markup=False)
    console.print(f"results in {folder}/ (report: {folder / 'report.md'})", highlight=False, markup=False)
    if outcome.interrupted:
        console.print("interrupted: the iterations completed before Ctrl-C are saved", highlight=False)
        raise typer.Exit(EXIT_INTERRUPTED)
    if outcome.diverged:
        raise typer.Exit(EXIT_DIVERGED)


@app.command()
def compare(
    config: Path = typer.Argument(None, help="Comparison config (TOML); the embedded one if omitted."),
    out: Path = typer.Option(None, "--out", help="Output folder (default runs/<config name>)."),
    assignments: list[str] = typer.Option([], "--set", help="Override a key: --set run.iterations=10"),
    quiet: bool = typer.Option(False, "--quiet", help="No progress bar."),
    workers: int = typer.Option(None, "--workers", help="Local worker processes (default: one per core; 0: this "
                                                         "process)."),
    scheduler: str = typer.Option(None, "--scheduler", help="Run on the Dask cluster at this address "
                                                             "(tcp://host:port)."),
) -> None:
    """Run every controller on every scenario; write comparison.csv, figures/comparison.png and report.md."""
    from rlc.experiments.casework import run_cases_on_engine
    from rlc.experiments.compare import load_comparison, write_comparison
    from rlc.experiments.engine import EngineError, EngineOptions
    from rlc.experiments.execute import validate
    from rlc.experiments.progressbar import progress_bar

    try:
        comparison = load_comparison(config, overrides=assignments)
        validate(comparison.config)
        options = EngineOptions(workers=workers, scheduler=scheduler)
    except (ConfigError, RLCError) as error:
        raise _fail(str(error)) from None
    folder = out if out is not None else Path("runs") / comparison.config.name
    try:
        with progress_bar(console, label="cases", quiet=quiet) as update:
            outcome, _ = run_cases_on_engine(comparison.config, folder, options=options, progress=update,
                                             notice=_warn)
    except EngineError as error:
        raise _fail(str(error)) from None
    for name, status in outcome.statuses.items():
        if status == "error":
            _warn(next(message for message in outcome.messages if message.startswith(f"{name}: ")))
    write_comparison(folder, comparison)
    console.print(f"comparison in {folder / 'comparison.csv'}, report {folder / 'report.md'}", highlight=False)
    if outcome.interrupted:
        raise typer.Exit(EXIT_INTERRUPTED)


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
    try:
        study = load_sweep(config, overrides=assignments)
        options = EngineOptions(workers=workers, scheduler=scheduler)
    except (ConfigError, RLCError) as error:
        raise _fail(str(error)) from None
    folder = resume if resume is not None else out if out is not None else Path("runs") / study.experiment.name
    try:
        with progress_bar(console, label="points", quiet=quiet) as update:
            outcome = run_sweep(study, folder, options=options, resume=resume is not None, notice=_warn,
                                progress=lambda done, total, row: update(done, total, row["status"] if row else ""))
    except (ConfigError, EngineError) as error:
        raise _fail(str(error)) from None
    except KeyboardInterrupt:  # a second Ctrl-C, while the figures were drawn: the table is saved already
        console.print(f"interrupted: the finished points are kept; continue with --resume {folder}",
                      highlight=False, markup=False)
        raise typer.Exit(EXIT_INTERRUPTED) from None
    except TableWriteError as error:
        console.print(f"[bold red]error:[/] {escape(str(error))}; the points written before are kept: continue "
                      f"with --resume {folder}", highlight=False, soft_wrap=True)
        raise typer.Exit(EXIT_DIVERGED) from None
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
def plot(directory: Path = typer.Argument(..., help="An output folder of `rlc run`.")) -> None:
    """Redraw the figures and the report of saved results (an experiment or a comparison), without simulating."""
    from rlc.experiments.compare import saved_comparison, write_comparison
    from rlc.experiments.execute import finish

    config_file = directory / "config.toml"
    if not config_file.exists():
        raise _fail(f"{directory}: not an rlc output folder (no config.toml)")
    with config_file.open("rb") as stream:
        experiment = _load(config_file, [])
        names = [name for name in tomllib.load(stream).get("cases", {}) if (directory / name / "trials.h5").exists()]
    if not names:
        raise _fail(f"{directory}: no saved case (no <case>/trials.h5)")
    comparison = saved_comparison(directory, experiment)
    if comparison is not None:
        write_comparison(directory, comparison)
    else:
        finish(directory, names, experiment)
    console.print(f"figures in {directory / 'figures'}/, report {directory / 'report.md'}", highlight=False)


@config_app.command("show")
def config_show(
    config: Path = typer.Argument(None, help="Config to resolve; the embedded paper experiment if omitted."),
    assignments: list[str] = typer.Option([], "--set", help="Override a key before resolving."),
) -> None:
    """Print a config resolved: every case complete, with every default filled in."""
    typer.echo(_load(config, assignments).to_toml())


@config_app.command("check")
def config_check(
    config: Path = typer.Argument(..., help="Config to check."),
    assignments: list[str] = typer.Option([], "--set", help="Override a key before checking."),
    strict: bool = typer.Option(False, "--strict", help="Exit 2 when the gain check warns."),
) -> None:
    """Validate a config and every combination in it, without running; predict the sampled-data gain limits."""
    from rlc.experiments.execute import validate

    experiment = _load(config, assignments)
    try:
        setups = validate(experiment)
    except (ConfigError, RLCError) as error:
        raise _fail(str(error)) from None
    for name, setup in setups.items():
        case = experiment.cases[name]
        typer.echo(f"{name}: ok — {case.run.mode}, {case.run.iterations} iterations, {setup.n_samples} samples "
                   f"per period, A is {setup.partition.n_channels}×{setup.partition.n_learned}")
    try:
        _gain_checks(setups, strict=strict, show=True)
    except (ConfigError, RLCError) as error:
        raise _fail(str(error)) from None
