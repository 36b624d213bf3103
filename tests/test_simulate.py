"""Tests of the simulate stage (fjm_verify/simulate/): integrator, closed loop, signals,
monitors, worst-case search and the certificate section.

References: scipy.integrate.solve_ivp at tight tolerance for the integrator, the published
order conditions of ROS34PW2, closed-form rate bounds of the generated signals, finite
differences of V along trajectories for V̇, and deliberately broken controllers (unstable,
NaN-producing, too-small ρ) that the stage must report without raising.
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import scipy.linalg
from scipy.integrate import solve_ivp

from fjm_verify.control import RhoFunction, build_controller, rho_from_spec
from fjm_verify.feedback_linearisation import build_baseline
from fjm_verify.model import build_model
from fjm_verify.simulate import (
    ClosedLoop,
    Guarantee,
    IntegratorOptions,
    Scenarios,
    SearchBudget,
    combine,
    figures,
    initial_box,
    integrate,
    lyapunov_derivative,
    monitor,
    param_box,
    search,
    settle_metrics,
    simulate,
    simulation_section,
    uub_check,
)
from fjm_verify.simulate import integrator as integrate_mod
from fjm_verify.simulate import signals as sg
from fjm_verify.spec import RobotSpec, load_spec_text

ROOT = Path(__file__).resolve().parents[1]
SEED = ROOT / "specs" / "seed_2link.yaml"


# --------------------------------------------------------------------------------------------
# Fixtures
# --------------------------------------------------------------------------------------------


def _lyap(lpos: list[float], lvel: list[float]) -> np.ndarray:
    n = len(lpos)
    a = np.block([[np.zeros((n, n)), np.eye(n)], [-np.diag(lpos), -np.diag(lvel)]])
    return scipy.linalg.solve_continuous_lyapunov(a.T, -np.eye(2 * n))


def _short(horizon: float) -> RobotSpec:
    text = SEED.read_text().replace("horizon: 20.0", f"horizon: {horizon}")
    assert f"horizon: {horizon}" in text
    return load_spec_text(text, "seed_short.yaml")


def _controller(spec: RobotSpec, seed_model: Any, rho2: float) -> Any:
    ctl = spec.doc.controller
    return build_controller(spec, seed_model, _lyap(ctl.L11, ctl.L21), _lyap(ctl.L12, ctl.L22),
                            rho_from_spec(spec, 1),
                            RhoFunction("norm2-polynomial", 2, (rho2,), spec.n))


@pytest.fixture(scope="module")
def robust(seed_spec: RobotSpec, seed_model: Any) -> Any:
    return _controller(seed_spec, seed_model, 30.0)


def _scenarios(spec: RobotSpec, count: int, seed_spec: int = 0) -> Scenarios:
    rng = np.random.default_rng(seed_spec)
    box = param_box(spec)
    ini = initial_box(spec)
    h = float(spec.doc.verification.horizon)
    parts = [Scenarios(ini.state(ini.vertices(4, rng)[0][:1]), sg.spec_variation(box),
                       ("spec-variation",))]
    if count > 1:
        parts.append(Scenarios(ini.state(ini.random(count - 1, rng)),
                               sg.piecewise(box, count - 1, h, rng), ("piecewise",) * (count - 1)))
    return combine(parts)


GUARANTEE = Guarantee(d_z=3.0, T_z=0.5, R_z=1.0, gamma1=0.2, gamma2=1.7, gamma3=0.1,
                      eps_bar=187.5, c1=-1.0, c2=0.5, z_radius=10.0, source="test")


# --------------------------------------------------------------------------------------------
# The method
# --------------------------------------------------------------------------------------------


def test_ros34pw2_order_conditions_and_l_stability() -> None:
    """The tableau satisfies the Rosenbrock order conditions up to 3 (embedded: 2), and the
    stability function vanishes at infinity (L-stable)."""
    m = integrate_mod
    beta = m.A + m.G + m.GAMMA * np.eye(4)
    alpha = m.A.sum(axis=1)
    bp = beta.sum(axis=1)
    for w, order in ((m.B, 3), (m.B_HAT, 2)):
        assert w.sum() == pytest.approx(1.0, abs=1e-14)
        assert w @ bp == pytest.approx(0.5, abs=1e-14)
        if order == 3:
            assert w @ alpha**2 == pytest.approx(1 / 3, abs=1e-14)
            assert w @ (beta @ bp) == pytest.approx(1 / 6, abs=1e-14)
    assert abs(m.B_HAT @ alpha**2 - 1 / 3) > 1e-3      # really of lower order
    z = -1e10
    r = 1 + z * m.B @ np.linalg.solve(np.eye(4) - z * beta, np.ones(4))
    assert abs(r) < 1e-8


def test_integrator_on_stiff_van_der_pol_matches_radau() -> None:
    """Three stiffness levels in one batch, each scenario against Radau at 1e-12."""
    mu = np.array([1.0, 10.0, 1000.0])

    def rhs(t: np.ndarray, y: np.ndarray, idx: np.ndarray) -> np.ndarray:
        mm = mu[idx]
        return np.stack([y[:, 1], mm * (1 - y[:, 0] ** 2) * y[:, 1] - y[:, 0]], 1)

    t_out = np.linspace(0.0, 3.0, 7)
    y0 = np.array([[2.0, 0.0]] * 3)
    res = integrate(rhs, y0, t_out, IntegratorOptions(rtol=1e-9, atol=1e-11))
    assert res.status_names == ["ok"] * 3
    for i in range(3):
        ref = solve_ivp(lambda t, y, i=i: rhs(np.array([t]), y[None], np.array([i]))[0],
                        (0.0, 3.0), y0[i], method="Radau", rtol=1e-12, atol=1e-13,
                        t_eval=t_out)
        np.testing.assert_allclose(res.y[i], ref.y.T, rtol=0, atol=2e-7)
    # the stiff one takes few steps: the method is not stability-limited
    assert res.steps[2] < res.steps[0]


def _pilot_rhs(bad: set[int]) -> Any:
    """Van der Pol (mu = 5); a scenario in ``bad`` has a right-hand side that no step
    resolves (a sign switch at every scale of t), so it ends as step-underflow."""
    def rhs(t: np.ndarray, y: np.ndarray, idx: np.ndarray) -> np.ndarray:
        f = np.stack([y[:, 1], 5.0 * (1 - y[:, 0] ** 2) * y[:, 1] - y[:, 0]], 1)
        hit = np.isin(idx, list(bad))
        f[hit, 0] = 1e3 * np.sign(np.sin(1e15 * t[hit]))
        return f
    return rhs


def test_pilot_goes_first_and_changes_no_trajectory() -> None:
    """With a pilot the others start once it has covered PILOT_RELEASE of the span; every
    scenario's steps are its own, so the trajectories are those of one batch."""
    t_out = np.linspace(0.0, 4.0, 9)
    y0 = np.array([[2.0, 0.0], [1.0, 0.5], [-1.5, 0.2], [0.5, -1.0], [1.2, 1.0]])
    opts = IntegratorOptions(rtol=1e-6, atol=1e-8)
    rhs = _pilot_rhs(set())
    plain = integrate(rhs, y0, t_out, opts)
    led = integrate(rhs, y0, t_out, opts, pilot=2)
    assert led.status_names == plain.status_names == ["ok"] * 5
    np.testing.assert_allclose(led.y, plain.y, rtol=1e-13, atol=1e-13)
    np.testing.assert_array_equal(led.steps, plain.steps)
    assert led.iterations > plain.iterations        # the pilot's head start


