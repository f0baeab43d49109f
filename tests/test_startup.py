"""The command's start-up holds the garbage collector and every long command releases it before its work; the
summary page drawn in a process forked from the figure worker is the page drawn alone, a failure in it is
reported, and the forked process dies with the worker."""

from __future__ import annotations

import gc
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from PIL import Image
from processes import survivors_of_a_kill

from rlc import startup
from rlc.errors import FiguresFailed

TINY = 'name = "t"\n[run]\niterations = 2\n[cases.one]\n[cases.two]\nrun.mode = "align"\n'


@pytest.fixture
def collector():
    """Leave the collector as the test found it (enabled, nothing frozen)."""
    enabled = gc.isenabled()
    yield
    gc.unfreeze()
    startup._HELD.update(by_entry_point=False, command_started=None)
    (gc.enable if enabled else gc.disable)()


def test_held_collection_is_released_frozen_and_only_if_the_entry_point_held_it(collector):
    gc.enable()
    startup.release_collection()  # not held: nothing changes
    assert gc.isenabled() and gc.get_freeze_count() == 0
    startup.hold_collection()
    assert not gc.isenabled()
    startup.release_collection()
    assert gc.isenabled() and gc.get_freeze_count() > 0
    gc.unfreeze()
    gc.disable()  # the embedding program turned it off itself: the entry point must not turn it on
    startup.hold_collection()
    startup.release_collection()
    assert not gc.isenabled() and gc.get_freeze_count() == 0


SPY = """
import gc, sys
import rlc.experiments.execute as execute
real = execute.simulate
def spy(*args, **kwargs):
    print("collector", gc.isenabled(), gc.get_freeze_count() > 0, file=sys.stderr)
    return real(*args, **kwargs)
execute.simulate = spy
sys.argv = ["rlc", "run", {config!r}, "--out", {out!r}, "--quiet", "--figures", "none"]
from rlc.__main__ import main
main()
"""


