"""``rlc sweep``: run every point of a sweep on the engine, stream the rows into the table, draw, report.

An output folder::

    DIR/
      config.toml                  the resolved base experiment and its [sweep] table (re-runs the study)
      sweep.json                   what --resume checks: the swept case resolved, its seed, the rlc version
      points.parquet, points.csv   one row per point (rlc.experiments.point), rewritten as points finish
      points.jsonl                 the same rows, appended as they finish (what a killed run leaves)
      points/<id>/                 metrics.csv (keep = "metrics"); trials.h5 too (keep = "all")
      figures/                     grid.png (one grid key: a line; two: a heat map), ecdf.png, scatter.png
      report.md                    the best points, the share that diverged, the figures

Points run on :mod:`rlc.experiments.engine`; a point is in the table exactly once, whether it finished, diverged
or raised. ``resume = True`` runs only the points not yet in the table, after checking that the table was made
by the same swept case. Where the grid's keys are ``controller.beta_ff`` and ``run.sample_period_s``, the
sampled-data gain check (:mod:`rlc.experiments.gaincheck`) predicts the largest stable β_ff at each ``T_s``.
"""

from __future__ import annotations

import functools
import json
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from rlc import __version__
from rlc.atomic import write_text
from rlc.experiments.build import build_case
from rlc.experiments.casework import CaseTask, warm_up, write_files
from rlc.experiments.engine import EngineOptions, EngineStats, run_tasks
from rlc.experiments.gaincheck import predicted_beta_ff_limit
from rlc.experiments.point import PointResult, PointTask, run_point
from rlc.experiments.pointtable import JOURNAL, PARQUET, PointTable, load_rows
from rlc.experiments.schema import ConfigError
from rlc.experiments.sweepconfig import GAIN_KEYS, Sweep

Progress = Callable[[int, int, dict[str, Any] | None], None]
"""``progress(done, total, row)``: called with ``done = 0`` and no row first, then as each point finishes."""


@dataclass
class SweepOutcome:
    """What a sweep did: points in the study, already in the table, run now; statuses of the whole table."""

    total: int
    skipped: int
    ran: int = 0
    counts: Counter = field(default_factory=Counter)
    interrupted: bool = False
    stats: EngineStats | None = None


def units(sweep: Sweep) -> dict[str, str]:
    """Unit of each metric column, from the swept plant's signals."""
    signals = build_case(sweep.case_name, sweep.base, seed=sweep.experiment.seed).plant.signals
    error, command = signals.error_unit(), signals.input_unit()
    return {"final_error": error, "best_error": error, "max_u_first": command, "max_u_last": command,
            "chattering": f"{command}/s", "run_time_s": "s"}


def _identity(sweep: Sweep) -> dict[str, Any]:
    return {"rlc_version": __version__, "name": sweep.experiment.name, "case": sweep.case_name,
            "seed": sweep.experiment.seed, "keys": list(sweep.keys),
            "base": sweep.base.model_dump(mode="json")}


def _differences(saved: Any, current: Any, prefix: str = "") -> list[str]:
    """Key paths where two JSON values differ."""
    if isinstance(saved, dict) and isinstance(current, dict):
        out = []
        for name in sorted(set(saved) | set(current)):
            out += _differences(saved.get(name), current.get(name), f"{prefix}{name}.")
        return out
    return [] if saved == current else [prefix.rstrip(".")]


def saved_rows(sweep: Sweep, out_dir: Path, *, resume: bool) -> dict[str, dict[str, Any]]:
    """The rows already in ``out_dir`` (none unless ``resume``); refuses a folder that holds another study.

    Raises
    ------
    ConfigError
        ``--out`` holding a sweep without ``resume``; ``--resume`` of a folder without a sweep, or of one made
        by another swept case (the differing keys named).
    """
    identity = out_dir / "sweep.json"
    holds = identity.exists() or (out_dir / PARQUET).exists() or (out_dir / JOURNAL).exists()
    if not resume:
        if holds:
            raise ConfigError(f"--out {out_dir}", "holds a sweep already: continue it with --resume "
                                                  f"{out_dir}, or choose another folder")
        return {}
    if not identity.exists():
        raise ConfigError(f"--resume {out_dir}", "no sweep there (no sweep.json)")
    saved = json.loads(identity.read_text(encoding="utf-8"))
    current = json.loads(json.dumps(_identity(sweep)))
    differing = [key for key in _differences({k: saved.get(k) for k in ("case", "seed", "base")},
                                             {k: current[k] for k in ("case", "seed", "base")})]
    if differing:
        shown = ", ".join(d.replace("base.", f"cases.{sweep.case_name}.", 1) for d in differing[:5])
        raise ConfigError(f"--resume {out_dir}", f"the table was made by another study: {shown} differ"
                                                 f"{' (and more)' if len(differing) > 5 else ''}")
    return load_rows(out_dir)