def test_an_unresolved_pilot_stops_the_others_before_they_start() -> None:
    t_out = np.linspace(0.0, 4.0, 9)
    y0 = np.array([[2.0, 0.0], [1.0, 0.5], [-1.5, 0.2], [0.5, -1.0]])
    opts = IntegratorOptions(rtol=1e-6, atol=1e-8, h_min_rel=1e-9)
    res = integrate(_pilot_rhs({1}), y0, t_out, opts, pilot=2)
    assert res.status_names == ["ok", "step-underflow", "stopped", "stopped"]
    assert list(res.steps[2:]) == [0, 0] and np.all(res.t_end[2:] == 0.0)
    assert np.isnan(res.y[2:, 1:]).all() and np.array_equal(res.y[2:, 0], y0[2:])
    # a bad scenario outside the pilot stops nothing
    res = integrate(_pilot_rhs({3}), y0, t_out, opts, pilot=2)
    assert res.status_names == ["ok", "ok", "ok", "step-underflow"]
    # the time limit before the release: the waiting ones never started (review)
    res = integrate(_pilot_rhs(set()), y0, t_out, dataclasses.replace(opts, time_limit=0.0),
                    pilot=2)
    assert res.status_names == ["time-limit"] * 2 + ["stopped"] * 2


def test_chunked_batch_with_an_unresolved_pilot(monkeypatch: pytest.MonkeyPatch,
                                                seed_spec: RobotSpec, seed_model: Any,
                                                robust: Any) -> None:
    """Beyond one chunk the first chunk (with the pilot) runs first; when its pilot cannot be
    resolved the other chunks are not started: all of them end as 'stopped', shaped as a run."""
    from fjm_verify.simulate import distribute

    monkeypatch.setattr(distribute, "CHUNK", 3)
    sc = _scenarios(seed_spec, 7)
    opts = IntegratorOptions(rtol=1e-3, atol=1e-5, max_steps=2)
    tr = distribute.simulate(seed_spec, sc, robust, model=seed_model, options=opts,
                             horizon=1.0, outputs=5, pilot=2)
    assert tr.status == ("max-steps", "max-steps", "stopped", *("stopped",) * 4)
    assert tr.q.shape == (7, 5, 2) and tr.z is not None and tr.z.shape == (7, 5, 8)
    np.testing.assert_array_equal(tr.q[3:, 0], sc.x0[3:, :2])
    assert np.isnan(tr.q[3:, 1:]).all() and not tr.steps[2:].any()
    # a resolvable pilot: the same trajectories as without one
    opts = IntegratorOptions(rtol=1e-3, atol=1e-5)
    led = distribute.simulate(seed_spec, sc, robust, model=seed_model, options=opts,
                              horizon=0.5, outputs=5, pilot=2)
    plain = distribute.simulate(seed_spec, sc, robust, model=seed_model, options=opts,
                                horizon=0.5, outputs=5)
    assert led.status == plain.status == ("ok",) * 7
    np.testing.assert_allclose(led.q, plain.q, rtol=1e-12, atol=1e-14)


