"""The compiled closed loop (fjm_verify.control_kernel) against its numpy twin.

The numpy closed loop (ClosedLoop with ``compiled=False``: RobustController, RhoFunction and
the model's numpy kernels) is the reference. The compiled one must give the same q̈ to round-off
and the same u, θ̈ to the round-off that the differences of u̇1 (and ü1) amplify, on random
states of the seed and of a random arm, for both structures and both information models, a
repaired nominal model, and a batch shared with the feedback-linearisation baseline; its
bounding-function programs must evaluate as the numpy evaluator does.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import scipy.linalg
from test_model import _random_dh_robot, _spec_text

from fjm_verify import build_model, expr
from fjm_verify import control_kernel as ck
from fjm_verify.control import RhoFunction, build_controller, rho_from_spec
from fjm_verify.feedback_linearisation import build_baseline
from fjm_verify.simulate import ClosedLoop, initial_box, param_box
from fjm_verify.simulate import signals as sg
from fjm_verify.spec import load_spec_text

pytestmark = pytest.mark.skipif(not ck.AVAILABLE, reason="no compiled kernel (numba)")

EXPRESSIONS = [
    "sqrt((1 + 2*e1**2 + 3*de1**2)**2 + (0.5 + e2**2*de2)**2)",
    "abs(e1) + abs(de2) - sign(e2)*2 + min(e1, de1) * max(e2, 3)",
    "exp(-z1norm) + log(1 + z1norm**2) + tanh(e1) + atan(de1) + cos(e2)*sin(de2) + tan(0.1*e1)",
    "1/e1 + sqrt(e2) + log(e1) + e1**0.5 + (-2)**de1",      # IEEE: inf and NaN as numpy
    "c * znorm ** 3 - pi + e",
    "s1 * ds2 + z2norm / (1 + znorm) - s2**2",
    "+".join(["e1*de1"] * 200),
]


def test_programs_evaluate_as_the_numpy_evaluator() -> None:
    names = ck.env_names(2)
    rng = np.random.default_rng(3)
    values = rng.normal(scale=2.0, size=(200, len(names)))
    values[:5, 0] = [0.0, -0.0, np.inf, -1.0, 1e-300]
    stack = np.empty(2000)
    for text in EXPRESSIONS:
        codes, args = expr.program(text, names, {"c": 1.5})
        ref = expr.parse(text)({**{n: values[:, i] for i, n in enumerate(names)}, "c": 1.5})
        ref = np.broadcast_to(np.asarray(ref, dtype=float), (values.shape[0],))
        got = np.array([ck.run_program(codes, args, v, stack) for v in values])
        np.testing.assert_array_equal(np.isnan(got), np.isnan(ref), err_msg=text)
        ok = ~np.isnan(ref)
        np.testing.assert_allclose(got[ok], ref[ok], rtol=1e-14, atol=0, err_msg=text)


def test_a_program_refuses_what_the_whitelist_refuses() -> None:
    for bad in ("__import__('os')", "e1.real", "q1", "e1 if e1 else 0", "e1 % 2"):
        with pytest.raises(expr.ExpressionError):
            expr.program(bad, ck.env_names(2))


@pytest.mark.parametrize("kind", ["norm-polynomial", "norm2-polynomial"])
@pytest.mark.parametrize("subsystem", [1, 2])
def test_polynomial_programs_are_numpy_polyval(kind: str, subsystem: int) -> None:
    n = 3
    rng = np.random.default_rng(4)
    z1, z2 = rng.normal(size=(50, 2 * n)), rng.normal(size=(50, 2 * n))
    rho = RhoFunction(kind, subsystem, (0.5, 2.0, -1.0, 0.25), n)   # type: ignore[arg-type]
    ref = rho(z1, z2 if subsystem == 2 else None)
    codes, args = ck.polynomial_program(rho.data, kind == "norm2-polynomial", n)  # type: ignore
    env, stack = np.empty(4 * n + 4), np.empty(64)
    got = []
    for a, b in zip(z1, z2, strict=True):
        ck._fill_env(a, b, n, env, subsystem == 2)
        got.append(ck.run_program(codes, args, env, stack))
    np.testing.assert_allclose(got, ref, rtol=1e-14)


def _lyap(n: int) -> np.ndarray:
    a = np.block([[np.zeros((n, n)), np.eye(n)], [-np.eye(n), -1.5 * np.eye(n)]])
    return scipy.linalg.solve_continuous_lyapunov(a.T, -np.eye(2 * n))


def _states(spec, model, b: int, seed: int):   # type: ignore[no-untyped-def]
    rng = np.random.default_rng(seed)
    ini = initial_box(spec, model)
    x = ini.state(ini.random(b, rng))
    x += rng.normal(scale=0.3, size=x.shape)          # off the initial set too
    return x, sg.smooth(param_box(spec), b, rng), np.arange(b), rng.uniform(0, 5, b)


def _compare(loop: ClosedLoop, x: np.ndarray, t: np.ndarray, idx: np.ndarray,
             ct: bool = False) -> None:
    """q̈ to 1e-12; u and θ̈ to 1e-10 relative (u̇1 exact in both; seen: 2e-14), also with
    computed torque (ü1 a central difference of the exact u̇1 at steps of 1e-5, which
    divides round-off by about 1e-5; seen: 2e-13)."""
    ref = dataclasses.replace(loop, compiled=False)
    tol_u = 1e-10
    assert any(loop._plan(c) is not None for c in range(len(loop.controllers)))
    params = loop.signals.params(t, idx)
    got = loop.evaluate(x, params, idx)
    want = ref.evaluate(x, params, idx)
    for name, a, b, tol in zip(("q''", "theta''", "u"), got, want, (1e-12, tol_u, tol_u),
                               strict=True):
        scale = np.maximum(np.abs(b).max(axis=0, keepdims=True), 1e-300)
        err = float(np.max(np.abs(a - b) / scale))
        assert err <= tol, f"{name}: {err:.3g}"
    np.testing.assert_allclose(loop.rhs(t, x, idx), ref.rhs(t, x, idx), rtol=tol_u,
                               atol=tol_u * float(np.abs(ref.rhs(t, x, idx)).max()))


@pytest.mark.parametrize("structure", ["robust-only", "computed-torque+robust"])
@pytest.mark.parametrize("information", ["measured", "nominal-model"])
def test_the_seed_closed_loop_compiled_agrees_with_numpy(seed_spec, seed_model, information,
                                                          structure) -> None:
    n = seed_spec.n
    ctrl = build_controller(seed_spec, seed_model, _lyap(n), 2 * _lyap(n),
                            rho_from_spec(seed_spec, 1), rho_from_spec(seed_spec, 2))
    ctrl = dataclasses.replace(ctrl, structure=structure)
    ct = structure != "robust-only"
    x, bank, idx, t = _states(seed_spec, seed_model, 300, 1)
    _compare(ClosedLoop(seed_model, (ctrl,), bank, information), x, t, idx, ct)
    # a repaired nominal model: the controller's D̄ and the acceleration estimate move
    nominal = {"links[0].mass": 1.05, "links[1].joint.stiffness": 1.1}
    rep = build_controller(seed_spec, seed_model, _lyap(n), _lyap(n),
                           rho_from_spec(seed_spec, 1), RhoFunction("norm2-polynomial", 2,
                                                                    (3.0, 0.5), n),
                           nominal=nominal)
    rep = dataclasses.replace(rep, structure=structure)
    _compare(ClosedLoop(seed_model, (rep,), bank, information, controller_nominal=nominal),
             x, t, idx, ct)


def test_a_batch_shared_with_the_baseline_is_split_by_controller(seed_spec, seed_model
                                                                 ) -> None:
    n = seed_spec.n
    ctrl = build_controller(seed_spec, seed_model, _lyap(n), _lyap(n),
                            rho_from_spec(seed_spec, 1), rho_from_spec(seed_spec, 2))
    base = build_baseline(seed_spec, seed_model)
    x, bank, idx, t = _states(seed_spec, seed_model, 40, 2)
    assign = np.arange(40) % 2
    loop = ClosedLoop(seed_model, (ctrl, base), bank, "measured", assign)
    assert loop._plan(0) is not None and loop._plan(1) is not None
    _compare(loop, x, t, idx, ct=True)    # the baseline's b(x) is a second difference


@pytest.mark.parametrize("robot", ["seed", "RPR"])
def test_the_feedback_linearisation_baseline_compiled_agrees_with_numpy(
        seed_spec, seed_model, robot: str) -> None:
    if robot == "seed":
        spec, model = seed_spec, seed_model
    else:
        spec = load_spec_text(_spec_text(_random_dh_robot(np.random.default_rng(32), "RPR"),
                                         "random_RPR"))
        model = build_model(spec)
    x, bank, idx, t = _states(spec, model, 200, 4)
    base = build_baseline(spec, model)
    _compare(ClosedLoop(model, (base,), bank, "measured"), x, t, idx, ct=True)
    # a baseline on another nominal model (the repaired one)
    name = next(p.name for p in spec.parameters if p.role == "mass")
    other = build_baseline(spec, model, nominal={name: 1.1 * model.nominal[name]})
    _compare(ClosedLoop(model, (other,), bank, "measured"), x, t, idx, ct=True)


def test_a_random_arm_with_prismatic_joints() -> None:
    spec = load_spec_text(_spec_text(_random_dh_robot(np.random.default_rng(31), "RPR"),
                                     "random_RPR"))
    model = build_model(spec)
    n = model.n
    ctrl = build_controller(spec, model, _lyap(n), _lyap(n),
                            RhoFunction("norm-polynomial", 1, (0.5, 0.2), n),
                            RhoFunction("norm2-polynomial", 2, (2.0, 0.1, 0.01), n))
    x, bank, idx, t = _states(spec, model, 100, 3)
    _compare(ClosedLoop(model, (ctrl,), bank, "measured"), x, t, idx)


def test_where_the_compiled_loop_does_not_apply_numpy_runs(seed_spec, seed_model) -> None:
    n = seed_spec.n
    ctrl = build_controller(seed_spec, seed_model, _lyap(n), _lyap(n),
                            rho_from_spec(seed_spec, 1), rho_from_spec(seed_spec, 2))
    bank = sg.smooth(param_box(seed_spec), 2, np.random.default_rng(0))
    ct = dataclasses.replace(ctrl, structure="computed-torque+robust")
    assert ClosedLoop(seed_model, (ct,), bank, "measured")._plan(0) is not None
    assert ClosedLoop(seed_model, (ct,), bank, "measured", compiled=False)._plan(0) is None
    # rho1 naming z2 (s1): numpy evaluates it and says what is missing, as before
    odd = dataclasses.replace(ctrl, rho1=RhoFunction("expression", 1, "1 + s1**2", n))
    assert ClosedLoop(seed_model, (odd,), bank, "measured")._plan(0) is None
    off = dataclasses.replace(seed_model, compiled=False)
    assert ClosedLoop(off, (dataclasses.replace(ctrl, model=off),), bank,
                      "measured")._plan(0) is None
    assert math.isfinite(float(ClosedLoop(seed_model, (ctrl,), bank, "measured").rhs(
        np.zeros(2), np.zeros((2, 4 * n)) + 0.1, np.arange(2)).sum()))


def test_a_run_compiles_one_specialisation_per_argument_type() -> None:
    """Every kernel argument is a writable C-contiguous array (dynamics_kernel.kernel_array):
    a read-only one (a frozen P1) compiled a second specialisation, and numba's cache,
    written by two processes at once, then paired one's index entry with the other's code
    and reloaded it on every call (a suite run grew to 23 GB). A fresh process runs a whole
    verification and lists the specialisations it compiled or loaded."""
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    code = (
        "from fjm_verify.spec import load_spec\n"
        "from fjm_verify.pipeline import verify, RunOptions\n"
        "from fjm_verify import control_kernel as ck, dynamics_kernel as dk\n"
        "verify(load_spec('specs/single_link_ct.yaml'), RunOptions(quick=True))\n"
        "ks = [getattr(m, a) for m in (ck, dk) for a in dir(m)\n"
        "      if hasattr(getattr(m, a), 'signatures')]\n"
        "print(sum(len(k.signatures) for k in ks))\n"
        "print([(k.__name__, str(s)) for k in ks for s in k.signatures\n"
        "       if any('readonly' in str(t) for t in s)])\n")
    env = {**__import__("os").environ, "FJM_VERIFY_JOBS": "1"}
    res = subprocess.run([sys.executable, "-c", code], cwd=root, env=env, capture_output=True,
                         text=True, timeout=600, check=False)
    assert res.returncode == 0, res.stderr[-2000:]
    count, readonly = res.stdout.strip().splitlines()[-2:]
    if not ck.AVAILABLE:
        pytest.skip("numba is not installed: nothing is compiled")
    assert int(count) > 0
    assert readonly == "[]", readonly


@pytest.mark.parametrize("structure", ["robust-only", "computed-torque+robust"])
def test_exact_rates_of_a_nonsmooth_bounding_function_at_the_setpoint(seed_spec, seed_model,
                                                                      structure) -> None:
    """ρ1 with sqrt, abs, min/max (one argument a constant) and powers, at states exactly at
    the setpoint (‖z1‖ = 0) and at rest: the compiled closed loop and numpy agree and stay
    finite."""
    n = seed_spec.n
    rho1 = RhoFunction("expression", 1, "1 + sqrt(e1**2 + de2**2) + abs(de1) + max(e2, de1)"
                       " + min(z1norm, 0.5) + z1norm**1.5 + e2**3", n)
    rho2 = RhoFunction("norm2-polynomial", 2, (5.0, 1.0), n)
    ctrl = dataclasses.replace(build_controller(seed_spec, seed_model, _lyap(n), 2 * _lyap(n),
                                                rho1, rho2), structure=structure, eps1=0.05)
    x, bank, idx, t = _states(seed_spec, seed_model, 40, 4)
    x[:5, :n] = ctrl.qd
    x[:10, n:2 * n] = 0.0
    loop = ClosedLoop(seed_model, (ctrl,), bank, "measured")
    params = loop.signals.params(t, idx)
    for a in loop.evaluate(x, params, idx):
        assert np.all(np.isfinite(a))
    _compare(loop, x, t, idx, structure != "robust-only")


@pytest.mark.parametrize("structure", ["robust-only", "computed-torque+robust"])
def test_where_rho1_is_not_differentiable_u1_dot_falls_back_to_the_difference(
        seed_spec, seed_model, structure) -> None:
    """At states where the exact rate of ρ1 is not finite while ρ1 is (sqrt at a tie of max
    at 0, exp(-1/x**2) at 0; de1 = 0 exactly while it moves), u̇1 is the central difference
    of u1 there, in numpy and compiled alike; a ‖z1‖ polynomial at a ‖z1‖ whose square
    underflows stays finite."""
    n = seed_spec.n
    rho1 = RhoFunction("expression", 1, "1 + sqrt(max(de1, 0)) + exp(-1/de1**2) + z1norm", n)
    rho2 = RhoFunction("norm2-polynomial", 2, (5.0, 1.0), n)
    ctrl = dataclasses.replace(build_controller(seed_spec, seed_model, _lyap(n), 2 * _lyap(n),
                                                rho1, rho2), structure=structure, eps1=0.05)
    x, bank, idx, t = _states(seed_spec, seed_model, 30, 5)
    x[:8, n] = 0.0                                      # de1 = 0 (its rate q̈1 is not)
    q, dq = x[:, :n], x[:, n:2 * n]
    ddq = np.random.default_rng(2).normal(size=q.shape)
    u1, rate = ctrl.u1_and_rate(q, dq, ddq)
    assert np.all(np.isfinite(rate[:8]))
    assert np.array_equal(rate[:8], ctrl._u1_rate_by_difference(q[:8], dq[:8], ddq[:8]))
    loop = ClosedLoop(seed_model, (ctrl,), bank, "measured")
    for a in loop.evaluate(x, loop.signals.params(t, idx), idx):
        assert np.all(np.isfinite(a))
    _compare(loop, x, t, idx, structure != "robust-only")
    tiny = dataclasses.replace(ctrl, rho1=RhoFunction("norm-polynomial", 1, (1.0, 2.0), n))
    x2 = x[:2].copy()
    x2[:, :n] = tiny.qd
    x2[:, n:2 * n] = 1e-170
    loop2 = ClosedLoop(seed_model, (tiny,), bank, "measured")
    for a in loop2.evaluate(x2, loop2.signals.params(t[:2], idx[:2]), idx[:2]):
        assert np.all(np.isfinite(a))
    _compare(loop2, x2, t[:2], idx[:2], structure != "robust-only")