def gain_limits(sweep: Sweep) -> dict[float, float] | None:
    """``T_s`` → predicted largest stable β_ff, where the grid's two keys are β_ff and ``T_s`` (else None)."""
    if set(sweep.section.grid) != set(GAIN_KEYS):
        return None
    limits: dict[float, float] = {}
    for point in sweep.points:
        period = float(point.values["run.sample_period_s"])
        if period in limits:
            continue
        limit = predicted_beta_ff_limit(build_case(sweep.case_name, sweep.cases[point.id], seed=sweep.experiment.seed))
        if limit is None:
            return None
        limits[period] = limit
    return dict(sorted(limits.items()))


def run_sweep(sweep: Sweep, out_dir: str | Path, *, options: EngineOptions, resume: bool = False,
              progress: Progress | None = None, notice: Callable[[str], None] = lambda text: None) -> SweepOutcome:
    """Run the points of ``sweep`` not yet in ``out_dir``'s table; write the table, figures and report.

    Ctrl-C cancels what runs and keeps what finished (``outcome.interrupted``); the figures and the report then
    show the finished points.

    Raises
    ------
    ConfigError
        Bad ``--out`` or ``--resume`` (see :func:`saved_rows`).
    rlc.experiments.engine.EngineError
        The cluster cannot run the points.
    rlc.experiments.pointtable.TableWriteError
        The table could not be written (what was written before stays readable).
    """
    out_dir = Path(out_dir)
    rows = saved_rows(sweep, out_dir, resume=resume)
    out_dir.mkdir(parents=True, exist_ok=True)
    write_text(out_dir / "config.toml", sweep.to_toml())
    write_text(out_dir / "sweep.json", json.dumps(_identity(sweep), indent=1) + "\n")
    table = PointTable(out_dir, keys=sweep.keys, order=[p.id for p in sweep.points], units=units(sweep), rows=rows)
    points = {p.id: p for p in sweep.points}
    todo = {p.id: PointTask(p.id, sweep.case_name, sweep.cases[p.id], sweep.experiment.seed, sweep.section.keep)
            for p in sweep.points if p.id not in table}
    outcome = SweepOutcome(total=len(sweep.points), skipped=len(sweep.points) - len(todo))
    if progress is not None:
        progress(0, len(todo), None)

    def record(row: dict[str, Any]) -> None:
        table.add({**points[row["point"]].values, **row})
        outcome.ran += 1
        if progress is not None:
            progress(outcome.ran, len(todo), row)

    def delivered(point: str, result: PointResult) -> None:
        if result.files:
            write_files(out_dir / "points" / point, result.files)
        record(result.row)

    def failed(point: str, message: str) -> None:
        record({"point": point, "status": "error", "message": message})

    first = next(iter(todo.values()), None)
    prepare = None if first is None else functools.partial(warm_up, CaseTask(first.case_name, first.case, first.seed))
    try:
        if todo:
            outcome.stats = run_tasks(run_point, todo, options=options, on_result=delivered, on_failure=failed,
                                      prepare=prepare, notice=notice)
    except KeyboardInterrupt:
        outcome.interrupted = True
    except BaseException:
        _save_quietly(table)
        raise
    try:
        table.save()
    finally:
        table.close()
    outcome.counts = Counter(row["status"] for row in table.rows.values() if row["point"] in points)
    finish(sweep, out_dir, table.ordered(), outcome, options=options)
    return outcome


def _save_quietly(table: PointTable) -> None:
    """Save what finished when the run stops on an error (which is the one reported)."""
    try:
        table.save()
    except Exception:  # noqa: BLE001 - the original error is raised by the caller
        pass
    table.close()


def finish(sweep: Sweep, out_dir: Path, rows: list[dict[str, Any]], outcome: SweepOutcome, *,
           options: EngineOptions) -> Path:
    """Figures and ``report.md`` of the rows of this study's points."""
    from rlc.experiments.sweepplots import plot_sweep
    from rlc.experiments.sweepreport import write_sweep_report

    ids = {p.id for p in sweep.points}
    rows = [row for row in rows if row["point"] in ids]
    limits = gain_limits(sweep)
    metric_units = units(sweep)
    figures = plot_sweep(sweep, rows, out_dir / "figures", units=metric_units, limits=limits)
    where = options.describe()
    if options.scheduler is not None and outcome.stats is not None:
        where += f" ({outcome.stats.workers} worker{'s' if outcome.stats.workers != 1 else ''})"
    return write_sweep_report(sweep, rows, out_dir, figures=figures, limits=limits, outcome=outcome, where=where,
                              units=metric_units)

