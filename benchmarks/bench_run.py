"""What a newcomer runs first, timed: ``rlc run`` of the paper experiment, its size, and the first commands.

Writes into ``benchmarks/results.json``:

* ``run_wall_over_simulate`` — wall time of a warm ``rlc run --out DIR --overwrite`` of the embedded paper
  experiment (a fresh process: imports, checks, simulation, records, default figures, report) over the sum of
  its cases' simulation times (``run_time_s`` in its ``summary.json``); target ≤ 2. Best of 5 runs, each ratio
  from one run; ``run_wall_over_simulate_median`` is the median of the five (this machine's run-to-run spread is
  ±15 %); ``paper_run_wall_s``, ``paper_simulate_s`` and ``paper_run_overhead_s`` (wall − simulation) are the
  best run's numbers.
* ``startup_floor_s`` — what every such run pays before its first case whatever it does: a fresh process that
  imports what ``rlc run`` imports and loads one compiled kernel from the cache (Numba's first use); best of 5.
  ``run_overhead_beyond_startup_over_simulate`` is ``(wall − simulation − startup_floor_s) / simulation`` of the
  best run: what the run adds beyond that floor (checks, records, figures, report) per second simulated.
* ``run_wall_over_simulate_without_figures`` — the same ratio with ``--figures none`` (what the figures add).
* ``paper_run_mb`` — the size of the output folder, MB (10⁶ bytes); target ≤ 25.
* ``cli_version_s``, ``cli_config_show_s`` — wall time of ``rlc --version`` and ``rlc config show`` (best of
  5); target ≤ 0.3 s.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from rlc.atomic import write_text

HERE = Path(__file__).resolve().parent
RLC = str(Path(sys.executable).with_name("rlc"))


def wall(command: list[str]) -> float:
    """Wall time of one run of ``command``, s (it must succeed)."""
    start = time.perf_counter()
    subprocess.run(command, check=True, capture_output=True)
    return time.perf_counter() - start


def ratios(command: list[str], out: Path, repeats: int = 5) -> list[tuple[float, float, float]]:
    """(wall / simulation, wall, simulation) of ``repeats`` runs of ``command``, smallest ratio first."""
    runs = []
    for _ in range(repeats):
        elapsed = wall(command)
        summary = json.loads((out / "summary.json").read_text())
        simulated = sum(case["run_time_s"] for case in summary["cases"].values())
        runs.append((elapsed / simulated, elapsed, simulated))
    return sorted(runs)


STARTUP = """
import os
from rlc.__main__ import WITHOUT_PYDANTIC_PLUGINS
from rlc.startup import hold_collection
os.environ.setdefault(*WITHOUT_PYDANTIC_PLUGINS)
hold_collection()
import numpy as np
import rlc.cli, rlc.experiments.execute, rlc.experiments.figures, rlc.experiments.schema
from rlc.models.two_link import mass_matrix_entries
mass_matrix_entries(0.0, np.ones(12))
os._exit(0)
"""
"""The start of any ``rlc run`` as the command starts: its imports and Numba's first use (one kernel loaded from
the cache), the collector held, and an exit without the interpreter's teardown."""


def folder_bytes(folder: Path) -> int:
    return sum(path.stat().st_size for path in folder.rglob("*") if path.is_file())


def main() -> None:
    results = {}
    with tempfile.TemporaryDirectory() as scratch:
        out = Path(scratch) / "paper"
        command = [RLC, "run", "--out", str(out), "--overwrite", "--quiet"]
        wall(command)  # warm: the compiled kernels cached, the files in the page cache
        runs = ratios(command, out)
        ratio, elapsed, simulated = runs[0]
        floor = min(wall([sys.executable, "-c", STARTUP]) for _ in range(5))
        results.update(run_wall_over_simulate=ratio, run_wall_over_simulate_median=runs[len(runs) // 2][0],
                       paper_run_wall_s=elapsed, paper_simulate_s=simulated, paper_run_overhead_s=elapsed - simulated,
                       startup_floor_s=floor,
                       run_overhead_beyond_startup_over_simulate=(elapsed - simulated - floor) / simulated,
                       paper_run_mb=folder_bytes(out) / 1e6)
        results["run_wall_over_simulate_without_figures"] = ratios([*command, "--figures", "none"], out)[0][0]
    results["cli_version_s"] = min(wall([RLC, "--version"]) for _ in range(5))
    results["cli_config_show_s"] = min(wall([RLC, "config", "show"]) for _ in range(5))
    results["load_average_1min"] = os.getloadavg()[0]  # other work on the machine inflates the ratios
    path = HERE / "results.json"
    previous = json.loads(path.read_text()) if path.exists() else {}
    write_text(path, json.dumps({**previous, **results}, indent=2) + "\n")
    for key, value in results.items():
        print(f"{key:42s} {value:.3f}")


if __name__ == "__main__":
    main()