def test_integrator_matches_solve_ivp_on_the_seed(seed_spec: RobotSpec, seed_model: Any,
                                                  robust: Any) -> None:
    """The seed's closed loop (robust-only controller, time-varying σ): state error <= 1e-6
    against solve_ivp (LSODA) at rtol 1e-10, two scenarios batched.

    (Tolerances much below 1e-9 are not meaningful here: u̇1 is a central difference in the
    control stage, whose rounding noise, about 1e-10 relative, then dominates the local
    error of any integrator.)"""
    sc = _scenarios(seed_spec, 2)
    loop = ClosedLoop(seed_model, (robust,), sc.signals, "measured")
    t_out = np.linspace(0.0, 0.3, 4)
    res = integrate(loop.rhs, sc.x0, t_out, IntegratorOptions(rtol=1e-7, atol=1e-9))
    assert res.status_names == ["ok", "ok"]
    for i in range(2):
        idx = np.array([i])
        ref = solve_ivp(lambda t, x, idx=idx: loop.rhs(np.array([t]), x[None], idx)[0],
                        (0.0, 0.3), sc.x0[i], method="LSODA", rtol=1e-10, atol=1e-12,
                        t_eval=t_out)
        assert ref.success
        err = np.abs(res.y[i] - ref.y.T).max()
        assert err <= 1e-6, f"scenario {i}: max state error {err:.3g}"


def test_simulate_trajectories_fields(seed_spec: RobotSpec, seed_model: Any, robust: Any) -> None:
    sc = _scenarios(seed_spec, 3)
    tr = simulate(seed_spec, sc, robust, model=seed_model, horizon=0.5, outputs=11,
                  options=IntegratorOptions(rtol=1e-4, atol=1e-6))
    n = seed_spec.n
    assert tr.status == ("ok",) * 3
    assert tr.q.shape == (3, 11, n) and tr.u.shape == (3, 11, n)
    assert tr.z is not None and tr.z.shape == (3, 11, 4 * n)
    assert tr.V is not None and np.all(tr.V > 0)
    np.testing.assert_allclose(tr.q[:, 0], sc.x0[:, :n])
    # z1 = (q - q_d, dq) exactly
    np.testing.assert_allclose(tr.z[..., :n], tr.q - seed_spec.setpoint, atol=1e-14)
    # V = z1'P1z1 + z2'P2z2
    z1, z2 = tr.z[..., :2 * n], tr.z[..., 2 * n:]
    v = (np.einsum("sti,ij,stj->st", z1, robust.P1, z1)
         + np.einsum("sti,ij,stj->st", z2, robust.P2, z2))
    np.testing.assert_allclose(tr.V, v, rtol=1e-12)
    # the torque recorded is the controller's at the recorded state
    k = 1
    u = robust.u(tr.q[:, k], tr.dq[:, k], tr.theta[:, k], tr.dtheta[:, k], tr.ddq[:, k])
    np.testing.assert_allclose(tr.u[:, k], u, rtol=1e-12)


def test_public_name_fjm_verify_simulate_simulate_is_the_function(seed_spec: RobotSpec,
                                                                  seed_model: Any,
                                                                  robust: Any) -> None:
    import fjm_verify

    sc = _scenarios(seed_spec, 2)
    opts = IntegratorOptions(rtol=1e-4, atol=1e-6)
    a = fjm_verify.simulate.simulate(seed_spec, sc, robust, model=seed_model, horizon=0.2,
                                     outputs=5, options=opts)
    b = simulate(seed_spec, sc, robust, model=seed_model, horizon=0.2, outputs=5, options=opts)
    np.testing.assert_array_equal(a.q, b.q)
    assert a.status == ("ok", "ok")
    assert fjm_verify.simulate.Scenarios is type(sc)
    assert not callable(fjm_verify.simulate)  # the namespace, not the function


def test_nominal_model_information_differs_from_measured(seed_spec: RobotSpec, seed_model: Any,
                                                         robust: Any) -> None:
    """Pitfall 3: with the nominal-model estimate of q̈ the controller computes something else
    (the seed's nominal model is biased), so the trajectories differ."""
    sc = _scenarios(seed_spec, 1)
    opts = IntegratorOptions(rtol=1e-5, atol=1e-7)
    a = simulate(seed_spec, sc, robust, model=seed_model, horizon=0.5, outputs=6, options=opts,
                 information="measured")
    b = simulate(seed_spec, sc, robust, model=seed_model, horizon=0.5, outputs=6, options=opts,
                 information="nominal-model")
    assert a.information == "measured" and b.information == "nominal-model"
    assert np.abs(a.theta[0, -1] - b.theta[0, -1]).max() > 1e-4


