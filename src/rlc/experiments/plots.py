"""Figures of saved results (matplotlib, Agg): drawn from the files alone, so ``rlc plot`` needs no run.

Per case: the paper's Figures 1–4 (max tracking error of each joint against iteration, log scale, with ε),
tracking error and torque of the first and last stored iteration, the learned memory against the true γ, and
the evaluation function ``E_i`` with ``ΔE_i`` against the bound of inequality (19). One summary page compares
all cases.
"""

from __future__ import annotations

import math
import textwrap
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402  (the backend must be chosen first)
import matplotlib.ticker  # noqa: E402
import numpy as np  # noqa: E402

from rlc.atomic import atomic_path  # noqa: E402
from rlc.experiments.report import case_config, inequality  # noqa: E402
from rlc.experiments.storage import read_case  # noqa: E402

PAPER_FIGURES = {"reset": "Figures 1–2", "repetitive": "Figures 3–4"}


def _save(figure: plt.Figure, path: Path, *, laid_out: bool = False) -> Path:
    """Write ``figure`` as PNG (atomically) and close it; a figure ``laid_out`` by hand is drawn once, any other
    is cropped to its contents (which costs a second drawing)."""
    with atomic_path(path, create_folder=False) as temporary:  # a removed staging folder stays removed
        figure.savefig(temporary, dpi=110, format="png", **({} if laid_out else {"bbox_inches": "tight"}))
    plt.close(figure)
    return path


_SUPERSCRIPT = str.maketrans("-0123456789", "⁻⁰¹²³⁴⁵⁶⁷⁸⁹")


class PowerOfTenFormatter(matplotlib.ticker.LogFormatterSciNotation):
    """Log-axis labels ``10⁻³``, ``2×10⁻³`` in plain text with superscript digits: the labels Matplotlib puts
    (the same ticks labelled), without a mathtext parse per label (a third of the time of drawing a small log
    plot)."""

    def __call__(self, x, pos=None):
        label = super().__call__(x, pos)  # "" where no label goes, mathtext where one does
        if not label.startswith("$"):
            return label
        if x == 0:
            return "0"
        fx = math.log(abs(x)) / math.log(self._base)
        exponent = math.floor(fx + 1e-9)
        coefficient = round(self._base ** (fx - exponent), 6)
        power = f"{self._base:g}{str(exponent).translate(_SUPERSCRIPT)}"
        sign = "−" if x < 0 else ""
        return f"{sign}{power}" if coefficient == 1 else f"{sign}{coefficient:g}×{power}"


def _log_minor_ticks(axis) -> None:
    """Plain-text labels (:class:`PowerOfTenFormatter`); minor ticks at 2 and 5 of each decade (far cheaper to
    draw than all eight), labelled when the axis spans little more than a decade (else it would show one number)."""
    axis.yaxis.set_major_formatter(PowerOfTenFormatter())
    axis.yaxis.set_minor_locator(matplotlib.ticker.LogLocator(subs=(2.0, 5.0)))
    axis.yaxis.set_minor_formatter(PowerOfTenFormatter(labelOnlyBase=False, minor_thresholds=(1.2, 1.2)))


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


class MaxErrorPage:
    """The max-error figure of cases with ``n_channels`` channels, built once and redrawn for each case: a new
    figure's axes, ticks and lines are a third of its drawing time (the paper's experiment draws six of them)."""

    def __init__(self, n_channels: int) -> None:
        width = 5.2 * n_channels
        self.figure, axes = plt.subplots(1, n_channels, figsize=(width, 3.6), squeeze=False)
        self.figure.subplots_adjust(left=1.0 / width, right=1.0 - 0.15 / width, bottom=0.14, top=0.86, wspace=0.38)
        self.axes = list(axes[0])
        self.curves, self.epsilons = [], []
        for axis in self.axes:
            (curve,) = axis.semilogy([1.0], [1.0], marker="o", markersize=2.5, linewidth=1.2)
            self.curves.append(curve)
            self.epsilons.append(axis.axhline(1.0, color="k", linestyle="--", linewidth=0.9, label="ε"))
            _log_minor_ticks(axis)
            axis.grid(True, which="major", alpha=0.3)
        self.title = self.figure.suptitle("")

    def draw(self, case: str, data: dict, path: Path) -> Path:
        """Redraw the page for ``case`` (its record read by :func:`rlc.experiments.storage.read_case`) into ``path``."""
        m, attrs = data["metrics"], data["attrs"]
        errors, iterations = m["max_abs_e"], m["iteration"]
        for j, (axis, curve, epsilon) in enumerate(zip(self.axes, self.curves, self.epsilons)):
            name, unit = channel(attrs, j)
            curve.set_data(iterations, errors[:, j])
            curve.set_label(name)
            epsilon.set_ydata([attrs["epsilon"], attrs["epsilon"]])
            axis.set_xlabel(_iteration_axis(attrs["mode"]))
            axis.set_ylabel(f"max |e| of {name} ({unit})")
            axis.relim()
            axis.autoscale_view()
            axis.legend()  # placed anew: the best corner depends on the curve
        label = PAPER_FIGURES.get(attrs["mode"], "")
        self.title.set_text(f"{case}: maximum tracking error ({attrs['mode']} mode)"
                            f"{' — cf. paper ' + label if label else ''}")
        with atomic_path(path, create_folder=False) as temporary:
            self.figure.savefig(temporary, dpi=110, format="png")
        return path