def test_rlc_run_simulates_with_the_collector_on_and_the_start_up_frozen(tmp_path):
    config = tmp_path / "t.toml"
    config.write_text(TINY)
    done = subprocess.run([sys.executable, "-c", SPY.format(config=str(config), out=str(tmp_path / "out"))],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    seen = [line for line in done.stderr.splitlines() if line.startswith("collector")]
    assert seen == ["collector True True"] * 2, done.stderr


@pytest.fixture(scope="module")
def saved_run(tmp_path_factory):
    from rlc.experiments.execute import run_experiment
    from rlc.experiments.schema import load

    folder = tmp_path_factory.mktemp("run")
    config = folder / "t.toml"
    config.write_text(TINY)
    run_experiment(load(config), folder / "out", figures="none")
    return folder / "out"


def _pixels(path: Path) -> np.ndarray:
    return np.asarray(Image.open(path))


def test_the_forked_summary_page_is_the_page_drawn_alone(saved_run, tmp_path):
    from rlc.experiments.figures import _draw_case, _draw_last_case_and_summary, _draw_summary

    together, alone = tmp_path / "together", tmp_path / "alone"
    together.mkdir()
    alone.mkdir()
    case = (str(saved_run / "two" / "trials.h5"), "two", str(together), ("max_error",))
    _draw_last_case_and_summary(case, (str(saved_run), ["one", "two"], str(together)))
    _draw_case(case[0], "two", str(alone), ("max_error",))
    _draw_summary(str(saved_run), ["one", "two"], str(alone))
    for name in ("two_max_error.png", "summary_max_error.png"):
        assert np.array_equal(_pixels(together / name), _pixels(alone / name)), name


def test_a_failing_summary_page_is_reported_and_the_case_figures_still_drawn(saved_run, tmp_path):
    from rlc.experiments.figures import _draw_last_case_and_summary

    case = (str(saved_run / "two" / "trials.h5"), "two", str(tmp_path), ("max_error",))
    with pytest.raises(FiguresFailed) as raised:
        _draw_last_case_and_summary(case, (str(saved_run), ["one", "missing"], str(tmp_path)))
    assert len(raised.value.failures) == 1 and raised.value.failures[0].startswith("the summary page: RecordError")
    assert "missing/trials.h5: no such file" in raised.value.failures[0]
    assert (tmp_path / "two_max_error.png").exists() and not (tmp_path / "summary_max_error.png").exists()


ORPHAN = """
import os, sys, time
from rlc.experiments import figures
def slow(out_dir, names, folder):
    open({pid_file!r}, "w").write(str(os.getpid()))
    time.sleep(60)
figures._draw_summary = slow
figures._draw_case = lambda *arguments: time.sleep(60)
figures._draw_last_case_and_summary((), ((), (), ()))
"""


def test_the_forked_summary_process_dies_with_its_worker(tmp_path):
    pid_file = tmp_path / "child.pid"
    script = ORPHAN.format(pid_file=str(pid_file))
    assert survivors_of_a_kill(script, pid_file, starting="the summary process") == []


def test_remembered_records_are_read_once_and_only_while_remembering(saved_run, tmp_path, monkeypatch):
    from rlc.experiments import plots, storage

    reads = []
    real = storage._read_case
    monkeypatch.setattr(storage, "_read_case", lambda path, **options: reads.append(Path(path).parent.name)
                        or real(path, **options))
    plots.plot_case(saved_run / "one" / "trials.h5", "one", tmp_path, ("max_error",))
    plots.plot_cases_summary(saved_run, ["one", "two"], tmp_path)
    assert reads == ["one", "one", "two"]  # not remembering: every record read again
    reads.clear()
    with storage.records_remembered():
        plots.plot_case(saved_run / "one" / "trials.h5", "one", tmp_path, ("max_error",))
        plots.plot_cases_summary(saved_run, ["one", "two"], tmp_path)
        light = storage.read_case(saved_run / "two" / "trials.h5", signals=False)
        light["attrs"]["case"] = "changed"  # a caller changing what it got changes nothing remembered
        light["metrics"] = None
        again = storage.read_case(saved_run / "two" / "trials.h5", signals=False)
    assert reads == ["one", "two"] and again["attrs"]["case"] == "two" and again["metrics"] is not None
    assert storage.read_case(saved_run / "two" / "trials.h5", signals=False)["attrs"]["case"] == "two"
    assert reads == ["one", "two", "two"]  # the block is over: read again


def test_a_summary_process_killed_before_it_could_tell_is_replaced_by_drawing_the_page_in_the_worker(
        saved_run, tmp_path, monkeypatch):
    import signal

    from rlc.experiments import figures

    worker, real = os.getpid(), figures._draw_summary

    def killed_in_the_child(*arguments):
        if os.getpid() != worker:
            os.kill(os.getpid(), signal.SIGKILL)  # the out-of-memory killer, say
        return real(*arguments)

    monkeypatch.setattr(figures, "_draw_summary", killed_in_the_child)
    case = (str(saved_run / "two" / "trials.h5"), "two", str(tmp_path), ("max_error",))
    figures._draw_last_case_and_summary(case, (str(saved_run), ["one", "two"], str(tmp_path)))
    assert (tmp_path / "summary_max_error.png").exists() and (tmp_path / "two_max_error.png").exists()


def test_remembered_records_are_copies_and_a_replaced_record_is_read_anew(saved_run, tmp_path):
    import shutil

    from rlc.experiments import storage

    record = tmp_path / "one" / "trials.h5"
    record.parent.mkdir()
    shutil.copyfile(saved_run / "one" / "trials.h5", record)
    with storage.records_remembered():
        first = storage.read_case(record, signals=False)
        first["metrics"]["max_abs_e"][0, 0] = 123.0
        first["attrs"]["input_units"].append("X")
        again = storage.read_case(record, signals=False)
        assert again["metrics"]["max_abs_e"][0, 0] != 123.0 and "X" not in again["attrs"]["input_units"]
        replacement = tmp_path / "other.h5"
        shutil.copyfile(saved_run / "two" / "trials.h5", replacement)
        os.replace(replacement, record)  # rlc replaces records whole: a new file
        assert storage.read_case(record, signals=False)["attrs"]["case"] == "two"
        with storage.records_remembered():  # nested: the outer block keeps remembering
            pass
        assert storage._REMEMBERING["on"]
    assert not storage._REMEMBERING["on"]


def test_without_fork_the_worker_draws_the_case_and_then_the_summary_page(saved_run, tmp_path, monkeypatch):
    from rlc.experiments import figures

    monkeypatch.delattr(os, "fork")
    case = (str(saved_run / "two" / "trials.h5"), "two", str(tmp_path), ("max_error",))
    figures._draw_last_case_and_summary(case, (str(saved_run), ["one", "two"], str(tmp_path)))
    assert (tmp_path / "summary_max_error.png").exists() and (tmp_path / "two_max_error.png").exists()
    with pytest.raises(FiguresFailed) as raised:
        figures._draw_last_case_and_summary(case, (str(saved_run), ["missing"], str(tmp_path)))
    assert raised.value.failures[0].startswith("the summary page: RecordError")


def test_the_run_says_how_long_the_whole_command_took_only_where_it_knows(tmp_path, monkeypatch):
    import re

    from typer.testing import CliRunner

    from rlc import startup
    from rlc.cli import app

    config = tmp_path / "one.toml"
    config.write_text('name = "one"\n[run]\niterations = 1\n')
    done = subprocess.run([str(Path(sys.executable).with_name("rlc")), "run", str(config), "--out",
                           str(tmp_path / "a"), "--quiet", "--figures", "none"], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    run, command = map(float, re.search(r"finished in ([\d.]+) s \(([\d.]+) s since the command started\)",
                                        done.stderr).groups())
    assert command >= run + 0.1  # the imports and checks before the cases count too
    monkeypatch.setitem(startup._HELD, "command_started", None)  # as in a process the entry point did not start
    result = CliRunner().invoke(app, ["run", str(config), "--out", str(tmp_path / "b"), "--quiet", "--figures",
                                      "none"])
    assert result.exit_code == 0 and "finished in" in result.output and "since the command" not in result.output