class _Unstable:
    """Positive motor-position feedback: the closed loop diverges exponentially."""

    def u(self, q: np.ndarray, dq: np.ndarray, theta: np.ndarray, dtheta: np.ndarray,
          ddq: np.ndarray) -> np.ndarray:
        return 50.0 * (theta - np.pi) + 20.0 * dtheta


class _NaNBeyond:
    """A PD law that returns NaN once the link error exceeds 0.6 rad."""

    def u(self, q: np.ndarray, dq: np.ndarray, theta: np.ndarray, dtheta: np.ndarray,
          ddq: np.ndarray) -> np.ndarray:
        e = q - np.array([np.pi, 0.0])
        out = -2.0 * (theta - np.array([np.pi, 0.0])) - 1.0 * dtheta
        bad = np.abs(e).max(axis=1) > 0.6
        out[bad] = np.nan
        return out


def test_divergence_and_nan_are_reported_per_scenario(seed_spec: RobotSpec, seed_model: Any,
                                                      robust: Any) -> None:
    """One batch: a diverging loop, a NaN-producing one and the robust controller; each ends
    with its own status, the healthy one completes, nothing raises."""
    box = param_box(seed_spec)
    ini = initial_box(seed_spec)
    x0 = ini.state(np.array([[0.5, 0.5, 0, 0, 0, 0, 0, 0]] * 3))
    x0[:, 4:6] = x0[:, 0:2]         # springs relaxed: the arm sags, the NaN law trips
    sc = Scenarios(x0, sg.concat([sg.constant(box, box.midpoint[None])] * 3), ("t",) * 3)
    tr = simulate(seed_spec, sc, [_Unstable(), _NaNBeyond(), robust], assign=[0, 1, 2],
                  model=seed_model, horizon=3.0, outputs=31,
                  options=IntegratorOptions(rtol=1e-4, atol=1e-6, divergence_limit=1e3))
    assert tr.status[0] == "diverged"
    assert tr.status[1] in ("non-finite", "step-underflow")
    assert tr.status[2] == "ok"
    assert tr.t_end[0] < 3.0 and tr.t_end[1] < 3.0 and tr.t_end[2] == pytest.approx(3.0)
    assert np.isnan(tr.q[0, -1]).all() and np.isfinite(tr.q[2]).all()
    assert tr.controllers == ("feedback-linearisation",) * 2 + ("robust",)


def test_mixed_batch_equals_separate_runs(seed_spec: RobotSpec, seed_model: Any, robust: Any
                                          ) -> None:
    """Per-scenario steps: sharing a batch with another controller changes nothing."""
    sc = _scenarios(seed_spec, 2)
    fl = build_baseline(seed_spec, seed_model)
    opts = IntegratorOptions(rtol=1e-5, atol=1e-7)
    alone = simulate(seed_spec, sc, robust, model=seed_model, horizon=0.5, outputs=6, options=opts)
    mixed = simulate(seed_spec, combine([sc, sc]), [robust, fl], assign=[0, 0, 1, 1],
                     model=seed_model, horizon=0.5, outputs=6, options=opts)
    np.testing.assert_allclose(mixed.state()[:2], alone.state(), rtol=0, atol=1e-12)
    assert np.abs(mixed.q[2:, -1] - alone.q[:, -1]).max() > 1e-6


# --------------------------------------------------------------------------------------------
# Signals and initial states
# --------------------------------------------------------------------------------------------


def _check_bank(bank: sg.SignalBank, horizon: float) -> None:
    box = bank.box
    t = np.linspace(0.0, horizon, 4001)
    for s in range(bank.count):
        idx = np.full(t.size, s)
        v = bank.values(t, idx)
        r = bank.rates(t, idx)
        tol = 1e-9 * np.maximum(1.0, np.abs(box.upper))
        assert np.all(v >= box.lower - tol) and np.all(v <= box.upper + tol), bank.kind[s]
        assert np.all(np.abs(r) <= box.rate * (1 + 1e-9) + 1e-12), bank.kind[s]
        # the analytic rates are the derivative of the values (central difference, 1e-7 s)
        h = 1e-7
        fd = (bank.values(t + h, idx) - bank.values(t - h, idx)) / (2 * h)
        np.testing.assert_allclose(r, fd, rtol=0, atol=1e-6 * max(1.0, box.rate.max()))


def test_generated_signals_respect_range_and_rate(seed_spec: RobotSpec) -> None:
    box = param_box(seed_spec)
    rng = np.random.default_rng(3)
    h = 20.0
    assert box.rate.max() == pytest.approx(0.2)
    _check_bank(sg.piecewise(box, 6, h, rng, knots=4), h)
    _check_bank(sg.smooth(box, 6, rng), h)
    _check_bank(sg.spec_variation(box), h)
    u = rng.random((6, box.size, 4))
    u[0] = np.where(np.arange(4) % 2 == 0, 0.0, 1.0)      # bang-bang: ramps must be cut
    _check_bank(sg.piecewise_from_unit(box, u, h, 3), h)


