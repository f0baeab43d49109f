"""The results of a run on the arm: ``metrics.csv`` (one row per period), ``trace.npz`` (loop timing, the first and
last period's signals), figures and ``report.md`` — every file written atomically.
"""

from __future__ import annotations

import io
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402  (the backend must be chosen first)
import numpy as np  # noqa: E402

from rlc.atomic import atomic_path, write_text  # noqa: E402
from rlc.experiments.plots import _save as save_figure  # noqa: E402
from rlc.robots.franka.session import SessionResult, Trace  # noqa: E402

HEADER = ("period", *(f"max_abs_e{j}_rad" for j in range(1, 8)), "worst_error_rad", "rms_sigma_rad_s",
          "max_torque_Nm", "max_torque_rate_Nm_s", "loop_p50_ms", "loop_p99_ms", "loop_max_ms", "late_samples",
          "lost_samples")


def metrics_csv(result: SessionResult) -> str:
    """One row per completed period (units in the column names)."""
    lines = [",".join(HEADER)]
    for s in result.periods:
        row = [str(s.period + 1), *(repr(float(v)) for v in s.max_abs_e), repr(s.worst), repr(s.rms_sigma),
               repr(s.max_torque), repr(s.max_torque_rate), *(repr(v) for v in s.loop_ms), str(s.late), str(s.lost)]
        lines.append(",".join(row))
    return "\n".join(lines) + "\n"


def _trace_arrays(prefix: str, trace: Trace | None) -> dict[str, np.ndarray]:
    if trace is None:
        return {}
    return {f"{prefix}_time_s": trace.time, f"{prefix}_q_rad": trace.q, f"{prefix}_q_desired_rad": trace.q_desired,
            f"{prefix}_torque_Nm": trace.torque}


