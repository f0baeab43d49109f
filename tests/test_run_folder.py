"""A run directory is a transaction: refusals, lock, overwrite, umask, summary, write failures, resume."""

from __future__ import annotations

import errno
import json
import os
import shutil
import stat
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from rlc.cli import app
from rlc.experiments.execute import run_experiment
from rlc.experiments.rundir import RunLock
from rlc.experiments.schema import load
from rlc.experiments.storage import read_case, read_metrics

RLC = str(Path(sys.executable).with_name("rlc"))
TWO_CASES = """
name = "two"
[run]
iterations = 3
[cases.first]
run.mode = "reset"
[cases.second]
run.mode = "align"
"""


def _config(tmp_path: Path, text: str = TWO_CASES, name: str = "c.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def _run(*args: str):
    result = CliRunner().invoke(app, ["run", *args, "--quiet", "--figures", "none"])
    return result, " ".join(result.output.split())


def _consistent(case_folder: Path) -> int:
    """Assert a case folder's files agree (metrics.csv, trials.h5 metrics, completed); returns completed."""
    saved = read_case(case_folder / "trials.h5")
    completed = saved["attrs"]["completed"]
    assert len(read_metrics(case_folder / "metrics.csv").get("iteration", [])) == completed
    assert len(saved["metrics"]["iteration"]) == completed
    return completed


def test_a_used_folder_is_refused_then_replaced_only_with_overwrite(tmp_path):
    config, out = _config(tmp_path), tmp_path / "out"
    assert _run(str(config), "--out", str(out))[0].exit_code == 0
    result, text = _run(str(config), "--out", str(out))
    assert result.exit_code == 2 and "holds another run" in text and "--overwrite" in text
    one = _config(tmp_path, 'name = "one"\n[run]\niterations = 2\n', "one.toml")
    assert _run(str(one), "--out", str(out), "--overwrite")[0].exit_code == 0
    assert sorted(p.name for p in out.iterdir()) == ["config.toml", "main", "report.md", "summary.json"]
    assert not list(tmp_path.glob(".out.*"))  # no staging folder or lock left beside it


def test_a_folder_of_other_files_is_never_replaced(tmp_path):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "notes.txt").write_text("precious")
    result, text = _run(str(_config(tmp_path)), "--out", str(out), "--overwrite")
    assert result.exit_code == 2 and "holds no rlc run" in text
    assert (out / "notes.txt").read_text() == "precious"


def test_a_second_run_into_a_locked_folder_names_the_holder(tmp_path):
    out = tmp_path / "out"
    lock = RunLock(out)
    lock.acquire()
    try:
        result, text = _run(str(_config(tmp_path)), "--out", str(out))
    finally:
        lock.release()
    assert result.exit_code == 2 and f"PID {os.getpid()}" in text
    assert not out.exists()


@pytest.mark.parametrize("umask", [0o022, 0o027])
def test_files_follow_the_umask(tmp_path, umask):
    out = tmp_path / "out"
    done = subprocess.run([RLC, "run", str(_config(tmp_path)), "--out", str(out), "--quiet"], capture_output=True,
                          text=True, preexec_fn=lambda: os.umask(umask))
    assert done.returncode == 0, done.stderr
    for path in out.rglob("*"):
        mode = stat.S_IMODE(path.stat().st_mode)
        assert mode == (0o777 if path.is_dir() else 0o666) & ~umask, (path, oct(mode))


def test_summary_is_written_last_and_describes_every_case(tmp_path):
    out = tmp_path / "out"
    assert _run(str(_config(tmp_path)), "--out", str(out))[0].exit_code == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "complete" and summary["rlc_version"] == "0.1.0"
    assert summary["start_utc"] <= summary["end_utc"] and summary["end_utc"].endswith("Z")
    import hashlib

    assert summary["config_sha256"] == hashlib.sha256((out / "config.toml").read_bytes()).hexdigest()
    assert set(summary["cases"]) == {"first", "second"}
    for name, case in summary["cases"].items():
        metrics = read_metrics(out / name / "metrics.csv")
        worst = metrics["max_abs_e"].max(axis=1)
        assert case["iterations"] == 3 and case["status"] == "completed"
        assert case["final_error"] == worst[-1] and case["best_error"] == worst.min()
        assert case["max_abs_u_first"] == metrics["max_abs_u"][0] and case["max_abs_u_last"] == metrics["max_abs_u"][-1]
        assert case["outcome"] and case["run_time_s"] > 0
    newest = max((p for p in out.rglob("*") if p.is_file()), key=lambda p: p.stat().st_mtime_ns)
    assert newest.name == "summary.json"


