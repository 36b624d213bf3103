"""The compiled dynamics kernel (fjm_verify.dynamics_kernel) against its numpy twin.

The numpy kernels of fjm_verify.model are the reference (the tests of test_model.py check them
against closed forms, ∂D/∂q, energy conservation and a second convention); the compiled kernel
must give the same D, Ḋ, C q̇ + G and q̈ to 1e-10 relative on random states and parameters of every
joint kind, with the same shapes, broadcasting and errors.
"""

from __future__ import annotations

import dataclasses
import os
import subprocess
import sys

import numpy as np
import pytest
from test_model import _configs, _model_of, _random_dh_robot, _random_origin_axis_robot

from fjm_verify import dynamics_kernel
from fjm_verify.errors import ModelError
from fjm_verify.model import RobotModel

pytestmark = pytest.mark.skipif(not dynamics_kernel.AVAILABLE,
                                reason=f"no compiled kernel: {dynamics_kernel.UNAVAILABLE_REASON}")

RTOL = 1e-10


def _pair(model: RobotModel) -> tuple[RobotModel, RobotModel]:
    return (dataclasses.replace(model, compiled=True), dataclasses.replace(model, compiled=False))


def _close(a: np.ndarray, b: np.ndarray, size: float = 0.0) -> None:
    """Agreement relative to the size of the reference (entries near 0 are judged on it), or
    to ``size`` when larger (Ḋ of a single joint is 0 up to round-off of D's size)."""
    assert a.shape == b.shape
    scale = max(float(np.max(np.abs(b))), size, 1e-300)
    assert float(np.max(np.abs(a - b))) <= RTOL * scale


def _random_params(model: RobotModel, rng: np.random.Generator, b: int) -> dict[str, np.ndarray]:
    """Every parameter of the model varied per row (±20 %; zeros stay zero)."""
    return {name: model.nominal[name] * rng.uniform(0.8, 1.2, size=b) for name in model.param_names}


MODELS = {
    "DH RPRRPR": lambda: _model_of(_random_dh_robot(np.random.default_rng(21), "RPRRPR")),
    "DH PPR": lambda: _model_of(_random_dh_robot(np.random.default_rng(22), "PPR")),
    "origin-axis RRPRPR": lambda: _model_of(
        _random_origin_axis_robot(np.random.default_rng(23), "RRPRPR")),
    "origin-axis R": lambda: _model_of(_random_origin_axis_robot(np.random.default_rng(24), "R")),
}


@pytest.fixture(scope="module", params=sorted(MODELS))
def model(request: pytest.FixtureRequest) -> RobotModel:
    return MODELS[request.param]()


def test_the_compiled_kernel_agrees_with_numpy_on_random_states(model: RobotModel) -> None:
    """D, C q̇ + G and q̈ at 200 random states, every parameter different in every row."""
    fast, ref = _pair(model)
    rng = np.random.default_rng(1)
    q = _configs(model, rng, 200)
    dq = rng.normal(scale=2.0, size=q.shape)
    theta = q + rng.normal(scale=0.3, size=q.shape)
    params = _random_params(model, rng, 200)
    _close(fast.inertia(q, params), ref.inertia(q, params))
    _close(fast.bias(q, dq, params), ref.bias(q, dq, params))
    _close(fast.acceleration(q, dq, theta, params), ref.acceleration(q, dq, theta, params))
    rhs = rng.normal(size=q.shape)
    _close(fast.solve_inertia(q, rhs, params), ref.solve_inertia(q, rhs, params))
    np.testing.assert_allclose(np.einsum("bij,bj->bi", ref.inertia(q, params),
                                         fast.solve_inertia(q, rhs, params)), rhs, atol=1e-9)
    size = float(np.max(np.abs(ref.inertia(q, params)))) * float(np.max(np.abs(dq)))
    _close(fast.inertia_rate(q, dq, params), ref.inertia_rate(q, dq, params), size)
    # nominal parameters, and one scalar override
    _close(fast.inertia(q), ref.inertia(q))
    _close(fast.inertia_rate(q, dq), ref.inertia_rate(q, dq), size)
    one = {model.param_names[0]: 1.3 * model.nominal[model.param_names[0]]}
    _close(fast.bias(q, dq, one), ref.bias(q, dq, one))
    _close(fast.acceleration(q, dq, theta, one), ref.acceleration(q, dq, theta, one))