def test_compiled_signals_agree_with_numpy(seed_spec: RobotSpec) -> None:
    """The compiled σ(t) (signals_kernel) against the numpy reference on a bank of every
    kind (constants, the spec's variation expressions, piecewise ramps, sinusoids, the
    optimiser's signals), at times before, inside and after every ramp and in any row order;
    and a bank whose expression has no program falls back to numpy."""
    from fjm_verify.simulate import signals_kernel as sk

    if not sk.AVAILABLE:
        pytest.skip("numba is not installed")
    box = param_box(seed_spec)
    rng = np.random.default_rng(11)
    bank = sg.concat([sg.constant(box, np.tile(box.midpoint, (3, 1))), sg.spec_variation(box),
                      sg.piecewise(box, 8, 20.0, rng, knots=4), sg.smooth(box, 8, rng),
                      sg.piecewise_from_unit(box, rng.random((5, box.size, 4)), 20.0, 3)])
    assert bank._compiled is not None
    t = np.concatenate([rng.uniform(-2.0, 25.0, 3000), bank.ramp_t.ravel(),
                        (bank.ramp_t + bank.ramp_d).ravel(), [0.0, math.nan, math.inf,
                                                              -math.inf]])
    idx = rng.integers(0, bank.count, t.size)
    with np.errstate(all="ignore"):
        got, want = bank.values(t, idx), bank.values_numpy(t, idx)
    assert got.shape == want.shape == (t.size, box.size)
    np.testing.assert_allclose(got, want, rtol=1e-14, atol=1e-15)   # NaN where numpy's is
    assert np.isnan(got[-3:]).all()
    # a ramp of zero length (none is generated) divides as numpy does: a step, NaN at it
    step = dataclasses.replace(bank, ramp_d=np.where(bank.ramp_dl != 0, 0.0, bank.ramp_d))
    at = np.concatenate([t[:500], step.ramp_t.ravel()])
    k = rng.integers(0, bank.count, at.size)
    with np.errstate(all="ignore"):
        np.testing.assert_allclose(step.values(at, k), step.values_numpy(at, k), rtol=1e-14,
                                   atol=1e-15)
    # one time for several rows broadcasts, as numpy does
    np.testing.assert_array_equal(bank.values(t[:1], idx[:3]), bank.values_numpy(t[:1],
                                                                                 idx[:3]))
    # scenario 0 is a constant: exactly its values at every time
    assert (bank.values(t[:50], np.zeros(50, dtype=np.int64)) == bank.const[0]).all()
    odd = dataclasses.replace(bank, box=dataclasses.replace(
        box, variation=tuple("1 +" if v else None for v in box.variation)))
    assert sk.programs(odd.box.variation, dict(box.constants)) is None
    assert odd._compiled is None


def test_piecewise_signals_reach_their_levels(seed_spec: RobotSpec) -> None:
    """A level change ramps at exactly the rate bound and then holds the new level."""
    box = param_box(seed_spec)
    u = np.zeros((1, box.size, 2))
    u[0, :, 1] = 1.0                                       # min -> max at t = 10 s
    bank = sg.piecewise_from_unit(box, u, 20.0, 1)
    j = box.names.index("links[0].mass")
    rate = box.rate[j]
    span = box.upper[j] - box.lower[j]
    assert math.pi * span / (2 * rate) < 10.0               # the full change fits
    t = np.array([9.99, 19.99])
    v = bank.values(t, np.zeros(2, dtype=np.int64))[:, j]
    assert v[0] == pytest.approx(box.lower[j]) and v[1] == pytest.approx(box.upper[j])
    r = bank.rates(np.linspace(10, 20, 2001), np.zeros(2001, dtype=np.int64))[:, j]
    assert r.max() == pytest.approx(rate, rel=1e-5)


def test_vertices_cap(seed_spec: RobotSpec) -> None:
    box = param_box(seed_spec)
    rng = np.random.default_rng(0)
    v, complete = sg.vertices(box, 64, rng)
    assert complete and v.shape[0] == 2 ** int(box.free.sum()) == 16
    assert len({tuple(r) for r in v}) == 16
    v2, complete2 = sg.vertices(box, 5, rng)
    assert not complete2 and v2.shape[0] == 5 and len({tuple(r) for r in v2}) == 5
    assert np.all((v2 == box.lower) | (v2 == box.upper))


def test_initial_box_round_trip(seed_spec: RobotSpec) -> None:
    ini = initial_box(seed_spec)
    rng = np.random.default_rng(1)
    u = ini.random(5, rng)
    np.testing.assert_allclose(ini.unit(ini.state(u)), u, atol=1e-12)
    x = ini.state(u)
    assert np.all(np.abs(x[:, :2] - seed_spec.setpoint) <= 0.5 + 1e-12)
    # at rest, springs holding gravity in the nominal model (as the analysis's initial set)
    from fjm_verify.control import static_deflection
    static = static_deflection(build_model(seed_spec), x[:, :2], None)
    assert np.abs(static).max() > 0.1
    np.testing.assert_allclose(x[:, 4:6], x[:, :2] + static, atol=1e-12)
    verts, complete = ini.vertices(16, rng)
    assert complete and verts.shape == (4, 8)


