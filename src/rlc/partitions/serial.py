"""Partition of any serial arm from Pinocchio's joint-torque regressor (eq. 7 with the paper's κ/π split).

With ``κ = q̈_d + c1 q̇_d`` (desired only) and ``π = −c1 q̇``, the inverse dynamics plus friction is
``M(q)(κ + π) + C(q, q̇) q̇ + g(q) + f_v q̇ + f_c sgn(q̇)``. Pinocchio's regressor ``Y(q, v, a)`` is linear in the
link parameters θ (10 per link). So

* ``M(q) κ = Σ_j Y₀(q, 0, e_j) θ κ_j`` (``Y₀``: gravity off): the columns ``Y₀(q, 0, e_j)`` go into A and
  the desired-only factors ``θ κ_j(t)`` into γ, as the paper does with κ;
* ``M(q) π + C q̇ + g = Y(q, q̇, π) θ``: the columns ``Y(q, q̇, π)`` with the constant γ entries θ;
* friction: columns ``diag(q̇)`` and ``diag(sgn q̇)`` with γ entries ``f_v``, ``f_c``.

θ is reduced to base parameters — for ``Y₀`` and for ``Y`` separately — by a pivoted QR of the regressors
stacked over random states (``Y θ = Y[:, base] θ_base`` exactly, with ``θ_base = θ[base] + β θ[rest]``), which
shrinks A. ``l_g`` is the norm of user-given bounds on the unmodelled torques per joint; ``ρ_BB = Σ_l λ_l |q̇_l|``
with ``λ_l`` from ``max ‖∂M/∂q_l‖`` sampled over the joint range times a safety factor.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import pinocchio as pin
import scipy.linalg

from rlc.errors import InvalidParameterError
from rlc.jit import nb
from rlc.partitions.base import Partition
from rlc.surface import SlidingSurface
from rlc.validation import finite_array, positive_scalar


DYNAMIC_PARAMETERS = ("m", "mc_x", "mc_y", "mc_z", "I_xx", "I_xy", "I_yy", "I_xz", "I_yz", "I_zz")
"""Pinocchio's ten dynamic parameters of a link, in its order."""


@dataclass(frozen=True)
class BaseParameters:
    """Column selection and recombination of a regressor: ``Y θ = Y[:, columns] (θ[columns] + β θ[rest])``."""

    columns: np.ndarray
    rest: np.ndarray
    beta: np.ndarray

    def reduce(self, theta: np.ndarray) -> np.ndarray:
        """Base parameters of the full parameter vector ``theta``."""
        return theta[self.columns] + self.beta @ theta[self.rest]


def base_parameters(stacked: np.ndarray, *, tolerance: float = 1e-9) -> BaseParameters:
    """Independent columns of a stacked regressor (samples × parameters) by pivoted QR."""
    _, r, pivots = scipy.linalg.qr(stacked, mode="economic", pivoting=True)
    diagonal = np.abs(np.diag(r))
    rank = int(np.sum(diagonal > tolerance * diagonal[0]))
    beta = scipy.linalg.solve_triangular(r[:rank, :rank], r[:rank, rank:])
    return BaseParameters(pivots[:rank], pivots[rank:], beta)


def joint_range(model: pin.Model) -> tuple[np.ndarray, np.ndarray]:
    """Joint limits clipped to ±π; a joint without a usable limit (infinite, or lower ≥ upper) gets ±π."""
    low = np.maximum(np.where(np.isfinite(model.lowerPositionLimit), model.lowerPositionLimit, -np.pi), -np.pi)
    high = np.minimum(np.where(np.isfinite(model.upperPositionLimit), model.upperPositionLimit, np.pi), np.pi)
    degenerate = low >= high
    return np.where(degenerate, -np.pi, low), np.where(degenerate, np.pi, high)


def mass_derivative_bounds(model: pin.Model, *, samples: int = 300, seed: int = 0) -> np.ndarray:
    """``max ‖∂M/∂q_l‖`` over random configurations in the joint range (central differences of CRBA), (nv,)."""
    data = model.createData()
    rng = np.random.default_rng(seed)
    low, high = joint_range(model)
    step = 1e-6
    worst = np.zeros(model.nv)
    for _ in range(samples):
        q = rng.uniform(low, high)
        for l in range(model.nv):
            up, down = q.copy(), q.copy()
            up[l] += step
            down[l] -= step
            mu = pin.crba(model, data, up)
            mu = np.triu(mu) + np.triu(mu, 1).T
            md = pin.crba(model, data, down)
            md = np.triu(md) + np.triu(md, 1).T
            worst[l] = max(worst[l], np.linalg.norm((mu - md) / (2 * step), 2))
    return worst


