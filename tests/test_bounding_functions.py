"""Bounding functions: a too-small rho is caught with its witness; 'auto' passes its check."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import solve_continuous_lyapunov

from fjm_verify import bounding_functions, control


def _p(kp: float, kv: float) -> np.ndarray:
    a = np.array([[0.0, 1.0], [-kp, -kv]])
    return solve_continuous_lyapunov(a.T, -np.eye(2))


def _block(p: np.ndarray, n: int) -> np.ndarray:
    return np.kron(p, np.eye(n))


def _factory(spec, model):
    ctl = spec.doc.controller
    n = spec.n
    # diagonal gains, equal per joint in these specs: P = P_joint (x) I, permuted to (e, de)
    p1 = _block(_p(ctl.L11[0], ctl.L21[0]), n)
    p2 = _block(_p(ctl.L12[0], ctl.L22[0]), n)
    placeholder = control.RhoFunction("norm2-polynomial", 2, (1.0,), n)

    def make(r1, r2=placeholder):
        return control.build_controller(spec, model, p1, p2, r1, r2)

    return make


def test_too_small_rho1_is_caught_with_its_witness(link_spec, link_model):
    make = _factory(link_spec, link_model)
    small = control.RhoFunction("norm-polynomial", 1, (1.0,), 1)
    rho, chk = bounding_functions.bound_rho1(link_spec, make, 0.7, samples=500, starts=2, seed=0,
                                   given=small)
    assert rho is small and chk.source == "spec"
    assert not chk.holds and chk.ratio > 1
    # the reported ratio is what the witness gives, recomputed independently
    w = chk.witness
    z1 = np.array([w["z"]])
    params = {k: np.array([v]) for k, v in w["sigma"].items()}
    h1 = make(small).h1(z1[:, :1] + link_spec.setpoint, z1[:, 1:], params)
    assert np.linalg.norm(h1) / (0.7 * 1.0) == pytest.approx(chk.ratio, rel=1e-9)


def test_auto_rho1_and_rho2_pass_their_checks(link_spec, link_model):
    make = _factory(link_spec, link_model)
    rho1, chk1 = bounding_functions.bound_rho1(link_spec, make, 0.7, samples=800, starts=2, seed=0,
                                     given=None)
    assert chk1.source == "auto" and chk1.holds and 0 < chk1.ratio <= 1
    assert rho1.kind == "norm-polynomial" and all(c >= 0 for c in rho1.data)
    rho2, chk2 = bounding_functions.bound_rho2(link_spec, make(rho1), 1.0, samples=400, starts=1,
                                     seed=0, given=None)
    assert chk2.holds and chk2.samples == 400
    assert "sigma_rate" not in chk2.witness  # the single link has no time-varying parameter


def test_rates_enter_rho2_for_time_varying_parameters(seed_spec, seed_model):
    make = _factory(seed_spec, seed_model)
    rho1 = control.rho_from_spec(seed_spec, 1)
    sp = bounding_functions._space(seed_spec, 8, with_rates=True)
    assert set(sp.rate_names) == {"links[0].mass", "links[1].mass", "links[0].joint.stiffness",
                                  "links[1].joint.stiffness"}
    # h2 changes with the rate of the parameters (pitfall 2): the jerk contains dsigma/dt
    ctrl = make(rho1)
    z = np.array([[0.1, -0.2, 0.3, 0.1, 0.05, -0.02, 0.1, 0.0]])
    params = {n: np.array([1.0]) for n in sp.names}
    zero = {n: np.array([0.0]) for n in sp.rate_names}
    fast = {n: np.array([0.2]) for n in sp.rate_names}
    a = bounding_functions.w2_norm(ctrl, z, params, zero)
    b = bounding_functions.w2_norm(ctrl, z, params, fast)
    assert abs(a[0] - b[0]) > 1e-6 * max(1.0, a[0])


def test_nonpositive_factor_fails_without_running(link_spec, link_model):
    make = _factory(link_spec, link_model)
    _, chk = bounding_functions.bound_rho1(link_spec, make, -0.5, samples=100, starts=0, seed=0,
                                 given=control.RhoFunction("norm-polynomial", 1, (100.0,), 1))
    assert not chk.holds and chk.samples == 0 and "not positive" in chk.message


# --------------------------------------------------------------------------------------------
# The verdict is sound against the spec's own rho
# --------------------------------------------------------------------------------------------


def _expression(text, n=1):
    return control.RhoFunction("expression", 1, text, n)


def test_rho_negative_on_part_of_the_set_fails_with_its_witness(link_spec, link_model):
    # positive at the loader's probe points (every error variable 0 or +-0.5), negative for
    # |e1| > 1.5; with rho as signed the ratio there is negative and "passed"
    make = _factory(link_spec, link_model)
    rho = _expression("50 - 10*e1**4")
    _, chk = bounding_functions.bound_rho1(link_spec, make, 0.7, samples=1000, starts=2, seed=0,
                                 given=rho)
    assert not chk.holds and "negative" in chk.message
    z = np.array([chk.witness["z"]])
    assert rho(z)[0] < 0  # the witness is where rho is negative


def test_rho_with_a_pole_in_the_set_fails(link_spec, link_model):
    make = _factory(link_spec, link_model)
    rho = _expression("50 + 1/abs(e1 - 0.3)")
    _, chk = bounding_functions.bound_rho1(link_spec, make, 0.7, samples=1000, starts=2, seed=0,
                                 given=rho)
    assert not chk.holds and "pole" in chk.message
    assert abs(chk.witness["z"][0] - 0.3) < 1e-2


def test_dominance_uses_the_magnitude_the_controller_uses():
    w = np.array([1.0, 1.0, 0.0, 2.0])
    rho = np.array([-2.0, 2.0, 0.0, 0.0])
    r = bounding_functions.dominance(w, 0.5, rho)
    assert r.tolist() == [1.0, 1.0, 0.0, np.inf]


def test_a_zero_rho_is_sound_and_fails_only_where_there_is_something_to_dominate(link_spec):
    sp = bounding_functions._space(link_spec, 2, with_rates=False)
    zero = control.RhoFunction("norm-polynomial", 1, (0.0,), 1)
    sound = bounding_functions.rho_soundness("rho1", zero, sp, np.random.default_rng(0), 200, 1)
    assert sound.holds and sound.status == "proven" and sound.low == sound.high == 0.0
    assert bounding_functions.dominance(np.array([0.0, 1e-12]), 1.0,
                                        np.zeros(2)).tolist() == [0.0, np.inf]


def test_a_positive_smooth_rho_is_proven_positive(link_spec):
    sp = bounding_functions._space(link_spec, 2, with_rates=False)
    rho = _expression("1 + e1**2 + de1**2")
    sound = bounding_functions.rho_soundness("rho1", rho, sp, np.random.default_rng(0), 500, 2)
    assert sound.holds and sound.status == "proven"
    assert 0.99 <= sound.low <= 1.0 and sound.high >= 1 + sp.radius**2


@pytest.mark.parametrize("text", [
    # a narrow dip far below zero that no sample or gradient finds (radius about 2e-3)
    "0.76 + 0.86*z1norm - 100*exp(-((e1-3)**2 + de1**2)*1000000)",
    # negative on a strip of width 1e-5
    "(0.76 + 0.86*z1norm)*(1 - 2*max(0, sign(e1 - 3))*max(0, sign(3.00001 - e1)))",
    # slowly growing poles
    "0.76 + 0.86*z1norm + 0.01*abs(log(abs(e1 - 3)))",
    "0.76 + 0.86*z1norm + 0.01/abs(e1 - 3)**0.05",
    # undefined (nan) beyond |e1| = 4 inside the ball of radius 5
    "sqrt(16 - e1**2) + 1",
])
def test_adversarial_rho_is_never_taken_for_a_bounding_function(link_spec, text):
    sp = bounding_functions._space(link_spec, 2, with_rates=False)
    assert sp.radius > 4
    sound = bounding_functions.rho_soundness("rho1", _expression(text), sp,
                                             np.random.default_rng(0),
                                   1000, 2)
    assert not sound.holds and sound.status in ("refuted", "undecided"), sound


def test_finite_rows_isolates_the_rows_the_model_refuses():
    """finite_rows: a batch the model refuses (a non-finite value in any row) is halved until
    the failing rows are alone; they give +inf, every other row its value."""
    from fjm_verify.errors import ModelError, NonFiniteError

    calls = []

    def f(x):
        calls.append(x.shape[0])
        if np.any(x[:, 0] < 0):
            raise NonFiniteError("q: expected finite values")
        return x[:, 0] * 2.0

    x = np.arange(16, dtype=float)[:, None]
    x[[3, 11]] = -1.0
    out = bounding_functions.finite_rows(f, x)
    expect = 2.0 * np.arange(16, dtype=float)
    expect[[3, 11]] = np.inf
    assert np.array_equal(out, expect)
    assert len(calls) <= 1 + 2 * 2 * 4 + 2
    assert np.array_equal(bounding_functions.finite_rows(f, np.ones((4, 1))), 2 * np.ones(4))

    def broken(x):
        raise ModelError("params: parameter arrays have different lengths [3, 5]")

    with pytest.raises(ModelError, match="different lengths"):   # a bug, not a state
        bounding_functions.finite_rows(broken, x)
