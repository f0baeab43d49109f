"""Physical invariants of the two-link arm (paper §6)."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import random_states
from rlc import TwoLinkArm, TwoLinkParameters
from rlc.errors import InvalidParameterError, NonFiniteError
from rlc.plants.two_link import two_link_dynamics


def test_lumped_parameters_follow_errata_item_2():
    b = TwoLinkParameters().lumped()
    # Hand-computed from m1=4, m2=3, l1=0.5, lc1=0.3, lc2=0.25, I1=0.4, I2=0.25, g=9.81.
    expected = [4 * 0.09 + 0.4 + 3 * (0.25 + 0.0625) + 0.25, 0.75, 0.4375, 0.375, (1.2 + 1.5) * 9.81, 0.75 * 9.81]
    np.testing.assert_allclose(b, expected, rtol=1e-15)


def test_mass_matrix_symmetric_positive_definite(rng, paper_plant):
    for x in random_states(rng, 200):
        m = paper_plant.mass_matrix(x[:2])
        np.testing.assert_array_equal(m, m.T)
        assert np.linalg.eigvalsh(m).min() > 0.0


def test_mdot_minus_two_c_is_skew_symmetric(rng, paper_plant):
    for x in random_states(rng, 200):
        q, qdot = x[:2], x[2:]
        mdot = np.tensordot(qdot, paper_plant.mass_matrix_derivative(q), axes=1)
        n = mdot - 2.0 * paper_plant.coriolis_matrix(q, qdot)
        np.testing.assert_allclose(n, -n.T, atol=1e-14)


def test_mass_matrix_derivative_matches_finite_difference(rng, paper_plant):
    for x in random_states(rng, 20):
        q = x[:2]
        for joint in range(2):
            step = np.zeros(2)
            step[joint] = 1e-6
            numeric = (paper_plant.mass_matrix(q + step) - paper_plant.mass_matrix(q - step)) / 2e-6
            np.testing.assert_allclose(paper_plant.mass_matrix_derivative(q)[joint], numeric, atol=1e-8)


def test_unforced_frictionless_arm_conserves_energy():
    plant = TwoLinkArm(TwoLinkParameters(f_c=0.0, f_s=0.0, f_v=0.0))
    b5, b6 = plant.parameters.lumped()[4:]

    def energy(x):
        q, qdot = x[:2], x[2:]
        potential = b5 * np.sin(q[0]) + b6 * np.sin(q[0] + q[1])  # ∂V/∂q = G(q)
        return 0.5 * qdot @ plant.mass_matrix(q) @ qdot + potential

    x = np.array([0.3, -0.8, 1.5, -2.0])
    dx = np.zeros(4)
    start = energy(x)
    h = 1e-4
    u = np.zeros(2)
    params = plant.kernel_params()
    for step in range(20000):  # 2 s of free motion, compiled dynamics with RK4
        t = step * h
        stages = []
        for c, base in ((0.0, None), (0.5, 0), (0.5, 1), (1.0, 2)):
            y = x if base is None else x + c * h * stages[base]
            two_link_dynamics(t, y, u, params, dx)
            stages.append(dx.copy())
        x = x + h / 6.0 * (stages[0] + 2 * stages[1] + 2 * stages[2] + stages[3])
    assert abs(energy(x) - start) < 1e-9 * max(1.0, abs(start))


@pytest.mark.parametrize("friction", ["paper", "stribeck"])
def test_compiled_dynamics_equal_numpy_dynamics(rng, friction):
    plant = TwoLinkArm(TwoLinkParameters(friction=friction))
    params = plant.kernel_params()
    dx = np.zeros(4)
    for x in random_states(rng, 100):
        u = rng.normal(scale=20.0, size=2)
        two_link_dynamics(0.0, x, u, params, dx)
        np.testing.assert_allclose(dx, plant.dynamics(0.0, x, u), rtol=1e-12, atol=1e-12)


def test_dynamics_invert_inverse_dynamics(rng, paper_plant):
    for x in random_states(rng, 50):
        qddot = rng.normal(size=2)
        u = paper_plant.inverse_dynamics(x[:2], x[2:], qddot)
        np.testing.assert_allclose(paper_plant.dynamics(0.0, x, u)[2:], qddot, atol=1e-11)


def test_paper_friction_is_unsigned_and_bounded():
    plant = TwoLinkArm()
    p = plant.parameters
    for velocity in (-2.0, -0.01, 0.0, 0.01, 2.0):
        structured, unstructured = plant.friction_torque(np.array([velocity, velocity]))
        np.testing.assert_allclose(structured, p.f_c + p.f_v * velocity)
        assert np.all(unstructured >= 0.0) and np.all(unstructured <= p.f_s - p.f_c)


def test_stribeck_friction_is_signed():
    plant = TwoLinkArm(TwoLinkParameters(friction="stribeck"))
    structured_pos, d_pos = plant.friction_torque(np.array([0.5, 0.5]))
    structured_neg, d_neg = plant.friction_torque(np.array([-0.5, -0.5]))
    np.testing.assert_allclose(structured_pos, -structured_neg)
    np.testing.assert_allclose(d_pos, -d_neg)
    assert np.all(d_pos > 0)


def test_parameters_are_validated():
    with pytest.raises(InvalidParameterError, match="m1"):
        TwoLinkParameters(m1=-1.0)
    with pytest.raises(NonFiniteError, match="f_v"):
        TwoLinkParameters(f_v=float("nan"))
    with pytest.raises(InvalidParameterError, match="f_s"):
        TwoLinkParameters(f_c=4.0, f_s=3.0)
    with pytest.raises(InvalidParameterError, match="friction"):
        TwoLinkParameters(friction="viscous")
    assert TwoLinkParameters().with_changes(m2=4.5).m2 == 4.5