class SerialPartitionParams(NamedTuple):
    """Kernel parameters of the serial-arm bounds: ``l_g`` (N·m) and ``λ_l`` per joint (n,)."""

    l_g: float
    lambda_max: np.ndarray


@nb.njit(cache=True)
def serial_bounds(t, x, reference, params):  # pragma: no cover - compiled
    """``(l_g, ρ_BB)`` with ``ρ_BB = Σ λ_l |q̇_l|``."""
    n = params.lambda_max.shape[0]
    rho = 0.0
    for l in range(n):
        rho += params.lambda_max[l] * abs(x[n + l])
    return params.l_g, rho


class SerialArmPartition(Partition):
    """The designer's partition of a serial arm, built from its Pinocchio model.

    Parameters
    ----------
    model : pinocchio.Model
        The nominal model (its structure is what A encodes; its parameters only matter for the true γ).
    surface : SlidingSurface
        σ with ``c1``.
    disturbance_bounds : array_like
        Per joint, bounds on the torques the partition does not model (N·m); ``l_g`` is their norm.
    lambda_max : array_like, optional
        ``λ_l ≥ max ‖∂M/∂q_l‖``; estimated from ``model`` times ``safety`` if omitted.
    safety : float
        Factor on the estimated ``λ_l`` (default 1.2).
    friction : bool
        Whether A carries viscous and Coulomb columns.
    samples, seed
        Random states used for the base parameters and the λ estimate.
    armature : array_like, optional
        Rotor inertia per joint the designer knows of (kg·m²); A does not model it, the sampled-data gain check
        adds it to the nominal inertia. Zero by default.
    gravity : bool
        Whether A carries the gravity torque ``g(q)`` (True). False for a robot that compensates gravity itself
        (a Franka arm in torque control): the regressor is then built with gravity switched off.
    """

    kernel_bounds = staticmethod(serial_bounds)
    compiled = False

    def __init__(self, model: pin.Model, *, surface: SlidingSurface, disturbance_bounds, lambda_max=None,
                 safety: float = 1.2, friction: bool = True, samples: int = 200, seed: int = 0,
                 armature=0.0, gravity: bool = True) -> None:
        if surface.order != 2:
            raise InvalidParameterError(f"a serial arm is second order; the surface has order {surface.order}")
        self.model = model
        self.surface = surface
        self.gravity = bool(gravity)
        self.name = f"serial_{model.name}" + ("" if self.gravity else "_nogravity")
        self.n_channels = n = model.nv
        self.friction = friction
        self._data = model.createData()
        self._zero = pin.Model(model)
        self._zero.gravity = pin.Motion.Zero()
        self._zero_data = self._zero.createData()
        self._dynamics = model if self.gravity else self._zero  # the model of the Y(q, q̇, π) columns
        self._dynamics_data = self._dynamics.createData()
        bounds = np.broadcast_to(finite_array("disturbance_bounds", disturbance_bounds), (n,))
        if np.any(bounds < 0):
            raise InvalidParameterError(f"disturbance_bounds must be >= 0, got {bounds}")
        self.disturbance_bounds = bounds.copy()
        armature = np.broadcast_to(finite_array("armature", armature), (n,))
        if np.any(armature < 0):
            raise InvalidParameterError(f"armature must be >= 0, got {armature}")
        self.armature = armature.copy()
        if lambda_max is None:
            safety = positive_scalar("safety", safety)
            self.lambda_max = safety * mass_derivative_bounds(model, seed=seed)
        else:
            self.lambda_max = np.broadcast_to(finite_array("lambda_max", lambda_max), (n,)).copy()
        rng = np.random.default_rng(seed)
        low, high = joint_range(model)
        inertial, full = [], []
        for _ in range(samples):
            q = rng.uniform(low, high)
            inertial.append(pin.computeJointTorqueRegressor(self._zero, self._zero_data, q, np.zeros(n),
                                                            rng.normal(size=n)).copy())
            full.append(pin.computeJointTorqueRegressor(self._dynamics, self._dynamics_data, q, rng.normal(size=n),
                                                        rng.normal(size=n)).copy())
        self.inertial_base = base_parameters(np.vstack(inertial))
        self.full_base = base_parameters(np.vstack(full))
        r_m, r = self.inertial_base.columns.size, self.full_base.columns.size
        self._slices = [slice(j * r_m, (j + 1) * r_m) for j in range(n)]
        self._stack = np.empty((n, n, 10 * n))   # the per-joint regressors of the M(q) columns
        self._taken = np.empty((n, n, r_m))      # their base columns, (joint j, row i, column)
        self._full = slice(n * r_m, n * r_m + r)
        self.n_learned = n * r_m + r + (2 * n if friction else 0)
        self._unit = np.eye(n)
        self._zero_velocity = np.zeros(n)
        self._rows = np.arange(n)
        self._viscous_columns = self._full.stop + np.arange(n)
        self._coulomb_columns = self._full.stop + n + np.arange(n)

    def nominal_inertia(self, x: np.ndarray) -> np.ndarray | None:
        """``M(q)`` of the nominal model plus the armature the designer knows of, kg·m²."""
        mass = pin.crba(self.model, self._data, np.ascontiguousarray(x[: self.n_channels]))
        return np.triu(mass) + np.triu(mass, 1).T + np.diag(self.armature)

    def kernel_params(self) -> SerialPartitionParams:
        return SerialPartitionParams(self.l_g, np.ascontiguousarray(self.lambda_max, dtype=float))

    @property
    def l_g(self) -> float:
        return float(np.linalg.norm(self.disturbance_bounds))

    def kernel_regressor(self, t: float, x: np.ndarray, params: np.ndarray, a: np.ndarray) -> None:
        """Write ``A(x̄)`` (n, p) into ``a`` (Python: calls Pinocchio n + 1 times)."""
        n = self.n_channels
        q, qdot = x[:n], x[n:2 * n]
        model, data, zero, unit, stack = self._zero, self._zero_data, self._zero_velocity, self._unit, self._stack
        for j in range(n):   # Y₀(q, 0, e_j): one (n, 10 n) regressor per joint, stacked (j, i, column)
            stack[j] = pin.computeJointTorqueRegressor(model, data, q, zero, unit[j])
        taken = self._taken
        np.take(stack, self.inertial_base.columns, axis=2, out=taken)      # base columns of all blocks at once
        for j, block in enumerate(self._slices):
            a[:, block] = taken[j]
        c1 = self.surface.coefficients[0]
        y = pin.computeJointTorqueRegressor(self._dynamics, self._dynamics_data, q, qdot, -c1 * qdot)
        np.take(y, self.full_base.columns, axis=1, out=a[:, self._full])
        if self.friction:
            a[:, self._full.stop:] = 0.0
            a[self._rows, self._viscous_columns] = qdot
            a[self._rows, self._coulomb_columns] = np.sign(qdot)

    def parameter_names(self) -> tuple[str, ...]:
        """A name for each entry of γ, in order: ``κ3·mc_z4`` (joint 3's desired acceleration term times the base
        parameter led by link 4's m·c_z), then the constant base parameters, then viscous and Coulomb friction."""
        def base(column: int) -> str:
            return f"{DYNAMIC_PARAMETERS[column % 10]}{column // 10 + 1}"

        inertial = [f"κ{j + 1}·{base(c)}" for j in range(self.n_channels) for c in self.inertial_base.columns]
        full = [base(c) for c in self.full_base.columns]
        friction = [f"f_v{j + 1}" for j in range(self.n_channels)] + [f"f_c{j + 1}" for j in range(self.n_channels)]
        return tuple(inertial + full + (friction if self.friction else []))

    def true_gamma(self, model: pin.Model, kappa: np.ndarray, *, viscous=0.0, coulomb=0.0) -> np.ndarray:
        """γ(t) of an arm with the dynamic parameters of ``model`` and the given friction, from κ (T, n)."""
        theta = np.concatenate([model.inertias[j].toDynamicParameters() for j in range(1, model.njoints)])
        inertial, full = self.inertial_base.reduce(theta), self.full_base.reduce(theta)
        n = self.n_channels
        rows = []
        for k in np.atleast_2d(kappa):
            parts = [inertial * k[j] for j in range(n)] + [full]
            if self.friction:
                parts += [np.broadcast_to(viscous, (n,)), np.broadcast_to(coulomb, (n,))]
            rows.append(np.concatenate(parts))
        return np.array(rows)
