"""``rlc compare``: every controller on every scenario, one table, one figure, the claims measured.

A comparison config has the base sections of an experiment, ``[scenarios.<name>]`` (overrides of any section
but ``controller``) and ``[controllers.<name>]`` (a ``[controller]`` section each). Case ``<scenario>.<controller>``
runs that controller on that scenario; all cases share plant, trajectory, sampling and integrator unless the
scenario changes them.
"""

from __future__ import annotations

import copy
import csv
import io
import json
import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from rlc.atomic import atomic_path, write_text  # noqa: E402
from rlc.errors import FiguresFailed  # noqa: E402
from rlc.experiments.schema import (  # noqa: E402
    SECTIONS, ConfigError, ExperimentConfig, apply_overrides, base_overrides, read_toml, resolve,
)
from rlc.experiments.plots import COLOURS, curve_styles  # noqa: E402
from rlc.experiments.storage import read_case  # noqa: E402

COLUMNS = ("scenario", "controller", "final_max_abs_e1", "final_max_abs_e2", "first_below_epsilon",
           "max_abs_u", "chattering", "diverged")


@dataclass(frozen=True)
class Comparison:
    """A resolved comparison: the experiment of all cases and the scenario and controller names in order."""

    config: ExperimentConfig
    scenarios: tuple[str, ...]
    controllers: tuple[str, ...]

    @staticmethod
    def case(scenario: str, controller: str) -> str:
        """Name of the case that runs ``controller`` on ``scenario``."""
        return f"{scenario}.{controller}"


def default_compare_raw() -> dict[str, Any]:
    """The embedded comparison config."""
    text = resources.files("rlc.experiments").joinpath("defaults/compare.toml").read_text(encoding="utf-8")
    return tomllib.loads(text)


def resolve_comparison(raw: dict[str, Any], *, overrides: list[tuple[list[str], Any]] | None = None,
                       base_dir: str | Path | None = None) -> Comparison:
    """Expand scenarios × controllers into cases and validate them (key paths name the scenario/controller);
    ``overrides`` and ``base_dir`` as for :func:`rlc.experiments.schema.resolve`."""
    allowed = {"name", "description", "seed", "scenarios", "controllers", *SECTIONS}
    for key in raw:
        if key not in allowed:
            raise ConfigError(key, f"unknown key; a comparison takes {sorted(allowed)}")
    scenarios, controllers = raw.get("scenarios"), raw.get("controllers")
    for key, table in (("scenarios", scenarios), ("controllers", controllers)):
        if not isinstance(table, dict) or not table or not all(isinstance(v, dict) for v in table.values()):
            raise ConfigError(key, "must be a non-empty table of named tables")
    for name, scenario in scenarios.items():
        if "controller" in scenario:
            raise ConfigError(f"scenarios.{name}.controller", "a scenario may not change the controller")
    cases: dict[str, Any] = {}
    for scenario_name, scenario in scenarios.items():
        for controller_name, controller in controllers.items():
            override = copy.deepcopy(scenario)
            override["controller"] = copy.deepcopy(controller)
            cases[Comparison.case(scenario_name, controller_name)] = override
    expanded = {key: value for key, value in raw.items() if key not in ("scenarios", "controllers")}
    expanded["cases"] = cases
    try:
        config = resolve(expanded, overrides=overrides, base_dir=base_dir)
    except ConfigError as error:
        raise ConfigError(_rename(error.path, scenarios, controllers), error.reason) from None
    return Comparison(config, tuple(scenarios), tuple(controllers))


def _rename(path: str, scenarios: dict, controllers: dict) -> str:
    """``cases.<s>.<c>.controller.x`` → ``controllers.<c>.x``; ``cases.<s>.<c>.y`` → ``scenarios.<s>.y``."""
    if not path.startswith("cases."):
        return path
    for scenario in scenarios:
        for controller in controllers:
            prefix = f"cases.{Comparison.case(scenario, controller)}"
            if path == prefix or path.startswith(prefix + "."):
                rest = path[len(prefix) + 1:]
                if rest.startswith("controller"):
                    return f"controllers.{controller}{rest[len('controller'):]}"
                return f"scenarios.{scenario}" + (f".{rest}" if rest else "")
    return path


def load_comparison(path: str | Path | None = None, *, overrides: list[str] | None = None) -> Comparison:
    """Read, override and validate a comparison config (the embedded one when ``path`` is None)."""
    raw = default_compare_raw() if path is None else read_toml(path)
    assignments = overrides or []
    return resolve_comparison(apply_overrides(raw, assignments), overrides=base_overrides(assignments),
                              base_dir=None if path is None else Path(path).resolve().parent)


