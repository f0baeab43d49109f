"""A sweep run in this process: the table against the library, its files, Ctrl-C, a full disk, resume, figures."""

from __future__ import annotations

import errno
import json
import tomllib
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
from typer.testing import CliRunner

from rlc import simulate
from rlc.cli import app
from rlc.errors import DivergenceError
from rlc.experiments import pointtable
from rlc.experiments.build import build_case
from rlc.experiments.engine import EngineOptions
from rlc.experiments.pointtable import TableWriteError, load_rows, read_table
from rlc.experiments.schema import ConfigError
from rlc.experiments.storage import read_case, read_metrics
from rlc.experiments.sweep import run_sweep
from rlc.experiments.sweepconfig import resolve_sweep
from rlc.sim.keep import KEEP_NONE

HERE = EngineOptions(workers=0)
GRID = """
name = "grid"
[run]
iterations = 4
keep_every = 0
[disturbance]
initial_state_error_bound = [0.01, 0.01, 0.0, 0.0]
[sweep]
grid."controller.beta_ff" = [2.0, 10.0, 400.0]
grid."run.sample_period_s" = [0.001, 0.002]
"""


def sweep_of(text: str):
    return resolve_sweep(tomllib.loads(text))


def library_row(sweep, point):
    """The point simulated directly with the library: (status, final worst-channel error, diverged iteration)."""
    case = sweep.cases[point.id]
    setup = build_case("main", case, seed=sweep.experiment.seed)
    try:
        result = simulate(setup.plant, setup.partition, setup.trajectory, iterations=case.run.iterations,
                          **{**setup.simulate_kwargs(), "keep": KEEP_NONE})
    except DivergenceError as error:
        return "diverged", None, error.iteration
    return "ok", float(result.max_abs_e[-1].max()), None


@pytest.fixture(scope="module")
def grid_run(tmp_path_factory):
    folder = tmp_path_factory.mktemp("sweep") / "out"
    sweep = sweep_of(GRID)
    outcome = run_sweep(sweep, folder, options=HERE)
    return sweep, folder, outcome


def test_every_point_has_its_row_and_the_rows_agree_with_the_library(grid_run):
    sweep, folder, outcome = grid_run
    rows = {row["point"]: row for row in read_table(folder)}
    assert set(rows) == {p.id for p in sweep.points} and outcome.ran == 6
    statuses = set()
    for point in sweep.points:
        row = rows[point.id]
        status, final, diverged = library_row(sweep, point)
        statuses.add(status)
        assert row["status"] == status
        assert row["controller.beta_ff"] == point.values["controller.beta_ff"]
        if status == "ok":
            assert row["final_error"] == final and row["iterations"] == 4 and row["message"] is None
        else:
            assert row["diverged_iteration"] == diverged
            assert f"at iteration {diverged}, t = " in row["message"]  # iteration and time
        assert row["worker"] == "local" and row["run_time_s"] > 0
    assert statuses == {"ok", "diverged"}  # β_ff = 400 is far beyond the sampled-data limit


def test_parquet_csv_and_journal_hold_the_same_rows(grid_run):
    _, folder, _ = grid_run
    table = read_table(folder)
    csv_lines = (folder / "points.csv").read_text().splitlines()
    assert csv_lines[0].split(",")[:4] == ["point", "controller.beta_ff", "run.sample_period_s", "status"]
    assert len(csv_lines) == 1 + len(table)
    journal = [json.loads(line) for line in (folder / "points.jsonl").read_text().splitlines()]
    assert sorted(r["point"] for r in journal) == sorted(r["point"] for r in table)
    by_point = {r["point"]: r for r in journal}
    for row in table:
        assert by_point[row["point"]]["final_error"] == row["final_error"]
    schema = pq.read_schema(folder / "points.parquet")
    assert schema.field("final_error").metadata == {b"unit": b"rad"}
    assert schema.field("max_u_last").metadata == {b"unit": "N·m".encode()}


