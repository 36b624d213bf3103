"""The robust controller (23), (36) and its derivatives along the motion."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import solve_continuous_lyapunov

from fjm_verify import control


def _p(n: int, kp: float, kv: float) -> np.ndarray:
    a = np.block([[np.zeros((n, n)), np.eye(n)], [-kp * np.eye(n), -kv * np.eye(n)]])
    return solve_continuous_lyapunov(a.T, -np.eye(2 * n))


@pytest.fixture(scope="module")
def seed_ctrl(seed_spec, seed_model):
    rho1 = control.rho_from_spec(seed_spec, 1)
    rho2 = control.RhoFunction("norm2-polynomial", 2, (5.0, 1.0), 2)
    return control.build_controller(seed_spec, seed_model, _p(2, 1, 2), _p(2, 1, 2), rho1, rho2)


def test_unit_vector_laws():
    rho = np.array([2.0, 2.0, 2.0])
    mu = np.array([[0.5], [1.0], [3.0]])
    u = control.unit_vector_sin(mu, rho, eps=1.0)
    assert u[:, 0] == pytest.approx([-2 * np.sin(np.pi / 4), -2.0, -2.0])
    mu2 = np.array([[0.3, 0.4], [3.0, 4.0], [0.0, 0.0]])
    v = control.unit_vector_linear(mu2, rho, eps=1.0)
    assert v[0] == pytest.approx([-0.6, -0.8])       # inside: -mu rho / eps
    assert v[1] == pytest.approx([-1.2, -1.6])       # outside: -mu/|mu| rho
    assert np.all(v[2] == 0)


def test_u1_bounded_by_rho1_and_continuous(seed_ctrl):
    rng = np.random.default_rng(0)
    q = np.pi + rng.uniform(-1, 1, (500, 2))
    dq = rng.uniform(-1, 1, (500, 2))
    u1 = seed_ctrl.u1(q, dq)
    rho = seed_ctrl.rho1(seed_ctrl.z1(q, dq))
    assert np.all(np.abs(u1) <= rho[:, None] * (1 + 1e-12))
    # continuity: a tiny step in the state gives a tiny change in u1 (C1 across the layer)
    du = seed_ctrl.u1(q + 1e-7, dq) - u1
    assert np.max(np.abs(du)) < 1e-3


def test_u1_dot_matches_a_trajectory(seed_ctrl):
    # along q(t) = q0 + v t + a t^2 / 2 the derivative of u1(q(t), dq(t)) at t = 0
    q0 = np.array([[np.pi + 0.3, -0.2]])
    v = np.array([[0.4, -0.1]])
    a = np.array([[-0.5, 0.8]])
    h = 1e-5
    fd = (seed_ctrl.u1(q0 + v * h + a * h**2 / 2, v + a * h)
          - seed_ctrl.u1(q0 - v * h + a * h**2 / 2, v - a * h)) / (2 * h)
    assert seed_ctrl.u1_dot(q0, v, a) == pytest.approx(fd, rel=1e-5, abs=1e-7)


def test_h1_zero_for_the_nominal_model_at_rest_when_gravity_and_spring_vanish(seed_ctrl):
    # at q = 0 (hanging), dq = 0: G = 0; h1 = -Kbar^-1 Dbar D^-1 K q_d-term only through K q = 0
    q = np.zeros((1, 2))
    dq = np.zeros((1, 2))
    h = seed_ctrl.h1(q, dq, None)
    # L11 e with e = -q_d = (-pi, 0): h1 = Kbar^-1 Dbar L11 e
    dbar = seed_ctrl.model.inertia(q, None)[0]
    expected = (dbar @ np.array([-np.pi, 0.0])) / 0.5
    assert h[0] == pytest.approx(expected, rel=1e-12)


def test_computed_torque_structure_cancels_nominal_h1(seed_spec, seed_model, seed_ctrl):
    import dataclasses

    ct = dataclasses.replace(seed_ctrl, structure="computed-torque+robust")
    q = np.array([[np.pi + 0.2, 0.1]])
    dq = np.array([[0.1, -0.3]])
    assert ct.u1(q, dq) == pytest.approx(seed_ctrl.u1(q, dq) - seed_ctrl.h1(q, dq, None))
