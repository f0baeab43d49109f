"""Learning memories between a simulated run and an online controller (``rlc memory export`` / ``import``).

A case of ``rlc run`` saves its last memory in ``<run>/<case>/trials.h5``. :func:`export_memory` rebuilds the case
from the run's ``config.toml`` and writes that memory as an online memory file, with the identity an
:class:`~rlc.control.online.OnlineController` of the same law, gains, partition, sampling and task checks — so
learning can start in simulation and continue on the robot. :func:`import_memory` is the way back: a memory
learned online replaces the case's memory (atomically), and ``rlc run CONFIG --resume <run>`` continues from it.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import h5py
import numpy as np

from rlc.atomic import atomic_path
from rlc.control.online import OnlineController
from rlc.experiments.build import CaseSetup, build_case
from rlc.experiments.schema import ConfigError, load
from rlc.experiments.storage import read_case


def _case(case_dir: str | Path) -> tuple[str, CaseSetup, Path]:
    case_dir = Path(case_dir)
    run_dir, name = case_dir.parent, case_dir.name
    if not (run_dir / "config.toml").is_file():
        raise ConfigError(str(case_dir), f"not a case of an rlc run: {run_dir / 'config.toml'} does not exist")
    config = load(run_dir / "config.toml")
    if name not in config.cases:
        raise ConfigError(str(case_dir), f"the run has no case {name!r} (cases: {', '.join(config.cases)})")
    path = case_dir / "trials.h5"
    if not path.is_file():
        raise ConfigError(str(case_dir), f"the case has no saved results ({path} does not exist)")
    return name, build_case(name, config.cases[name], seed=config.seed), path


def online_controller(setup: CaseSetup, *, memory: np.ndarray | None = None, iteration: int = 0) -> OnlineController:
    """The online controller of a simulated case: same law, partition, sampling, task and knowledge."""
    return OnlineController(
        setup.controller, setup.partition, n_samples=setup.n_samples, sample_period=setup.options.sample_period,
        memory=memory, torque_limit=setup.actuator.limits(setup.plant.n_channels),
        limit_known=setup.actuator.limit_known,
        known_delay=setup.actuator.known_delay() + setup.sensor.known_delay(), trajectory=setup.trajectory,
        periodic=setup.mode.name == "repetitive", iteration=iteration)


def export_memory(case_dir: str | Path, to: str | Path) -> dict[str, object]:
    """Write the last memory of a simulated case as an online memory file; returns its identity."""
    _, setup, path = _case(case_dir)
    saved = read_case(path)
    online = online_controller(setup, memory=saved["memory_final"], iteration=int(saved["attrs"]["next_iteration"]))
    online.save(to)
    return online.identity()


def import_memory(source: str | Path, case_dir: str | Path) -> dict[str, object]:
    """Make a memory file the last memory of a simulated case (refused unless it belongs to the case); the
    case's ``trials.h5`` is replaced atomically. Returns the memory's identity."""
    _, setup, path = _case(case_dir)
    online = online_controller(setup)
    online.load(source)
    identity = online.identity()
    with atomic_path(path) as temporary:
        shutil.copyfile(path, temporary)
        with h5py.File(temporary, "r+") as f:
            units = f["memory_final"].attrs.get("units", "")
            del f["memory_final"]
            f.create_dataset("memory_final", data=online.memory).attrs["units"] = units
            f.attrs["next_iteration"] = int(identity["iteration"])
            f.attrs["memory_source"] = str(source)
    return identity

