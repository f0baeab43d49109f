"""Numerical checks of Assumptions 1–6 (Section 5) on a box of states and a period of time, before any run.

Each check samples states in the system's box (and times in ``[0, T_f]``) and reports the worst point found:

* Assumption 1 — ``‖f(x̄_d, t) − f(x̄, t)‖ ≤ l_f ‖x̄_d − x̄‖`` on random pairs;
* Assumption 3 — ``d_min ≤ d(x̄, t, i) ≤ d_max`` over several iterations;
* Assumption 4 — ``λ(B) ≥ λ_min`` (smallest eigenvalue of the symmetric part) and ``‖∂B/∂z_l‖ ≤ λ_l,max``
  (central differences);
* the partition's structure against the truth, when φ and θ are given: ``h_i = θ_iᵀ ξ_i`` and
  ``(B⁻¹)_ij = φ_ijᵀ η_ij``;
* Assumption 5 (alignment mode) — ``B(z, 0) = B(z, T_f)``;
* Assumption 6 (repetitive mode) — f, h and B periodic in t with period ``T_f`` (a parameter of h with another
  period fails here).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rlc.errors import RLCError
from rlc.systems.system import NormalFormSystem


class AssumptionError(RLCError, ValueError):
    """A system violates an assumption its mode needs; the message names each one and its worst point."""


@dataclass(frozen=True)
class AssumptionCheck:
    """One check: its name, whether it held, and the worst point found."""

    name: str
    holds: bool
    worst: str


def _point(x: np.ndarray, t: float) -> str:
    return f"x = {np.array2string(np.asarray(x), precision=4)}, t = {t:.4g} s"


def _call(function, x: np.ndarray, t: float, *extra) -> np.ndarray:
    return np.asarray(function(np.ascontiguousarray(x, dtype=float), float(t), *extra), dtype=float)


def _split(flat: np.ndarray, sizes) -> list[np.ndarray]:
    return np.split(flat, np.cumsum(sizes)[:-1]) if len(sizes) > 1 else [flat]


def check_assumptions(system: NormalFormSystem, *, mode: str, period: float, samples: int = 400,
                      seed: int = 0) -> list[AssumptionCheck]:
    """Run every check that applies to ``mode`` (see the module docstring); returns one entry per check."""
    rng = np.random.default_rng(seed)
    low, high = np.asarray(system.box_low), np.asarray(system.box_high)
    n, m = system.n_channels, system.order
    states = rng.uniform(low, high, size=(samples, low.size))
    others = rng.uniform(low, high, size=(samples, low.size))
    times = rng.uniform(0.0, period, size=samples)
    checks = []

    ratios = [np.linalg.norm(_call(system.f, a, t) - _call(system.f, b, t)) / max(np.linalg.norm(a - b), 1e-300)
              for a, b, t in zip(states, others, times)]
    k = int(np.argmax(ratios))
    checks.append(AssumptionCheck(
        "Assumption 1 (Lipschitz bound of f)", ratios[k] <= system.lipschitz * (1 + 1e-9),
        f"‖Δf‖/‖Δx̄‖ = {ratios[k]:.4g} > l_f = {system.lipschitz:g} between {_point(states[k], times[k])} and "
        f"x̄_d = {np.array2string(others[k], precision=4)}" if ratios[k] > system.lipschitz * (1 + 1e-9)
        else f"max ‖Δf‖/‖Δx̄‖ = {ratios[k]:.4g} ≤ l_f = {system.lipschitz:g}"))

    d_min, d_max = np.asarray(system.d_min), np.asarray(system.d_max)
    excess, where = 0.0, ""
    for iteration in range(5):
        for x, t in zip(states, times):
            value = _call(system.d, x, t, iteration)
            over = float(np.max(np.maximum(value - d_max, d_min - value)))
            if over > excess:
                excess, where = over, f"d = {np.array2string(value, precision=4)} at {_point(x, t)}, iteration {iteration}"
    checks.append(AssumptionCheck("Assumption 3 (bounds of d)", excess <= 1e-12,
                                  f"outside [d_min, d_max] = [{list(d_min)}, {list(d_max)}] by {excess:.4g}: {where}"
                                  if excess > 1e-12 else "d within [d_min, d_max] on every sample"))

    eigen = [float(np.min(np.linalg.eigvalsh(0.5 * (b + b.T)))) for b in
             (_call(system.B, x, t) for x, t in zip(states, times))]
    k = int(np.argmin(eigen))
    checks.append(AssumptionCheck(
        "Assumption 4 (B ≥ λ_min)", eigen[k] >= system.lambda_min * (1 - 1e-9),
        f"smallest eigenvalue of B is {eigen[k]:.4g} < λ_min = {system.lambda_min:g} at {_point(states[k], times[k])}"
        if eigen[k] < system.lambda_min * (1 - 1e-9) else f"min λ(B) = {eigen[k]:.4g} ≥ λ_min = {system.lambda_min:g}"))

    if system.gain_max is not None:
        largest = [float(np.max(np.linalg.eigvalsh(0.5 * (b + b.T)))) for b in
                   (_call(system.B, x, t) for x, t in zip(states, times))]
        k = int(np.argmax(largest))
        holds = largest[k] <= system.gain_max * (1 + 1e-9)
        checks.append(AssumptionCheck(
            "designer's gain_max (B ≤ gain_max)", holds,
            f"largest eigenvalue of B is {largest[k]:.4g} > gain_max = {system.gain_max:g} at "
            f"{_point(states[k], times[k])}" if not holds else
            f"max λ(B) = {largest[k]:.4g} ≤ gain_max = {system.gain_max:g}"))

    worst_ratio, worst_text = 0.0, "B does not depend on z"
    step = 1e-6 * np.maximum(1.0, high - low)
    for l in range((m - 1) * n):
        for x, t in zip(states[:100], times[:100]):
            up, down = x.copy(), x.copy()
            up[l] += step[l]
            down[l] -= step[l]
            norm = np.linalg.norm((_call(system.B, up, t) - _call(system.B, down, t)) / (2 * step[l]), 2)
            bound = system.lambda_max[l]
            ratio = norm / bound if bound > 0 else (np.inf if norm > 1e-6 else 0.0)
            if ratio > worst_ratio:
                worst_ratio = ratio
                worst_text = f"‖∂B/∂z_{l + 1}‖ = {norm:.4g} against λ_{l + 1},max = {bound:g} at {_point(x, t)}"
    checks.append(AssumptionCheck("Assumption 4 (‖∂B/∂z_l‖ ≤ λ_l,max)", worst_ratio <= 1 + 1e-4, worst_text))

    if system.phi is not None and system.theta is not None:
        residual, where = 0.0, ""
        for x, t in zip(states[:100], times[:100]):
            theta = _split(np.asarray(system.theta(float(t))), system.xi_sizes)
            xi = _split(_call(system.xi, x, t), system.xi_sizes)
            h_model = np.array([theta[i] @ xi[i] for i in range(n)])
            flat = [s for row in system.eta_sizes for s in row]
            phi = _split(np.asarray(system.phi(float(t))), flat)
            eta = _split(_call(system.eta, x, t), flat)
            inverse = np.array([[phi[i * n + j] @ eta[i * n + j] if flat[i * n + j] else 0.0 for j in range(n)]
                                for i in range(n)])
            error_h = np.abs(h_model - _call(system.h, x, t)).max() / (1 + np.abs(h_model).max())
            error_b = np.abs(inverse @ _call(system.B, x, t) - np.eye(n)).max()
            if max(error_h, error_b) > residual:
                residual, where = max(error_h, error_b), _point(x, t)
        checks.append(AssumptionCheck("Assumptions 2 and 4 (h = θᵀξ, B⁻¹ = φᵀη)", residual <= 1e-9,
                                      f"largest relative residual {residual:.3g} at {where}"))

    def periodic(function, name: str, *extra) -> AssumptionCheck:
        gap, where = 0.0, ""
        for x, t in zip(states[:200], times[:200]):
            now, later = _call(function, x, t, *extra), _call(function, x, t + period, *extra)
            value = np.abs(now - later).max() / (1 + np.abs(now).max())
            if value > gap:
                gap, where = value, _point(x, t)
        return AssumptionCheck(f"Assumption 6 ({name} periodic with T_f = {period:g} s)", gap <= 1e-9,
                               f"{name}(x, t) != {name}(x, t + T_f) by {gap:.3g} (relative) at {where}")

    if mode == "align":
        gap, where = 0.0, ""
        for x in states[:200]:
            value = np.abs(_call(system.B, x, 0.0) - _call(system.B, x, period)).max()
            if value > gap:
                gap, where = value, _point(x, 0.0)
        checks.append(AssumptionCheck("Assumption 5 (B(z, 0) = B(z, T_f))", gap <= 1e-9,
                                      f"B differs by {gap:.3g} between t = 0 and T_f at {where}"))
    if mode == "repetitive":
        checks += [periodic(system.f, "f"), periodic(system.h, "h"), periodic(system.B, "B")]
    return checks


def require_assumptions(system: NormalFormSystem, *, mode: str, period: float, samples: int = 400) -> None:
    """Raise :class:`AssumptionError` naming every violated assumption and its worst point."""
    failed = [c for c in check_assumptions(system, mode=mode, period=period, samples=samples) if not c.holds]
    if failed:
        raise AssumptionError(f"{system.name} violates " + "; ".join(f"{c.name}: {c.worst}" for c in failed))