def summarise(out_dir: Path, comparison: Comparison) -> list[dict[str, Any]]:
    """One row per case from the saved results (see :data:`COLUMNS`)."""
    rows = []
    for scenario in comparison.scenarios:
        for controller in comparison.controllers:
            name = comparison.case(scenario, controller)
            path = out_dir / name / "trials.h5"
            if not path.exists():
                continue
            data = read_case(path, signals=False)
            m, attrs = data["metrics"], data["attrs"]
            errors = m["max_abs_e"]
            below = np.flatnonzero(np.all(errors < attrs["epsilon"], axis=1)) if len(errors) else np.array([])
            diverged = attrs["status"] == "diverged"
            rows.append({
                "scenario": scenario, "controller": controller,
                "final_max_abs_e1": float(errors[-1, 0]) if len(errors) else float("nan"),
                "final_max_abs_e2": float(errors[-1, 1]) if len(errors) else float("nan"),
                "first_below_epsilon": int(m["iteration"][below[0]]) if below.size else None,
                "max_abs_u": float(np.max(m["max_abs_u"])) if len(errors) else float("nan"),
                "chattering": float(m["chattering"][-1]) if len(errors) else float("nan"),
                "diverged": f"yes (iteration {attrs['next_iteration']})" if diverged else "no",
                "worst": errors.max(axis=1) if len(errors) else np.array([]),
                "iterations": m["iteration"],
                "epsilon": attrs["epsilon"],
                "status": attrs["status"],
            })
    return rows


def table_csv(rows: list[dict[str, Any]]) -> str:
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(COLUMNS)
    for row in rows:
        writer.writerow(["" if row[c] is None else row[c] for c in COLUMNS])
    return buffer.getvalue()


def table_markdown(rows: list[dict[str, Any]]) -> str:
    lines = ["| scenario | controller | final max \\|e1\\| (rad) | final max \\|e2\\| (rad) | first < ε | "
             "max \\|u\\| (N·m) | chattering (N·m/s) | diverged |", "|---|---|---|---|---|---|---|---|"]
    for row in rows:
        first = "never" if row["first_below_epsilon"] is None else str(row["first_below_epsilon"])
        lines.append(f"| {row['scenario']} | {row['controller']} | {row['final_max_abs_e1']:.2e} | "
                     f"{row['final_max_abs_e2']:.2e} | {first} | {row['max_abs_u']:.1f} | {row['chattering']:.0f} | "
                     f"{row['diverged']} |")
    return "\n".join(lines)