def test_settle_metrics_on_an_exponential() -> None:
    t = np.linspace(0.0, 10.0, 1001)
    e = 0.5 * np.exp(-t)[None, :, None] * np.array([1.0, -0.5])
    e_ss, ts, band = settle_metrics(t, e)
    assert band[0] == pytest.approx(0.01)
    assert ts[0] == pytest.approx(math.log(50.0), abs=0.011)
    assert e_ss[0] == pytest.approx(0.5 * math.exp(-8.0), rel=1e-9)
    never = settle_metrics(t, 0.5 * np.cos(t)[None, :, None])[1]
    assert never[0] == math.inf


# --------------------------------------------------------------------------------------------
# Monitors
# --------------------------------------------------------------------------------------------


def test_lyapunov_derivative_matches_the_slope_of_v(seed_spec: RobotSpec, seed_model: Any,
                                                    robust: Any) -> None:
    sc = _scenarios(seed_spec, 2)
    tr = simulate(seed_spec, sc, robust, model=seed_model, horizon=0.5, outputs=201,
                  options=IntegratorOptions(rtol=1e-7, atol=1e-9))
    vdot = lyapunov_derivative(tr, robust, seed_model)
    assert tr.V is not None
    v, dt = tr.V, tr.t[1] - tr.t[0]
    fd = (-v[:, 4:] + 8 * v[:, 3:-1] - 8 * v[:, 1:-3] + v[:, :-4]) / (12 * dt)  # 4th order
    scale = np.abs(vdot).max()
    np.testing.assert_allclose(vdot[:, 2:-2][:, 20:], fd[:, 20:], rtol=0, atol=1e-3 * scale)


def test_monitor_catches_a_too_small_rho2(seed_spec: RobotSpec, seed_model: Any) -> None:
    """||h2|| is of order 1-10 on the seed: rho2 = 0.01 cannot dominate it, rho2 = 1e3 does."""
    sc = _scenarios(seed_spec, 2)
    opts = IntegratorOptions(rtol=1e-4, atol=1e-6)
    small = _controller(seed_spec, seed_model, 0.01)
    tr = simulate(seed_spec, sc, small, model=seed_model, horizon=0.5, outputs=11, options=opts)
    rep = monitor(tr, small, GUARANTEE, model=seed_model)
    h2 = rep.get("h2-bound")
    assert not h2.holds and h2.violations > 0 and h2.first is not None
    assert h2.first.value > h2.first.bound
    assert 0.0 <= h2.first.t <= 0.5 and len(h2.first.state["q"]) == seed_spec.n
    assert set(h2.first.sigma) == set(param_box(seed_spec).names)
    big = _controller(seed_spec, seed_model, 1e3)
    tr2 = simulate(seed_spec, sc, big, model=seed_model, horizon=0.5, outputs=11, options=opts)
    rep2 = monitor(tr2, big, GUARANTEE, model=seed_model)
    assert rep2.get("h2-bound").holds
    assert rep2.get("h2-bound").worst_ratio < 1.0
    # Assumption 2 fails on the seed (c1 < 0): the h1 monitor cannot hold, and says why
    h1 = rep2.get("h1-bound")
    assert not h1.holds and not h1.applicable and "c1" in h1.note
    assert rep2.get("h2-bound").applicable
    from fjm_verify.results import Monitors

    json.dumps(Monitors.model_validate(rep, from_attributes=True).model_dump(mode="json"),
               allow_nan=False)


def test_monitor_operating_set(seed_spec: RobotSpec, seed_model: Any, robust: Any) -> None:
    sc = _scenarios(seed_spec, 1)
    tr = simulate(seed_spec, sc, robust, model=seed_model, horizon=0.3, outputs=4,
                  options=IntegratorOptions(rtol=1e-4, atol=1e-6))
    zmax = float(np.nanmax(tr.znorm))
    tight = Guarantee(d_z=1.0, T_z=0.0, c1=1.0, c2=1.0, z_radius=0.5 * zmax)
    rep = monitor(tr, robust, tight, model=seed_model)
    assert not rep.get("operating-set").holds
    loose = Guarantee(d_z=1.0, T_z=0.0, c1=1.0, c2=1.0, z_radius=2.0 * zmax)
    assert monitor(tr, robust, loose, model=seed_model).get("operating-set").holds


