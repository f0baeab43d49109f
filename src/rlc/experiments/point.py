"""One point of a sweep, run as an engine task: its case built and simulated, one row of the table back.

The point is a :class:`~rlc.experiments.schema.CaseConfig` with the point's values applied; the worker builds it
with :func:`~rlc.experiments.build.build_case` and runs :func:`rlc.simulate` with the case's
:meth:`~rlc.experiments.build.CaseSetup.simulate_kwargs` (signals not kept); with ``keep = "metrics"`` or
``"all"`` it runs :func:`~rlc.experiments.execute.run_case` into a scratch folder instead and sends the files
back (:mod:`rlc.experiments.casework`). The worker writes nothing.

A row (:data:`METRIC_COLUMNS`; errors in the output's unit, inputs in the input's, rad and N·m for the arms):

* ``status`` — ``ok``, ``diverged`` (``diverged_iteration`` is the iteration that diverged) or ``error``;
  ``message`` says where it diverged (iteration and time into the period) or what the error was;
* ``iterations`` — the iterations completed;
* ``final_error``, ``best_error`` — the worst channel's ``max_k |e_j|`` in the last completed iteration and its
  smallest value over the run (at ``best_iteration``);
* ``first_below_epsilon`` — the first iteration whose every channel stays below ``run.epsilon`` (empty: never);
* ``max_u_first``, ``max_u_last`` — ``max_k max_j |u_j|`` in the first and the last completed iterations;
* ``chattering`` — the input's total variation per second in the last completed iteration;
* ``run_time_s`` — the point's wall time on its worker (build, simulation, files); ``worker`` — its address.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from rlc.errors import DivergenceError
from rlc.experiments.build import build_case
from rlc.experiments.casework import CaseTask, folder_files, saved_case
from rlc.experiments.engine import worker_address
from rlc.experiments.schema import CaseConfig
from rlc.experiments.storage import read_case
from rlc.sim.keep import KEEP_NONE
from rlc.sim.runner import RunInterrupted, simulate

METRIC_COLUMNS = ("status", "iterations", "final_error", "best_error", "best_iteration", "first_below_epsilon",
                  "max_u_first", "max_u_last", "chattering", "diverged_iteration", "message", "run_time_s",
                  "worker")
STATUS = {"completed": "ok", "diverged": "diverged"}


@dataclass(frozen=True)
class PointTask:
    """A point to run: its id, its case (values applied), the experiment's seed and what it keeps."""

    point: str
    case_name: str
    case: CaseConfig
    seed: int
    keep: str


@dataclass(frozen=True)
class PointResult:
    """A point's row (:data:`METRIC_COLUMNS` and ``point``) and the files it keeps (name → content)."""

    row: dict[str, Any]
    files: dict[str, bytes]


def summary(metrics: dict[str, np.ndarray], *, epsilon: float) -> dict[str, Any]:
    """The metric columns of a row from per-iteration metrics (``max_abs_e`` (I, n), the others (I,))."""
    if "max_abs_e" not in metrics or len(metrics["max_abs_e"]) == 0:
        return {"iterations": 0, "final_error": None, "best_error": None, "best_iteration": None,
                "first_below_epsilon": None, "max_u_first": None, "max_u_last": None, "chattering": None}
    errors = np.asarray(metrics["max_abs_e"], dtype=float)
    worst = errors.max(axis=1)
    iterations = np.asarray(metrics["iteration"], dtype=int)
    best = int(np.argmin(worst))
    below = np.flatnonzero(np.all(errors < epsilon, axis=1))
    return {"iterations": int(len(worst)), "final_error": float(worst[-1]), "best_error": float(worst[best]),
            "best_iteration": int(iterations[best]),
            "first_below_epsilon": int(iterations[below[0]]) if below.size else None,
            "max_u_first": float(metrics["max_abs_u"][0]), "max_u_last": float(metrics["max_abs_u"][-1]),
            "chattering": float(metrics["chattering"][-1])}


def run_point(task: PointTask) -> PointResult:
    """Build and simulate one point (on a worker); its row and kept files."""
    started = time.perf_counter()
    if task.keep == "summary":
        row, files = _simulated(task), {}
    else:
        row, files = _saved(task)
    row.update(point=task.point, run_time_s=time.perf_counter() - started, worker=worker_address())
    return PointResult(row, files)


def _simulated(task: PointTask) -> dict[str, Any]:
    epsilon = task.case.run.epsilon
    try:
        setup = build_case(task.case_name, task.case, seed=task.seed)
        result = simulate(setup.plant, setup.partition, setup.trajectory, iterations=task.case.run.iterations,
                          **{**setup.simulate_kwargs(), "keep": KEEP_NONE})
    except RunInterrupted:
        raise
    except DivergenceError as error:
        return {**summary(error.result.metrics, epsilon=epsilon), "status": "diverged",
                "diverged_iteration": int(error.iteration), "message": str(error)}
    except Exception as error:  # noqa: BLE001 - a point's error is its result; the others go on
        return {**summary({}, epsilon=epsilon), "status": "error", "diverged_iteration": None,
                "message": f"{type(error).__name__}: {error}"}
    return {**summary(result.metrics, epsilon=epsilon), "status": "ok", "diverged_iteration": None, "message": None}


def _saved(task: PointTask) -> tuple[dict[str, Any], dict[str, bytes]]:
    case_task = CaseTask(task.point, task.case, task.seed, keep=None if task.keep == "all" else KEEP_NONE)
    try:
        with saved_case(case_task) as (status, message, folder):
            if status == "interrupted":
                raise KeyboardInterrupt
            data = read_case(folder / "trials.h5")
            files = folder_files(folder)
    except KeyboardInterrupt:
        raise
    except Exception as error:  # noqa: BLE001 - as in _simulated
        return {**summary({}, epsilon=task.case.run.epsilon), "status": "error", "diverged_iteration": None,
                "message": f"{type(error).__name__}: {error}"}, {}
    row = {**summary(data["metrics"], epsilon=task.case.run.epsilon), "status": STATUS.get(status, status),
           "diverged_iteration": int(data["attrs"]["next_iteration"]) if status == "diverged" else None,
           "message": None if status == "completed" else message.removeprefix(f"{task.point}: ")}
    return row, files if task.keep == "all" else {"metrics.csv": files["metrics.csv"]}
