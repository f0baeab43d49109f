"""Figures of a sweep's table (matplotlib, Agg), drawn from the rows alone.

* one grid key: the final error (the worst channel's max |e| in the last iteration) against the key, with the
  best error of the run, ε, and every diverged point marked with the iteration it diverged in;
* two grid keys: a heat map of the final error on a log colour scale, diverged cells marked ``✗ k`` (k: the
  iteration that diverged), errors ``err``; where the keys are ``controller.beta_ff`` and ``run.sample_period_s``
  the sampled-data gain check's predicted largest stable β_ff at each ``T_s`` is drawn over it;
* random keys: the empirical CDF of the final error over all points (diverged ones count, off the curve) and a
  scatter of the final error against each sampled key.

With random keys on a grid, a grid cell shows the median over its samples and how many diverged.
"""

from __future__ import annotations

import math
import typing
from collections import defaultdict
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402  (the backend must be chosen first)
import numpy as np  # noqa: E402
from matplotlib.colors import LogNorm  # noqa: E402
from pydantic import BaseModel  # noqa: E402

from rlc.atomic import atomic_path  # noqa: E402
from rlc.experiments.schema import CaseConfig  # noqa: E402
from rlc.experiments.sweepconfig import GAIN_KEYS, Sweep  # noqa: E402


def _save(figure: plt.Figure, path: Path) -> Path:
    with atomic_path(path) as temporary:
        figure.savefig(temporary, dpi=100, format="png", bbox_inches="tight")
    plt.close(figure)
    return path


def _models(annotation: Any) -> list[type[BaseModel]]:
    """The pydantic models inside a field's annotation (the members of a union by kind)."""
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return [annotation]
    return [model for argument in typing.get_args(annotation) for model in _models(argument)]


def key_label(path: str) -> str:
    """A swept key with its unit from the schema (``run.sample_period_s (s)``; ``× nominal`` for a true scale)."""
    parts = path.split(".")
    models: list[type[BaseModel]] = [CaseConfig]
    for index, part in enumerate(parts):
        fields = [model.model_fields[part] for model in models if part in model.model_fields]
        if not fields:
            return f"{path} (× nominal)" if "true_scale" in parts[:index] else path
        if index == len(parts) - 1:
            unit = (fields[0].json_schema_extra or {}).get("unit", "")
            return f"{path} ({unit})" if unit else path
        models = [model for f in fields for model in _models(f.annotation)]
    return path


def _numeric(values: list[Any]) -> bool:
    return all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values)


def _logarithmic(values: list[Any]) -> bool:
    return _numeric(values) and min(values) > 0 and max(values) / min(values) >= 10.0


def _edges(values: list[float], *, log: bool) -> np.ndarray:
    """Cell edges around sorted values: midpoints (geometric on a log axis), the ends mirrored."""
    v = np.log(values) if log else np.asarray(values, dtype=float)
    if len(v) == 1:
        half = 0.5 * (abs(v[0]) if not log and v[0] != 0 else 1.0)
        inner = np.array([v[0] - half, v[0] + half])
    else:
        middle = 0.5 * (v[1:] + v[:-1])
        inner = np.concatenate([[2 * v[0] - middle[0]], middle, [2 * v[-1] - middle[-1]]])
    return np.exp(inner) if log else inner


