"""Up-front estimates of a case's size: samples per period and the memory its run keeps, refused when absurd.

A case is refused before anything is built when ``T_f / T_s`` exceeds :data:`MAX_SAMPLES_PER_PERIOD`, and before
it runs when the memory its run holds — the kept iterations' signals and memories, the per-period logs, the
learning memory and its copies, γ(t) — exceeds the machine's physical memory; both with the estimate.
"""

from __future__ import annotations

import math
import os

from rlc.experiments.schema import CaseConfig, ConfigError
from rlc.sim.keep import KeepEvery, KeepLogSpaced, KeepPolicy

MAX_SAMPLES_PER_PERIOD = 10_000_000
BYTES = 8


def samples_per_period(case: CaseConfig) -> float:
    """``T_f / T_s`` of a case, from its config alone."""
    return case.trajectory.duration_s / case.run.sample_period_s


def check_samples(prefix: str, case: CaseConfig) -> None:
    """Refuse a case with more than :data:`MAX_SAMPLES_PER_PERIOD` samples per period (key ``run.sample_period_s``)."""
    count = samples_per_period(case)
    if count > MAX_SAMPLES_PER_PERIOD:
        raise ConfigError(f"{prefix}.run.sample_period_s",
                          f"T_f / T_s = {case.trajectory.duration_s:g} s / {case.run.sample_period_s:g} s = "
                          f"{count:.3g} samples per period, more than the {MAX_SAMPLES_PER_PERIOD:.0e} rlc accepts "
                          f"(one period's logs alone would take {_size(count * 16 * BYTES)}); sample less often or "
                          "shorten trajectory.duration_s")


def keep_policy(case: CaseConfig) -> KeepPolicy:
    """The case's keep policy: every ``run.keep_every``-th iteration if set, else first, last and
    ``run.keep_log_spaced`` log-spaced ones."""
    run = case.run
    return KeepEvery(run.keep_every) if run.keep_every is not None else KeepLogSpaced(run.keep_log_spaced)


def kept_count(policy: KeepPolicy, iterations: int) -> int:
    """How many of ``iterations`` the policy keeps (an upper bound)."""
    if isinstance(policy, KeepEvery):
        return 0 if policy.every == 0 else min(iterations, iterations // policy.every + 2)
    if isinstance(policy, KeepLogSpaced):
        return min(iterations, policy.count + 2)
    return iterations


def run_bytes(*, n_samples: int, state_dim: int, n_channels: int, memory_size: int, n_learned: int,
              kept: int, iterations: int) -> int:
    """Bytes a run holds: per kept iteration x, σ, u and the memory; the logs, the memory with its copies,
    the reference, γ(t) and the per-iteration metrics; doubled for the record assembled in memory."""
    per_trial = (n_samples + 1) * (state_dim + n_channels) + n_samples * n_channels + memory_size
    fixed = 6 * memory_size + (n_samples + 1) * (2 * state_dim + 3 * n_channels) + n_samples * n_learned
    metrics = iterations * (n_channels + 10)
    return 2 * BYTES * (kept * per_trial + fixed + metrics)


def machine_memory() -> int | None:
    """The machine's physical memory in bytes, or None if unknown."""
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):
        return None


def check_memory(prefix: str, *, estimate: int, kept: int, iterations: int) -> None:
    """Refuse a run whose memory estimate exceeds the machine's memory (key ``run``)."""
    available = machine_memory()
    if available is not None and estimate > available:
        raise ConfigError(f"{prefix}.run", f"this case would hold about {_size(estimate)} in memory ({kept} kept "
                                           f"iteration(s) of {iterations}, their signals and memories), more than "
                                           f"this machine's {_size(available)}; keep fewer iterations "
                                           "(run.keep_every, run.keep_log_spaced) or sample less often")


def _size(count: float) -> str:
    if not math.isfinite(count):
        return "an unbounded amount"
    for unit in ("B", "kB", "MB", "GB", "TB", "PB"):
        if count < 1000:
            return f"{count:.3g} {unit}"
        count /= 1000
    return f"{count:.3g} EB"
