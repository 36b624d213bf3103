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


def _along(ctrl, q, dq, ddq, dddq, h):
    """The motion to third order at t = ±h."""
    def at(t):
        return (q + dq * t + ddq * t**2 / 2 + dddq * t**3 / 6, dq + ddq * t + dddq * t**2 / 2,
                ddq + dddq * t)
    return at(h), at(-h)


@pytest.mark.parametrize("structure", ["robust-only", "computed-torque+robust"])
@pytest.mark.parametrize("eps1", [1e3, 0.3])         # wide layer: inside; narrow: both sides
def test_the_exact_u1_dot_and_u1_ddot_are_the_derivatives_along_the_motion(
        seed_ctrl, structure, eps1):
    """u̇1 (forward mode) against a Richardson-extrapolated central difference of u1 along
    random motions (error ~1e-9), and ü1 against one of the exact u̇1, both structures, a
    boundary layer the states lie inside of and one they straddle."""
    import dataclasses

    ctrl = dataclasses.replace(seed_ctrl, structure=structure, eps1=eps1)
    rng = np.random.default_rng(3)
    q = np.pi + rng.uniform(-0.6, 0.6, (60, 2))
    dq, ddq, dddq = (rng.normal(scale=s, size=(60, 2)) for s in (0.8, 1.5, 3.0))

    def fd(f, h):
        (qp, vp, ap), (qm, vm, am) = _along(ctrl, q, dq, ddq, dddq, h)
        return (f(qp, vp, ap) - f(qm, vm, am)) / (2 * h)

    def rich(f, h):
        return (4 * fd(f, h / 2) - fd(f, h)) / 3

    u1_of = lambda a, b, c: ctrl.u1(a, b)                      # noqa: E731
    u1d = ctrl.u1_dot(q, dq, ddq)
    assert np.allclose(u1d, rich(u1_of, 2e-4), rtol=1e-7, atol=1e-8 * np.max(np.abs(u1d)))
    # the layer's edge makes u1 only C¹ there: keep the rows away from it for ü1
    x = np.abs(ctrl.kbar * ctrl.model.solve_inertia(q, (ctrl.z1(q, dq) @ ctrl.P1.T)[:, 2:])
               * ctrl.rho1(ctrl.z1(q, dq))[:, None] / eps1)
    smooth = np.all(np.abs(x - 1.0) > 0.05, axis=1)
    assert smooth.sum() >= 20
    u1dd = ctrl.u1_ddot(q, dq, ddq, dddq)[smooth]
    ref = rich(ctrl.u1_dot, 2e-4)[smooth]
    assert np.allclose(u1dd, ref, rtol=1e-6, atol=1e-7 * np.max(np.abs(ref)))
    # the value beside the rate is u1 itself, to the last bit
    u1, rate = ctrl.u1_and_rate(q, dq, ddq)
    assert np.array_equal(u1, ctrl.u1(q, dq)) and np.array_equal(rate, u1d)


def test_a_rho1_not_finite_at_an_initial_state_is_named_in_the_error(seed_spec, seed_model):
    """region.initial_radius: z(0) not finite because rho1 is NaN at a point of the initial
    set (finite where the spec's upfront probe looks) is a spec error naming controller.rho1
    and the state (was: 'r0 must be a finite radius >= 0, got nan')."""
    from fjm_verify.errors import SpecError
    from fjm_verify.region import initial_radius

    rho1 = control.RhoFunction("expression", 1, "1 + 0*sqrt(e1 - de1 + 0.3)", 2)
    rho2 = control.RhoFunction("norm2-polynomial", 2, (5.0, 1.0), 2)
    ctrl = control.build_controller(seed_spec, seed_model, _p(2, 1, 2), _p(2, 1, 2), rho1, rho2)
    with pytest.raises(SpecError, match=r"controller\.rho1: not finite at an initial state"):
        initial_radius(seed_spec, ctrl, samples=50)


def _single_joint(stiffness: str, mass: str):
    from pathlib import Path

    from fjm_verify.spec import load_spec_text

    text = (Path(__file__).resolve().parents[1] / "specs" / "single_link_ct.yaml").read_text()
    for old, new in (("stiffness: {nominal: 1.0, min: 0.9, max: 1.1}", stiffness),
                     ("mass: {nominal: 1.0, min: 0.9, max: 1.1}", mass),
                     ("q_error: [0.05]", "q_error: [0.0]")):
        assert old in text
        text = text.replace(old, new)
    return load_spec_text(text, "point_biased.yaml")


def test_a_parameter_fixed_away_from_its_nominal_value_enters_z0():
    """min = max away from a biased nominal: the plant is at that point. region.initial_radius
    left such parameters out and so took z(0) at the nominal values (r0 = 0 for an initial
    set at rest), although the springs, pre-deflected for the nominal model, do not hold the
    true arm (found by a hostile test)."""
    from fjm_verify.model import build_model
    from fjm_verify.region import initial_radius

    point = _single_joint("stiffness: {nominal: 1.0, min: 1.12, max: 1.12, biased: true}",
                          "mass: {nominal: 1.0, min: 0.9, max: 0.9, biased: true}")
    wide = _single_joint("stiffness: {nominal: 1.0, min: 1.12, max: 1.1200000001, biased: true}",
                         "mass: {nominal: 1.0, min: 0.9, max: 0.9000000001, biased: true}")

    def r0(spec):
        model = build_model(spec)
        rho1 = control.RhoFunction("norm2-polynomial", 1, (2.0,), 1)
        rho2 = control.RhoFunction("norm2-polynomial", 2, (5.0,), 1)
        ctrl = control.build_controller(spec, model, _p(1, 1, 2), _p(1, 25, 10), rho1, rho2)
        return initial_radius(spec, ctrl, samples=50)

    got, ref = r0(point), r0(wide)
    assert got.parameters == {"links[0].joint.stiffness": 1.12, "links[0].mass": 0.9}
    # by hand: at rest at q = 0.5 with theta - q = m g lc sin(q) / K of the nominal model,
    # the true q'' = (K (theta - q) - m g lc sin q) / (m lc^2 + Izz) is 1.678 rad/s^2, and
    # z2's second half is -d(u1)/dt, which carries it: z(0) is not 0
    defl = 9.81 * 0.5 * np.sin(0.5)
    ddq = (1.12 * defl - 0.9 * defl) / (0.9 * 0.25 + 1 / 12)
    model = build_model(point)
    q, dq, theta, _ = control.initial_states(point, model, np.zeros((1, 4)))
    true = control.link_acceleration(model, q, dq, theta, {k: np.array([v]) for k, v in
                                                          got.parameters.items()})
    assert float(true[0, 0]) == pytest.approx(ddq, rel=1e-12) and ddq == pytest.approx(1.678,
                                                                                         abs=1e-3)
    assert got.radius > 1.0
    assert got.radius == pytest.approx(ref.radius, rel=1e-6)