class _Axis:
    """One grid key on a figure axis: positions, cell edges, scale and tick labels. ``uniform`` puts the values
    at 0, 1, 2, ... (equal cells on a heat map); otherwise numeric values sit at their values (log-spaced ones on
    a log axis)."""

    def __init__(self, key: str, values: list[Any], *, uniform: bool) -> None:
        self.key = key
        self.numeric = _numeric(values)
        self.values = sorted(set(values)) if self.numeric else list(dict.fromkeys(values))
        self.log = _logarithmic(self.values)
        self.uniform = uniform or not self.numeric
        self.positions = np.arange(len(self.values), dtype=float) if self.uniform else np.asarray(self.values, float)
        self.edges = np.arange(len(self.values) + 1) - 0.5 if self.uniform else _edges(list(self.positions),
                                                                                          log=self.log)
        self.label = key_label(key)

    def position(self, value: Any) -> float:
        """Where a grid value sits."""
        return float(self.values.index(value)) if self.uniform else float(value)

    def locate(self, value: float) -> float:
        """Where any value of a numeric key sits: interpolated between the grid's values (in log for a log-spaced
        key) and extrapolated past its ends."""
        if not self.uniform:
            return value
        scale = np.log if self.log else np.asarray
        known = scale(np.asarray(self.values, dtype=float))
        target = float(scale(np.asarray(value, dtype=float)))
        if len(known) == 1:
            return 0.0
        if target <= known[0]:
            return float((target - known[0]) / (known[1] - known[0]))
        if target >= known[-1]:
            return float(len(known) - 1 + (target - known[-1]) / (known[-1] - known[-2]))
        return float(np.interp(target, known, np.arange(len(known))))

    def apply(self, axis, which: str) -> None:
        set_scale, set_ticks, set_labels, set_limits, set_label, ruler = (
            (axis.set_xscale, axis.set_xticks, axis.set_xticklabels, axis.set_xlim, axis.set_xlabel, axis.xaxis)
            if which == "x" else
            (axis.set_yscale, axis.set_yticks, axis.set_yticklabels, axis.set_ylim, axis.set_ylabel, axis.yaxis))
        if self.log and not self.uniform:
            set_scale("log")
        set_ticks(self.positions)
        set_labels([f"{v:g}" if self.numeric else str(v) for v in self.values])
        ruler.set_minor_locator(matplotlib.ticker.NullLocator())
        set_label(self.label)
        set_limits(self.edges[0], self.edges[-1])


class _Cell:
    """The rows of one grid cell: the median final error of the finished ones, divergences and errors."""

    def __init__(self, rows: list[dict[str, Any]]) -> None:
        finals = [row["final_error"] for row in rows if row["status"] == "ok" and row["final_error"] is not None]
        self.median = float(np.median(finals)) if finals else math.nan
        diverged = [row for row in rows if row["status"] == "diverged"]
        self.count = len(rows)
        self.diverged = len(diverged)
        self.first_divergence = min((row["diverged_iteration"] for row in diverged), default=None)
        self.errors = sum(row["status"] == "error" for row in rows)

    def mark(self) -> str:
        """``✗ k`` (diverged at iteration k; ``d/n ✗ k`` when some of n samples did), ``err``, or nothing."""
        if self.diverged:
            share = "" if self.diverged == self.count else f"{self.diverged}/{self.count} "
            return f"{share}✗ {self.first_divergence}"
        return "err" if self.errors else ""


def _cells(rows: list[dict[str, Any]], keys: tuple[str, ...]) -> dict[tuple, _Cell]:
    grouped: dict[tuple, list[dict[str, Any]]] = defaultdict(list)
    for row in rows:
        grouped[tuple(row[key] for key in keys)].append(row)
    return {values: _Cell(members) for values, members in grouped.items()}


def _epsilon(sweep: Sweep) -> float:
    return sweep.base.run.epsilon


def plot_line(sweep: Sweep, rows: list[dict[str, Any]], path: Path, *, units: dict[str, str]) -> Path:
    """One grid key: the final and best error against the key's values; diverged points marked."""
    key = next(iter(sweep.section.grid))
    axis_info = _Axis(key, sweep.section.grid[key], uniform=False)
    cells = _cells(rows, (key,))
    best = _cells([{**r, "final_error": r["best_error"]} for r in rows], (key,))
    figure, axis = plt.subplots(figsize=(6.4, 4.0))
    x = [axis_info.position(v) for v in axis_info.values]
    finals = [cells[(v,)].median if (v,) in cells else math.nan for v in axis_info.values]
    bests = [best[(v,)].median if (v,) in best else math.nan for v in axis_info.values]
    axis.plot(x, finals, "o-", label="final (last iteration)")
    axis.plot(x, bests, "s--", markersize=4, linewidth=1.0, label="best over the run")
    axis.axhline(_epsilon(sweep), color="k", linestyle=":", linewidth=0.9, label="ε")
    axis.set_yscale("log")
    marked = False
    for value, position in zip(axis_info.values, x):
        cell = cells.get((value,))
        if cell is not None and cell.mark():
            axis.annotate(cell.mark(), (position, 0.97), xycoords=("data", "axes fraction"), ha="center",
                          va="top", color="tab:red", fontsize=9)
            marked = True
    axis_info.apply(axis, "x")
    axis.set_ylabel(f"worst channel's max |e| ({units['final_error']})")
    title = "Final error against " + key + (" (✗ k: diverged at iteration k)" if marked else "")
    if sweep.section.random:
        title += f"\nmedian over {sweep.section.samples} samples per value"
    axis.set_title(title, fontsize=10)
    axis.grid(True, which="both", alpha=0.3)
    axis.legend(fontsize=8, loc="lower left")
    return _save(figure, path)


