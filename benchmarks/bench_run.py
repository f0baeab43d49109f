"""What a newcomer runs first, timed: ``rlc run`` of the paper experiment, its size, and the first commands.

Writes into ``benchmarks/results.json``:

* ``run_wall_over_simulate`` — wall time of a warm ``rlc run --out DIR --overwrite`` of the embedded paper
  experiment (a fresh process: imports, checks, simulation, records, default figures, report) over the sum of
  its cases' simulation times (``run_time_s`` in its ``summary.json``); target ≤ 2. Best of 3 runs, each ratio
  from one run; ``paper_run_wall_s`` and ``paper_simulate_s`` are that run's numbers.
* ``run_wall_over_simulate_without_figures`` — the same with ``--figures none`` (what the figures add).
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


def best_ratio(command: list[str], out: Path, repeats: int = 3) -> tuple[float, float, float]:
    """(wall / simulation, wall, simulation) of the run of ``command`` with the smallest ratio of ``repeats``."""
    runs = []
    for _ in range(repeats):
        elapsed = wall(command)
        summary = json.loads((out / "summary.json").read_text())
        simulated = sum(case["run_time_s"] for case in summary["cases"].values())
        runs.append((elapsed / simulated, elapsed, simulated))
    return min(runs)


def folder_bytes(folder: Path) -> int:
    return sum(path.stat().st_size for path in folder.rglob("*") if path.is_file())


def main() -> None:
    results = {}
    with tempfile.TemporaryDirectory() as scratch:
        out = Path(scratch) / "paper"
        command = [RLC, "run", "--out", str(out), "--overwrite", "--quiet"]
        wall(command)  # warm: the compiled kernels cached, the files in the page cache
        ratio, elapsed, simulated = best_ratio(command, out)
        results.update(run_wall_over_simulate=ratio, paper_run_wall_s=elapsed, paper_simulate_s=simulated,
                       paper_run_mb=folder_bytes(out) / 1e6)
        results["run_wall_over_simulate_without_figures"] = best_ratio([*command, "--figures", "none"], out)[0]
    results["cli_version_s"] = min(wall([RLC, "--version"]) for _ in range(5))
    results["cli_config_show_s"] = min(wall([RLC, "config", "show"]) for _ in range(5))
    results["load_average_1min"] = os.getloadavg()[0]  # other work on the machine inflates the ratios
    path = HERE / "results.json"
    previous = json.loads(path.read_text()) if path.exists() else {}
    write_text(path, json.dumps({**previous, **results}, indent=2) + "\n")
    for key, value in results.items():
        print(f"{key:26s} {value:.3f}")


if __name__ == "__main__":
    main()
