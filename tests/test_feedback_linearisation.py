"""Tests of the feedback-linearisation baseline (fjm_verify/feedback_linearisation.py) and of
the seed comparison built on it (fjm_verify/simulate/compare.py).

Reference: on the nominal plant, Spong's exact linearisation makes every joint error obey
the designed linear ODE e'''' + k3 e''' + k2 e'' + k1 e' + k0 e = 0, whose solution is the
matrix exponential of its companion matrix.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import scipy.linalg

from fjm_verify.control import RhoFunction, build_controller, rho_from_spec
from fjm_verify.errors import ModelError
from fjm_verify.feedback_linearisation import build_baseline, default_poles, gains_from_poles
from fjm_verify.model import build_model
from fjm_verify.results import BaselineComparison, ComparisonFigure
from fjm_verify.simulate import IntegratorOptions, Scenarios, compare_with_baseline, simulate
from fjm_verify.simulate import signals as sg
from fjm_verify.simulate.core import initial_box
from fjm_verify.spec import RobotSpec, load_spec_text

ROOT = Path(__file__).resolve().parents[1]
SEED = ROOT / "specs" / "seed_2link.yaml"


def test_gains_from_poles() -> None:
    np.testing.assert_allclose(gains_from_poles([[-1, -1, -1, -1]]), [[1, 4, 6, 4]])
    # (s+1)(s+2)(s^2+2s+5) = s^4 + 5 s^3 + 13 s^2 + 19 s + 10
    k = gains_from_poles([[-1, -2, -1 + 2j, -1 - 2j]])
    np.testing.assert_allclose(k, [[10, 19, 13, 5]], atol=1e-12)
    with pytest.raises(ModelError, match="left half-plane"):
        gains_from_poles([[-1, -1, -1, 0.5]])
    with pytest.raises(ModelError, match="conjugation"):
        gains_from_poles([[-1, -1, -1 + 1j, -2 - 1j]])
    with pytest.raises(ModelError, match="4 poles"):
        gains_from_poles([[-1, -1, -1]])


def test_default_poles_are_those_of_the_robust_design(seed_spec: RobotSpec) -> None:
    """(s^2 + 2s + 1)^2 for the seed's L11 = L12 = 1, L21 = L22 = 2."""
    np.testing.assert_allclose(default_poles(seed_spec), -np.ones((2, 4)), atol=1e-6)


def _nominal_run(spec: RobotSpec, seed_model: Any, x0: np.ndarray, horizon: float,
                 poles: Any = None, rtol: float = 1e-7) -> tuple[Any, Any]:
    fl = build_baseline(spec, seed_model, poles=poles)
    box = sg.param_box(spec)
    bank = sg.constant(box, np.repeat(box.nominal[None], x0.shape[0], 0), clip=False)
    sc = Scenarios(x0, bank, ("nominal",) * x0.shape[0])
    tr = simulate(spec, sc, fl, model=seed_model, horizon=horizon, outputs=11,
                  options=IntegratorOptions(rtol=rtol, atol=rtol * 1e-2))
    return fl, tr


@pytest.mark.parametrize("poles", [None, [[-2.0, -1.5, -1 + 1j, -1 - 1j]] * 2])
def test_exact_on_the_nominal_plant(seed_spec: RobotSpec, seed_model: Any, poles: Any) -> None:
    """Zero uncertainty (true parameters = the nominal ones, biased nominal included): each
    joint's error follows the designed linear dynamics to integration accuracy."""
    n = seed_spec.n
    x0 = np.zeros((2, 4 * n))
    x0[:, :n] = seed_spec.setpoint + np.array([[-0.5, 0.3], [0.2, -0.4]])
    x0[:, n:2 * n] = [[0.1, -0.2], [0.0, 0.3]]
    x0[:, 2 * n:3 * n] = x0[:, :n] + [[0.05, -0.02], [0.0, 0.01]]
    fl, tr = _nominal_run(seed_spec, seed_model, x0, 1.0, poles)
    assert tr.status == ("ok", "ok")
    n = seed_spec.n
    acc, jerk, _ = fl.derivatives(x0[:, :n], x0[:, n:2 * n], x0[:, 2 * n:3 * n], x0[:, 3 * n:])
    for s in range(2):
        for i in range(n):
            k = fl.gains[i]
            a = np.array([[0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1], -k])
            e0 = np.array([x0[s, i] - seed_spec.setpoint[i], x0[s, n + i], acc[s, i], jerk[s, i]])
            lin = np.array([(scipy.linalg.expm(a * t) @ e0)[0] for t in tr.t])
            err = tr.q[s, :, i] - seed_spec.setpoint[i]
            np.testing.assert_allclose(err, lin, rtol=0, atol=1e-6)