def plot_heat_map(sweep: Sweep, rows: list[dict[str, Any]], path: Path, *, units: dict[str, str],
                  limits: dict[float, float] | None) -> Path:
    """Two grid keys: the final error on a log colour scale, diverged cells marked, the predicted limit drawn."""
    keys = tuple(sweep.section.grid)
    x_key, y_key = GAIN_KEYS if set(keys) == set(GAIN_KEYS) else keys
    x_axis = _Axis(x_key, sweep.section.grid[x_key], uniform=True)
    y_axis = _Axis(y_key, sweep.section.grid[y_key], uniform=True)
    cells = _cells(rows, (x_key, y_key))
    values = np.full((len(y_axis.values), len(x_axis.values)), np.nan)
    for (x_value, y_value), cell in cells.items():
        values[y_axis.values.index(y_value), x_axis.values.index(x_value)] = cell.median
    figure, axis = plt.subplots(figsize=(7.6, 5.4))
    finite = values[np.isfinite(values) & (values > 0)]
    norm = LogNorm(vmin=finite.min(), vmax=max(finite.max(), finite.min() * 10)) if finite.size else None
    colours = plt.get_cmap("viridis").with_extremes(bad="#d9d9d9")
    mesh = axis.pcolormesh(x_axis.edges, y_axis.edges, np.ma.masked_invalid(values), cmap=colours, norm=norm,
                           shading="flat")
    bar = figure.colorbar(mesh, ax=axis)
    bar.set_label(f"final max |e|, worst channel ({units['final_error']})" +
                  (" — median over samples" if sweep.section.random else ""))
    for (x_value, y_value), cell in cells.items():
        x, y = x_axis.position(x_value), y_axis.position(y_value)
        mark = cell.mark()
        if mark:
            axis.text(x, y, mark, ha="center", va="center", fontsize=8, color="tab:red", fontweight="bold")
        elif math.isfinite(cell.median):
            shade = mesh.cmap(mesh.norm(cell.median)) if norm is not None else (0, 0, 0, 1)
            light = 0.299 * shade[0] + 0.587 * shade[1] + 0.114 * shade[2] > 0.5
            axis.text(x, y, f"{cell.median:.1e}", ha="center", va="center", fontsize=6.5,
                      color="black" if light else "white")
    if limits and (x_key, y_key) == GAIN_KEYS:
        x = [x_axis.locate(period) for period in limits]
        y = [y_axis.locate(limit) for limit in limits.values()]
        axis.plot(x, y, "w-", linewidth=3.0)
        axis.plot(x, y, "k--", linewidth=1.3, marker="o", markersize=3,
                  label="predicted largest stable β_ff (sampled-data gain check)")
        axis.legend(loc="upper center", bbox_to_anchor=(0.5, -0.13), fontsize=8, frameon=False)
    x_axis.apply(axis, "x")
    y_axis.apply(axis, "y")
    axis.set_title(f"Final error over {x_key} × {y_key}\n(✗ k on grey: diverged at iteration k; colour: log scale)",
                   fontsize=10)
    return _save(figure, path)