@pytest.mark.parametrize("kind", ["ilc", "computed_torque", "adaptive"])
def test_every_baseline_runs_and_plots(tmp_path, kind):
    config = _config(tmp_path, f'name = "b"\n[controller]\nkind = "{kind}"\n[run]\niterations = 3\n')
    out = tmp_path / "out"
    result = CliRunner().invoke(app, ["run", str(config), "--out", str(out), "--quiet", "--figures", "all"])
    assert result.exit_code == 0, result.output
    figures = sorted(p.name for p in (out / "figures").iterdir())
    assert "main_max_error.png" in figures and "main_tracking.png" in figures
    assert "main_memory.png" not in figures  # no memory of the partition's shape to compare with γ
    assert "| main | reset | 3 |" in (out / "report.md").read_text()
    report = (out / "report.md").read_text()
    (out / "report.md").unlink()
    result = CliRunner().invoke(app, ["plot", str(out)])
    assert result.exit_code == 0, result.output
    assert (out / "report.md").read_text() == report


def test_a_memory_figure_only_for_a_memory_of_the_partitions_shape(tmp_path):
    out = tmp_path / "out"
    config = _config(tmp_path, 'name = "m"\n[run]\niterations = 2\n')
    assert CliRunner().invoke(app, ["run", str(config), "--out", str(out), "--quiet", "--figures", "all"]).exit_code == 0
    assert (out / "figures" / "main_memory.png").stat().st_size > 10_000


def test_injected_full_disk_exits_1_naming_the_file_and_keeps_complete_cases(tmp_path, monkeypatch):
    import rlc.experiments.storage as storage

    real = storage.write_bytes
    calls = []

    def full_disk(path, data):
        calls.append(path)
        if len(calls) == 2:  # the second case's trials.h5
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))
        real(path, data)

    monkeypatch.setattr(storage, "write_bytes", full_disk)
    out = tmp_path / "out"
    result, text = _run(str(_config(tmp_path)), "--out", str(out))
    assert result.exit_code == 1, text
    assert "No space left on device" in text and "trials.h5" in text and "Traceback" not in text
    assert "holds the complete records of first" in text
    assert _consistent(out / "first") == 3
    assert not (out / "second").exists() and not list(out.glob(".*partial*"))
    monkeypatch.setattr(storage, "write_bytes", real)
    result, text = _run(str(_config(tmp_path)), "--resume", str(out))  # once there is room: finish it
    assert result.exit_code == 0, text
    assert _consistent(out / "first") == 3 and _consistent(out / "second") == 3


def test_injected_full_disk_during_overwrite_keeps_the_previous_run(tmp_path, monkeypatch):
    import rlc.experiments.storage as storage

    config, out = _config(tmp_path), tmp_path / "out"
    assert _run(str(config), "--out", str(out))[0].exit_code == 0
    before = {p.relative_to(out): p.read_bytes() for p in out.rglob("*") if p.is_file()}

    def full_disk(path, data):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))

    monkeypatch.setattr(storage, "write_bytes", full_disk)
    result, text = _run(str(config), "--out", str(out), "--overwrite", "--set", "run.iterations=2")
    assert result.exit_code == 1 and "still holds the previous run, unchanged" in text
    assert {p.relative_to(out): p.read_bytes() for p in out.rglob("*") if p.is_file()} == before
    assert not list(tmp_path.glob(".out.*"))


@pytest.fixture
def small_tmpfs(tmp_path):
    """A 5 MB tmpfs (root only; else the injected-ENOSPC tests above stand in)."""
    if os.geteuid() != 0:
        pytest.skip("mounting a tmpfs needs root; the injected-ENOSPC tests cover the same paths")
    mount = tmp_path / "small"
    mount.mkdir()
    subprocess.run(["mount", "-t", "tmpfs", "-o", "size=5m", "tmpfs", str(mount)], check=True)
    try:
        yield mount
    finally:
        subprocess.run(["umount", str(mount)], check=True)


def test_a_real_full_disk_exits_1_without_a_crash_and_never_mixes_runs(tmp_path, small_tmpfs):
    config = _config(tmp_path, TWO_CASES.replace("iterations = 3", "iterations = 20\nkeep_every = 1"))
    out = small_tmpfs / "out"
    done = subprocess.run([RLC, "run", str(config), "--out", str(out), "--quiet"], capture_output=True, text=True)
    assert done.returncode == 1, done.stderr  # 20 kept iterations of 1000 samples: ~4 MB per case
    assert "No space left on device" in done.stderr and "Traceback" not in done.stderr
    assert not list(out.glob(".*partial*")) and not list(small_tmpfs.glob(".out.*"))
    for case in ("first", "second"):
        if (out / case).exists():
            assert _consistent(out / case) == 20
    # a smaller run fits (once the first one is gone); replacing it with one that does not fit leaves it whole
    shutil.rmtree(out)
    small = _config(tmp_path, TWO_CASES, "small.toml")
    fresh = small_tmpfs / "fresh"
    assert subprocess.run([RLC, "run", str(small), "--out", str(fresh), "--quiet", "--figures", "none"],
                          capture_output=True).returncode == 0
    before = {p.relative_to(fresh): p.read_bytes() for p in fresh.rglob("*") if p.is_file()}
    done = subprocess.run([RLC, "run", str(config), "--out", str(fresh), "--overwrite", "--quiet"],
                          capture_output=True, text=True)
    assert done.returncode == 1 and "still holds the previous run, unchanged" in " ".join(done.stderr.split())
    assert {p.relative_to(fresh): p.read_bytes() for p in fresh.rglob("*") if p.is_file()} == before


