"""Example (b): a two-channel, second-order, non-robotic system of the class (22) in repetitive mode (Theorem 6)
— two carriages on a shared guide, coupled through a nonlinear spring, with drag whose coefficients vary over
the machine's cycle (e.g. with the temperature of a periodic process) and an aperiodic disturbance.

State ``x = [p1, p2, v1, v2]`` (m = 2, n = 2); ``ẋ2 = f + h + d + B u`` with

* ``f = [−2 sin p1 − 3 tanh(p1 − p2) − 0.5 v1, −2 sin p2 + 3 tanh(p1 − p2) − 0.5 v2]`` — unknown, only its
  Lipschitz constant (``l_f = 10``) is known;
* ``h_i = θ_i(t)ᵀ ξ_i``, ``ξ_1 = [v1 |v1|, p1³]``, ``ξ_2 = [v2 |v2|, p1 p2]`` (known), with unknown parameters
  that vary periodically with the task period T_f = 2 s: ``θ_1 = [−1.5 (1 + 0.3 sin ωt), −0.8 (1 + 0.2 cos ωt)]``,
  ``θ_2 = [−1.0 (1 + 0.4 sin ωt), 0.5]``, ``ω = 2π/T_f``;
* ``d = 0.3 [sin(√2 t), cos(√5 t)]`` — bounded and aperiodic;
* ``B = diag(2 (1 + 0.3 cos p1), 1.5 (1 + 0.2 sin p2))``: ``B⁻¹`` is diagonal with known ``η_ii`` and
  unknown constant gains; ``λ_min = 1.2``, ``λ_max = (0.6, 0.3)`` for ``z = (p1, p2)``.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from rlc.signals import Signals
from rlc.systems.system import NormalFormSystem

PERIOD = 2.0
OMEGA = 2.0 * math.pi / PERIOD


@nb.njit(cache=True)
def drift_f(x, t):
    p1, p2, v1, v2 = x[0], x[1], x[2], x[3]
    coupling = 3.0 * math.tanh(p1 - p2)
    out = np.empty(2)
    out[0] = -2.0 * math.sin(p1) - coupling - 0.5 * v1
    out[1] = -2.0 * math.sin(p2) + coupling - 0.5 * v2
    return out


@nb.njit(cache=True)
def known_xi(x, t):
    p1, p2, v1, v2 = x[0], x[1], x[2], x[3]
    out = np.empty(4)
    out[0] = v1 * abs(v1)
    out[1] = p1 ** 3
    out[2] = v2 * abs(v2)
    out[3] = p1 * p2
    return out


@nb.njit(cache=True)
def true_theta(t):
    out = np.empty(4)
    out[0] = -1.5 * (1.0 + 0.3 * math.sin(OMEGA * t))
    out[1] = -0.8 * (1.0 + 0.2 * math.cos(OMEGA * t))
    out[2] = -1.0 * (1.0 + 0.4 * math.sin(OMEGA * t))
    out[3] = 0.5
    return out


@nb.njit(cache=True)
def drift_h(x, t):
    theta = true_theta(t)
    xi = known_xi(x, t)
    out = np.empty(2)
    out[0] = theta[0] * xi[0] + theta[1] * xi[1]
    out[1] = theta[2] * xi[2] + theta[3] * xi[3]
    return out


@nb.njit(cache=True)
def disturbance(x, t, iteration):
    out = np.empty(2)
    out[0] = 0.3 * math.sin(math.sqrt(2.0) * t)
    out[1] = 0.3 * math.cos(math.sqrt(5.0) * t)
    return out


@nb.njit(cache=True)
def input_gain(x, t):
    out = np.zeros((2, 2))
    out[0, 0] = 2.0 * (1.0 + 0.3 * math.cos(x[0]))
    out[1, 1] = 1.5 * (1.0 + 0.2 * math.sin(x[1]))
    return out


@nb.njit(cache=True)
def known_eta(x, t):
    out = np.empty(2)
    out[0] = 1.0 / (1.0 + 0.3 * math.cos(x[0]))
    out[1] = 1.0 / (1.0 + 0.2 * math.sin(x[1]))
    return out


@nb.njit(cache=True)
def true_phi(t):
    out = np.empty(2)
    out[0] = 1.0 / 2.0
    out[1] = 1.0 / 1.5
    return out


system = NormalFormSystem(
    name="coupled_stage",
    order=2,
    n_channels=2,
    f=drift_f,
    h=drift_h,
    d=disturbance,
    B=input_gain,
    xi=known_xi,
    xi_sizes=(2, 2),
    eta=known_eta,
    eta_sizes=((1, 0), (0, 1)),
    lipschitz=10.0,
    d_min=(-0.3, -0.3),
    d_max=(0.3, 0.3),
    lambda_min=1.2,
    lambda_max=(0.6, 0.3),
    box_low=(-1.0, -1.0, -3.0, -3.0),
    box_high=(1.0, 1.0, 3.0, 3.0),
    phi=true_phi,
    theta=true_theta,
    description=__doc__.split("\n\n")[0],
    signals=Signals(("p1", "p2"), ("m", "m"), ("F1", "F2"), ("N", "N"), 2),
    gain_max=2.6,
)
