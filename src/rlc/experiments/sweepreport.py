"""``report.md`` of a sweep: what ran where, the share that diverged, the best points, the distribution of the
final error (random keys), the predicted gain limit against the divergences (β_ff × T_s), the figures."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from rlc.atomic import write_text
from rlc.experiments.sweepconfig import Sweep

BEST = 10


def _value(value: Any) -> str:
    if value is None:
        return "—"
    if isinstance(value, float):
        return f"{value:.4g}"
    return str(value)


def _error(value: float | None) -> str:
    return "—" if value is None else f"{value:.2e}"


def best_table(sweep: Sweep, rows: list[dict[str, Any]], *, unit: str, count: int = BEST) -> list[str]:
    """The ``count`` points of smallest final error (finished ones) as a markdown table."""
    finished = sorted((r for r in rows if r["status"] == "ok" and r["final_error"] is not None),
                      key=lambda r: r["final_error"])[:count]
    keys = list(sweep.keys)
    header = ["rank", *keys, f"final max \\|e\\| ({unit})", f"best ({unit})", "first < ε", "max \\|u\\| first → last",
              "chattering"]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for rank, row in enumerate(finished, 1):
        first = "never" if row["first_below_epsilon"] is None else str(row["first_below_epsilon"])
        lines.append("| " + " | ".join([str(rank), *(_value(row[k]) for k in keys), _error(row["final_error"]),
                                        f"{_error(row['best_error'])} (it. {row['best_iteration']})", first,
                                        f"{row['max_u_first']:.3g} → {row['max_u_last']:.3g}",
                                        f"{row['chattering']:.3g}"]) + " |")
    return lines


def distribution(rows: list[dict[str, Any]], *, epsilon: float, unit: str) -> list[str]:
    """Quantiles of the final error over the finished points and the share below ε over all points."""
    finals = np.array([r["final_error"] for r in rows if r["status"] == "ok" and r["final_error"] is not None])
    if not finals.size:
        return ["No point finished."]
    q = np.quantile(finals, [0.5, 0.9, 0.99])
    below = int(np.sum(finals < epsilon))
    return [f"Over the {finals.size} finished points the final error has median {q[0]:.2e} {unit}, 90th "
            f"percentile {q[1]:.2e}, 99th {q[2]:.2e}, maximum {finals.max():.2e} (minimum {finals.min():.2e}); "
            f"{below} of all {len(rows)} points ({100 * below / len(rows):.0f} %) end below ε = {epsilon:g}."]


def limit_lines(rows: list[dict[str, Any]], limits: dict[float, float]) -> list[str]:
    """The predicted β_ff limit at each T_s against what diverged: a confusion count over the grid."""
    beyond = [r for r in rows if r["controller.beta_ff"] > limits.get(float(r["run.sample_period_s"]), np.inf)]
    within = [r for r in rows if r not in beyond]

    def diverged(group: list[dict[str, Any]]) -> int:
        return sum(r["status"] == "diverged" for r in group)

    lines = ["| T_s (s) | predicted largest stable β_ff | largest β_ff that did not diverge | smallest β_ff that "
             "diverged |", "|---|---|---|---|"]
    for period, limit in limits.items():
        at = [r for r in rows if float(r["run.sample_period_s"]) == period]
        stable = [r["controller.beta_ff"] for r in at if r["status"] == "ok"]
        unstable = [r["controller.beta_ff"] for r in at if r["status"] == "diverged"]
        lines.append(f"| {period:g} | {limit:.3g} | {_value(max(stable, default=None))} | "
                     f"{_value(min(unstable, default=None))} |")
    lines += ["", f"Beyond the predicted limit {diverged(beyond)} of {len(beyond)} points diverged; within it "
                  f"{diverged(within)} of {len(within)}."]
    return lines


def write_sweep_report(sweep: Sweep, rows: list[dict[str, Any]], out_dir: Path, *, figures: dict[str, Path],
                       limits: dict[float, float] | None, outcome, where: str, units: dict[str, str]) -> Path:
    """Write ``out_dir/report.md`` (``outcome``: the run's :class:`~rlc.experiments.sweep.SweepOutcome`, ``where``
    the engine it ran on); returns its path."""
    unit = units["final_error"]
    counts = {status: sum(r["status"] == status for r in rows) for status in ("ok", "diverged", "error")}
    total = len(sweep.points)
    section = sweep.section
    shape = " × ".join(f"{key} ({len(values)})" for key, values in section.grid.items())
    if section.random:
        drawn = ", ".join(section.random)
        shape = (f"{shape} × " if shape else "") + f"{section.samples} random samples of {drawn} (seed {section.seed})"
    config = sweep.experiment
    lines = [f"# rlc sweep: {config.name}", ""]
    if config.description:
        lines += [config.description, ""]
    run_time = sum(r["run_time_s"] or 0.0 for r in rows)
    lines += [f"{total} points of case `{sweep.case_name}`: {shape}; {sweep.base.run.iterations} iterations each, "
              f"ε = {sweep.base.run.epsilon:g} {unit}.", "",
              f"In the table: {len(rows)} of {total} points — {counts['ok']} finished, **{counts['diverged']} "
              f"diverged ({100 * counts['diverged'] / max(len(rows), 1):.1f} %)**, {counts['error']} failed. "
              f"This run: {outcome.ran} point(s) on {where}"
              + (f", {outcome.skipped} already in the table" if outcome.skipped else "")
              + (" — **interrupted** (continue with `--resume`)" if outcome.interrupted else "")
              + f"; the points' run times add up to {run_time:.1f} s.", "",
              "The final error is the worst channel's max |e| in the last iteration; `first < ε` the first iteration "
              "whose every channel stayed below ε; max |u| in the first and the last iteration; chattering the "
              "input's total variation per second in the last iteration.", "",
              "## Best points", ""]
    lines += best_table(sweep, rows, unit=unit)
    if section.random:
        lines += ["", "## Distribution of the final error", ""]
        lines += distribution(rows, epsilon=sweep.base.run.epsilon, unit=unit)
    if limits:
        lines += ["", "## The predicted gain limit", "",
                  "The sampled-data gain check (README, \"Choosing gains\") predicts the largest stable β_ff at each "
                  "T_s from the designer's model along the task, before anything runs:", ""]
        lines += limit_lines(rows, limits)
    failed = [r for r in rows if r["status"] == "error"]
    if failed:
        lines += ["", "## Failed points", ""] + [f"- `{r['point']}`: {r['message']}" for r in failed[:20]]
    if figures:
        lines += ["", "## Figures", ""] + [f"![{name}](figures/{path.name})" for name, path in figures.items()]
    elif len(section.grid) > 2 and not section.random:
        lines += ["", "No figure: a sweep over more than two grid keys is in the table only."]
    path = out_dir / "report.md"
    write_text(path, "\n".join(lines) + "\n")
    return path