_PAGES: dict[int, MaxErrorPage] = {}


def plot_max_error(case: str, data: dict, folder: Path) -> Path | None:
    """Max |e_j| against iteration for each joint, log scale, with ε (the paper's Figures 1–4)."""
    n = data["metrics"]["max_abs_e"].shape[1] if len(data["metrics"]["iteration"]) else 0
    if n == 0:
        return None
    if n not in _PAGES:
        _PAGES[n] = MaxErrorPage(n)
    return _PAGES[n].draw(case, data, folder / f"{case}_max_error.png")


def plot_tracking(case: str, data: dict, folder: Path) -> Path | None:
    """Tracking error and torque against time, first and last stored iteration."""
    if len(data["iteration"]) == 0:
        return None
    n = data["u"].shape[2]
    figure, axes = plt.subplots(2, 2, figsize=(11, 6.5), sharex="col", layout="constrained")
    for column, index in enumerate((0, -1)):
        t = data["time"][index] - data["time"][index][0]
        error = data["x_desired"][index][:, :n] - data["x"][index][:, :n]
        for j in range(n):
            axes[0, column].plot(t, error[:, j], label=channel(data["attrs"], j)[0])
            axes[1, column].step(t[:-1], data["u"][index][:, j], where="post", label=input_channel(data["attrs"], j)[0])
        name = f"{_iteration_axis(data['attrs']['mode'])} {int(data['iteration'][index])}"
        axes[0, column].set_title(f"tracking error, {name}")
        axes[1, column].set_title(f"{_input_word(data['attrs'])}, {name}")
        axes[0, column].set_ylabel(f"x_d − x ({common_unit(data['attrs']['output_units'])})")
        axes[1, column].set_ylabel(f"u ({common_unit(data['attrs']['input_units'])})")
        axes[1, column].set_xlabel("t within the period (s)")
        for axis in axes[:, column]:
            axis.grid(True, alpha=0.3)
            axis.legend(loc="best")
    figure.suptitle(f"{case}: first and last stored iteration")
    return _save(figure, folder / f"{case}_tracking.png")


MEMORY_NOTE = ("Why v can differ from γ, as each panel reads: learning drives A(x̄_d)(γ − v) to zero along the task, "
               "not γ − v itself, so an entry the task hardly excites keeps about what it started with, and entries "
               "whose columns of A are nearly proportional along the task (a term times a near-constant signal and a "
               "constant term) share what they learn; the paper's literal law at 1 ms also grows high-frequency "
               "content that γ lacks (README, 'The long run').")


def _rms(values: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(values)))) if values.size else 0.0


