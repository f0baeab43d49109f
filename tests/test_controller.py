"""The RLC law (eqs. 11, 12, 17, 34) against a direct NumPy transcription."""

from __future__ import annotations

import numpy as np
import pytest

from rlc import OnlineController, RLCGains, TwoLinkPartition
from rlc.control.base import LawContext
from rlc.errors import InvalidParameterError, NonFiniteError, ShapeError

X = np.zeros(4)
REF = np.zeros(6)
PARTITION = TwoLinkPartition.paper()


def law(gains, memory):
    """The law's compiled (step, finish) kernels for the 2×15 partition (its options are compiled in), and its
    typed parameters and state around ``memory`` (N rows, no known limit, no delay)."""
    context = LawContext(1e-3, memory.shape[0], np.full(2, np.inf))
    return (*gains.kernels(PARTITION), gains.kernel_params(context, PARTITION),
            gains.init_state(memory, PARTITION, context))


def _switch(sigma, name, delta):
    if name == "sgn":
        return np.sign(sigma)
    if name == "sat":
        return np.clip(sigma / delta, -1.0, 1.0)
    return np.tanh(sigma / delta)


@pytest.mark.parametrize("switching", ["sgn", "sat", "tanh"])
def test_control_equals_eq_17(rng, switching):
    gains = RLCGains(beta_ff=7.0, beta_fb=3.0, switching=switching, boundary_layer=0.2, learning_law="literal")
    for _ in range(20):
        a = rng.normal(size=(2, 15))
        sigma = rng.normal(scale=0.3, size=2)
        memory = rng.normal(size=(5, 15))
        l_g, rho = 0.4, 1.7
        u = np.zeros(2)
        before = memory.copy()
        rlc_step, rlc_finish, params, state = law(gains, memory)
        rlc_step(3, 0.0, X, REF, sigma, a, l_g, rho, params, state, u)
        w = 0.5 * 7.0 * a @ a.T @ sigma + (0.5 * rho + 3.0) * sigma + l_g * _switch(sigma, switching, 0.2)
        np.testing.assert_allclose(u, a @ before[3] + w, rtol=1e-13)
        # eq. (12): only the row of this sample changes, by β_ff Aᵀσ
        np.testing.assert_allclose(memory[3], before[3] + 7.0 * a.T @ sigma, rtol=1e-13, atol=1e-14)
        np.testing.assert_array_equal(np.delete(memory, 3, axis=0), np.delete(before, 3, axis=0))


def test_shifted_law_learns_row_k_from_sigma_k_plus_1(rng):
    memory = np.zeros((3, 15))
    rlc_step, rlc_finish, params, state = law(RLCGains(beta_ff=2.0, learning_law="shifted"), memory)
    a0, a1, a2 = (rng.normal(size=(2, 15)) for _ in range(3))
    s0, s1, s2, s_end = (rng.normal(size=2) for _ in range(4))
    u = np.zeros(2)
    rlc_step(0, 0.0, X, REF, s0, a0, 0.1, 0.0, params, state, u)
    np.testing.assert_array_equal(memory, 0.0)  # nothing learned before σ[1] is seen
    rlc_step(1, 0.0, X, REF, s1, a1, 0.1, 0.0, params, state, u)
    rlc_step(2, 0.0, X, REF, s2, a2, 0.1, 0.0, params, state, u)
    rlc_finish(3, 0.003, X, REF, s_end, params, state)
    np.testing.assert_allclose(memory, 2.0 * np.stack([a0.T @ s1, a1.T @ s2, a2.T @ s_end]), rtol=1e-13)


def test_no_learning_law_leaves_memory_alone(rng):
    memory = rng.normal(size=(2, 15))
    before = memory.copy()
    rlc_step, rlc_finish, params, state = law(RLCGains(learning_law="none"), memory)
    rlc_step(0, 0.0, X, REF, rng.normal(size=2), rng.normal(size=(2, 15)), 0.1, 0.0, params, state, np.zeros(2))
    rlc_finish(2, 0.002, X, REF, rng.normal(size=2), params, state)
    np.testing.assert_array_equal(memory, before)


def test_online_controller_one_sample_at_a_time(rng):
    partition = TwoLinkPartition.paper()
    controller = OnlineController(RLCGains(learning_law="literal"), partition, n_samples=2, sample_period=1e-3)
    x = np.array([-1.5, 0.1, 0.2, -0.3])
    xd = np.array([-1.4, 0.0, 0.0, 0.0, 0.0, 0.0])
    u = controller.step(0.0, x, xd)
    sigma = 2.0 * (xd[:2] - x[:2]) + (xd[2:4] - x[2:])
    a = partition.regressor(0.0, x)
    rho = 1.2 * abs(x[3])
    expected = 0.5 * 10 * a @ a.T @ sigma + (0.5 * rho + 10) * sigma + partition.l_g * np.clip(sigma / 0.1, -1, 1)
    np.testing.assert_allclose(u, expected, rtol=1e-13)
    controller.step(0.001, x, xd)
    with pytest.raises(InvalidParameterError, match="close the period"):
        controller.step(0.002, x, xd)
    controller.end_period(x, xd)
    np.testing.assert_allclose(controller.step(0.002, x, xd), controller.last_output)  # t = T_f: next period's 0
    assert controller.fault is None and controller.iteration == 1


def test_gains_and_memory_are_validated():
    with pytest.raises(NonFiniteError, match="beta_ff"):
        RLCGains(beta_ff=float("nan"))
    with pytest.raises(InvalidParameterError, match="beta_fb"):
        RLCGains(beta_fb=-1.0)
    with pytest.raises(InvalidParameterError, match="boundary_layer"):
        RLCGains(boundary_layer=0.0)
    with pytest.raises(InvalidParameterError, match="learning_law"):
        RLCGains(learning_law="forgetful")
    with pytest.raises(InvalidParameterError, match="switching"):
        RLCGains(switching="sign")
    with pytest.raises(ShapeError, match="memory"):
        OnlineController(RLCGains(), TwoLinkPartition.paper(), n_samples=10, sample_period=1e-3,
                         memory=np.zeros((10, 14)))