def _finished(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    return [row for row in rows if row["status"] == "ok" and row["final_error"] is not None]


def plot_ecdf(sweep: Sweep, rows: list[dict[str, Any]], path: Path, *, units: dict[str, str]) -> Path:
    """The empirical CDF of the final error over every point (diverged and failed ones count, off the curve)."""
    finished = sorted(row["final_error"] for row in _finished(rows))
    total = len(rows)
    diverged = sum(row["status"] == "diverged" for row in rows)
    errors = sum(row["status"] == "error" for row in rows)
    figure, axis = plt.subplots(figsize=(6.4, 4.0))
    if finished:
        share = np.arange(1, len(finished) + 1) / max(total, 1)
        axis.step(finished, share, where="post", label=f"{len(finished)} finished points")
        median = float(np.median(finished))
        axis.axvline(median, color="tab:green", linestyle="--", linewidth=0.9, label=f"median {median:.2e}")
        axis.set_xscale("log")
    axis.axvline(_epsilon(sweep), color="k", linestyle=":", linewidth=0.9, label="ε")
    if diverged or errors:
        axis.axhline(len(finished) / max(total, 1), color="tab:red", linewidth=0.8,
                     label=f"{diverged} diverged, {errors} failed: not on the curve")
    axis.set_ylim(0.0, 1.02)
    axis.set_xlabel(f"final max |e|, worst channel ({units['final_error']})")
    axis.set_ylabel(f"share of the {total} points")
    axis.set_title("Distribution of the final error (empirical CDF)", fontsize=10)
    axis.grid(True, which="both", alpha=0.3)
    axis.legend(fontsize=8, loc="upper left")
    return _save(figure, path)


def plot_scatter(sweep: Sweep, rows: list[dict[str, Any]], path: Path, *, units: dict[str, str]) -> Path:
    """The final error against each sampled key; diverged points marked at the top."""
    keys = list(sweep.section.random)
    columns = min(3, len(keys))
    lines = (len(keys) + columns - 1) // columns
    figure, axes = plt.subplots(lines, columns, figsize=(4.6 * columns, 3.6 * lines), squeeze=False, sharey=True)
    finished = _finished(rows)
    for index, key in enumerate(keys):
        axis = axes[index // columns, index % columns]
        drawn = [row[key] for row in finished]
        numeric = _numeric(drawn)
        if numeric:
            axis.scatter(drawn, [row["final_error"] for row in finished], s=10, alpha=0.7)
        else:
            labels = list(dict.fromkeys(row[key] for row in rows))
            axis.scatter([labels.index(v) for v in drawn], [row["final_error"] for row in finished], s=10, alpha=0.7)
            axis.set_xticks(range(len(labels)), [str(v) for v in labels])
        for row in rows:
            if row["status"] in ("diverged", "error"):
                x = row[key] if numeric else list(dict.fromkeys(r[key] for r in rows)).index(row[key])
                axis.annotate("✗", (x, 0.97), xycoords=("data", "axes fraction"), ha="center", va="top",
                              color="tab:red", fontsize=9)
        axis.axhline(_epsilon(sweep), color="k", linestyle=":", linewidth=0.9)
        axis.set_yscale("log")
        also = sweep.section.random[key].also
        axis.set_xlabel(key_label(key) + (f"\nand {', '.join(also)}" if also else ""))
        axis.grid(True, which="both", alpha=0.3)
        if index % columns == 0:
            axis.set_ylabel(f"final max |e| ({units['final_error']})")
    for index in range(len(keys), lines * columns):
        axes[index // columns, index % columns].axis("off")
    figure.suptitle("Final error against each sampled key (dotted: ε; ✗ at the top: diverged)", fontsize=10)
    figure.tight_layout()
    return _save(figure, path)


def plot_sweep(sweep: Sweep, rows: list[dict[str, Any]], folder: Path, *, units: dict[str, str],
               limits: dict[float, float] | None) -> dict[str, Path]:
    """Every figure that fits the sweep (see the module docstring): name → path."""
    figures: dict[str, Path] = {}
    if not rows:
        return figures
    folder.mkdir(parents=True, exist_ok=True)
    grid = len(sweep.section.grid)
    if grid == 1:
        figures["grid"] = plot_line(sweep, rows, folder / "grid.png", units=units)
    elif grid == 2:
        figures["grid"] = plot_heat_map(sweep, rows, folder / "grid.png", units=units, limits=limits)
    if sweep.section.random:
        figures["ecdf"] = plot_ecdf(sweep, rows, folder / "ecdf.png", units=units)
        figures["scatter"] = plot_scatter(sweep, rows, folder / "scatter.png", units=units)
    return figures