def test_monitor_level_set(seed_spec: RobotSpec, seed_model: Any, robust: Any) -> None:
    """V(z(t)) against the level the uniform bound rests on: a level below the largest V
    seen fails (the scenario and time named), one above holds, none claimed holds."""
    sc = _scenarios(seed_spec, 1)
    tr = simulate(seed_spec, sc, robust, model=seed_model, horizon=0.3, outputs=4,
                  options=IntegratorOptions(rtol=1e-4, atol=1e-6))
    z = tr.z.reshape(-1, tr.z.shape[-1])
    n2 = z.shape[1] // 2
    v = (np.einsum("bi,ij,bj->b", z[:, :n2], robust.P1, z[:, :n2])
         + np.einsum("bi,ij,bj->b", z[:, n2:], robust.P2, z[:, n2:]))
    vmax = float(np.nanmax(v))
    for level, holds in ((0.5 * vmax, False), (2.0 * vmax, True), (math.inf, True)):
        g = Guarantee(d_z=1.0, T_z=0.0, c1=1.0, c2=1.0, v_level=level)
        res = monitor(tr, robust, g, model=seed_model).get("level-set")
        assert res.holds == holds, (level, res.note)
        if not holds:
            assert res.first is not None and res.violations > 0
            assert res.worst_ratio == pytest.approx(2.0, rel=1e-9)


# --------------------------------------------------------------------------------------------
# Search and certificate section
# --------------------------------------------------------------------------------------------

TINY = SearchBudget(vertex_cap=4, initial_vertex_cap=2, piecewise=2, smooth=2, knots=2,
                    population=4, generations=1, outputs=11, rtol=1e-3, atol=1e-5,
                    confirm_rtol=0.0, time_limit=None)


@pytest.fixture(scope="module")
def short_setup() -> tuple[RobotSpec, Any, Any]:
    spec = _short(1.0)
    mdl = build_model(spec)
    return spec, mdl, _controller(spec, mdl, 30.0)


def test_search_is_reproducible(short_setup: tuple[RobotSpec, Any, Any]) -> None:
    spec, mdl, ctrl = short_setup
    a = search(spec, ctrl, GUARANTEE, model=mdl, budget=TINY, seed=7)
    b = search(spec, ctrl, GUARANTEE, model=mdl, budget=TINY, seed=7)
    assert a.scenarios == b.scenarios >= 4 + 2 + 2 + 2 + 4
    np.testing.assert_array_equal(a.scores, b.scores)
    assert a.worst.scenario == b.worst.scenario
    assert a.worst.as_dict() == b.worst.as_dict()
    assert a.methods["vertex"]["count"] == 4 and not a.methods["vertex"]["complete"]
    assert a.methods["optimiser"]["generations_run"] == 1
    c = search(spec, ctrl, GUARANTEE, model=mdl, budget=TINY, seed=8)
    assert not np.array_equal(a.scores, c.scores)


def test_search_section_and_check(short_setup: tuple[RobotSpec, Any, Any]) -> None:
    spec, mdl, ctrl = short_setup
    budget = dataclasses.replace(TINY, confirm_rtol=1e-4)
    g = Guarantee(**(GUARANTEE.__dict__ | {"d_z": 50.0}))
    res = search(spec, ctrl, g, model=mdl, budget=budget, seed=1)
    sec = simulation_section(res)
    for key in ("scenarios", "integrator", "methods", "worst", "baseline", "monitors"):
        assert key in sec
    for key in ("sigma", "x0", "max_z_after_T_z", "ratio_to_d_z", "t_entry"):
        assert key in sec["worst"]
    from fjm_verify.results import Figures, Simulation

    json.dumps(Simulation.model_validate(sec, from_attributes=True).model_dump(mode="json"),
               allow_nan=False)
    figs = {"lambda_min_D": {"samples": [1.0], "alpha": 1.0}, **figures(res)}
    json.dumps(Figures.model_validate(figs, from_attributes=True).model_dump(mode="json"),
               allow_nan=False)
    # the worst case is the largest score, and its confirmation agrees at 1e-4
    assert res.worst.ratio_to_d_z == pytest.approx(float(np.max(res.scores)))
    conf = res.worst.confirmed
    assert conf is not None and conf["status"] == "ok"
    assert conf["ratio_to_d_z"] == pytest.approx(res.worst.ratio_to_d_z, rel=1e-2)
    chk = uub_check(res)
    assert chk["id"] == "simulation-uub" and chk["holds"] is res.uub_holds
    # every trajectory stays in the (generous) ball, but Assumption 2 fails on the seed: the
    # h1 monitor fails, so the check cannot hold
    assert res.worst.ratio_to_d_z < 1.0
    assert not res.uub_holds and "h1-bound" in res.uub_reason
    merged = res.monitors.get("h1-bound")
    assert not merged.applicable and "c1" in merged.note
    assert merged.points == res.scenarios * budget.outputs


def test_uub_fails_without_a_finite_bound(short_setup: tuple[RobotSpec, Any, Any]) -> None:
    spec, mdl, ctrl = short_setup
    g = Guarantee(d_z=math.inf, T_z=math.inf, c1=1.0, c2=0.5, z_radius=10.0)
    budget = dataclasses.replace(TINY, generations=0)
    res = search(spec, ctrl, g, model=mdl, budget=budget, seed=1)
    assert not res.uub_holds and "no finite ultimate bound" in res.uub_reason
    assert math.isnan(res.conservatism)
    assert "last quarter" in res.t_ref_rule
    assert res.methods["optimiser"]["count"] == 0