def test_the_compiled_kernel_broadcasts_as_the_model_does(model: RobotModel) -> None:
    """One configuration with a batch of parameters, a batch of configurations with one
    parameter row, and no batch at all give the shapes of the numpy path."""
    fast, ref = _pair(model)
    rng = np.random.default_rng(2)
    n = model.n
    q1, dq1 = _configs(model, rng, 1)[0], rng.normal(size=n)
    th1 = q1 + 0.1
    params = _random_params(model, rng, 7)
    for args in [(q1, params), (q1[None], params), (q1,), (_configs(model, rng, 5),)]:
        a, b = fast.inertia(*args), ref.inertia(*args)
        assert a.shape == b.shape
        _close(a, b)
    a, b = fast.acceleration(q1, dq1, th1), ref.acceleration(q1, dq1, th1)
    assert a.shape == b.shape == (n,)
    _close(a, b)
    a = fast.acceleration(q1, dq1, th1, params)
    assert a.shape == (7, n)
    _close(a, ref.acceleration(q1, dq1, th1, params))
    one_row = {k: v[:1] for k, v in params.items()}
    qs = _configs(model, rng, 4)
    _close(fast.bias(qs, np.zeros_like(qs), one_row), ref.bias(qs, np.zeros_like(qs), one_row))


def test_the_compiled_path_refuses_what_the_model_refuses(seed_model: RobotModel) -> None:
    fast, _ = _pair(seed_model)
    q = np.zeros((3, 2))
    with pytest.raises(ModelError, match="links\\[0\\].mass"):
        fast.inertia(q, {"links[0].mass": np.array([1.0, np.nan, 1.0])})
    with pytest.raises(ModelError, match="rotor_inertia"):   # not a slot of the kernel
        fast.inertia(q, {"links[0].joint.rotor_inertia": np.array([1.0, np.inf, 1.0])})
    with pytest.raises(ModelError, match="unknown parameter"):
        fast.inertia(q, {"links[9].mass": 1.0})
    with pytest.raises(ModelError, match="batch sizes disagree"):
        fast.bias(q, q, {"links[0].mass": np.ones(4)})
    with pytest.raises(ModelError, match="different lengths"):
        fast.inertia(q, {"links[0].mass": np.ones(3), "links[1].mass": np.ones(4)})
    with pytest.raises(ModelError, match="theta"):
        fast.acceleration(q, q, np.zeros((3, 5)))
    # integers and lists are read as numbers, as on the numpy path
    np.testing.assert_allclose(fast.inertia(q, {"links[0].mass": [1, 1, 1]}),
                               fast.inertia(q, {"links[0].mass": 1.0}), rtol=0)


def test_a_copy_with_other_nominal_values_packs_its_own_row(seed_model: RobotModel) -> None:
    from types import MappingProxyType

    fast, ref = _pair(seed_model)
    heavier = MappingProxyType({**seed_model.nominal, "links[1].mass": 2.5})
    q = np.array([[0.3, -0.7], [1.0, 0.2]])
    fast.inertia(q)                                   # packs the first model's row
    a = dataclasses.replace(fast, nominal=heavier).inertia(q)
    b = dataclasses.replace(ref, nominal=heavier).inertia(q)
    _close(a, b)
    assert not np.allclose(a, fast.inertia(q))


