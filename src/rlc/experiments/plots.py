"""Figures of saved results (matplotlib, Agg): drawn from the files alone, so ``rlc plot`` needs no run.

Per case: the paper's Figures 1–4 (max tracking error of each joint against iteration, log scale, with ε),
tracking error and torque of the first and last stored iteration, the learned memory against the true γ, and
the evaluation function ``E_i`` with ``ΔE_i`` against the bound of inequality (19). One summary page compares
all cases.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402  (the backend must be chosen first)
import numpy as np  # noqa: E402

from rlc.atomic import atomic_path  # noqa: E402
from rlc.experiments.storage import read_case  # noqa: E402

PAPER_FIGURES = {"reset": "Figures 1–2", "repetitive": "Figures 3–4"}


def _save(figure: plt.Figure, path: Path) -> Path:
    with atomic_path(path) as temporary:
        figure.savefig(temporary, dpi=110, format="png", bbox_inches="tight")
    plt.close(figure)
    return path


def _iteration_axis(mode: str) -> str:
    return "period" if mode == "repetitive" else "iteration"


def channel(attrs: dict, j: int) -> tuple[str, str]:
    """(name, unit) of output channel ``j`` of a saved case."""
    return attrs["output_names"][j], attrs["output_units"][j]


def input_channel(attrs: dict, j: int) -> tuple[str, str]:
    """(name, unit) of input channel ``j`` of a saved case."""
    return attrs["input_names"][j], attrs["input_units"][j]


def common_unit(units: list[str]) -> str:
    """The unit shared by every channel, or ``mixed units``."""
    return units[0] if len(set(units)) == 1 else "mixed units"


def plot_max_error(case: str, data: dict, folder: Path) -> Path:
    """Max |e_j| against iteration for each joint, log scale, with ε (the paper's Figures 1–4)."""
    m, attrs = data["metrics"], data["attrs"]
    errors, iterations = m["max_abs_e"], m["iteration"]
    n = errors.shape[1]
    figure, axes = plt.subplots(1, n, figsize=(5.2 * n, 3.6), squeeze=False)
    for j, axis in enumerate(axes[0]):
        name, unit = channel(attrs, j)
        axis.semilogy(iterations, errors[:, j], marker="o", markersize=2.5, linewidth=1.2, label=name)
        axis.axhline(attrs["epsilon"], color="k", linestyle="--", linewidth=0.9, label="ε")
        axis.set_xlabel(_iteration_axis(attrs["mode"]))
        axis.set_ylabel(f"max |e| of {name} ({unit})")
        axis.grid(True, which="both", alpha=0.3)
        axis.legend()
    label = PAPER_FIGURES.get(attrs["mode"], "")
    figure.suptitle(f"{case}: maximum tracking error ({attrs['mode']} mode){' — cf. paper ' + label if label else ''}")
    return _save(figure, folder / f"{case}_max_error.png")


def plot_tracking(case: str, data: dict, folder: Path) -> Path | None:
    """Tracking error and torque against time, first and last stored iteration."""
    if len(data["iteration"]) == 0:
        return None
    n = data["u"].shape[2]
    figure, axes = plt.subplots(2, 2, figsize=(11, 6.5), sharex="col")
    for column, index in enumerate((0, -1)):
        t = data["time"][index] - data["time"][index][0]
        error = data["x_desired"][index][:, :n] - data["x"][index][:, :n]
        for j in range(n):
            axes[0, column].plot(t, error[:, j], label=channel(data["attrs"], j)[0])
            axes[1, column].step(t[:-1], data["u"][index][:, j], where="post", label=input_channel(data["attrs"], j)[0])
        name = f"{_iteration_axis(data['attrs']['mode'])} {int(data['iteration'][index])}"
        axes[0, column].set_title(f"tracking error, {name}")
        axes[1, column].set_title(f"input torque, {name}")
        axes[0, column].set_ylabel(f"x_d − x ({common_unit(data['attrs']['output_units'])})")
        axes[1, column].set_ylabel(f"u ({common_unit(data['attrs']['input_units'])})")
        axes[1, column].set_xlabel("t within the period (s)")
        for axis in axes[:, column]:
            axis.grid(True, alpha=0.3)
            axis.legend(loc="upper right")
    figure.suptitle(f"{case}: first and last stored iteration")
    return _save(figure, folder / f"{case}_tracking.png")


def plot_memory(case: str, data: dict, folder: Path) -> Path | None:
    """The learned memory v against the true γ for the time-varying entries of γ (the κ terms)."""
    if "gamma_true" not in data:
        return None
    gamma, memory = data["gamma_true"], data["memory_final"]
    varying = np.flatnonzero(np.ptp(gamma, axis=0) > 1e-9)[:4]
    if varying.size == 0:
        return None
    t = np.arange(gamma.shape[0]) * data["attrs"]["sample_period_s"]
    figure, axes = plt.subplots(1, varying.size, figsize=(4.2 * varying.size, 3.4), squeeze=False)
    for axis, column in zip(axes[0], varying):
        axis.plot(t, gamma[:, column], "k--", label="true γ")
        axis.plot(t, memory[:, column], label="learned v")
        axis.set_title(f"entry {column}")
        axis.set_xlabel("t within the period (s)")
        axis.grid(True, alpha=0.3)
        axis.legend()
    axes[0, 0].set_ylabel("γ, v (units of γ)")
    figure.suptitle(f"{case}: learned memory after the last iteration against the true γ(t)", y=1.04)
    return _save(figure, folder / f"{case}_memory.png")


def plot_evaluation(case: str, data: dict, folder: Path) -> Path | None:
    """E_i (eq. 13) and ΔE_i against the right-hand side of inequality (19)."""
    m = data["metrics"]
    if "E" not in m or len(m["E"]) == 0:
        return None
    axis_name = _iteration_axis(data["attrs"]["mode"])
    figure, axes = plt.subplots(2, 1, figsize=(7.5, 6), sharex=True)
    axes[0].plot(m["iteration"], m["E"], marker="o", markersize=2.5)
    axes[0].set_ylabel("E_i")
    axes[0].set_title("evaluation function E_i = ∫‖γ − v_i‖² dt (eq. 13)")
    axes[1].plot(m["iteration"], m["dE"], marker="o", markersize=2.5, label="ΔE_i")
    axes[1].plot(m["iteration"], m["dE_bound"], linestyle="--", label="bound of (19)")
    axes[1].set_yscale("symlog", linthresh=1e-6)
    axes[1].set_ylabel("ΔE_i")
    axes[1].set_xlabel(axis_name)
    violated = m["dE"] > m["dE_bound"]
    if violated.any():
        axes[1].scatter(m["iteration"][violated], m["dE"][violated], color="red", zorder=3, s=14,
                        label="(19) violated")
    axes[1].legend()
    for axis in axes:
        axis.grid(True, alpha=0.3)
    figure.suptitle(f"{case}: evaluation function and inequality (19)")
    return _save(figure, folder / f"{case}_evaluation.png")


def plot_summary(cases: dict[str, dict], folder: Path) -> Path:
    """All cases on one page: the worst joint's max error against iteration."""
    figure, axis = plt.subplots(figsize=(8, 4.5))
    styles = ("-", "--", ":", "-.")
    for index, (case, data) in enumerate(cases.items()):
        m = data["metrics"]
        if len(m["iteration"]):
            axis.semilogy(m["iteration"], m["max_abs_e"].max(axis=1), styles[index % len(styles)], label=case,
                          linewidth=1.3)
    epsilons = {data["attrs"]["epsilon"] for data in cases.values()}
    for epsilon in epsilons:
        axis.axhline(epsilon, color="k", linestyle="--", linewidth=0.9)
    axis.set_xlabel("iteration (period)")
    units = {unit for data in cases.values() for unit in data["attrs"]["output_units"]}
    axis.set_ylabel(f"max over channels of max |e_j| ({units.pop() if len(units) == 1 else 'mixed units'})")
    axis.grid(True, which="both", alpha=0.3)
    axis.legend(fontsize=8)
    axis.set_title("all cases (dashed: ε)")
    return _save(figure, folder / "summary_max_error.png")


def plot_results(out_dir: str | Path, case_names: list[str]) -> dict[str, list[Path]]:
    """Draw every figure of the saved cases into ``out_dir/figures``; returns the files per case."""
    out_dir = Path(out_dir)
    folder = out_dir / "figures"
    folder.mkdir(parents=True, exist_ok=True)
    loaded = {case: read_case(out_dir / case / "trials.h5") for case in case_names}
    drawn: dict[str, list[Path]] = {}
    for case, data in loaded.items():
        paths = [plot_max_error(case, data, folder) if len(data["metrics"]["iteration"]) else None,
                 plot_tracking(case, data, folder), plot_memory(case, data, folder),
                 plot_evaluation(case, data, folder)]
        drawn[case] = [p for p in paths if p is not None]
    drawn["summary"] = [plot_summary(loaded, folder)]
    return drawn