def test_not_exact_under_uncertainty(seed_spec: RobotSpec, seed_model: Any) -> None:
    """With the true (biased-away) parameters the linear dynamics are no longer exact."""
    n = seed_spec.n
    x0 = np.zeros((1, 4 * n))
    x0[:, :n] = seed_spec.setpoint + np.array([-0.5, 0.3])
    x0[:, 2 * n:3 * n] = x0[:, :n]
    fl = build_baseline(seed_spec, seed_model)
    box = sg.param_box(seed_spec)
    sc = Scenarios(x0, sg.constant(box, box.upper[None]), ("upper",))
    tr = simulate(seed_spec, sc, fl, model=seed_model, horizon=1.0, outputs=11,
                  options=IntegratorOptions(rtol=1e-5, atol=1e-7))
    _, ref = _nominal_run(seed_spec, seed_model, x0, 1.0, rtol=1e-5)
    assert np.abs(tr.q[0] - ref.q[0]).max() > 1e-3


def test_baseline_uses_only_the_nominal_model(seed_spec: RobotSpec, seed_model: Any) -> None:
    """The torque does not depend on a measured acceleration (it is ignored)."""
    fl = build_baseline(seed_spec, seed_model)
    rng = np.random.default_rng(0)
    q, dq, th, dth = (rng.standard_normal((3, 2)) for _ in range(4))
    u1 = fl.u(q, dq, th, dth, rng.standard_normal((3, 2)))
    u2 = fl.u(q, dq, th, dth, None)
    np.testing.assert_array_equal(u1, u2)
    alt = build_baseline(seed_spec, seed_model, nominal={"links[0].joint.stiffness": 1.0})
    assert alt.kbar[0] == 1.0 and np.abs(alt.u(q, dq, th, dth) - u1).max() > 1e-6


def test_seed_comparison_structure(seed_spec: RobotSpec) -> None:
    """Short horizon, one initial state: the comparison's numbers and figure layout."""
    text = SEED.read_text().replace("horizon: 20.0", "horizon: 2.0")
    spec = load_spec_text(text, "seed_short.yaml")
    mdl = build_model(spec)
    ctl = spec.doc.controller

    def lyap(lp: list[float], lv: list[float]) -> np.ndarray:
        a = np.block([[np.zeros((2, 2)), np.eye(2)], [-np.diag(lp), -np.diag(lv)]])
        return scipy.linalg.solve_continuous_lyapunov(a.T, -np.eye(4))

    ctrl = build_controller(spec, mdl, lyap(ctl.L11, ctl.L21), lyap(ctl.L12, ctl.L22),
                            rho_from_spec(spec, 1), RhoFunction("norm2-polynomial", 2, (30.0,), 2))
    ini = initial_box(spec)
    cmp = compare_with_baseline(spec, ctrl, model=mdl, initial=[[-1, 1, 0, 0, 0, 0, 0, 0]],
                                assumptions=["rho2 = 30 (test)"])
    assert cmp.robust.status == ("ok",) and cmp.baseline.status == ("ok",)
    assert cmp.assumptions[0] == "rho2 = 30 (test)"
    assert cmp.reproduces == (cmp.robust.steady_state_error < cmp.baseline.steady_state_error
                              and cmp.robust.settling_time < cmp.baseline.settling_time)
    fig = cmp.figure()
    t = fig["t"]
    for name in ("robust", "baseline"):
        for key in ("q_err", "dq", "theta_err", "dtheta", "u"):
            assert len(fig[name][key]) == 2 and all(len(s) == len(t) for s in fig[name][key])
    # the series start at the initial state
    x0 = ini.state(np.array([[-1, 1, 0, 0, 0, 0, 0, 0]]))[0]
    np.testing.assert_allclose([s[0] for s in fig["robust"]["q_err"]], x0[:2] - spec.setpoint)
    # both enter the certificate as its typed parts, which write strict JSON
    part = BaselineComparison.model_validate(cmp.as_dict())
    json.dumps(part.model_dump(mode="json"), allow_nan=False)
    json.dumps(ComparisonFigure.model_validate(fig).model_dump(mode="json"), allow_nan=False)
