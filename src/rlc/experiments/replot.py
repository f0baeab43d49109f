"""``rlc plot DIR``: redraw the figures and the report of a saved run or comparison, without simulating.

The folder is locked as a run would lock it (a run writing into it makes ``rlc plot`` exit 2 naming its PID),
every record is read and checked first (a missing, truncated or foreign ``trials.h5`` is bad input naming the
file), and the figures are built in a temporary folder and renamed onto ``figures/``.
"""

from __future__ import annotations

import tomllib
from pathlib import Path

from rlc.experiments.rundir import RunLock
from rlc.experiments.schema import ConfigError, ExperimentConfig
from rlc.experiments.storage import read_case


def saved_cases(directory: Path) -> list[str]:
    """The cases of the run saved in ``directory``, in config order, each checked readable."""
    config_file = directory / "config.toml"
    if not directory.is_dir():
        raise ConfigError(str(directory), "no such folder")
    if not config_file.is_file():
        raise ConfigError(str(directory), "not an rlc output folder (no config.toml)")
    with config_file.open("rb") as stream:
        cases = tomllib.load(stream).get("cases", {})
    names = [name for name in cases if (directory / name / "trials.h5").exists()]
    if not names:
        raise ConfigError(str(directory), "no saved case (no <case>/trials.h5)")
    for name in names:
        read_case(directory / name / "trials.h5")  # RecordError names the file
    return names


def replot(directory: Path, experiment: ExperimentConfig | None, *, figures: str = "all") -> None:
    """Figures and report of the results saved in ``directory`` (an experiment or a comparison)."""
    from rlc.experiments.compare import saved_comparison, write_comparison
    from rlc.experiments.execute import finish

    if experiment is None:
        raise ConfigError(str(directory), "not an rlc output folder (no config.toml)")
    lock = RunLock(directory.resolve())
    lock.acquire()
    try:
        names = saved_cases(directory)
        comparison = saved_comparison(directory, experiment)
        if comparison is not None:
            write_comparison(directory, comparison)
            return
        finish(directory, names, experiment, figures=figures, workers=2)
    finally:
        lock.release()