# --- resume -----------------------------------------------------------------------------------------------


def test_an_interrupted_multi_case_run_is_resumed_to_the_uninterrupted_result(tmp_path):
    text = TWO_CASES.replace("iterations = 3", "iterations = 5") + "[cases.third]\nrun.mode = \"reset\"\n"
    config = _config(tmp_path, text)
    experiment = load(config)
    whole = tmp_path / "whole"
    run_experiment(experiment, whole, figures="none")

    def stop(case, done, total, error):
        if case == "second" and done == 2:
            raise KeyboardInterrupt

    out = tmp_path / "out"
    outcome = run_experiment(experiment, out, progress=stop, figures="none")
    assert outcome.statuses == {"first": "completed", "second": "interrupted"}
    assert _consistent(out / "first") == 5 and _consistent(out / "second") == 2 and not (out / "third").exists()
    assert json.loads((out / "summary.json").read_text())["status"] == "interrupted"
    first_before = (out / "first" / "trials.h5").read_bytes()
    result, text = _run(str(config), "--resume", str(out))
    assert result.exit_code == 0, text
    assert "first: kept as saved" in text and "second: align, 3 iteration(s) from iteration 2" in text
    assert (out / "first" / "trials.h5").read_bytes() == first_before  # finished cases are left alone
    for case in ("first", "second", "third"):
        resumed, reference = read_metrics(out / case / "metrics.csv"), read_metrics(whole / case / "metrics.csv")
        np.testing.assert_array_equal(resumed["iteration"], np.arange(5))
        np.testing.assert_allclose(resumed["max_abs_e"], reference["max_abs_e"], rtol=1e-12)
        assert read_case(out / case / "trials.h5")["attrs"]["next_iteration"] == 5


def test_ilc_resumes_with_its_own_memory_shape(tmp_path):
    config = _config(tmp_path, 'name = "i"\n[controller]\nkind = "ilc"\n[run]\niterations = 2\n')
    out = tmp_path / "out"
    assert _run(str(config), "--out", str(out))[0].exit_code == 0
    result, text = _run(str(config), "--resume", str(out))
    assert result.exit_code == 0, text
    assert read_case(out / "main" / "trials.h5")["attrs"]["next_iteration"] == 4


def test_a_resume_that_diverges_at_once_records_the_right_next_iteration(tmp_path):
    config = _config(tmp_path, 'name = "d"\n[run]\niterations = 3\n')
    out = tmp_path / "out"
    assert _run(str(config), "--out", str(out))[0].exit_code == 0
    result, text = _run(str(config), "--resume", str(out), "--set", "run.input_limit=1.0")
    assert result.exit_code == 1 and "at iteration 3" in text
    attrs = read_case(out / "main" / "trials.h5")["attrs"]
    assert attrs["next_iteration"] == 3 and attrs["status"] == "diverged" and attrs["completed"] == 3


def test_a_resume_with_another_plant_is_refused_unless_anyway(tmp_path):
    config = _config(tmp_path, 'name = "p"\n[run]\niterations = 2\n')
    out = tmp_path / "out"
    assert _run(str(config), "--out", str(out))[0].exit_code == 0
    result, text = _run(str(config), "--resume", str(out), "--set", "plant.parameters.m2=30.0")
    assert result.exit_code == 2 and "cases.main.plant.parameters.m2" in text and "--resume-anyway" in text
    result, text = _run(str(config), "--resume", str(out), "--set", "plant.parameters.m2=30.0", "--resume-anyway")
    assert result.exit_code == 0, text


