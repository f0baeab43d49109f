"""`rlc compare` on the sweep engine: the same table on two local workers as in this process; Ctrl-C."""

from __future__ import annotations

import os
import tomllib

from typer.testing import CliRunner

from rlc.cli import app
from rlc.experiments.casework import run_cases_on_engine
from rlc.experiments.compare import resolve_comparison
from rlc.experiments.engine import EngineOptions

SMALL = """
name = "engine-compare"
[run]
iterations = 3
keep_every = 0
[disturbance]
initial_state_error_bound = [0.01, 0.01, 0.0, 0.0]
[scenarios.nominal]
[scenarios.payload]
plant.true_scale = { m2 = 1.5 }
[controllers.rlc]
kind = "rlc"
[controllers.ilc]
kind = "ilc"
"""


def test_both_cores_by_default_and_the_same_table_as_in_this_process(tmp_path):
    assert EngineOptions().local_workers == os.cpu_count()
    config = tmp_path / "c.toml"
    config.write_text(SMALL)
    tables = {}
    for name, extra in (("default", []), ("here", ["--workers", "0"])):
        result = CliRunner().invoke(app, ["compare", str(config), "--out", str(tmp_path / name), "--quiet", *extra])
        assert result.exit_code == 0, result.output
        tables[name] = (tmp_path / name / "comparison.csv").read_text()
    assert tables["default"] == tables["here"] and len(tables["here"].splitlines()) == 5


def test_ctrl_c_keeps_the_finished_cases_and_marks_the_rest_interrupted(tmp_path):
    comparison = resolve_comparison(tomllib.loads(SMALL))

    finished = []

    def progress(case, done, total, error):
        if done and done == total:
            finished.append(case)
            if len(finished) == 2:
                raise KeyboardInterrupt

    outcome = run_cases_on_engine(comparison.config, tmp_path / "run", options=EngineOptions(workers=0),
                                  progress=progress)
    assert outcome.interrupted
    assert list(outcome.statuses.values()) == ["completed", "completed", "interrupted", "interrupted"]
    assert {p.name for p in (tmp_path / "run").iterdir() if (p / "trials.h5").exists()} == \
        set(list(outcome.statuses)[:2])
    assert (tmp_path / "run" / "summary.json").exists()        # the run closed as a transaction
