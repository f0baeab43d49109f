"""Sampled-data gain check: the largest β_ff and β_fb a loop at ``T_s`` supports, from what the designer knows.

The paper's proofs are continuous-time; Remark 2 warns that sampled data limits the gains. With a zero-order
hold, a command change ``Δu`` held over one sample changes σ by about ``−T_s M⁻¹ Δu`` at the next sample (``B``
in place of ``M⁻¹`` for the normal form). Two loops close through that:

* **learning, over iterations**: the shifted law adds ``β_ff A Aᵀ σ`` to the command of the sample whose σ it
  saw, so σ of the next iteration is about ``(I − T_s β_ff M⁻¹ A Aᵀ) σ``; it converges where
  ``T_s β_ff λ_max(M⁻¹ A Aᵀ) < 2``;
* **feedback, within an iteration**: the robust part is the gain ``K = ½ β_ff A Aᵀ + (β_fb + ½ ρ_BB + l_g/δ) I``
  on σ (``l_g/δ``: the slope of ``sat(σ/δ)``); the hold keeps it stable where ``T_s λ_max(M⁻¹ K) < 2``.

The designer knows a lower bound ``m`` of the inertia's eigenvalues (``λ_min(M) ≥ m``, or ``λ_min(B⁻¹) = 1/λ_max(B)``),
the regressor along the desired trajectory and ``T_s``; with ``λ_max(M⁻¹ A Aᵀ) ≤ λ_max(A Aᵀ)/m`` the check
predicts ``β_ff < 2 m / (T_s Λ)`` and ``β_fb < 2 m / T_s − ½ β_ff Λ − ½ ρ_max − l_g/δ`` with
``Λ = max_t λ_max(A(x̄_d(t)) A(x̄_d(t))ᵀ)``. It is a prediction from bounds along the desired trajectory, not a
proof: the tests bisect the real divergence boundary and compare.

``GainAnalysis.auto_gains`` is the per-parameter version (beyond the paper): a diagonal ``Γ`` with
``Γ_j ∝ 1/⟨‖A_j‖²⟩`` (the mean square of column j along the task), so that every entry of γ learns at a
comparable rate, scaled so that ``T_s λ_max(A Γ Aᵀ)/m`` stays at a quarter of the learning limit.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rlc.partitions.base import Partition

AUTO_MARGIN = 0.25
"""The share of the learning limit ``T_s λ_max(M⁻¹ A Γ Aᵀ) < 2`` that :func:`auto_gains` uses."""


def regressor_along(partition: Partition, reference: np.ndarray) -> np.ndarray:
    """``A(x̄_d(t_k))`` at every sample of one period's reference, shape (N, n, p)."""
    nx = partition.order * partition.n_channels
    samples = reference.shape[0] - 1
    out = np.zeros((samples, partition.n_channels, partition.n_learned))
    params = partition.kernel_params()
    for k in range(samples):
        partition.kernel_regressor(0.0, np.ascontiguousarray(reference[k, :nx]), params, out[k])
    return out


@dataclass(frozen=True, eq=False)
class GainAnalysis:
    """What the gain check found for one case.

    Attributes
    ----------
    inertia_min : float
        ``m``, the designer's lower bound of ``λ_min(M)`` (or of ``λ_min(B⁻¹)``).
    regressor_peak : float
        ``Λ = max_t λ_max(A Aᵀ)`` along the desired trajectory.
    column_power : ndarray, shape (p,)
        ``⟨‖A_j‖²⟩``, the mean square of each column of A along the trajectory.
    rho_peak : float
        ``max_t ρ_BB`` along the trajectory.
    l_g : float
        ``l_g`` on the trajectory.
    sample_period : float
        ``T_s``, s.
    auto_gains : ndarray, shape (p,)
        The per-parameter Γ of ``gain_scaling = "auto"``: ``Γ_j = c / ⟨‖A_j‖²⟩`` (columns that vanish along the
        task get the smallest such gain), with ``c`` such that ``T_s max_t λ_max(A Γ Aᵀ) / m = 2 AUTO_MARGIN``.
    """

    inertia_min: float
    regressor_peak: float
    column_power: np.ndarray
    rho_peak: float
    l_g: float
    sample_period: float
    auto_gains: np.ndarray

    def beta_ff_limit(self) -> float:
        """The predicted largest stable β_ff (learning loop): ``2 m / (T_s Λ)``."""
        if self.regressor_peak <= 0.0:
            return float("inf")
        return 2.0 * self.inertia_min / (self.sample_period * self.regressor_peak)

    def beta_fb_limit(self, *, beta_ff: float, boundary_layer: float | None) -> float:
        """The predicted largest stable β_fb (feedback loop) with this β_ff and switching boundary layer δ
        (None for ``sgn``, which has no finite slope)."""
        slope = 0.0 if boundary_layer is None else self.l_g / boundary_layer
        return (2.0 * self.inertia_min / self.sample_period - 0.5 * beta_ff * self.regressor_peak
                - 0.5 * self.rho_peak - slope)


def analyse(partition: Partition, reference: np.ndarray, *, sample_period: float,
            inertia_min: float | None = None) -> GainAnalysis | None:
    """The gain analysis of a partition along one period's reference (N+1, (m+1) n); None when the designer's
    inertia bound is unknown."""
    inertia = partition.inertia_lower_bound() if inertia_min is None else inertia_min
    if inertia is None:
        return None
    along = regressor_along(partition, reference)
    peak = _peak(along, np.ones(partition.n_learned))
    power = np.mean(np.sum(along**2, axis=1), axis=0) if along.size else np.zeros(partition.n_learned)
    params = partition.kernel_params()
    nx = partition.order * partition.n_channels
    bounds = [partition.kernel_bounds(0.0, np.ascontiguousarray(row[:nx]), np.ascontiguousarray(row), params)
              for row in reference[:-1]]
    rho = max((b[1] for b in bounds), default=0.0)
    l_g = max((b[0] for b in bounds), default=0.0)
    shape = np.ones_like(power)
    positive = power > 1e-12 * max(float(power.max(initial=0.0)), 1e-300)
    if positive.any():
        shape[positive] = 1.0 / power[positive]
        shape[~positive] = shape[positive].min()
    weighted_peak = _peak(along, shape)
    scale = 2.0 * AUTO_MARGIN * inertia / (sample_period * weighted_peak) if weighted_peak > 0.0 else 1.0
    return GainAnalysis(float(inertia), peak, power, float(rho), float(l_g), float(sample_period), scale * shape)


def _peak(along: np.ndarray, gains: np.ndarray) -> float:
    """``max_k λ_max(A_k Γ A_kᵀ)`` over the samples of ``along`` (N, n, p)."""
    if along.size == 0:
        return 0.0
    return float(np.max(np.linalg.eigvalsh(np.einsum("kij,j,klj->kil", along, gains, along))))