def memory_reading(gamma: np.ndarray, learned: np.ndarray, initial: np.ndarray, *, literal: bool) -> str:
    """How the learned ``v`` of one entry compares with ``γ`` (shape (N,) each, ``initial``: v before the first
    stored iteration) and which of the reasons of :data:`MEMORY_NOTE` applies: a short line for a panel's title."""
    scale = _rms(gamma) or 1.0
    off = _rms(learned - gamma) / scale
    if off <= 0.2:
        return f"v within {off:.0%} of γ (RMS)"
    moved = _rms(learned - initial) / scale
    if moved < 0.2:
        return f"v {off:.0%} off γ: barely learned ({moved:.0%} of γ), the task hardly excites it"
    shared = "possibly shared with entries of nearly proportional columns of A"
    roughness = _rms(np.diff(learned)) / max(_rms(np.diff(gamma)), 1e-12 * scale)
    if roughness <= 5.0:
        return f"v {off:.0%} off γ: {shared}"
    width = max(3, learned.size // 50)  # a moving average over 2 % of the period, applied to both

    def smooth(values: np.ndarray) -> np.ndarray:
        return np.convolve(np.pad(values, width // 2, mode="edge"), np.ones(width) / width, mode="valid")[:values.size]

    smooth_off = _rms(smooth(learned) - smooth(gamma)) / scale
    cause = "the literal law's high-frequency growth" if literal else "high-frequency content γ lacks"
    if smooth_off <= 0.5 * off:
        return f"v {off:.0%} off γ, {smooth_off:.0%} once smoothed: {cause} ({roughness:.0f}× γ's roughness)"
    return f"v {off:.0%} off γ, {smooth_off:.0%} once smoothed: {shared}; {cause} on top"


def plot_memory(case: str, data: dict, folder: Path) -> Path | None:
    """The learned memory v against the true γ for the time-varying entries of γ (the κ terms), each named."""
    attrs = data["attrs"]
    if "gamma_true" not in data or not attrs.get("memory_learns_gamma", False):
        return None
    gamma, memory = data["gamma_true"], data["memory_final"]
    if memory.shape != gamma.shape:
        return None
    varying = np.flatnonzero(np.ptp(gamma, axis=0) > 1e-9)[:4]
    if varying.size == 0:
        return None
    names = list(attrs.get("parameter_names") or [])
    initial = data["memory"][0] if len(data.get("memory", ())) else np.zeros_like(memory)
    literal = case_config(attrs).get("controller", {}).get("learning_law") == "literal"
    t = np.arange(gamma.shape[0]) * attrs["sample_period_s"]
    figure, axes = plt.subplots(1, varying.size, figsize=(4.2 * varying.size, 3.8), squeeze=False,
                                layout="constrained")
    for axis, column in zip(axes[0], varying):
        axis.plot(t, gamma[:, column], "k--", label="true γ")
        axis.plot(t, memory[:, column], label="learned v")
        name = names[column] if column < len(names) else f"entry {column}"
        reading = memory_reading(gamma[:, column], memory[:, column], initial[:, column], literal=literal)
        axis.set_title("\n".join([f"γ[{column}] = {name}", *textwrap.wrap(reading, 62)]), fontsize=8)
        axis.set_xlabel("t within the period (s)")
        axis.grid(True, alpha=0.3)
        axis.legend(fontsize=8)
    axes[0, 0].set_ylabel("γ, v (units of γ)")
    figure.suptitle(f"{case}: learned memory after the last iteration against the true γ(t)")
    figure.text(0.5, -0.02, "\n".join(textwrap.wrap(MEMORY_NOTE, 40 * varying.size + 30)), ha="center", va="top",
                fontsize=8)
    return _save(figure, folder / f"{case}_memory.png")


def _input_word(attrs: dict) -> str:
    """``input torque`` when every input is a torque (N·m), else ``input``."""
    return "input torque" if set(attrs["input_units"]) == {"N·m"} else "input"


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
    number = inequality(data["attrs"])
    axes[1].plot(m["iteration"], m["dE_bound"], linestyle="--", label=f"bound of ({number})")
    scale = float(np.max(np.abs(np.concatenate([m["dE"], m["dE_bound"]])))) or 1.0
    threshold = max(scale * 1e-4, float(np.min(np.abs(m["dE_bound"][m["dE_bound"] != 0]), initial=scale)) * 0.5)
    axes[1].set_yscale("symlog", linthresh=threshold, linscale=0.5)
    axes[1].yaxis.set_major_locator(matplotlib.ticker.SymmetricalLogLocator(
        base=10, linthresh=threshold, subs=[1.0]))
    axes[1].yaxis.set_minor_locator(matplotlib.ticker.NullLocator())
    _thin_ticks(axes[1], 9, keep_out=3.0 * threshold)
    axes[1].set_ylabel("ΔE_i")
    axes[1].set_xlabel(axis_name)
    violated = m["dE"] > m["dE_bound"]
    if violated.any():
        axes[1].scatter(m["iteration"][violated], m["dE"][violated], color="red", zorder=3, s=14,
                        label=f"({number}) violated")
    axes[1].legend()
    for axis in axes:
        axis.grid(True, alpha=0.3)
    figure.suptitle(f"{case}: evaluation function and inequality ({number})")
    return _save(figure, folder / f"{case}_evaluation.png")


LINE_STYLES = ("-", (0, (5, 2)), (0, (6, 2, 1.5, 2)))
"""Solid, dashed, dash-dotted: nearly equal curves of different styles both show (dotted means ε or diverged)."""
COLOURS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#000000", "#bcbd22",
           "#17becf")
"""Matplotlib's tab10 with black for its grey (a grey line is hard to see on the grid)."""


def curve_styles(curves: dict[str, tuple[np.ndarray, np.ndarray]]) -> dict[str, dict]:
    """Line options per named curve: a colour and a line style each (so nearly equal curves both show), and for a
    curve equal to an earlier one a thinner line and ``(= other)`` in its label, so that no curve hides another
    without saying so."""
    styles: dict[str, dict] = {}
    seen: list[tuple[str, np.ndarray, np.ndarray]] = []
    for index, (name, (x, y)) in enumerate(curves.items()):
        twin = next((other for other, ox, oy in seen if len(ox) == len(x) and np.array_equal(ox, x)
                     and np.allclose(oy, y, rtol=1e-9, atol=0.0)), None)
        styles[name] = {"color": COLOURS[index % 10], "linestyle": LINE_STYLES[index % 3],
                        "linewidth": 1.0 if twin else 1.4, "label": f"{name} (= {twin})" if twin else name}
        seen.append((name, np.asarray(x), np.asarray(y)))
    return styles


def _thin_ticks(axis, count: int, *, keep_out: float = 0.0) -> None:
    """Keep at most ``count`` major y ticks (every second one, or third, ...), always 0, none with
    ``0 < |tick| < keep_out`` (they would crowd 0 on a symmetric log scale)."""
    low, high = axis.get_ylim()
    ticks = [t for t in axis.get_yticks() if low <= t <= high and not 0 < abs(t) < keep_out]
    step = max(1, -(-len(ticks) // count))
    zero = min(range(len(ticks)), key=lambda i: abs(ticks[i])) if ticks else 0
    axis.set_yticks([t for i, t in enumerate(ticks) if (i - zero) % step == 0])


def plot_summary(cases: dict[str, dict], folder: Path) -> Path:
    """All cases on one page: the worst joint's max error against iteration."""
    figure, axis = plt.subplots(figsize=(8, 4.5))
    figure.subplots_adjust(left=0.1, right=0.98, bottom=0.11, top=0.93)
    curves = {case: (data["metrics"]["iteration"], data["metrics"]["max_abs_e"].max(axis=1))
              for case, data in cases.items() if len(data["metrics"]["iteration"])}
    for case, (x, y) in curves.items():
        style = curve_styles(curves)[case]
        axis.semilogy(x, y, **style)
    epsilons = sorted({data["attrs"]["epsilon"] for data in cases.values()})
    for k, epsilon in enumerate(epsilons):
        axis.axhline(epsilon, color="0.35", linestyle=(0, (1, 2)), linewidth=1.2,
                     label="ε" if k == 0 else None)
    axis.set_xlabel("iteration (period)")
    units = {unit for data in cases.values() for unit in data["attrs"]["output_units"]}
    axis.set_ylabel(f"max over channels of max |e_j| ({units.pop() if len(units) == 1 else 'mixed units'})")
    axis.grid(True, which="major", alpha=0.3)
    axis.legend(fontsize=8, ncol=2 if len(cases) > 6 else 1)
    axis.set_title("all cases: the worst channel's max error (dotted grey: ε)")
    _log_minor_ticks(axis)
    return _save(figure, folder / "summary_max_error.png", laid_out=True)


FIGURES = ("max_error", "tracking", "memory", "evaluation")
"""Per-case figures, in the order they are drawn."""
DRAW = {"max_error": plot_max_error, "tracking": plot_tracking, "memory": plot_memory, "evaluation": plot_evaluation}
"""How each figure is drawn: ``DRAW[kind](case, data, folder)``, a path or None when the case has none."""


def plot_case(record: str | Path, case: str, folder: str | Path, kinds: tuple[str, ...] = FIGURES) -> list[Path]:
    """Draw the figures ``kinds`` of one saved case (its ``trials.h5``) into ``folder``; returns the files."""
    data = read_case(record)
    drawn = [DRAW[kind](case, data, Path(folder)) for kind in kinds]
    return [path for path in drawn if path is not None]


def plot_cases_summary(out_dir: str | Path, case_names: list[str], folder: str | Path) -> Path:
    """The summary page of the saved cases into ``folder``."""
    out_dir = Path(out_dir)
    cases = {case: read_case(out_dir / case / "trials.h5", signals=False) for case in case_names}
    return plot_summary(cases, Path(folder))


def plot_results(out_dir: str | Path, case_names: list[str], kinds: tuple[str, ...] = FIGURES) -> dict[str, list[Path]]:
    """Draw the figures ``kinds`` of the saved cases and the summary into ``out_dir/figures`` (in this process);
    returns the files per case."""
    out_dir = Path(out_dir)
    folder = out_dir / "figures"
    folder.mkdir(parents=True, exist_ok=True)
    drawn = {case: plot_case(out_dir / case / "trials.h5", case, folder, kinds) for case in case_names}
    drawn["summary"] = [plot_cases_summary(out_dir, case_names, folder)]
    return drawn
