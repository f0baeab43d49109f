"""Sampled-data gain check: the largest β_ff and β_fb a loop at ``T_s`` supports, from what the designer knows.

The paper's proofs are continuous-time; Remark 2 warns that sampled data limits the gains. With a zero-order
hold, a command change ``Δu`` held over one sample changes σ by about ``−T_s M⁻¹ Δu`` at the next sample (``B``
in place of ``M⁻¹`` for the normal form). Two loops close through that, and each must keep the eigenvalues of
``I − T_s M⁻¹ K`` inside the unit circle, that is ``T_s λ_max(M⁻¹ K) < 2``:

* **learning, over iterations** — the shifted law adds ``Γ Aᵀ σ`` to the memory of the sample whose σ it saw,
  so the command of that sample in the next iteration changes by ``A Γ Aᵀ σ``: ``K = A Γ Aᵀ``;
* **feedback, within an iteration** — the robust part is the gain
  ``K = ½ A Γ Aᵀ + (β_fb + ½ ρ_BB + l_g/δ) I`` on σ (``l_g/δ``: the slope of ``sat(σ/δ)`` inside its boundary
  layer, where a converged loop lives). A delay of ``d`` samples between the measurement and the command's effect
  (command delay, measurement delay, the lag of a velocity filter) lowers its limit: ``σ_{k+1} = σ_k − g σ_{k−d}``
  is stable for ``g < 2 sin(π / (2 (2d + 1)))`` — 2 without delay, 1 with one sample, 0.62 with two. (The learning
  condition does not change when the shifted law's lead includes the delay.)

With ``Γ = β_ff Ĝ`` (``Ĝ = I`` for the paper's law) the check evaluates both along the desired trajectory with the
designer's nominal inertia ``M̂(q_d(t))`` — the partition's nominal model plus any rotor inertia (armature) the
designer knows of, or the bound ``λ_min(B⁻¹) ≥ 1/gain_max`` for a normal-form system — and reports

* ``β_ff`` limit: the largest β_ff for which both hold at every sample (0 when the feedback alone already fails);
* ``β_fb`` limit: the largest β_fb for which the feedback condition holds at the configured β_ff.

It is a prediction along the desired trajectory, not a proof: a run that strays far from it (an arm sagging under
gravity its feedback cannot hold) sees other regressors and inertias. The tests bisect the real divergence
boundary and compare (README, "Choosing gains").

``GainAnalysis.auto_gains`` is the per-parameter version (beyond the paper): a diagonal ``Γ = c Ĝ`` with
``Ĝ_j = 1/⟨‖A_j‖²⟩`` (the mean square of column j along the task, capped at :data:`SPREAD` times the median), so
that every entry of γ learns at a comparable rate, and ``c`` putting the stiffest learning mode at half its limit
(deadbeat, ``T_s λ_max(M̂⁻¹ A Γ Aᵀ) = 1``) or the feedback at 0.8 of its limit, whichever is lower.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from rlc.partitions.base import Partition

AUTO_LEARNING_SHARE = 0.5
"""``gain_scaling = "auto"`` puts the stiffest learning mode at this share of its limit (0.5: deadbeat), times
``(delay_factor(d) / 2)²`` with ``d`` samples of known loop delay (¼ for d = 1, 0.095 for d = 2). The factor is
measured, not derived: on the Franka FR3 the plain share diverged after period 10 (MuJoCo, d = 1) and the linear
factor from period 13 (the simulated robot, d = 2); the squared one learned 18× in 20 periods (docs/franka.md)..."""
AUTO_FEEDBACK_SHARE = 0.8
"""... unless the feedback limit, at this share, is lower."""
SPREAD = 10.0
"""``gain_scaling = "auto"`` caps each Γ_j at this many times the median Γ: a column almost idle along the
desired trajectory would otherwise get a gain that a run straying from it turns into instability."""
STRIDE_SAMPLES = 200
"""At most this many samples of the trajectory are evaluated (evenly spaced)."""


def regressor_along(partition: Partition, reference: np.ndarray, *, stride: int = 1) -> np.ndarray:
    """``A(x̄_d(t_k))`` at every ``stride``-th sample of one period's reference, shape (K, n, p)."""
    nx = partition.order * partition.n_channels
    rows = reference[:-1:stride]
    out = np.zeros((rows.shape[0], partition.n_channels, partition.n_learned))
    params = partition.kernel_params()
    for k, row in enumerate(rows):
        partition.kernel_regressor(0.0, np.ascontiguousarray(row[:nx]), params, out[k])
    return out


@dataclass(frozen=True, eq=False)
class GainAnalysis:
    """The sampled-data gain check of one task (see the module docstring).

    Attributes
    ----------
    sample_period : float
        ``T_s``, s.
    learning_limit : float
        Largest β_ff of the learning condition.
    feedback_limit : float
        Largest β_ff of the feedback condition with the analysed β_fb and δ (0: the feedback alone fails).
    beta_fb_limit : float
        Largest β_fb of the feedback condition at the analysed β_ff (negative: none).
    feedback_alone : float
        ``max_t T_s λ_max(M̂⁻¹ (β_fb + ½ ρ + l_g/δ) I)`` as a share of its limit (2 without delay): above 1, the
        feedback alone fails.
    auto_gains : ndarray, shape (p,)
        Γ of ``gain_scaling = "auto"`` (see the module docstring).
    inertia_min : float
        The smallest eigenvalue of ``M̂`` along the trajectory.
    """

    sample_period: float
    learning_limit: float
    feedback_limit: float
    beta_fb_limit: float
    feedback_alone: float
    auto_gains: np.ndarray
    inertia_min: float

    def beta_ff_limit(self) -> float:
        """The predicted largest stable β_ff: both conditions."""
        return min(self.learning_limit, self.feedback_limit)