def plot_comparison(rows: list[dict[str, Any]], comparison: Comparison, path: Path) -> Path:
    """All scenarios on one page: the worst joint's max error against iteration, one line per controller."""
    count = len(comparison.scenarios)
    columns = min(3, count)
    lines = (count + columns - 1) // columns
    figure, axes = plt.subplots(lines, columns, figsize=(5.4 * columns, 3.8 * lines), squeeze=False)
    for index, scenario in enumerate(comparison.scenarios):
        axis = axes[index // columns, index % columns]
        curves, status = {}, {}
        for controller in comparison.controllers:
            row = next((r for r in rows if r["scenario"] == scenario and r["controller"] == controller), None)
            if row is None or len(row["worst"]) == 0:
                continue
            curves[controller], status[controller] = (row["iterations"], row["worst"]), row["status"]
            epsilon = row["epsilon"]
        styles = curve_styles(curves)
        for controller, (x, y) in curves.items():
            style = dict(styles[controller], color=COLOURS[list(comparison.controllers).index(controller) % 10])
            if status[controller] == "diverged":
                style.update(linestyle=":", label=style["label"] + " (diverged)")
            axis.semilogy(x, y, **style)
        axis.axhline(epsilon, color="0.4", linestyle=(0, (1, 2)), linewidth=0.9)
        axis.set_title(scenario)
        axis.set_xlabel("iteration")
        axis.set_ylabel("max over joints of max |e_j| (rad)")
        axis.grid(True, which="both", alpha=0.3)
    for index in range(count, lines * columns):
        axes[index // columns, index % columns].axis("off")
    handles, labels = [], []
    for axis in axes.flat:
        for handle, label in zip(*axis.get_legend_handles_labels()):
            label = label.replace(" (diverged)", "").split(" (= ")[0]
            if label not in labels:
                handles.append(handle)
                labels.append(label)
    figure.legend(handles, labels, loc="lower center", ncol=min(5, len(labels)), bbox_to_anchor=(0.5, 0.0))
    for axis in axes.flat:
        if axis.get_legend_handles_labels()[0]:
            twins = [label for label in axis.get_legend_handles_labels()[1] if " (= " in label]
            if twins:
                axis.text(0.98, 0.02, "\n".join(twins), transform=axis.transAxes, ha="right", va="bottom", fontsize=7)
    figure.suptitle("Error against iteration for every controller, per scenario (grey dotted: ε; dotted: diverged; "
                    "a line equal to another is named in the corner)")
    figure.tight_layout(rect=(0, 0.06, 1, 0.97))
    with atomic_path(path) as temporary:
        figure.savefig(temporary, dpi=100, format="png", bbox_inches="tight")
    plt.close(figure)
    return path


def claims(rows: list[dict[str, Any]]) -> list[str]:
    """The paper's claims, checked on the saved numbers (only those whose cases are present)."""
    def get(scenario: str, controller: str) -> dict[str, Any] | None:
        return next((r for r in rows if r["scenario"] == scenario and r["controller"] == controller), None)

    def worst(row: dict[str, Any]) -> str:
        return f"{row['worst'][-1]:.2e} rad" if len(row["worst"]) else "—"

    out = []
    robust = get("nominal", "robust")
    if robust is not None and len(robust["worst"]) > 1:
        change = robust["worst"][-1] / robust["worst"][0]
        verdict = "holds" if change > 0.999 else "does not hold"
        out.append(f"Robust control alone does not improve over iterations ({verdict}): its error goes from "
                   f"{robust['worst'][0]:.3e} to {robust['worst'][-1]:.3e} rad (ratio {change:.4f}).")
    rlc, learning = get("disturbed", "rlc"), get("disturbed", "learning")
    if rlc is not None and learning is not None:
        verdict = "holds" if learning["first_below_epsilon"] is None and rlc["first_below_epsilon"] is not None \
            else "does not hold"
        out.append(f"Under a non-repeatable disturbance learning alone does not reach ε while RLC does ({verdict}): "
                   f"learning alone ends at {worst(learning)} (first < ε: {learning['first_below_epsilon']}), RLC at "
                   f"{worst(rlc)} (first < ε: {rlc['first_below_epsilon']}).")
    reset, align = get("reset-error", "rlc"), get("align-error", "rlc")
    if reset is not None and align is not None:
        verdict = "holds" if align["worst"][-1] < 0.1 * reset["worst"][-1] else "does not hold"
        out.append(f"Alignment copes with the initial-state error that breaks resetting ({verdict}): RLC ends at "
                   f"{worst(reset)} with imperfect resetting and at {worst(align)} with alignment.")
    fast = get("fast", "robust")
    if fast is not None:
        verdict = "holds" if fast["first_below_epsilon"] is None else "does not hold"
        out.append(f"On the fast trajectory under the torque limit, feedback alone stays above ε ({verdict}): "
                   f"robust control ends at {worst(fast)}; RLC at {worst(get('fast', 'rlc'))} (limit unknown) and "
                   f"{worst(get('fast-known', 'rlc')) if get('fast-known', 'rlc') else '—'} (limit known).")
    payload = [get("payload", c) for c in ("rlc", "computed-torque", "adaptive")]
    if all(row is not None for row in payload):
        out.append("With the link-2 payload +50 % (unknown to all): RLC ends at " + worst(payload[0]) +
                   ", computed torque at " + worst(payload[1]) + ", adaptive at " + worst(payload[2]) + ".")
    plain, filtered = get("realistic", "rlc"), get("realistic", "rlc-q")
    if plain is not None and filtered is not None and len(plain["worst"]) and len(filtered["worst"]):
        verdict = "holds" if filtered["worst"][-1] < 0.1 * plain["worst"][-1] else "does not hold"
        out.append(f"With a real arm's sensing and actuation, learning needs the Q-filter ({verdict}): the "
                   f"Q-filtered RLC ends at {worst(filtered)}, the unfiltered law at {worst(plain)}.")
    diverged = [f"{r['controller']} on {r['scenario']}" for r in rows if r["status"] == "diverged"]
    if diverged:
        out.append("Diverged: " + ", ".join(diverged) + ".")
    return out


def saved_comparison(out_dir: str | Path, config: ExperimentConfig) -> Comparison | None:
    """The comparison saved in ``out_dir`` by :func:`write_comparison`, or None if it holds an experiment."""
    path = Path(out_dir) / "comparison.json"
    if not path.exists():
        return None
    names = json.loads(path.read_text(encoding="utf-8"))
    return Comparison(config, tuple(names["scenarios"]), tuple(names["controllers"]))


def write_comparison(out_dir: str | Path, comparison: Comparison) -> Path:
    """``comparison.csv``, ``comparison.json``, ``figures/comparison.png`` and ``report.md`` from the saved cases.

    Raises
    ------
    FiguresFailed
        After writing the rest, if the figure could not be drawn (the table and the report stand).
    """
    out_dir = Path(out_dir)
    write_text(out_dir / "comparison.json", json.dumps(
        {"scenarios": list(comparison.scenarios), "controllers": list(comparison.controllers)}, indent=2) + "\n")
    rows = summarise(out_dir, comparison)
    write_text(out_dir / "comparison.csv", table_csv(rows))
    (out_dir / "figures").mkdir(parents=True, exist_ok=True)
    figure = out_dir / "figures" / "comparison.png"
    failure = None
    try:
        plot_comparison(rows, comparison, figure)
    except Exception as error:  # noqa: BLE001 - a figure is derived: the table and the report stand
        failure = FiguresFailed.line("the comparison figure", error)
    config = comparison.config
    lines = [f"# rlc comparison: {config.name}", "", config.description, "",
             "Final values are those of the last iteration; max |u| over the whole run; chattering is the total "
             "variation of the applied input per second in the last iteration.", "",
             table_markdown(rows), "", "## The claims, measured", ""]
    lines += [f"- {claim}" for claim in claims(rows)]
    if figure.exists():
        lines += ["", "## Error against iteration", "", "![comparison](figures/comparison.png)", ""]
    path = out_dir / "report.md"
    write_text(path, "\n".join(lines) + "\n")
    if failure is not None:
        raise FiguresFailed([failure])
    return path
