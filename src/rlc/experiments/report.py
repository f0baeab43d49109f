"""``report.md``: the key numbers of every case, what converged and what did not, run times, figures."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from rlc.atomic import write_text
from rlc.experiments.storage import read_case

CHOSEN = (0, 1, 9, 19, 49, 99, 299)


ERROR_RISE = 2.0
"""The last error above this many times the best one (and above the noise floor) is rising error."""
TORQUE_RISE = 1.5
"""The last max |u| above this many times the median of the first half of the history after its first iteration
is rising torque, unless the error is still at its best (a slow learner's torque grows while its feedforward
builds up). The first iteration is left out: it runs on an empty memory, so the torque always grows once the
learned feedforward comes in (the paper's arm: 16.8 → 29 N·m from iteration 0 to 1)."""
TORQUE_SPIKE = 3.0
"""The last max |u| above this many times that median is rising torque whatever the error does."""
AT_BEST = 1.05
"""A last error within this factor of the best one is still at its best."""
NOISE_FLOOR = 1e-3
"""Changes of the error below this fraction of ε do not count as rising."""


def case_config(attrs: dict) -> dict:
    """The case's config as saved with its record (empty for a record without one)."""
    text = attrs.get("case_config")
    return json.loads(text) if text else {}


def inequality(attrs: dict) -> str:
    """The paper's number of the inequality ΔE_i is bounded by: (19) for a manipulator, (27) for a normal-form
    system."""
    return "27" if case_config(attrs).get("plant", {}).get("kind") == "normal_form" else "19"


def verdict(data: dict) -> str:
    """One-phrase outcome of a case from its saved metrics and status.

    ``diverged`` / ``interrupted`` for a case that did not complete; else ``losing convergence (error rising |
    torque rising | error and torque rising)`` whenever the last error exceeds twice the best (beyond a noise
    floor of 1e-3 ε), or the last max |u| exceeds 1.5 times the median max |u| of the first half of the iterations
    after the first while the error is no longer at its best (within 5 %), or 3 times that median at any rate —
    whatever the error is against ε; else ``converging`` (last error below ε) or ``not below ε``.
    """
    attrs, m = data["attrs"], data["metrics"]
    if attrs["status"] != "completed":
        return attrs["status"]
    if len(m["iteration"]) == 0:
        return "no iteration"
    worst = m["max_abs_e"].max(axis=1)
    epsilon = attrs["epsilon"]
    best_index = int(np.argmin(worst))
    best, last = worst[best_index], worst[-1]
    error_rising = last > ERROR_RISE * best and last - best > NOISE_FLOOR * epsilon
    u = m["max_abs_u"]
    torque_rising = False
    if len(u) > 2:
        settled = float(np.median(u[1: 1 + (len(u) - 1) // 2]))  # the first half after the memory-less first
        torque_rising = u[-1] > TORQUE_SPIKE * settled or (u[-1] > TORQUE_RISE * settled and last > AT_BEST * best)
    rising = [what for what, flag in (("error", error_rising), ("torque", torque_rising)) if flag]
    if rising:
        return f"losing convergence ({' and '.join(rising)} rising)"
    return "converging" if last < epsilon else "not below ε"


def _row(case: str, data: dict) -> str:
    attrs, m = data["attrs"], data["metrics"]
    iterations = m["iteration"]
    if len(iterations) == 0:
        return f"| {case} | {attrs['mode']} | 0 | — | — | — | — | {attrs['status']} | {attrs['run_time_s']:.2f} |"
    worst = m["max_abs_e"].max(axis=1)
    chosen = [i for i in CHOSEN if i in set(iterations.tolist())]
    if int(iterations[-1]) not in chosen:
        chosen.append(int(iterations[-1]))
    index = {int(v): k for k, v in enumerate(iterations)}
    errors = ", ".join(f"{i}: {worst[index[i]]:.2e}" for i in chosen)
    below = np.flatnonzero(worst < attrs["epsilon"])
    first = str(int(iterations[below[0]])) if below.size else "never"
    u = m["max_abs_u"]
    return (f"| {case} | {attrs['mode']} | {len(iterations)} | {errors} | {first} | {u[0]:.2f} | {u[-1]:.2f} | "
            f"{verdict(data)} | {attrs['run_time_s']:.2f} |")


def write_report(out_dir: str | Path, case_names: list[str], *, title: str, description: str) -> Path:
    """Write ``out_dir/report.md`` from the saved cases (and the figures drawn next to them)."""
    out_dir = Path(out_dir)
    loaded = {case: read_case(out_dir / case / "trials.h5", signals=False) for case in case_names}
    units = {data["attrs"]["epsilon_unit"] for data in loaded.values()}
    inputs = {unit for data in loaded.values() for unit in data["attrs"]["input_units"]}
    lines = [f"# {title}", "", description, "",
             f"Max |e| is the worst channel's maximum tracking error in {' / '.join(sorted(units))} at the iterations "
             f"named; ε is the accuracy of the case's config; max |u| in {' / '.join(sorted(inputs))}.", "",
             "| case | mode | iterations | max \\|e\\| at iteration | first < ε | max \\|u\\| first | max \\|u\\| last "
             "| outcome | run time (s) |",
             "|---|---|---|---|---|---|---|---|---|"]
    lines += [_row(case, data) for case, data in loaded.items()]
    lines += ["", "## What converged and what did not", ""]
    for case, data in loaded.items():
        m = data["metrics"]
        outcome = verdict(data)
        if len(m["iteration"]) == 0:
            lines.append(f"- **{case}**: {outcome} before completing an iteration.")
            continue
        worst = m["max_abs_e"].max(axis=1)
        best = int(np.argmin(worst))
        unit = data["attrs"]["epsilon_unit"]
        text = (f"- **{case}** ({data['attrs']['mode']}): {outcome}; smallest error {worst[best]:.2e} {unit} at "
                f"iteration {int(m['iteration'][best])}, last {worst[-1]:.2e} {unit}")
        if "dE" in m:
            violated = np.flatnonzero(m["dE"] > m["dE_bound"])
            number = inequality(data["attrs"])
            text += (f", inequality ({number}) held in every iteration" if violated.size == 0 else
                     f", inequality ({number}) first violated at iteration {int(m['iteration'][violated[0]])}")
        lines.append(text + ".")
    lines += ["", "## Figures", ""]
    if (out_dir / "figures" / "summary_max_error.png").exists():
        lines += ["![all cases](figures/summary_max_error.png)", ""]
    for case, data in loaded.items():
        for suffix, caption in (("max_error", "max tracking error per channel"), ("tracking", "tracking and input"),
                                ("memory", "learned memory against true γ"),
                                ("evaluation", f"evaluation function and ({inequality(data['attrs'])})")):
            if (out_dir / "figures" / f"{case}_{suffix}.png").exists():
                lines.append(f"![{case}: {caption}](figures/{case}_{suffix}.png)")
        lines.append("")
    path = out_dir / "report.md"
    write_text(path, "\n".join(lines) + "\n")
    return path
