"""A minimal hand-written Numba loop of the paper's case: the baseline the generic compiled loop is measured against.

The same sampled-data semantics as :mod:`rlc.sim.loop` for the two-link arm, the paper's friction, the RLC law
with the shifted learning law (lead 1), ``sat`` switching and exact measurement: ZOH input, RK4 with sub-steps,
the same logs. No interfaces: everything written out in one function with scalars and fixed shapes.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np


@nb.njit(cache=True, error_model="numpy")
def _dynamics(x, u1, u2, b, fc, spread, theta_s, delta_s, fv, dx):
    q1, q2, w1, w2 = x[0], x[1], x[2], x[3]
    c2 = math.cos(q2)
    m11 = b[0] + b[1] * c2
    m12 = b[2] + b[3] * c2
    m22 = b[2]
    h = b[3] * math.sin(q2)
    c12 = math.cos(q1 + q2)
    f1 = fc + fv * w1 + (spread if w1 == 0.0 else spread * math.exp(-math.exp(delta_s * math.log(abs(w1 / theta_s)))))
    f2 = fc + fv * w2 + (spread if w2 == 0.0 else spread * math.exp(-math.exp(delta_s * math.log(abs(w2 / theta_s)))))
    r1 = u1 + h * (2.0 * w1 * w2 + w2 * w2) - b[4] * math.cos(q1) - b[5] * c12 - f1
    r2 = u2 - h * w1 * w1 - b[5] * c12 - f2
    det = m11 * m22 - m12 * m12
    dx[0] = w1
    dx[1] = w2
    dx[2] = (m22 * r1 - m12 * r2) / det
    dx[3] = (m11 * r2 - m12 * r1) / det


@nb.njit(cache=True)
def _regressor(x, c1, a):
    q1, q2, w1, w2 = x[0], x[1], x[2], x[3]
    p1, p2 = -c1 * w1, -c1 * w2
    c2, s2, c12 = math.cos(q2), math.sin(q2), math.cos(q1 + q2)
    a[0, 0], a[0, 1], a[0, 2], a[0, 3], a[0, 4] = 1.0, c2, p1, p1 * c2, p2
    a[0, 5], a[0, 6], a[0, 7], a[0, 8] = p2 * c2 - s2 * (2.0 * w1 * w2 + w2 * w2), math.cos(q1), c12, w1
    a[1, 9], a[1, 10], a[1, 11], a[1, 12], a[1, 13], a[1, 14] = 1.0, c2, p1 + p2, p1 * c2 + s2 * w1 * w1, c12, w2


@nb.njit(cache=True)
def handwritten_period(x0, reference, memory, b, friction, c1, lambda2, l_g, beta_ff, beta_fb, delta, ts, substeps,
                       x_log, u_log, s_log):
    """One period of RLC on the paper's arm, written out; returns nothing (the logs and memory are filled)."""
    n_samples = memory.shape[0]
    fc, spread, theta_s, delta_s, fv = friction[0], friction[1], friction[2], friction[3], friction[4]
    a = np.zeros((2, 15))
    a_prev = np.zeros((2, 15))
    x = x0.copy()
    k1, k2, k3, k4, stage = np.zeros(4), np.zeros(4), np.zeros(4), np.zeros(4), np.zeros(4)
    sigma = np.zeros(2)
    h = ts / substeps
    for k in range(n_samples + 1):
        for i in range(4):
            x_log[k, i] = x[i]
        sigma[0] = c1 * (reference[k, 0] - x[0]) + reference[k, 2] - x[2]
        sigma[1] = c1 * (reference[k, 1] - x[1]) + reference[k, 3] - x[3]
        s_log[k, 0], s_log[k, 1] = sigma[0], sigma[1]
        if k > 0:
            for j in range(15):
                memory[k - 1, j] += beta_ff * (a_prev[0, j] * sigma[0] + a_prev[1, j] * sigma[1])
        if k == n_samples:
            break
        _regressor(x, c1, a)
        feedback = 0.5 * lambda2 * abs(x[3]) + beta_fb
        u1 = feedback * sigma[0] + l_g * min(1.0, max(-1.0, sigma[0] / delta))
        u2 = feedback * sigma[1] + l_g * min(1.0, max(-1.0, sigma[1] / delta))
        for j in range(15):
            at_sigma = a[0, j] * sigma[0] + a[1, j] * sigma[1]
            u1 += a[0, j] * (memory[k, j] + 0.5 * beta_ff * at_sigma)
            u2 += a[1, j] * (memory[k, j] + 0.5 * beta_ff * at_sigma)
        u_log[k, 0], u_log[k, 1] = u1, u2
        a, a_prev = a_prev, a
        for sub in range(substeps):
            _dynamics(x, u1, u2, b, fc, spread, theta_s, delta_s, fv, k1)
            for i in range(4):
                stage[i] = x[i] + 0.5 * h * k1[i]
            _dynamics(stage, u1, u2, b, fc, spread, theta_s, delta_s, fv, k2)
            for i in range(4):
                stage[i] = x[i] + 0.5 * h * k2[i]
            _dynamics(stage, u1, u2, b, fc, spread, theta_s, delta_s, fv, k3)
            for i in range(4):
                stage[i] = x[i] + h * k3[i]
            _dynamics(stage, u1, u2, b, fc, spread, theta_s, delta_s, fv, k4)
            for i in range(4):
                x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
