"""The sampled-data gain check of every case of a config: what ``rlc config check`` and ``rlc run`` print.

For each RLC case the check (:mod:`rlc.control.gains`) predicts the largest stable β_ff and β_fb from the
designer's knowledge along the desired trajectory; a case whose ``controller.beta_ff`` exceeds the prediction, or
whose feedback alone is beyond what its sampling period supports, gets a warning naming the key.
"""

from __future__ import annotations

import dataclasses
import hashlib
from dataclasses import dataclass

import numpy as np

from rlc.control.gains import GainAnalysis
from rlc.control.rlc import RLCGains
from rlc.experiments.build import CaseSetup
from rlc.partitions.base import Partition
from rlc.trajectory import reference_samples


@dataclass(frozen=True)
class GainCheck:
    """The gain check of one case: a line to print and the warnings (each naming its key)."""

    line: str
    warnings: tuple[str, ...]


def check_case(name: str, setup: CaseSetup) -> GainCheck:
    """The gain check of case ``name``."""
    ts = setup.options.sample_period
    return check_law(name, f"cases.{name}.controller", setup.controller, setup.partition, _reference(setup),
                     sample_period=ts, delay=loop_delay(setup))


def _reference(setup: CaseSetup) -> np.ndarray:
    """One period's reference of a case, (N + 1, (m + 1) n)."""
    ts = setup.options.sample_period
    return reference_samples(setup.trajectory, np.arange(setup.n_samples + 1) * ts, setup.plant.order)


def check_law(name: str, key: str, law: object, partition: Partition, reference: np.ndarray, *,
              sample_period: float, delay: float) -> GainCheck:
    """The gain check of a law on a task: ``reference`` (N + 1, (m + 1) n) sampled every ``sample_period`` s,
    ``delay`` samples of loop delay; warnings name the config ``key`` of the controller."""
    ts = sample_period
    if not isinstance(law, RLCGains) or law.is_pd:
        return GainCheck(f"{name}: no sampled-data gain check for this law", ())
    analysis = _analysis(law, partition, reference, ts, delay)
    if analysis is None:
        return GainCheck(f"{name}: no sampled-data gain check (the partition knows no nominal inertia)", ())
    limit = beta_ff_limit(law, analysis)
    warnings = []
    delayed = f" with {delay:.2g} samples of delay" if delay else ""
    if analysis.feedback_alone >= 1.0:
        warnings.append(
            f"{key}.beta_fb: the feedback alone (β_fb + ½ρ_BB + l_g/δ on the lightest inertia) is "
            f"{analysis.feedback_alone:.2f} times the sampled-data limit at T_s = {ts * 1e3:g} ms{delayed}: lower "
            f"beta_fb, widen boundary_layer or sample faster")
    if law.gain_scaling == "auto":
        line = (f"{name}: gain_scaling = 'auto': the stiffest learning mode deadbeat "
                f"(Γ from {analysis.auto_gains.min():.3g} to {analysis.auto_gains.max():.3g})")
    else:
        line = (f"{name}: predicted largest stable beta_ff ≈ {limit:.3g} (learning {analysis.learning_limit:.3g}, "
                f"feedback {analysis.feedback_limit:.3g}), beta_fb ≈ {max(analysis.beta_fb_limit, 0.0):.3g} at "
                f"T_s = {ts * 1e3:g} ms{delayed}; configured beta_ff = {law.beta_ff:g}, beta_fb = {law.beta_fb:g}")
        if law.beta_ff > limit:
            warnings.append(f"{key}.beta_ff = {law.beta_ff:g} exceeds the predicted sampled-data limit {limit:.3g} at "
                            f"T_s = {ts * 1e3:g} ms: expect divergence (README, \"Choosing gains\")")
        if analysis.beta_fb_limit >= 0 and law.beta_fb > analysis.beta_fb_limit:
            warnings.append(f"{key}.beta_fb = {law.beta_fb:g} exceeds the predicted sampled-data limit "
                            f"{analysis.beta_fb_limit:.3g} at T_s = {ts * 1e3:g} ms")
    return GainCheck(line, tuple(warnings))


def beta_ff_limit(law: RLCGains, analysis: GainAnalysis) -> float:
    """The predicted largest stable β_ff of a law (its feedback limit when it does not learn)."""
    return analysis.feedback_limit if law.learning_law == "none" else analysis.beta_ff_limit()


def predicted_beta_ff_limit(setup: CaseSetup) -> float | None:
    """The predicted largest stable ``controller.beta_ff`` of an RLC case with ``Γ = β_ff I``, along its desired
    trajectory at its sampling period and loop delay (None for another law, a PD-only law, a partition without a
    nominal inertia, or ``gain_scaling = "auto"``, where β_ff does not set Γ)."""
    law = setup.controller
    if not isinstance(law, RLCGains) or law.is_pd or law.gain_scaling == "auto":
        return None
    analysis = law.gain_analysis(setup.partition, _reference(setup), sample_period=setup.options.sample_period,
                                 delay=loop_delay(setup))
    return None if analysis is None else beta_ff_limit(law, analysis)


_ANALYSES: dict[tuple, object] = {}
"""Analyses already made, by what they depend on (cases of one config often share them)."""


def _analysis(law: RLCGains, partition, reference: np.ndarray, ts: float, delay: float):
    """``law.gain_analysis`` of this task, once per (the gains it reads, partition, reference, T_s, delay) for
    partitions that are dataclasses (whose ``repr`` is their value)."""
    if not dataclasses.is_dataclass(partition):
        return law.gain_analysis(partition, reference, sample_period=ts, delay=delay)
    gains = (law.is_pd, law.beta_ff, law.beta_fb, law.switching == "sgn" or law.boundary_layer, law.robust_part)
    key = (gains, repr(partition), hashlib.sha256(np.ascontiguousarray(reference).tobytes()).hexdigest(), ts,
           delay)
    if key not in _ANALYSES:
        _ANALYSES[key] = law.gain_analysis(partition, reference, sample_period=ts, delay=delay)
    return _ANALYSES[key]


def loop_delay(setup: CaseSetup) -> float:
    """Samples between a measurement and the effect of the command computed from it, beyond the hold: the
    actuator's and the sensor's delays and, for a velocity estimated through a first-order low-pass of cut-off
    ``f_c``, its lag ``1/(2π f_c T_s)``."""
    sensor = setup.sensor
    delay = float(getattr(setup.actuator, "delay_samples", 0)) + float(getattr(sensor, "delay_samples", 0))
    if getattr(sensor, "velocity", "measured") == "difference":
        delay += 1.0 / (2.0 * np.pi * sensor.velocity_cutoff_hz * setup.options.sample_period)
    return delay
