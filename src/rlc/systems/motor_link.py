"""Example (a): a single link driven by a DC motor whose armature dynamics are not negligible and whose torque
constant varies with position — a third-order, single-input system of the class (22) (Theorems 4, 5).

Physics (truth): ``J q̈ + b q̇ + mgl sin q = K_t(q) i``, ``L di/dt + R i + K_b q̇ = u`` (u in V), with
``K_t(q) = K0 (1 + ε cos q)``. With the state ``x = [q, q̇, q̈]`` (m = 3, n = 1), eliminating i gives
``ẋ3 = f + h + d + B u`` with ``B(q) = K_t(q) / (J L)`` and, writing ``g(q) = K_t'/K_t = −ε sin q/(1 + ε cos q)``,

* ``h = θᵀ ξ``, ``ξ = [g q̇ q̈, g q̇², q̈, q̇, q̇ cos q]`` (known functions; ε is known),
  ``θ = [1, b/J, −(R/L + b/J), −(R b + K0 K_b)/(L J), −ε K0 K_b/(L J)]`` (unknown);
* ``f = (mgl/J) (g q̇ sin q − (R/L) sin q − q̇ cos q)`` — gravity's share, unknown, Lipschitz on the box;
* ``d = 0.3 sin(2π 0.7 t + 1.3 i)`` — a bounded disturbance that changes from trial i to trial;
* ``B⁻¹ = φ η`` with ``η = 1/(1 + ε cos q)`` (known) and ``φ = J L/K0`` (unknown).

Designer's bounds: ``l_f = 16`` (checked on the box), ``|d| ≤ 0.3``, ``λ_min = K0 (1 − ε)/(J L) = 2.8``,
``‖∂B/∂q‖ ≤ K0 ε/(J L) = 1.2``, ``∂B/∂q̇ = 0``. Units: rad, s, V.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from rlc.signals import Signals
from rlc.systems.system import NormalFormSystem

J, FRICTION, MGL, K0, EPSILON, RESISTANCE, INDUCTANCE, K_B = 0.5, 0.2, 2.0, 1.0, 0.3, 1.0, 0.5, 0.5


@nb.njit(cache=True)
def _gain_shape(q):
    return -EPSILON * math.sin(q) / (1.0 + EPSILON * math.cos(q))


@nb.njit(cache=True)
def drift_f(x, t):
    q, w = x[0], x[1]
    out = np.empty(1)
    out[0] = MGL / J * (_gain_shape(q) * w * math.sin(q) - RESISTANCE / INDUCTANCE * math.sin(q) - w * math.cos(q))
    return out


@nb.njit(cache=True)
def known_xi(x, t):
    q, w, a = x[0], x[1], x[2]
    g = _gain_shape(q)
    out = np.empty(5)
    out[0] = g * w * a
    out[1] = g * w * w
    out[2] = a
    out[3] = w
    out[4] = w * math.cos(q)
    return out


@nb.njit(cache=True)
def true_theta(t):
    out = np.empty(5)
    out[0] = 1.0
    out[1] = FRICTION / J
    out[2] = -(RESISTANCE / INDUCTANCE + FRICTION / J)
    out[3] = -(RESISTANCE * FRICTION + K0 * K_B) / (INDUCTANCE * J)
    out[4] = -EPSILON * K0 * K_B / (INDUCTANCE * J)
    return out


@nb.njit(cache=True)
def drift_h(x, t):
    out = np.empty(1)
    out[0] = np.dot(true_theta(t), known_xi(x, t))
    return out


@nb.njit(cache=True)
def disturbance(x, t, iteration):
    out = np.empty(1)
    out[0] = 0.3 * math.sin(2.0 * math.pi * 0.7 * t + 1.3 * iteration)
    return out


@nb.njit(cache=True)
def input_gain(x, t):
    out = np.empty((1, 1))
    out[0, 0] = K0 * (1.0 + EPSILON * math.cos(x[0])) / (J * INDUCTANCE)
    return out


@nb.njit(cache=True)
def known_eta(x, t):
    out = np.empty(1)
    out[0] = 1.0 / (1.0 + EPSILON * math.cos(x[0]))
    return out


@nb.njit(cache=True)
def true_phi(t):
    out = np.empty(1)
    out[0] = J * INDUCTANCE / K0
    return out


system = NormalFormSystem(
    name="motor_link",
    order=3,
    n_channels=1,
    f=drift_f,
    h=drift_h,
    d=disturbance,
    B=input_gain,
    xi=known_xi,
    xi_sizes=(5,),
    eta=known_eta,
    eta_sizes=((1,),),
    lipschitz=16.0,
    d_min=(-0.3,),
    d_max=(0.3,),
    lambda_min=K0 * (1.0 - EPSILON) / (J * INDUCTANCE),
    lambda_max=(K0 * EPSILON / (J * INDUCTANCE), 0.0),
    box_low=(-1.0, -2.0, -10.0),
    box_high=(1.0, 2.0, 10.0),
    phi=true_phi,
    theta=true_theta,
    description=__doc__.split("\n\n")[0],
    signals=Signals(("q",), ("rad",), ("u",), ("V",), 3),
    gain_max=K0 * (1.0 + EPSILON) / (J * INDUCTANCE),
)
