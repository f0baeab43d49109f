"""A figure that cannot be drawn costs the figure, not the run: the results, the report and the other figures are
put in place, the failure is named with its reason, and the command exits 1 saying that ``rlc plot`` draws them
again — whether the figure was drawn in this process, in the figure worker, or beside the summary page."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from processes import survivors_of_a_kill
from typer.testing import CliRunner

from rlc.cli import app
from rlc.errors import FiguresFailed
from rlc.experiments.execute import run_experiment
from rlc.experiments.schema import load

CONFIG = 'name = "f"\n[run]\niterations = 2\n[cases.one]\n[cases.two]\nrun.mode = "align"\n'


def _config(tmp_path: Path) -> Path:
    path = tmp_path / "f.toml"
    path.write_text(CONFIG)
    return path


def test_a_failing_figure_in_this_process_leaves_the_run_complete(tmp_path, monkeypatch):
    from rlc.experiments import plots

    real = plots.DRAW["max_error"]

    def broken_for_one(case, data, folder):
        if case == "one":
            raise ValueError("a plotting bug\nsecond line")
        return real(case, data, folder)

    monkeypatch.setitem(plots.DRAW, "max_error", broken_for_one)
    out = tmp_path / "out"
    outcome = run_experiment(load(_config(tmp_path)), out)
    assert outcome.figure_failures == ["the figures of one: ValueError: a plotting bug"]
    assert "not every figure" in outcome.state and "rlc plot" in outcome.state
    assert json.loads((out / "summary.json").read_text())["status"] == "complete"
    assert (out / "report.md").exists() and (out / "one" / "trials.h5").exists()
    figures = sorted(path.name for path in (out / "figures").iterdir())
    assert figures == ["summary_max_error.png", "two_max_error.png"]


def test_a_failing_figure_in_the_worker_is_named_and_the_others_published(tmp_path):
    from rlc.experiments.figures import FigureDrawer

    out = tmp_path / "out"
    run_experiment(load(_config(tmp_path)), out, figures="none")
    drawer = FigureDrawer("default", parallel=True)
    try:
        drawer.submit(out, "one")
        drawer.submit(out, "ghost")  # no such record: the worker's drawing fails
        with pytest.raises(FiguresFailed) as raised:
            drawer.finish(out, ["one", "two"])
    finally:
        drawer.close()
    assert len(raised.value.failures) == 1
    assert raised.value.failures[0].startswith("the figures of ghost: RecordError: ")
    assert "ghost/trials.h5: no such file" in raised.value.failures[0]
    assert sorted(path.name for path in (out / "figures").iterdir()) == ["one_max_error.png",
                                                                          "summary_max_error.png"]


def test_the_command_names_the_missing_figures_and_exits_1(tmp_path, monkeypatch):
    from rlc.experiments.figures import FigureDrawer

    real = FigureDrawer.finish

    def finish(self, parent, names, **options):
        real(self, parent, names, **options)
        raise FiguresFailed(["the figures of one: ValueError: a plotting bug"])

    monkeypatch.setattr(FigureDrawer, "finish", finish)
    out = tmp_path / "out"
    result = CliRunner().invoke(app, ["run", str(_config(tmp_path)), "--out", str(out), "--quiet"])
    text = " ".join(result.output.split())
    assert result.exit_code == 1, result.output
    assert "figure not drawn: the figures of one: ValueError: a plotting bug" in text
    assert f"`rlc plot {out}` draws them again" in text
    assert json.loads((out / "summary.json").read_text())["status"] == "complete"
    plotted = CliRunner().invoke(app, ["plot", str(out), "--figures", "default"])
    assert plotted.exit_code == 1 and "figure not drawn: the figures of one" in " ".join(plotted.output.split())


def test_a_failing_summary_page_leaves_no_link_to_it_in_the_report(tmp_path, monkeypatch):
    from rlc.experiments import plots

    def broken(cases, folder):
        raise RuntimeError("no page today")

    monkeypatch.setattr(plots, "plot_summary", broken)
    out = tmp_path / "out"
    outcome = run_experiment(load(_config(tmp_path)), out)
    assert outcome.figure_failures == ["the summary page: RuntimeError: no page today"]
    report = (out / "report.md").read_text()
    assert "summary_max_error" not in report and "figures/one_max_error.png" in report


def test_ctrl_c_while_figures_are_drawn_leaves_no_unfinished_figures_in_a_replaced_run(tmp_path, monkeypatch):
    from rlc.experiments.figures import FigureDrawer

    config, out = load(_config(tmp_path)), tmp_path / "out"
    run_experiment(config, out, figures="none")

    def interrupted(self, parent, names, **options):
        (self._folder(parent) / "half.png").write_bytes(b"")  # figures under way when Ctrl-C comes
        raise KeyboardInterrupt

    monkeypatch.setattr(FigureDrawer, "finish", interrupted)
    outcome = run_experiment(config, out, overwrite=True)
    assert outcome.figures_interrupted
    assert json.loads((out / "summary.json").read_text())["status"] == "complete"
    assert [path.name for path in out.iterdir() if path.name.startswith(".")] == []


ORPHANED_WORKER = """
import os, sys, time
from rlc.experiments.figures import FigureDrawer
drawer = FigureDrawer("default", parallel=True)
drawer.start()
pool = drawer._pool
pool.submit(os.getpid).result(timeout=120)  # the worker is up (its initializer ran)
open({pid_file!r}, "w").write(" ".join(str(pid) for pid in pool._processes))
time.sleep(120)
"""


def test_a_run_killed_outright_leaves_no_figure_worker_behind(tmp_path):
    pid_file = tmp_path / "workers"
    script = ORPHANED_WORKER.format(pid_file=str(pid_file))
    assert survivors_of_a_kill(script, pid_file, starting="the figure worker") == []


def test_a_failing_comparison_figure_leaves_the_table_and_the_report(tmp_path, monkeypatch):
    from rlc.experiments import compare

    def broken(rows, comparison, path):
        raise ValueError("no comparison today")

    monkeypatch.setattr(compare, "plot_comparison", broken)
    config = tmp_path / "c.toml"
    config.write_text('name = "c"\n[run]\niterations = 2\n[scenarios.nominal]\n[controllers.ilc]\nkind = "ilc"\n')
    out = tmp_path / "out"
    result = CliRunner().invoke(app, ["compare", str(config), "--out", str(out), "--quiet", "--workers", "0"])
    text = " ".join(result.output.split())
    assert result.exit_code == 1, result.output
    assert "figure not drawn: the comparison figure: ValueError: no comparison today" in text
    assert (out / "comparison.csv").exists() and "comparison.png" not in (out / "report.md").read_text()
    assert json.loads((out / "summary.json").read_text())["status"] == "complete"