def test_figures_and_report(grid_run):
    sweep, folder, _ = grid_run
    assert (folder / "figures" / "grid.png").stat().st_size > 20_000
    report = (folder / "report.md").read_text()
    diverged = sum(r["status"] == "diverged" for r in read_table(folder))
    assert f"**{diverged} diverged ({100 * diverged / 6:.1f} %)**" in report
    assert "## The predicted gain limit" in report and "![grid](figures/grid.png)" in report
    config = (folder / "config.toml").read_text()
    assert resolve_sweep(tomllib.loads(config)).points == sweep.points  # the written config re-runs the study


def test_one_grid_key_draws_a_line_and_random_keys_an_ecdf_and_scatter(tmp_path):
    line = sweep_of(GRID.replace('grid."run.sample_period_s" = [0.001, 0.002]\n', ""))
    run_sweep(line, tmp_path / "line", options=HERE)
    assert (tmp_path / "line" / "figures" / "grid.png").stat().st_size > 15_000
    random = sweep_of(GRID.split("[sweep]")[0] + '[sweep]\nsamples = 5\nrandom."plant.true_scale.m2" = '
                      '{ distribution = "uniform", low = 0.5, high = 1.5 }\n')
    run_sweep(random, tmp_path / "random", options=HERE)
    for name in ("ecdf", "scatter"):
        assert (tmp_path / "random" / "figures" / f"{name}.png").stat().st_size > 15_000
    assert "## Distribution of the final error" in (tmp_path / "random" / "report.md").read_text()


@pytest.mark.parametrize("keep", ["metrics", "all"])
def test_kept_files_of_each_point(tmp_path, keep):
    sweep = sweep_of(GRID.replace("[sweep]", f'[sweep]\nkeep = "{keep}"').replace("[2.0, 10.0, 400.0]", "[2.0]"))
    run_sweep(sweep, tmp_path, options=HERE)
    rows = {r["point"]: r for r in read_table(tmp_path)}
    for point in sweep.points:
        folder = tmp_path / "points" / point.id
        metrics = read_metrics(folder / "metrics.csv")
        assert np.max(metrics["max_abs_e"][-1]) == rows[point.id]["final_error"]
        assert (folder / "trials.h5").exists() == (keep == "all")
        if keep == "all":
            assert read_case(folder / "trials.h5")["attrs"]["completed"] == 4


def interrupt_after(count: int):
    def progress(done, total, row):
        if done == count:
            raise KeyboardInterrupt
    return progress


def test_ctrl_c_keeps_the_finished_points_and_resume_runs_only_the_rest(tmp_path):
    sweep = sweep_of(GRID)
    first = run_sweep(sweep, tmp_path, options=HERE, progress=interrupt_after(2))
    assert first.interrupted and first.ran == 2
    kept = {r["point"]: r for r in read_table(tmp_path)}
    assert len(kept) == 2 and "interrupted" in (tmp_path / "report.md").read_text()
    second = run_sweep(sweep, tmp_path, options=HERE, resume=True)
    assert (second.skipped, second.ran, second.interrupted) == (2, 4, False)
    rows = read_table(tmp_path)
    assert sorted(r["point"] for r in rows) == sorted(p.id for p in sweep.points)
    for row in rows:
        if row["point"] in kept:
            assert row == kept[row["point"]]  # not run again: same run time, same everything
    third = run_sweep(sweep, tmp_path, options=HERE, resume=True)
    assert (third.skipped, third.ran) == (6, 0)


def test_a_grown_study_runs_only_its_new_points(tmp_path):
    run_sweep(sweep_of(GRID), tmp_path, options=HERE)
    grown = sweep_of(GRID.replace("[2.0, 10.0, 400.0]", "[2.0, 10.0, 20.0, 400.0]"))
    outcome = run_sweep(grown, tmp_path, options=HERE, resume=True)
    assert (outcome.skipped, outcome.ran) == (6, 2)
    assert len(read_table(tmp_path)) == 8