@pytest.mark.parametrize("damage", ["empty", "truncated", "bad header", "incomplete"])
def test_a_damaged_record_is_bad_input_for_resume_and_plot(tmp_path, damage):
    import h5py

    config = _config(tmp_path, 'name = "r"\n[run]\niterations = 2\n')
    out = tmp_path / "out"
    assert _run(str(config), "--out", str(out))[0].exit_code == 0
    record = out / "main" / "trials.h5"
    data = record.read_bytes()
    if damage == "empty":
        record.write_bytes(b"")
    elif damage == "truncated":
        record.write_bytes(data[: len(data) // 3])
    elif damage == "bad header":
        record.write_bytes(b"NOTHDF5!" + data[8:])
    else:
        with h5py.File(record, "a") as f:
            del f["memory_final"]
    for command in (["run", str(config), "--resume", str(out), "--quiet"], ["plot", str(out)]):
        result = CliRunner().invoke(app, command)
        text = " ".join(result.output.split())
        assert result.exit_code == 2, text
        assert "trials.h5" in text and "Traceback" not in text


# --- bad input ------------------------------------------------------------------------------------------


@pytest.mark.parametrize(("content", "expected"), [
    (b"name = \"\xff\xfe\"\n", "not UTF-8"),
    ("x = " + "[" * 100_000 + "]" * 100_000, "nested too deeply"),
    ("[trajectory]\nduration_s = 1e308", "cases.main.trajectory.duration_s"),
    ("[run]\nsample_period_s = 1e-9", "cases.main.run.sample_period_s: T_f / T_s"),
    ("seed = -1\n[disturbance]\ninitial_state_error_bound = [0.01, 0.0, 0.0, 0.0]", "seed"),
    ('name = "a\\u0000b"', "name"),
    ('name = "../x"', "name: Value error, must be a plain folder name"),
    ('name = "/"', "name"),
    (f'[cases.{"c" * 250}]', "a case name is a plain folder name"),
    ("[partition]\nlambda_max = [0.0, 1e308]", "cases.main.partition.lambda_max"),
    ("[trajectory]\noffset_rad = [1e308, 0.0]", "cases.main.trajectory.offset_rad"),
    ("[partition]\nc1 = 1e308", "cases.main.partition.c1"),
])
def test_bad_input_exits_2_before_anything_runs(tmp_path, content, expected):
    config = tmp_path / "bad.toml"
    config.write_bytes(content if isinstance(content, bytes) else content.encode())
    for command in (["config", "check", str(config)], ["run", str(config), "--out", str(tmp_path / "o"), "--quiet"]):
        result = CliRunner().invoke(app, command)
        text = " ".join(result.output.split())
        assert result.exit_code == 2, text
        assert expected in text and "Traceback" not in text
    assert not (tmp_path / "o").exists()


def test_bad_paths_exit_2(tmp_path):
    config = _config(tmp_path, 'name = "x"\n[run]\niterations = 1\n')
    assert CliRunner().invoke(app, ["config", "check", str(tmp_path)]).exit_code == 2  # a folder as config
    regular = tmp_path / "file"
    regular.write_text("")
    for out, expected in ((regular / "out", "is a file, not a folder"), (tmp_path / ("d" * 300), "bytes")):
        result, text = _run(str(config), "--out", str(out))
        assert result.exit_code == 2 and expected in text, text


def test_an_absurd_memory_estimate_is_refused_with_the_estimate(tmp_path):
    config = _config(tmp_path, 'name = "big"\n[run]\nsample_period_s = 1e-6\niterations = 100000\nkeep_every = 1\n')
    result = CliRunner().invoke(app, ["config", "check", str(config)])
    text = " ".join(result.output.split())
    assert result.exit_code == 2 and "cases.main.run: this case would hold about" in text and "TB" in text


def test_ctrl_c_while_figures_are_drawn_keeps_the_results_and_writes_the_report(tmp_path, monkeypatch):
    from rlc.experiments.figures import FigureDrawer

    def interrupted(self, parent, names, **options):
        raise KeyboardInterrupt

    monkeypatch.setattr(FigureDrawer, "finish", interrupted)
    out = tmp_path / "out"
    outcome = run_experiment(load(_config(tmp_path)), out)
    assert outcome.figures_interrupted and outcome.interrupted and not outcome.cases_interrupted
    assert "rlc plot" in outcome.state
    assert (out / "report.md").exists() and json.loads((out / "summary.json").read_text())["status"] == "complete"
    assert _consistent(out / "first") == 3 and _consistent(out / "second") == 3


def test_the_config_a_comparison_wrote_runs_again(tmp_path):
    config = _config(tmp_path, '[run]\niterations = 2\n[scenarios.nominal]\n[controllers.ilc]\nkind = "ilc"\n'
                               '[controllers.adaptive]\nkind = "adaptive"\n')
    first = tmp_path / "compare"
    assert CliRunner().invoke(app, ["compare", str(config), "--out", str(first), "--quiet"]).exit_code == 0
    result = CliRunner().invoke(app, ["run", str(first / "config.toml"), "--out", str(tmp_path / "again"), "--quiet",
                                      "--figures", "all"])
    assert result.exit_code == 0, result.output
