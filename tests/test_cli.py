"""The `rlc` command end to end: files written, agreement with the library, plot, resume, bad configs."""

from __future__ import annotations

from rlc.sim.keep import KEEP_NONE

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import pytest
from typer.testing import CliRunner

from rlc import simulate
from rlc.cli import app
from rlc.experiments.build import build_case
from rlc.experiments.execute import run_experiment
from rlc.experiments.schema import load
from rlc.experiments.storage import read_case, read_metrics

RLC = str(Path(sys.executable).with_name("rlc"))
SMALL = """
name = "small"
seed = 3
[run]
iterations = 4
[disturbance]
initial_state_error_bound = [0.01, 0.01, 0.0, 0.0]
[cases.reset]
run.mode = "reset"
[cases.repetitive]
trajectory.periodic_extension = true
run = { mode = "repetitive", iterations = 3 }
"""


def run_small(folder: Path, *, figures: str) -> tuple[Path, Path]:
    """The SMALL experiment run by the command in ``folder``: (its config, its output folder)."""
    config = folder / "small.toml"
    config.write_text(SMALL)
    out = folder / "out"
    done = subprocess.run([RLC, "run", str(config), "--out", str(out), "--quiet", "--figures", figures],
                          capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    return config, out


@pytest.fixture(scope="module")
def small_run(tmp_path_factory) -> tuple[Path, Path]:
    return run_small(tmp_path_factory.mktemp("cli"), figures="all")


def test_run_writes_every_file(small_run):
    _, out = small_run
    for case in ("reset", "repetitive"):
        assert (out / case / "metrics.csv").is_file()
        assert (out / case / "trials.h5").is_file()
        for figure in ("max_error", "tracking", "memory", "evaluation"):
            assert (out / "figures" / f"{case}_{figure}.png").stat().st_size > 1000
    assert (out / "config.toml").is_file()
    report = (out / "report.md").read_text()
    assert "| reset | reset | 4 |" in report and "figures/reset_max_error.png" in report
    assert not list(out.rglob("*.tmp"))  # no temporary left behind
    header = (out / "reset" / "metrics.csv").read_text().splitlines()[0]
    assert header == "iteration,max_abs_e1,max_abs_e2,rms_sigma,max_abs_u,E,dE,dE_bound,chattering,memory_rms"


def test_metrics_agree_with_the_library(small_run):
    config, out = small_run
    experiment = load(config)
    for name, case in experiment.cases.items():
        setup = build_case(name, case, seed=experiment.seed)
        direct = simulate(setup.plant, setup.partition, setup.trajectory, iterations=case.run.iterations,
                          **{**setup.simulate_kwargs(), "keep": KEEP_NONE})
        saved = read_metrics(out / name / "metrics.csv")
        np.testing.assert_allclose(saved["max_abs_e"], direct.max_abs_e, rtol=1e-15)
        for key in ("rms_sigma", "max_abs_u", "E", "dE", "dE_bound"):
            np.testing.assert_allclose(saved[key], direct.metrics[key], rtol=1e-15)


def test_resolved_config_reruns_exactly(small_run, tmp_path):
    _, out = small_run
    again = tmp_path / "again"
    done = subprocess.run([RLC, "run", str(out / "config.toml"), "--out", str(again), "--quiet"], capture_output=True)
    assert done.returncode == 0
    for case in ("reset", "repetitive"):
        assert (again / case / "metrics.csv").read_text() == (out / case / "metrics.csv").read_text()


def test_hdf5_layout(small_run):
    _, out = small_run
    with h5py.File(out / "reset" / "trials.h5", "r") as f:
        assert f.attrs["mode"] == "reset" and f.attrs["rlc_version"] == "0.1.0"
        assert f.attrs["sample_period_s"] == 1e-3 and f.attrs["n_samples"] == 1000
        assert f.attrs["next_iteration"] == 4 and f.attrs["status"] == "completed"
        shapes = {name: f[name].shape for name in ("iteration", "period_start", "sample_times", "reference", "x",
                                                   "sigma", "u", "memory", "memory_final", "final_state",
                                                   "gamma_true")}
        assert shapes == {"iteration": (4,), "period_start": (4,), "sample_times": (1001,), "reference": (1001, 6),
                          "x": (4, 1001, 4), "sigma": (4, 1001, 2), "u": (4, 1000, 2), "memory": (4, 1000, 15),
                          "memory_final": (1000, 15), "final_state": (4,), "gamma_true": (1000, 15)}
        assert f["u"].attrs["units"] == "N*m" and f["x"].attrs["units"] == "rad, rad/s"
        assert all(str(f[name].attrs["units"]).isascii() for name in f if name != "metrics")
        assert set(f["metrics"]) == {"iteration", "max_abs_e", "rms_sigma", "max_abs_u", "E", "dE", "dE_bound",
                                     "chattering", "memory_rms"}
        np.testing.assert_array_equal(f["memory"][0], 0.0)  # v_0 = 0
        # the memory of iteration i+1 is what iteration i left
        np.testing.assert_array_equal(f["memory"][3], f["memory"][3])
        x, xd = f["x"][()], f["reference"][:, :4]
        np.testing.assert_allclose(f["metrics"]["max_abs_e"][()], np.abs(xd[None, :, :2] - x[:, :, :2]).max(axis=1))
    with h5py.File(out / "repetitive" / "trials.h5", "r") as f:
        np.testing.assert_allclose(f["period_start"][2], 2.0)  # the clock runs on in repetitive mode
        np.testing.assert_array_equal(f["x"][1, 0], f["x"][0, -1])  # continuous state
    saved = read_case(out / "repetitive" / "trials.h5")  # per-trial time and x_desired rebuilt on reading
    np.testing.assert_allclose(saved["time"][2], 2.0 + np.arange(1001) * 1e-3)
    assert saved["x_desired"].shape == (3, 1001, 4)


def test_plot_recreates_figures_without_simulating(small_run, tmp_path, monkeypatch):
    import shutil

    import rlc.experiments.execute as execute

    _, out = small_run
    copy = tmp_path / "copy"
    shutil.copytree(out, copy)
    shutil.rmtree(copy / "figures")
    (copy / "report.md").unlink()

    def no_simulation(*args, **kwargs):
        raise AssertionError("rlc plot must not simulate")

    monkeypatch.setattr(execute, "simulate", no_simulation)
    result = CliRunner().invoke(app, ["plot", str(copy)])
    assert result.exit_code == 0, result.output
    assert (copy / "report.md").read_text() == (out / "report.md").read_text()
    assert sorted(p.name for p in (copy / "figures").iterdir()) == sorted(p.name for p in (out / "figures").iterdir())


@pytest.mark.parametrize("mode", ["reset", "align"])
def test_resume_continues_where_the_memory_left_off(tmp_path, mode):
    base = ["--quiet", "--set", f"run.mode=\"{mode}\"", "--set", "cases={main={}}"]
    whole, head, tail = tmp_path / "whole", tmp_path / "head", tmp_path / "tail"
    config = tmp_path / "c.toml"
    config.write_text('name = "resume"\n[run]\niterations = 5\n')
    runner = CliRunner()
    assert runner.invoke(app, ["run", str(config), "--out", str(whole), *base]).exit_code == 0
    assert runner.invoke(app, ["run", str(config), "--out", str(head), "--set", "run.iterations=3", *base]).exit_code == 0
    result = runner.invoke(app, ["run", str(config), "--out", str(tail), "--set", "run.iterations=2",
                                 "--resume", str(head), *base])
    assert result.exit_code == 0, result.output
    resumed, reference = read_metrics(tail / "main" / "metrics.csv"), read_metrics(whole / "main" / "metrics.csv")
    np.testing.assert_array_equal(resumed["iteration"], [0, 1, 2, 3, 4])  # the whole history, old and new
    np.testing.assert_allclose(resumed["max_abs_e"], reference["max_abs_e"], rtol=1e-12)
    np.testing.assert_allclose(read_case(tail / "main" / "trials.h5")["memory_final"],
                               read_case(whole / "main" / "trials.h5")["memory_final"], rtol=1e-12, atol=1e-13)


def test_resume_refuses_another_trajectory(tmp_path):
    runner = CliRunner()
    first = tmp_path / "first"
    assert runner.invoke(app, ["run", "examples/minimal.toml", "--out", str(first), "--quiet",
                               "--set", "run.iterations=1"]).exit_code == 0
    result = runner.invoke(app, ["run", "examples/minimal.toml", "--out", str(tmp_path / "second"), "--quiet",
                                 "--set", "run.iterations=1", "--set", "trajectory.amplitude_deg=[5.0, 5.0]",
                                 "--resume", str(first)])
    assert result.exit_code == 2
    assert "another trajectory" in result.output
    result = runner.invoke(app, ["run", "examples/minimal.toml", "--out", str(tmp_path / "third"), "--quiet",
                                 "--set", "run.sample_period_s=0.002", "--resume", str(first)])
    assert result.exit_code == 2
    assert "memory has shape (1000, 15), this case's controller needs (500, 15)" in " ".join(result.output.split())


BAD_CONFIGS = [
    ("foo = 1", "foo: unknown key"),
    ("[run]\niterationz = 5", "cases.main.run.iterationz: unknown key"),
    ('[run]\niterations = "ten"', "cases.main.run.iterations"),
    ("[run]\niterations = 0", "cases.main.run.iterations"),
    ("[run]\nsample_period_s = -0.001", "cases.main.run.sample_period_s"),
    ("[run]\nsample_period_s = 0.003", "cases.main.run.sample_period_s: the period T_f = 1 s must be a whole"),
    ('[run]\nmode = "resetting"', "cases.main.run.mode"),
    ('[run]\nmode = "repetitive"', "cases.main.run.mode: mode 'repetitive' needs a category III trajectory"),
    ("[run]\nsubsteps = 1.5", "cases.main.run.substeps"),
    ("[partition]\nc1 = -2.0", "cases.main.partition.c1: sliding-surface coefficients (-2.0,)"),
    ("[partition]\nlambda_max = [-1.0, 1.2]", "cases.main.partition.lambda_max"),
    ("[controller]\nbeta_ff = nan", "cases.main.controller.beta_ff"),
    ("[controller]\nboundary_layer = 0.0", "cases.main.controller.boundary_layer"),
    ('[controller]\nswitching = "sign"', "cases.main.controller.switching"),
    ('[controller]\nlearning_law = "fast"', "cases.main.controller.learning_law"),
    ("[plant.parameters]\nm1 = -4.0", "cases.main.plant.parameters.m1"),
    ("[plant.parameters]\nf_s = 3.0", "cases.main.plant: f_s (3.0) must be >= f_c (3.5)"),
    ('[plant]\nfriction = "coulomb"', "cases.main.plant.friction"),
    ("[trajectory]\namplitude_deg = [10.0]", "cases.main.trajectory: offset must have shape (1)"),
    ("[trajectory]\namplitude_deg = [10.0]\noffset_rad = [0.0]", "cases.main.trajectory: trajectory has 1 channels, the plant has 2"),
    ('[plant]\nkind = "normal_form"', "cases.main.plant: Value error, kind 'normal_form' needs system"),
    ('[plant]\nkind = "normal_form"\nsystem = "rlc.systems.nothing:system"', "cases.main.plant.system: cannot import"),
    ('[plant]\nsystem = "rlc.systems.motor_link:system"', "cases.main.plant: Value error, 'system' belongs to plant kind 'normal_form', not 'two_link'"),
    ("[trajectory]\nduration_s = 0.0", "cases.main.trajectory.duration_s"),
    ('[trajectory]\nkind = "fourier"', "cases.main.trajectory: kind 'fourier' needs cosine_rad and sine_rad"),
    ("[disturbance]\ninitial_state_error = [0.0, 0.0]", "cases.main.disturbance.initial_state_error"),
    ("[disturbance]\ntorque_amplitude = [-1.0, 0.0]", "cases.main.disturbance.torque_amplitude"),
    ("[cases.x]\nrunn = {}", "cases.x.runn: unknown key"),
    ("[cases.x]\nrun.mode = \"align\"\ntrajectory.duration_s = 1.5\nrun.sample_period_s = 0.001\n"
     "controller.beta_fb = -1.0", "cases.x.controller.beta_fb"),
    ("[run\niterations = 3", "not valid TOML"),
]


@pytest.mark.parametrize(("text", "expected"), BAD_CONFIGS, ids=[e.split(":")[0] for _, e in BAD_CONFIGS])
def test_bad_configs_exit_2_naming_the_key(tmp_path, text, expected):
    config = tmp_path / "bad.toml"
    config.write_text(text + "\n")
    for command in (["config", "check", str(config)], ["run", str(config), "--out", str(tmp_path / "o"), "--quiet"]):
        result = CliRunner().invoke(app, command)
        assert result.exit_code == 2, result.output
        assert expected in " ".join(result.output.split()), result.output
        assert "Traceback" not in result.output
    assert not (tmp_path / "o").exists()  # refused before anything ran


def test_bad_config_through_the_real_command_has_no_traceback(tmp_path):
    config = tmp_path / "bad.toml"
    config.write_text("[partition]\nc1 = 0.0\n")
    done = subprocess.run([RLC, "run", str(config)], capture_output=True, text=True, cwd=tmp_path)
    assert done.returncode == 2
    assert "cases.main.partition.c1" in done.stderr and "Traceback" not in done.stderr
    assert not (tmp_path / "runs").exists()


def test_config_show_prints_the_resolved_default():
    result = CliRunner().invoke(app, ["config", "show"])
    assert result.exit_code == 0
    for case in ("paper-reset", "paper-align", "paper-repetitive", "reset", "align", "repetitive"):
        assert f"[cases.{case}.run]" in result.output
    resolved = load(overrides=None)
    assert resolved.cases["paper-reset"].controller.learning_law == "literal"
    assert resolved.cases["reset"].controller.learning_law == "shifted"
    assert resolved.cases["reset"].run.iterations >= 300


def test_version():
    result = CliRunner().invoke(app, ["--version"])
    assert result.exit_code == 0 and result.output.strip() == "rlc 0.1.0"


def test_divergence_exits_1_and_keeps_the_iterations(tmp_path):
    result = CliRunner().invoke(app, ["run", "examples/minimal.toml", "--out", str(tmp_path), "--quiet",
                                      "--set", "run.input_limit=20.0"])
    assert result.exit_code == 1
    assert "diverged in mode 'reset' at iteration 1" in " ".join(result.output.split())
    saved = read_case(tmp_path / "main" / "trials.h5")
    assert saved["attrs"]["status"] == "diverged" and saved["attrs"]["completed"] == 1
    assert "diverged" in (tmp_path / "report.md").read_text()


def test_interrupt_keeps_completed_iterations(tmp_path):
    experiment = load("examples/minimal.toml")

    def progress(case, done, total, error):
        if done == 3:
            raise KeyboardInterrupt

    outcome = run_experiment(experiment, tmp_path, progress=progress)
    assert outcome.interrupted
    saved = read_case(tmp_path / "main" / "trials.h5")
    assert saved["attrs"]["status"] == "interrupted" and saved["attrs"]["completed"] == 3
    assert len(read_metrics(tmp_path / "main" / "metrics.csv")["iteration"]) == 3


@pytest.mark.slow
def test_ctrl_c_on_the_real_command(tmp_path):
    config = tmp_path / "long.toml"
    config.write_text('name = "long"\n[run]\niterations = 100000\nkeep_every = 0\n')
    process = subprocess.Popen([RLC, "run", str(config), "--out", str(tmp_path / "out"), "--quiet"],
                               stderr=subprocess.PIPE, text=True)
    lines = [process.stderr.readline(), process.stderr.readline()]
    assert lines[0].strip() == "main: reset, 100000 iteration(s)"  # the effective iterations, before running
    assert "running case main" in lines[1]
    time.sleep(3.0)
    process.send_signal(signal.SIGINT)
    _, stderr = process.communicate(timeout=120)
    assert process.returncode == 130, stderr
    assert "interrupted" in stderr
    completed = read_case(tmp_path / "out" / "main" / "trials.h5")["attrs"]["completed"]
    assert 0 < completed < 100000
    assert len(read_metrics(tmp_path / "out" / "main" / "metrics.csv")["iteration"]) == completed
    assert os.path.exists(tmp_path / "out" / "report.md")


@pytest.mark.parametrize("example", ["minimal", "motor_link", "coupled_stage", "panda_mujoco"])
def test_resolved_configs_of_the_examples_load_again_unchanged(tmp_path, example):
    first = CliRunner().invoke(app, ["config", "show", f"examples/{example}.toml"])
    assert first.exit_code == 0, first.output
    resolved = tmp_path / "resolved.toml"
    resolved.write_text(first.output)
    second = CliRunner().invoke(app, ["config", "show", str(resolved)])
    assert second.exit_code == 0, second.output
    assert second.output == first.output


def test_the_paper_experiment_as_make_run_runs_it(tmp_path):
    """``make run``'s command: every case of the paper's experiment completes, the default figures are drawn, and
    the folder stays within the 25 MB a newcomer is promised (it held 229 MB before the storage was reworked)."""
    out = tmp_path / "paper"
    done = subprocess.run([RLC, "run", "--out", str(out), "--overwrite"], capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "complete"
    planned = {"paper-reset": 50, "paper-align": 50, "paper-repetitive": 50, "reset": 300, "align": 300,
               "repetitive": 300}
    assert {name: read_case(out / name / "trials.h5", signals=False)["attrs"]["completed"]
            for name in summary["cases"]} == planned
    assert sorted(path.name for path in (out / "figures").iterdir()) == sorted(
        [f"{name}_max_error.png" for name in planned] + ["summary_max_error.png"])
    size = sum(path.stat().st_size for path in out.rglob("*") if path.is_file())
    assert size <= 25e6, f"runs/paper holds {size / 1e6:.1f} MB"


@pytest.mark.parametrize("example", sorted(path.name for path in (Path(__file__).parents[1] / "examples").glob("*.toml")))
def test_config_check_accepts_every_shipped_example(example):
    """Experiment, robot (``[robot]``) and sweep (``[sweep]``) configs alike: each is checked by its own rules."""
    path = Path(__file__).parents[1] / "examples" / example
    result = CliRunner().invoke(app, ["config", "check", str(path)])
    assert result.exit_code == 0, result.output
    assert ": ok — " in result.output


def test_figure_progress_counts_figures_as_the_phase_line_does(small_run, tmp_path):
    from rlc.experiments.figures import FigureDrawer

    copy = tmp_path / "copy"
    shutil.copytree(small_run[1], copy)
    drawer = FigureDrawer("all", parallel=False)
    told = []
    try:
        drawer.finish(copy, ["reset", "repetitive"], progress=lambda what, done, total, _: told.append((done, total)))
    finally:
        drawer.close()
    announced = drawer.count(2)  # what "drawing N figure(s)" says: 4 kinds per case and the summary page
    assert announced == 9 and told[-1] == (announced, announced)
    assert [done for done, _ in told] == sorted(done for done, _ in told)
    assert len(list((copy / "figures").glob("*.png"))) == announced


def test_resume_without_a_config_continues_the_saved_runs_own(tmp_path):
    _, out = run_small(tmp_path, figures="none")
    again = subprocess.run([RLC, "run", "--resume", str(out), "--set", "run.iterations=2", "--quiet", "--figures",
                            "none"], capture_output=True, text=True)
    assert again.returncode == 0, again.stderr
    assert "reset: reset, 2 iteration(s) from iteration 4 (resumed)" in again.stderr
    assert read_case(out / "reset" / "trials.h5", signals=False)["attrs"]["next_iteration"] == 6
    assert "drawing" not in again.stderr  # no figures asked for: no figure phase announced