def test_out_and_resume_are_checked(tmp_path):
    sweep = sweep_of(GRID)
    run_sweep(sweep, tmp_path, options=HERE)
    with pytest.raises(ConfigError, match="holds a sweep already"):
        run_sweep(sweep, tmp_path, options=HERE)
    with pytest.raises(ConfigError, match=r"cases.main.run.iterations differ"):
        run_sweep(sweep_of(GRID.replace("iterations = 4", "iterations = 5")), tmp_path, options=HERE, resume=True)
    with pytest.raises(ConfigError, match="no sweep there"):
        run_sweep(sweep, tmp_path / "empty", options=HERE, resume=True)


def _disk_full(*args, **kwargs):
    raise OSError(errno.ENOSPC, "No space left on device")


def test_a_full_disk_while_the_table_is_rewritten_keeps_the_previous_table(tmp_path, monkeypatch):
    monkeypatch.setattr(pointtable, "FLUSH_EVERY", 2)
    sweep = sweep_of(GRID)
    real = pq.write_table
    calls = []

    def half_then_full(table, path, **kwargs):
        calls.append(path)
        if len(calls) >= 2:  # from the second rewrite on: half a file on the disk, then no space
            Path(path).write_bytes(b"PAR1" + b"\0" * 100)
            _disk_full()
        real(table, path, **kwargs)

    monkeypatch.setattr(pq, "write_table", half_then_full)
    with pytest.raises(TableWriteError, match="points.parquet: No space left on device"):
        run_sweep(sweep, tmp_path, options=HERE)
    assert len(read_table(tmp_path)) == 2  # the first rewrite, whole
    assert len(load_rows(tmp_path)) == 4  # and the journal has every delivered point
    assert not list(tmp_path.glob(".points.parquet.*"))  # no temporary left behind
    monkeypatch.setattr(pq, "write_table", real)
    outcome = run_sweep(sweep, tmp_path, options=HERE, resume=True)
    assert (outcome.skipped, outcome.ran) == (4, 2)
    assert sorted(r["point"] for r in read_table(tmp_path)) == sorted(p.id for p in sweep.points)


def test_a_full_disk_while_journalling_tears_a_line_that_resume_runs_again(tmp_path, monkeypatch):
    sweep = sweep_of(GRID)
    real = pq.write_table
    opened = pointtable.PointTable._open_journal
    writes = []

    class Tearing:
        def __init__(self, stream):
            self.stream = stream

        def write(self, text):
            writes.append(text)
            if len(writes) == 3:  # half the third row, then the disk is full for everything
                self.stream.write(text[: len(text) // 2])
                self.stream.flush()
                monkeypatch.setattr(pq, "write_table", _disk_full)
                _disk_full()
            return self.stream.write(text)

        def __getattr__(self, name):
            return getattr(self.stream, name)

    monkeypatch.setattr(pointtable.PointTable, "_open_journal", staticmethod(lambda path: Tearing(opened(path))))
    with pytest.raises(TableWriteError, match="points.jsonl: No space left on device"):
        run_sweep(sweep, tmp_path, options=HERE)
    assert len(load_rows(tmp_path)) == 2  # the torn third line is skipped
    assert not (tmp_path / "points.parquet").exists()
    monkeypatch.setattr(pointtable.PointTable, "_open_journal", staticmethod(opened))
    monkeypatch.setattr(pq, "write_table", real)
    outcome = run_sweep(sweep, tmp_path, options=HERE, resume=True)
    assert (outcome.skipped, outcome.ran) == (2, 4)
    lines = (tmp_path / "points.jsonl").read_text().splitlines()
    assert len([line for line in lines if line.endswith("}")]) == 6  # the rows after the torn line are whole
    assert sorted(r["point"] for r in read_table(tmp_path)) == sorted(p.id for p in sweep.points)


def test_the_command_exits_1_on_a_full_disk_and_names_the_file(tmp_path, monkeypatch):
    config = tmp_path / "grid.toml"
    config.write_text(GRID)
    monkeypatch.setattr(pq, "write_table", _disk_full)
    result = CliRunner().invoke(app, ["sweep", str(config), "--out", str(tmp_path / "o"), "--workers", "0",
                                      "--quiet"])
    assert result.exit_code == 1
    text = " ".join(result.output.split())
    assert "points.parquet: No space left on device" in text and "--resume" in text
    assert "Traceback" not in result.output