def write_results(out_dir: str | Path, result: SessionResult, *, title: str, epsilon: float) -> list[Path]:
    """Write metrics, trace, figures and report of ``result`` into ``out_dir``; returns the files written."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    write_text(out / "metrics.csv", metrics_csv(result))
    buffer = io.BytesIO()
    np.savez(buffer, loop_period_s=result.loop_periods, compute_s=result.compute_times,
             lost_samples=result.lost_samples,
             **_trace_arrays("first", result.first), **_trace_arrays("last", result.last))
    with atomic_path(out / "trace.npz") as temporary:
        temporary.write_bytes(buffer.getvalue())
    files = [out / "metrics.csv", out / "trace.npz"]
    if result.periods:
        files.append(plot_errors(result, out / "error_per_period.png", epsilon=epsilon))
    if result.loop_periods.size:
        files.append(plot_loop_periods(result, out / "loop_period_histogram.png"))
    if result.last is not None:
        files.append(plot_last_period(result, out / "last_period.png"))
    files.append(write_report(out / "report.md", result, title=title, figures=[f.name for f in files[2:]]))
    return files


def plot_errors(result: SessionResult, path: Path, *, epsilon: float) -> Path:
    """Max |e| per joint against the period, log scale, with ε."""
    periods = np.array([s.period + 1 for s in result.periods])
    errors = np.array([s.max_abs_e for s in result.periods])
    figure, axis = plt.subplots(figsize=(7.5, 4.2))
    for j in range(errors.shape[1]):
        axis.semilogy(periods, errors[:, j], marker="o", markersize=3, label=f"joint {j + 1}")
    axis.axhline(epsilon, color="k", linestyle="--", linewidth=1, label=f"ε = {epsilon:g} rad")
    axis.set_xlabel("period")
    axis.set_ylabel("max |q_d − q| (rad)")
    axis.set_title("Tracking error per period on the arm")
    axis.grid(True, which="both", alpha=0.3)
    axis.legend(ncol=4, fontsize=8)
    return save_figure(figure, path)


def plot_loop_periods(result: SessionResult, path: Path) -> Path:
    """Histogram of the wall-clock loop period (log count), with the 1 ms target and the 1.5 ms deadline."""
    ms = result.loop_periods[np.isfinite(result.loop_periods)] * 1e3
    figure, axis = plt.subplots(figsize=(7.5, 4.2))
    top = max(float(np.percentile(ms, 99.9)) * 1.2, 2.0) if ms.size else 2.0
    axis.hist(np.clip(ms, 0.0, top), bins=np.linspace(0.0, top, 120), color="tab:blue", log=True)
    axis.axvline(1.0, color="k", linewidth=1, label="1 ms (the robot's period)")
    axis.axvline(1.5, color="tab:red", linestyle="--", linewidth=1, label="1.5 ms (deadline)")
    if ms.size:
        p50, p99 = np.percentile(ms, [50, 99])
        axis.set_title(f"Loop period over {ms.size} samples: p50 {p50:.2f} ms, p99 {p99:.2f} ms, "
                       f"max {ms.max():.1f} ms")
    axis.set_xlabel("wall-clock time between two reads (ms; the last bin holds everything beyond)")
    axis.set_ylabel("samples")
    axis.legend(fontsize=8)
    return save_figure(figure, path)


def plot_last_period(result: SessionResult, path: Path) -> Path:
    """Tracking error and torque per joint over the last (and the first) period."""
    figure, axes = plt.subplots(2, 1, figsize=(8.5, 6.5), sharex=True)
    for trace, style, label in ((result.first, ":", "first"), (result.last, "-", "last")):
        if trace is None or (label == "first" and trace is result.last):
            continue
        for j in range(trace.q.shape[1]):
            color = f"C{j}"
            axes[0].plot(trace.time, trace.q_desired[:, j] - trace.q[:, j], style, color=color, linewidth=1,
                         label=f"joint {j + 1}" if label == "last" else None)
            if label == "last":
                axes[1].plot(trace.time, trace.torque[:, j], color=color, linewidth=1)
    axes[0].set_ylabel("q_d − q (rad)")
    axes[0].set_title("Tracking error: first period dotted, last period solid")
    axes[0].legend(ncol=4, fontsize=8)
    axes[1].set_ylabel("τ commanded (N·m)")
    axes[1].set_xlabel("time in the period (s)")
    axes[1].set_title("Torque of the last period (gravity is the robot's)")
    for axis in axes:
        axis.grid(True, alpha=0.3)
    return save_figure(figure, path)


def write_report(path: Path, result: SessionResult, *, title: str, figures: list[str]) -> Path:
    """A Markdown summary of the run."""
    lines = [f"# {title}", "", f"Status: **{result.status}** — {result.message}", ""]
    if result.fault:
        lines += [f"Fault: {result.fault}", ""]
    lines += [f"Approach: {result.approach_duration:.3f} s, ended {result.approach_error:.2e} rad from the task's "
              f"start. Real-time scheduling: {result.realtime or 'off'}.", ""]
    if result.periods:
        first, last = result.periods[0], result.periods[-1]
        ms = result.loop_periods[np.isfinite(result.loop_periods)] * 1e3
        lines += ["| | first period | last period |", "|---|---|---|",
                  f"| period | {first.period + 1} | {last.period + 1} |",
                  f"| worst joint error (rad) | {first.worst:.3e} | {last.worst:.3e} |",
                  f"| max torque (N·m) | {first.max_torque:.2f} | {last.max_torque:.2f} |",
                  f"| max torque rate (N·m/s) | {first.max_torque_rate:.0f} | {last.max_torque_rate:.0f} |", "",
                  f"Loop period over the run: p50 {np.percentile(ms, 50):.2f} ms, p99 {np.percentile(ms, 99):.2f} "
                  f"ms, max {ms.max():.2f} ms; {int(np.sum(ms > 1.5))} samples later than 1.5 ms; "
                  f"{int(result.lost_samples.sum())} samples lost on the robot's clock.", "",
                  f"Computation per sample (read to write): p50 {np.percentile(result.compute_times, 50) * 1e6:.0f} "
                  f"µs, p99 {np.percentile(result.compute_times, 99) * 1e6:.0f} µs, max "
                  f"{result.compute_times.max() * 1e6:.0f} µs.", ""]
    if result.ramp_samples:
        lines += [f"Ramp down: {result.ramp_samples} samples ({result.ramp_samples:.0f} ms), largest torque rate "
                  f"{result.ramp_max_rate:.0f} N·m/s.", ""]
    for failure in result.checkpoint_failures:
        lines += [f"- {failure}"]
    lines += [""] + [f"![{name}]({name})" for name in figures]
    write_text(path, "\n".join(lines) + "\n")
    return path