def test_without_numba_the_model_falls_back_to_numpy() -> None:
    """FJM_VERIFY_COMPILED=0 (or numba missing) leaves the numpy kernels in charge."""
    code = ("from fjm_verify import dynamics_kernel as k, load_spec, build_model; "
            "m = build_model(load_spec('specs/seed_2link.yaml')); "
            "print(k.AVAILABLE, m.compiled, m.acceleration([0.1, 0.2], [0, 0], [0, 0]).shape)")
    env = dict(os.environ, FJM_VERIFY_COMPILED="0")
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    out = subprocess.run([sys.executable, "-c", code], env=env, cwd=root, capture_output=True,
                         text=True, check=True)
    assert out.stdout.split() == ["False", "False", "(2,)"]


def test_the_inertia_rate_is_the_derivative_of_the_inertia(model: RobotModel) -> None:
    """Ḋ (compiled and numpy) against a central difference of D along q̇, whose error is
    about 1e-10 relative here (step 1e-6): an independent check of the formula."""
    rng = np.random.default_rng(5)
    q = _configs(model, rng, 50)
    dq = rng.normal(scale=2.0, size=q.shape)
    params = _random_params(model, rng, 50)
    h = 1e-6
    for m in _pair(model):
        fd = (m.inertia(q + h * dq, params) - m.inertia(q - h * dq, params)) / (2 * h)
        rate = m.inertia_rate(q, dq, params)
        assert float(np.max(np.abs(rate - fd))) <= 1e-7 * max(float(np.max(np.abs(fd))), 1.0)


def test_solve_with_rate_is_two_solves_and_the_inertia_rate(model: RobotModel) -> None:
    """dynamics_kernel.solve_with_rate (one kinematic pass: the compiled u̇1's α̇1, D̄ and Ḋ̄)
    gives what two WANT_SOLVE calls, one WANT_DDOT and one WANT_D give, bit for bit."""
    rng = np.random.default_rng(6)
    q = np.ascontiguousarray(_configs(model, rng, 40))
    dq = rng.normal(scale=2.0, size=q.shape)
    b, db = rng.normal(size=q.shape), rng.normal(size=q.shape)
    pk, par = model._packed, model._parameter_rows(_random_params(model, rng, 40))
    n = model.n
    none3, none2 = np.empty((0, n, n)), np.empty((0, n))
    y, dy = np.empty_like(q), np.empty_like(q)
    dynamics_kernel.solve_with_rate(pk.kind, pk.const, par, q, dq, b, db, y, dy, none3, none3)
    y2, dy2, d2, rate2 = (np.empty_like(q), np.empty_like(q), np.empty((40, n, n)),
                          np.empty((40, n, n)))
    dynamics_kernel.solve_with_rate(pk.kind, pk.const, par, q, dq, b, db, y2, dy2, d2, rate2)
    d_ref = np.empty((40, n, n))
    dynamics_kernel.evaluate(dynamics_kernel.WANT_D, pk.kind, pk.const, par, q, q, q, d_ref,
                             none2, none2)
    y_ref, dy_ref, rate = np.empty_like(q), np.empty_like(q), np.empty((40, n, n))
    dynamics_kernel.evaluate(dynamics_kernel.WANT_SOLVE, pk.kind, pk.const, par, q, q, b,
                             none3, none2, y_ref)
    dynamics_kernel.evaluate(dynamics_kernel.WANT_DDOT, pk.kind, pk.const, par, q, dq, q,
                             rate, none2, none2)
    rhs = np.empty_like(q)
    for r in range(40):
        for i in range(n):
            v = 0.0
            for j in range(n):
                v += rate[r, i, j] * y_ref[r, j]
            rhs[r, i] = db[r, i] - v
    dynamics_kernel.evaluate(dynamics_kernel.WANT_SOLVE, pk.kind, pk.const, par, q, q, rhs,
                             none3, none2, dy_ref)
    assert np.array_equal(y, y_ref) and np.array_equal(dy, dy_ref)
    assert np.array_equal(y2, y) and np.array_equal(dy2, dy)        # D and Ḋ asked for too
    assert np.array_equal(d2, d_ref) and np.array_equal(rate2, rate)