def test_a_horizon_that_does_not_outlast_the_loop_cannot_hold(
        short_setup: tuple[RobotSpec, Any, Any]) -> None:
    spec, mdl, ctrl = short_setup  # horizon 1 s
    g = Guarantee(**(GUARANTEE.__dict__ | {"d_z": 50.0, "c1": 1.0, "time_constant": 1.0}))
    budget = dataclasses.replace(TINY, generations=0)
    res = search(spec, ctrl, g, model=mdl, budget=budget, seed=1)
    assert not res.uub_holds and "shorter than 3 times" in res.uub_reason
    assert "at least 3 s" in res.uub_reason
    # what was simulated is on record
    sec = simulation_section(res)
    assert sec["horizon"] == 1.0 and sec["integrated"] == res.statuses.get("ok", 0)
    assert sec["steps"]["accepted"] >= sec["steps"]["fewest_per_scenario"] * res.scenarios > 0


def test_search_finds_the_violation_of_a_small_d_z(short_setup: tuple[RobotSpec, Any, Any]
                                                   ) -> None:
    """With d_z far below the trajectories' size the check must fail on the ball itself."""
    spec, mdl, ctrl = short_setup
    g = Guarantee(d_z=1e-3, T_z=0.2, c1=1.0, c2=0.5, z_radius=1e3)
    res = search(spec, ctrl, g, model=mdl, budget=dataclasses.replace(TINY, generations=0),
                 seed=1)
    assert not res.uub_holds and "exceed d_z" in res.uub_reason
    assert res.worst.ratio_to_d_z > 1.0 and res.worst.t_entry == math.inf
    assert res.conservatism > 1.0


@pytest.mark.slow
def test_default_search_on_the_seed(seed_spec: RobotSpec, seed_model: Any) -> None:
    """The default budget sized as the pipeline sizes it: 256 scenarios, every method used,
    all complete within the step budget (rho2 = 60, the spec's)."""
    ctrl = _controller(seed_spec, seed_model, 60.0)
    res = search(seed_spec, ctrl, GUARANTEE, model=seed_model,
                 budget=SearchBudget().sized(seed_spec, 256))
    assert res.scenarios == 256
    assert all(res.methods[k]["count"] > 0 for k in ("vertex", "spec-variation", "piecewise",
                                                     "smooth", "optimiser"))
    assert res.statuses == {"ok": res.scenarios}


def test_unresolvable_loop_stops_after_the_pilot(short_setup: tuple[RobotSpec, Any, Any]
                                                 ) -> None:
    """A closed loop that needs more steps than the budget: the search simulates only the
    pilot, says why, and simulation-uub cannot hold; the budget is a count, not a clock."""
    spec, mdl, ctrl = short_setup
    budget = dataclasses.replace(TINY, max_steps=3, confirm_rtol=1e-4)
    g = Guarantee(**(GUARANTEE.__dict__ | {"d_z": 50.0}))
    res = search(spec, ctrl, g, model=mdl, budget=budget, seed=1)
    assert res.scenarios == 4
    assert dict(res.statuses) == {"max-steps": 4}
    assert res.methods["optimiser"]["count"] == 0
    assert "pilot" in res.methods["optimiser"]["note"]
    assert sum(m["count"] for m in res.methods.values()) == 4
    assert not res.uub_holds and "max-steps" in res.uub_reason
    assert res.worst.confirmed is None
    # the section is a valid part of the certificate, and writes strict JSON
    from fjm_verify.results import Simulation

    part = Simulation.model_validate(simulation_section(res), from_attributes=True)
    json.dumps(part.model_dump(mode="json"), allow_nan=False)


def test_budget_sized_to_the_spec_count(seed_spec: RobotSpec) -> None:
    b = SearchBudget().sized(seed_spec, 256)
    # seed: 64 vertex pairs + 4 spec-variation + 48 random optimiser members + 1 x 64
    # generation leave 76 for the random signals
    assert (b.piecewise, b.smooth) == (38, 38)
    assert b.time_limit is None and b.confirm_time_limit is None


@pytest.mark.slow
def test_single_link_ct_is_certified_with_its_simulation(tmp_path: Path) -> None:
    """The full default run on the certified example: every check holds, simulation-uub
    included, and the search tried the full budget."""
    from click.testing import CliRunner

    from fjm_verify.cli import main

    spec = Path(__file__).resolve().parent.parent / "specs" / "single_link_ct.yaml"
    result = CliRunner().invoke(main, [str(spec), "-q", "--format", "json", "--out",
                                       str(tmp_path)], catch_exceptions=False)
    assert result.exit_code == 0, result.output
    cert = json.loads((tmp_path / "certificate.json").read_text())
    uub = next(c for c in cert["checks"] if c["id"] == "simulation-uub")
    assert uub["holds"] and 0 < uub["value"] < 1
    assert cert["simulation"]["scenarios"] >= 200