def _largest(condition: Callable[[float], bool], *, upper: float = 1e9) -> float:
    """The largest x in [0, upper] with ``condition(x)`` (monotone: true below, false above), to 0.1 %."""
    if not condition(0.0):
        return 0.0
    if condition(upper):
        return upper
    low, high = 0.0, 1.0
    while condition(high):
        low, high = high, high * 4.0
    while high - low > 1e-3 * high:
        middle = 0.5 * (low + high)
        low, high = (middle, high) if condition(middle) else (low, middle)
    return low


def delay_factor(delay: float) -> float:
    """``2 sin(π / (2 (2d + 1)))``: the largest stable loop gain ``T_s λ(M⁻¹ K)`` with ``d`` samples of delay."""
    return 2.0 * float(np.sin(np.pi / (2.0 * (2.0 * max(delay, 0.0) + 1.0))))


def analyse(partition: Partition, reference: np.ndarray, *, sample_period: float, beta_ff: float, beta_fb: float,
            boundary_layer: float | None, full_robust: bool = True, delay: float = 0.0) -> GainAnalysis | None:
    """The gain check of a partition along one period's reference (N+1, (m+1) n) for an RLC law with these gains
    (``boundary_layer`` None for ``sgn``: its slope is not finite and is left out) and ``delay`` samples between
    measurement and effect; None when the partition gives no nominal inertia."""
    nx = partition.order * partition.n_channels
    samples = reference.shape[0] - 1
    stride = max(1, samples // STRIDE_SAMPLES)
    rows = reference[:-1:stride]
    inertias = [partition.nominal_inertia(np.ascontiguousarray(row[:nx])) for row in rows]
    if any(m is None for m in inertias):
        return None
    along = regressor_along(partition, reference, stride=stride)
    params = partition.kernel_params()
    bounds = np.array([partition.kernel_bounds(0.0, np.ascontiguousarray(row[:nx]), np.ascontiguousarray(row), params)
                       for row in rows])
    power = np.mean(np.sum(along**2, axis=1), axis=0) if along.size else np.zeros(partition.n_learned)
    shape = np.ones_like(power)
    positive = power > 1e-12 * max(float(power.max(initial=0.0)), 1e-300)
    if positive.any():
        shape[positive] = 1.0 / power[positive]
        shape[~positive] = shape[positive].min()
    shape = np.minimum(shape, SPREAD * np.median(shape))
    # λ(M⁻¹ K) = λ(L⁻¹ K L⁻ᵀ) with M = L Lᵀ: symmetric, batched over the samples
    inverse = np.linalg.inv(np.linalg.cholesky(np.array(inertias)))
    congruent = inverse @ np.swapaxes(inverse, 1, 2)  # L⁻¹ L⁻ᵀ = M⁻¹ in the congruent frame
    slope = 0.0 if boundary_layer is None else bounds[:, 0] / boundary_layer
    diagonal = (0.5 * bounds[:, 1] + slope) if full_robust else np.zeros(len(rows))
    limit = 2.0 / sample_period
    feedback_limit = delay_factor(delay) / sample_period

    def peak(matrices: np.ndarray) -> float:
        return float(np.max(np.linalg.eigvalsh(matrices))) if matrices.size else 0.0

    def frame(gains: np.ndarray) -> np.ndarray:
        grams = np.einsum("kij,j,klj->kil", along, gains, along)
        return inverse @ grams @ np.swapaxes(inverse, 1, 2)

    def feedback(beta: float, gram: np.ndarray, fb: float) -> np.ndarray:
        scale = (0.5 * beta if full_robust else 0.0)
        return scale * gram + (fb + diagonal)[:, None, None] * congruent

    limits = {}
    for name, gains in (("paper", np.ones_like(shape)), ("auto", shape)):
        gram = frame(gains)
        learning_peak = peak(gram)
        learning = float("inf") if learning_peak <= 0.0 else limit / learning_peak
        fed = _largest(lambda beta: peak(feedback(beta, gram, beta_fb)) < feedback_limit, upper=4.0 * learning + 1.0)
        limits[name] = (learning, fed, gram)
    learning, fed, gram = limits["paper"]
    fb_limit = _largest(lambda fb: peak(feedback(beta_ff, gram, fb)) < feedback_limit) \
        if peak(feedback(beta_ff, gram, 0.0)) < feedback_limit else -1.0
    alone = sample_period * peak(feedback(0.0, gram, beta_fb)) / delay_factor(delay)
    auto_scale = min(AUTO_LEARNING_SHARE * (delay_factor(delay) / 2.0) ** 2 * limits["auto"][0],
                     AUTO_FEEDBACK_SHARE * limits["auto"][1])
    minimum = float(np.min(np.linalg.eigvalsh(np.array(inertias))))
    return GainAnalysis(float(sample_period), learning, fed, fb_limit, alone, auto_scale * shape, minimum)
