"""``plant.system = "file.py:attribute"``: relative to the config file, copied into the results, and importable
under one stable name so that its Numba cache serves ``rlc run`` and a Python import in either order."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

RLC = str(Path(sys.executable).with_name("rlc"))
SYSTEM = '''
import numba as nb
import numpy as np

from rlc.systems import NormalFormSystem


@nb.njit(cache=True)
def spring(x, t):
    out = np.empty(1)
    out[0] = -4.0 * x[0]
    return out


@nb.njit(cache=True)
def damping(x, t):
    out = np.empty(1)
    out[0] = -0.5 * x[1]
    return out


@nb.njit(cache=True)
def nothing(x, t, iteration):
    return np.zeros(1)


@nb.njit(cache=True)
def gain(x, t):
    out = np.empty((1, 1))
    out[0, 0] = 2.0
    return out


@nb.njit(cache=True)
def velocity(x, t):
    out = np.empty(1)
    out[0] = x[1]
    return out


@nb.njit(cache=True)
def one(x, t):
    return np.ones(1)


system = NormalFormSystem(name="msd", order=2, n_channels=1, f=spring, h=damping, d=nothing, B=gain, xi=velocity,
                          xi_sizes=(1,), eta=one, eta_sizes=((1,),), lipschitz=4.5, d_min=(0.0,), d_max=(0.0,),
                          lambda_min=1.5, lambda_max=(0.0,), box_low=(-1.0, -2.0), box_high=(1.0, 2.0))
'''
CONFIG = '''name = "msd"
[plant]
kind = "normal_form"
system = "msd.py:system"
[trajectory]
amplitude = [0.3]
offset = [0.0]
[controller]
beta_ff = 1.0
beta_fb = 2.0
[run]
iterations = 2
'''
IMPORT = "import numpy as np, msd; print(msd.spring(np.array([0.5, 0.0]), 0.0)[0])"


def _project(folder: Path) -> Path:
    folder.mkdir()
    (folder / "msd.py").write_text(SYSTEM)
    (folder / "msd.toml").write_text(CONFIG)
    return folder


@pytest.mark.slow
def test_a_system_file_runs_from_anywhere_and_imports_in_both_orders(tmp_path):
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    first = _project(tmp_path / "first")  # rlc run, then import
    done = subprocess.run([RLC, "run", str(first / "msd.toml"), "--out", str(tmp_path / "out1"), "--quiet"],
                          capture_output=True, text=True, cwd=elsewhere)  # the path is the config file's, not cwd's
    assert done.returncode == 0, done.stderr
    assert (tmp_path / "out1" / "main" / "system.py").read_text() == SYSTEM
    imported = subprocess.run([sys.executable, "-c", IMPORT], capture_output=True, text=True, cwd=first)
    assert imported.returncode == 0, imported.stderr
    assert float(imported.stdout) == -2.0
    second = _project(tmp_path / "second")  # import, then rlc run
    imported = subprocess.run([sys.executable, "-c", IMPORT], capture_output=True, text=True, cwd=second)
    assert imported.returncode == 0, imported.stderr
    done = subprocess.run([RLC, "run", "msd.toml", "--out", str(tmp_path / "out2"), "--quiet"], capture_output=True,
                          text=True, cwd=second)
    assert done.returncode == 0, done.stderr
    resolved = (tmp_path / "out2" / "config.toml").read_text()
    assert f'system = "{second / "msd.py"}:system"' in resolved


def test_a_system_file_that_fails_to_import_is_bad_input(tmp_path):
    from typer.testing import CliRunner

    from rlc.cli import app

    (tmp_path / "broken_system.py").write_text("raise RuntimeError('no')\n")
    config = tmp_path / "c.toml"
    config.write_text(CONFIG.replace("msd.py", "broken_system.py"))
    result = CliRunner().invoke(app, ["config", "check", str(config)])
    assert result.exit_code == 2
    assert "cases.main.plant.system: importing" in " ".join(result.output.split()) and "RuntimeError" in result.output
