"""``rlc robot run`` (a learning run on a Franka arm) and ``rlc memory export|import`` (memories between a
simulated run and an online controller).

Exit status of ``rlc robot run``: 0 completed, 1 a fault, a reflex of the robot or an error (the torque was
ramped to zero and the memory saved), 2 bad input (nothing was sent to the robot), 130 interrupted by Ctrl-C
(ramped down, memory saved).
"""

from __future__ import annotations

from pathlib import Path

import typer

from rlc.startup import release_collection

robot_app = typer.Typer(add_completion=False, no_args_is_help=True, help="Run learning control on a real robot.")
memory_app = typer.Typer(add_completion=False, no_args_is_help=True,
                         help="Move learning memories between simulated runs and online controllers.")
EXIT_BAD_INPUT = 2


def _stderr(label: str, message: str) -> None:
    """``label: message`` on stderr (rich, imported here: ``rlc --version`` does without it)."""
    from rich.console import Console
    from rich.markup import escape

    Console(stderr=True).print(f"{label} {escape(message)}", highlight=False, soft_wrap=True)


def _fail(message: str) -> typer.Exit:
    _stderr("[bold red]error:[/]", message)
    return typer.Exit(EXIT_BAD_INPUT)


def _errors():
    """The exceptions that mean bad input."""
    from rlc.errors import RLCError
    from rlc.experiments.schema import ConfigError

    return ConfigError, RLCError


def _say(line: str) -> None:
    typer.echo(line)


@robot_app.command("run")
def robot_run(
    config: Path = typer.Argument(..., help="Robot config (TOML), e.g. examples/franka.toml."),
    host: str = typer.Option(..., "--host", help="The robot's address (127.0.0.1 for the simulated robot)."),
    periods: int = typer.Option(None, "--periods", min=1, help="Periods to run (default: run.periods)."),
    out: Path = typer.Option(None, "--out", help="Output folder (default runs/<config name>)."),
    memory: Path = typer.Option(None, "--memory", help="Memory file to continue from (if it exists) and to save "
                                                       "to (default <out>/memory.npz)."),
    assignments: list[str] = typer.Option([], "--set", help="Override a key: --set controller.beta_ff=0.05"),
) -> None:
    """Approach the task's start, run the task period after period in torque control with RLC, stop cleanly;
    write metrics.csv, trace.npz, figures and report.md, and the memory."""
    from rlc.errors import RLCError
    from rlc.experiments.gaincheck import check_law
    from rlc.experiments.schema import ConfigError
    from rlc.robots.franka import config as robot_config
    from rlc.robots.franka.protocol import RobotProtocolError, fetch_urdf
    from rlc.robots.franka.results import write_results
    from rlc.robots.franka.session import Session, build_partition

    try:
        task = robot_config.prepare(robot_config.load(config, overrides=assignments))
    except (ConfigError, RLCError) as error:
        raise _fail(str(error)) from None
    settings = task.config
    folder = out if out is not None else Path("runs") / settings.name
    memory_path = memory if memory is not None else folder / "memory.npz"
    try:
        if settings.robot.urdf:
            path = Path(settings.robot.urdf)
            if not path.is_file():
                raise ConfigError("robot.urdf", f"no such file {path}")
            urdf, source = path.read_text(encoding="utf-8"), str(path)
        else:
            urdf, source = fetch_urdf(host), f"served by {host}"
        partition = build_partition(task, urdf)
    except RobotProtocolError as error:
        _stderr("[bold red]error:[/]", str(error))
        raise typer.Exit(1) from None
    except (ConfigError, RLCError, ValueError, RuntimeError) as error:
        raise _fail(f"the arm's model ({settings.robot.urdf or 'served'}): {error}") from None
    _say(f"model: {partition.name} from the URDF {source}: {partition.n_channels} joints, gravity left to the robot")
    check = check_law("robot", "controller", task.spec, partition, task.reference, sample_period=task.sample_period,
                      delay=float(settings.robot.command_delay_samples))
    _say(check.line)
    for warning in check.warnings:
        _stderr("[bold yellow]warning:[/]", warning)
    release_collection()
    try:
        session = Session(task, partition, host=host, periods=periods or settings.run.periods,
                          memory_path=memory_path, print_line=_say)
    except (ConfigError, RLCError) as error:
        raise _fail(str(error)) from None
    result = session.run()
    write_results(folder, result, title=f"rlc on the arm: {settings.name}", epsilon=settings.run.epsilon_rad)
    for failure in result.checkpoint_failures:
        _stderr("[bold yellow]warning:[/]", failure)
    _say(f"{result.status}: {result.message}")
    _say(f"memory in {memory_path}; results in {folder}/ (report: {folder / 'report.md'})")
    raise typer.Exit(result.exit_code)


@memory_app.command("export")
def memory_export(
    case: Path = typer.Argument(..., help="A case folder of `rlc run`: RUN/CASE."),
    to: Path = typer.Option(..., "--to", help="The online memory file to write (.npz)."),
) -> None:
    """Turn the last memory of a simulated case into an online memory file (OnlineController.load, rlc robot run
    --memory)."""
    from rlc.experiments.memory_transfer import export_memory

    try:
        identity = export_memory(case, to)
    except (*_errors(), OSError) as error:
        raise _fail(str(error)) from None
    _say(f"wrote {to}: {identity['law']} memory {tuple(identity['shape'])} after {identity['iteration']} "
         f"iteration(s), task {identity['task']}")


@memory_app.command("import")
def memory_import(
    source: Path = typer.Argument(..., help="An online memory file (.npz)."),
    to: Path = typer.Option(..., "--to", help="The case folder RUN/CASE whose memory it replaces."),
) -> None:
    """Make an online memory the last memory of a simulated case (refused unless law, gains, partition, sampling
    and task match); `rlc run CONFIG --resume RUN` then continues from it."""
    from rlc.experiments.memory_transfer import import_memory

    try:
        identity = import_memory(source, to)
    except (*_errors(), OSError) as error:
        raise _fail(str(error)) from None
    _say(f"{to}: memory replaced by {source} ({identity['iteration']} iteration(s))")
