"""Tests of the model stage (fjm_verify/model.py): Spong's elastic-joint dynamics.

References used here: the seed paper's closed forms (60)-(63) for its 2-link arm, the
PUMA 560 values stated by the Robotics Toolbox for Python (tests/data/README.md), and
properties any correct rigid-body model has (Ḋ − 2C skew-symmetric, Christoffel symbols
from ∂D/∂q, energy conservation, convention independence).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from scipy.integrate import solve_ivp

import fjm_verify.model as model_mod
from fjm_verify import build_model, load_spec
from fjm_verify.errors import ModelError, SpecError
from fjm_verify.model import RobotModel
from fjm_verify.spec import load_spec_text

ROOT = Path(__file__).resolve().parents[1]
SPECS = ROOT / "specs"
DATA = Path(__file__).resolve().parent / "data"


# --------------------------------------------------------------------------------------------
# Fixtures and helpers
# --------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def seed() -> RobotModel:
    return build_model(load_spec(SPECS / "seed_2link.yaml"))


@pytest.fixture(scope="module")
def single() -> RobotModel:
    return build_model(load_spec(SPECS / "single_link.yaml"))


@pytest.fixture(scope="module")
def puma() -> RobotModel:
    return build_model(load_spec(SPECS / "puma560.yaml"))


_CONTROLLER_TAIL = """
controller:
  L11: {ones}
  L21: {ones}
  L12: {ones}
  L22: {ones}
  eps1: 1.0
  eps2: 1.0
  Q1: identity
  Q2: identity
  setpoint: {zeros}
  region: {{operating: {{z_radius: 1.0}}}}
"""


def _spec_text(robot: dict[str, Any], name: str) -> str:
    n = len(robot["links"])
    head = yaml.safe_dump({"format": "fjm-verify/spec/1", "name": name, "robot": robot},
                          sort_keys=False)
    return head + _CONTROLLER_TAIL.format(ones=[1.0] * n, zeros=[0.0] * n)


def _random_rotation(rng: np.random.Generator) -> np.ndarray:
    qr, r = np.linalg.qr(rng.normal(size=(3, 3)))
    qr = qr * np.sign(np.diag(r))
    if np.linalg.det(qr) < 0:
        qr[:, 0] = -qr[:, 0]
    return qr


def _random_inertia(rng: np.random.Generator, mass: float) -> dict[str, float]:
    """Inertia of a random solid box, rotated: positive definite, triangle inequality holds."""
    a, b, c = rng.uniform(0.05, 0.4, size=3)
    principal = mass / 12 * np.array([b * b + c * c, a * a + c * c, a * a + b * b])
    rot = _random_rotation(rng)
    t = rot @ np.diag(principal) @ rot.T
    return {"xx": float(t[0, 0]), "yy": float(t[1, 1]), "zz": float(t[2, 2]),
            "xy": float(t[0, 1]), "xz": float(t[0, 2]), "yz": float(t[1, 2])}


def _random_link(rng: np.random.Generator, joint: dict[str, Any]) -> dict[str, Any]:
    mass = float(rng.uniform(0.5, 3.0))
    joint = dict(joint, stiffness=float(rng.uniform(50, 150)),
                 rotor_inertia=float(rng.uniform(0.05, 0.2)))
    if joint["type"] == "prismatic":
        joint["range"] = [-0.3, 0.4]
    return {"joint": joint, "mass": mass,
            "com": [float(x) for x in rng.uniform(-0.2, 0.2, size=3)],
            "inertia": _random_inertia(rng, mass)}


def _random_dh_robot(rng: np.random.Generator, types: str) -> dict[str, Any]:
    links = []
    for t in types:
        dh: dict[str, float] = {"a": float(rng.uniform(-0.5, 0.5)),
                                "alpha": float(rng.uniform(-np.pi, np.pi)),
                                "offset": float(rng.uniform(-1, 1))}
        if t == "R":
            dh["d"] = float(rng.uniform(-0.3, 0.3))
            links.append(_random_link(rng, {"type": "revolute", "dh": dh}))
        else:
            dh["theta"] = float(rng.uniform(-np.pi, np.pi))
            links.append(_random_link(rng, {"type": "prismatic", "dh": dh}))
    g = rng.normal(size=3)
    return {"name": f"random DH {types}", "convention": "dh",
            "gravity": [float(x) for x in 9.81 * g / np.linalg.norm(g)], "links": links}


def _random_origin_axis_robot(rng: np.random.Generator, types: str) -> dict[str, Any]:
    links = []
    for t in types:
        joint = {"type": "revolute" if t == "R" else "prismatic",
                 "origin": {"xyz": [float(x) for x in rng.uniform(-0.4, 0.4, size=3)],
                            "rpy": [float(x) for x in rng.uniform(-np.pi, np.pi, size=3)]},
                 # deliberately not unit length: the model must normalise it
                 "axis": [float(x) for x in rng.normal(size=3) * rng.uniform(0.5, 3.0)]}
        links.append(_random_link(rng, joint))
    g = rng.normal(size=3)
    return {"name": f"random origin-axis {types}", "convention": "origin-axis",
            "gravity": [float(x) for x in 9.81 * g / np.linalg.norm(g)], "links": links}


def _model_of(robot: dict[str, Any], name: str = "random") -> RobotModel:
    return build_model(load_spec_text(_spec_text(robot, name)))


@pytest.fixture(scope="module")
def random_dh() -> RobotModel:
    return _model_of(_random_dh_robot(np.random.default_rng(11), "RPRRPR"))


@pytest.fixture(scope="module")
def random_oa() -> RobotModel:
    return _model_of(_random_origin_axis_robot(np.random.default_rng(12), "RRPRPR"))


def _configs(model: RobotModel, rng: np.random.Generator, size: int) -> np.ndarray:
    lo = np.array([-0.3 if t == "prismatic" else -np.pi for t in model.joint_types])
    hi = np.array([0.4 if t == "prismatic" else np.pi for t in model.joint_types])
    return rng.uniform(lo, hi, size=(size, model.n))


def _rpy_of(r: np.ndarray) -> list[float]:
    """Roll, pitch, yaw with r = Rz(yaw) Ry(pitch) Rx(roll)."""
    pitch = math.atan2(-r[2, 0], math.hypot(r[0, 0], r[1, 0]))
    return [math.atan2(r[2, 1], r[2, 2]), pitch, math.atan2(r[1, 0], r[0, 0])]


def _rz(t: float) -> np.ndarray:
    c, s = math.cos(t), math.sin(t)
    return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])


def _rx(t: float) -> np.ndarray:
    c, s = math.cos(t), math.sin(t)
    return np.array([[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1.0]])


def _tr(x: float, y: float, z: float) -> np.ndarray:
    out = np.eye(4)
    out[:3, 3] = [x, y, z]
    return out


def _dh_to_origin_axis(robot: dict[str, Any]) -> dict[str, Any]:
    """The same physical arm in the origin-axis convention (independent of the model code).

    With standard DH, frame_i = frame_{i-1} Rz(θ) Tz(d) Tx(a) Rx(α). Let link i's origin-axis
    frame be frame_{i-1} P_i Motion(q_i) where P_i = Rz(offset) for a revolute joint and
    Rz(θ) Tz(offset) for a prismatic one (axis z in both cases); then frame_i = L_i X_i with
    X_i = Tz(d) Tx(a) Rx(α) (revolute) or Tx(a) Rx(α) (prismatic), the next joint frame is
    L_i X_i P_{i+1}, and link i's com and inertia move into L_i by X_i.
    """
    links = []
    x_prev = np.eye(4)
    for link in robot["links"]:
        j = link["joint"]
        dh = j["dh"]
        if j["type"] == "revolute":
            p = _rz(dh["offset"])
            x = _tr(0, 0, dh.get("d", 0.0)) @ _tr(dh["a"], 0, 0) @ _rx(dh["alpha"])
        else:
            p = _rz(dh.get("theta", 0.0)) @ _tr(0, 0, dh["offset"])
            x = _tr(dh["a"], 0, 0) @ _rx(dh["alpha"])
        origin = x_prev @ p
        c = x[:3, :3] @ np.asarray(link["com"]) + x[:3, 3]
        inert = link["inertia"]
        t = np.array([[inert.get("xx", 0.0), inert.get("xy", 0.0), inert.get("xz", 0.0)],
                      [inert.get("xy", 0.0), inert.get("yy", 0.0), inert.get("yz", 0.0)],
                      [inert.get("xz", 0.0), inert.get("yz", 0.0), inert.get("zz", 0.0)]])
        t = x[:3, :3] @ t @ x[:3, :3].T
        new_joint = {k: v for k, v in j.items() if k != "dh"}
        new_joint["origin"] = {"xyz": [float(v) for v in origin[:3, 3]],
                               "rpy": _rpy_of(origin[:3, :3])}
        new_joint["axis"] = [0.0, 0.0, 1.0]
        links.append({"joint": new_joint, "mass": link["mass"], "com": [float(v) for v in c],
                      "inertia": {"xx": float(t[0, 0]), "yy": float(t[1, 1]),
                                  "zz": float(t[2, 2]), "xy": float(t[0, 1]),
                                  "xz": float(t[0, 2]), "yz": float(t[1, 2])}})
        x_prev = x
    return {"name": robot["name"] + " as origin-axis", "convention": "origin-axis",
            "gravity": robot["gravity"], "links": links}


def _ddot_fd(model: RobotModel, q: np.ndarray, dq: np.ndarray, h: float = 1e-4,
             params: Any = None) -> np.ndarray:
    """Ḋ = dD/dt along q̇ by a 4th-order central difference (independent of the model's Ḋ)."""
    def d(t: float) -> np.ndarray:
        return model.inertia(q + t * dq, params)
    return (-d(2 * h) + 8 * d(h) - 8 * d(-h) + d(-2 * h)) / (12 * h)


def _christoffel_fd(model: RobotModel, q: np.ndarray, dq: np.ndarray,
                    h: float = 1e-4) -> np.ndarray:
    """C from the definition C_kj = Σ_i ½ (∂_i D_kj + ∂_j D_ki − ∂_k D_ij) q̇_i, with ∂D/∂q
    by 4th-order central differences; q, dq of shape (B, n)."""
    n = model.n
    dd = []
    for i in range(n):
        e = np.zeros(n)
        e[i] = 1.0
        dd.append(_ddot_fd(model, q, np.broadcast_to(e, q.shape), h))
    dd_arr = np.stack(dd, axis=1)                      # (B, i, k, j) = ∂_i D_kj
    term1 = np.einsum("bikj,bi->bkj", dd_arr, dq)
    term2 = np.einsum("bjki,bi->bkj", dd_arr, dq)
    term3 = np.einsum("bkij,bi->bkj", dd_arr, dq)
    return 0.5 * (term1 + term2 - term3)


# --------------------------------------------------------------------------------------------
# 1. The seed's closed forms (60)-(63)
# --------------------------------------------------------------------------------------------


def _seed_params(rng: np.random.Generator, size: int) -> dict[str, np.ndarray]:
    """Masses within the spec's range; the geometric and inertial values (fixed numbers in
    the spec) perturbed by ±20 % to exercise every parameter path: (60)-(63) hold for any."""
    def around(x: float) -> np.ndarray:
        return x * rng.uniform(0.8, 1.2, size)
    return {
        "links[0].mass": rng.uniform(0.8, 1.2, size),
        "links[1].mass": rng.uniform(0.8, 1.2, size),
        "links[1].joint.origin.xyz[0]": around(1.0),      # l1
        "links[0].com[0]": around(0.5),                   # lc1
        "links[1].com[0]": around(0.5),                   # l2 (link-2 com distance)
        "links[0].inertia.zz": around(1.0),               # I1
        "links[1].inertia.zz": around(1.0),               # I2
        "gravity[0]": around(1.0),                        # g
    }


def test_seed_closed_forms_60_to_63(seed: RobotModel) -> None:
    rng = np.random.default_rng(1)
    size = 64
    q = rng.uniform(-np.pi, np.pi, (size, 2))
    dq = rng.uniform(-3, 3, (size, 2))
    p = _seed_params(rng, size)
    m1, m2 = p["links[0].mass"], p["links[1].mass"]
    l1, lc1, l2 = p["links[1].joint.origin.xyz[0]"], p["links[0].com[0]"], p["links[1].com[0]"]
    i1, i2, g = p["links[0].inertia.zz"], p["links[1].inertia.zz"], p["gravity[0]"]
    # (61)
    a11 = m2 * l1 * l2
    a12 = m2 * (l1**2 + l2**2) + m1 * lc1**2 + i1 + i2
    a22 = m2 * l2**2 + i2
    c2 = np.cos(q[:, 1])
    d_ref = np.empty((size, 2, 2))
    d_ref[:, 0, 0] = 2 * a11 * c2 + a12
    d_ref[:, 0, 1] = d_ref[:, 1, 0] = a11 * c2 + a22
    d_ref[:, 1, 1] = a22
    np.testing.assert_allclose(seed.inertia(q, p), d_ref, rtol=1e-12, atol=1e-12)
    # (63)
    s1, s12 = np.sin(q[:, 0]), np.sin(q[:, 0] + q[:, 1])
    g_ref = np.stack([(m1 * lc1 + m2 * l1) * g * s1 + m2 * l2 * g * s12, m2 * l2 * g * s12], -1)
    np.testing.assert_allclose(seed.gravity(q, p), g_ref, rtol=1e-12, atol=1e-12)
    # (60): C q̇ of the standard model, h = m2 l1 l2 sin q2. The printed matrix (with the
    # column separator of its first row restored, see docs/model.md) is the Christoffel one.
    h = a11 * np.sin(q[:, 1])
    c_ref = np.zeros((size, 2, 2))
    c_ref[:, 0, 0] = -h * dq[:, 1]
    c_ref[:, 0, 1] = -h * (dq[:, 0] + dq[:, 1])
    c_ref[:, 1, 0] = h * dq[:, 0]
    c = seed.coriolis(q, dq, p)
    np.testing.assert_allclose(np.einsum("bij,bj->bi", c, dq),
                               np.einsum("bij,bj->bi", c_ref, dq), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(c, c_ref, rtol=1e-12, atol=1e-12)
    # (62): the entry bounds hold for each sample's parameters
    d = seed.inertia(q, p)
    assert np.all(np.abs(d[:, 0, 0]) <= 2 * a11 + a12 + 1e-12)
    assert np.all(np.abs(d[:, 0, 1]) <= a11 + a22 + 1e-12)
    assert np.all(np.abs(d[:, 1, 1]) <= a22 + 1e-12)


def test_seed_rotor_and_stiffness(seed: RobotModel) -> None:
    k = np.array([0.9, 1.1])
    j = seed.rotor_inertia()
    np.testing.assert_allclose(j, np.diag([0.25, 0.25]), rtol=0, atol=0)  # nominal (biased)
    kk = seed.stiffness({"links[0].joint.stiffness": k, "links[1].joint.stiffness": 1.2})
    assert kk.shape == (2, 2, 2)
    np.testing.assert_allclose(kk[:, 0, 0], k, rtol=0, atol=0)
    np.testing.assert_allclose(kk[:, 1, 1], [1.2, 1.2], rtol=0, atol=0)
    assert np.all(kk[:, 0, 1] == 0) and np.all(kk[:, 1, 0] == 0)


# --------------------------------------------------------------------------------------------
# 2. Ḋ − 2C skew-symmetric; C is the Christoffel matrix; bias = C q̇ + G
# --------------------------------------------------------------------------------------------

MODELS = ["seed", "single", "puma", "random_dh", "random_oa"]


@pytest.mark.parametrize("name", MODELS)
def test_ddot_minus_2c_is_skew(name: str, request: pytest.FixtureRequest) -> None:
    model: RobotModel = request.getfixturevalue(name)
    rng = np.random.default_rng(2)
    q = _configs(model, rng, 16)
    dq = rng.uniform(-2, 2, q.shape)
    ddot = _ddot_fd(model, q, dq)
    n_mat = ddot - 2 * model.coriolis(q, dq)
    # the size of Ḋ's entries is |D| |q̇| / (length scale 1); FD rounding is ~1e-12 of it
    scale = np.abs(model.inertia(q)).max() * np.abs(dq).max()
    np.testing.assert_allclose(n_mat + np.swapaxes(n_mat, 1, 2), 0.0, rtol=0,
                               atol=1e-8 * scale)
    # and the skew part is not trivially zero (the test could fail)
    assert np.abs(n_mat).max() > 1e-3 * scale or model.n == 1


@pytest.mark.parametrize("name", ["seed", "puma", "random_dh", "random_oa"])
def test_coriolis_is_christoffel(name: str, request: pytest.FixtureRequest) -> None:
    model: RobotModel = request.getfixturevalue(name)
    rng = np.random.default_rng(3)
    q = _configs(model, rng, 8)
    dq = rng.uniform(-2, 2, q.shape)
    c = model.coriolis(q, dq)
    c_fd = _christoffel_fd(model, q, dq)
    scale = np.abs(model.inertia(q)).max() * np.abs(dq).max()
    np.testing.assert_allclose(c, c_fd, rtol=0, atol=1e-8 * scale)
    # the Christoffel form is the unique C with C(q, x) y = C(q, y) x
    x, y = rng.normal(size=q.shape), rng.normal(size=q.shape)
    lhs = np.einsum("bij,bj->bi", model.coriolis(q, x), y)
    rhs = np.einsum("bij,bj->bi", model.coriolis(q, y), x)
    np.testing.assert_allclose(lhs, rhs, rtol=1e-10, atol=1e-12 * np.abs(lhs).max())


@pytest.mark.parametrize("name", MODELS)
def test_bias_energy_and_gravity_consistent(name: str, request: pytest.FixtureRequest) -> None:
    """RNEA bias = C q̇ + G; KE = ½ q̇ᵀ D q̇; G = ∂P/∂q (central differences of P)."""
    model: RobotModel = request.getfixturevalue(name)
    rng = np.random.default_rng(4)
    q = _configs(model, rng, 16)
    dq = rng.uniform(-2, 2, q.shape)
    c, g, d = model.coriolis(q, dq), model.gravity(q), model.inertia(q)
    bias = model.bias(q, dq)
    np.testing.assert_allclose(bias, np.einsum("bij,bj->bi", c, dq) + g, rtol=1e-10,
                               atol=1e-11 * np.abs(bias).max())
    ke = model.kinetic_energy(q, dq)
    np.testing.assert_allclose(ke, 0.5 * np.einsum("bi,bij,bj->b", dq, d, dq), rtol=1e-12)
    h = 1e-5
    grad = np.empty_like(q)
    for k in range(model.n):
        e = np.zeros(model.n)
        e[k] = h
        grad[:, k] = (model.potential_energy(q + e) - model.potential_energy(q - e)) / (2 * h)
    np.testing.assert_allclose(g, grad, rtol=0, atol=1e-7 * (np.abs(g).max() + 1.0))


def test_conventions_agree_on_the_same_arm() -> None:
    """A random DH arm (revolute and prismatic) and its origin-axis transcription give the
    same D, C and G: both conventions place frames, axes, com and inertia consistently."""
    rng = np.random.default_rng(5)
    robot = _random_dh_robot(rng, "RRPRPR")
    dh_model = _model_of(robot, "dh")
    oa_model = _model_of(_dh_to_origin_axis(robot), "oa")
    q = _configs(dh_model, rng, 32)
    dq = rng.uniform(-2, 2, q.shape)
    np.testing.assert_allclose(oa_model.inertia(q), dh_model.inertia(q), rtol=1e-10,
                               atol=1e-12)
    np.testing.assert_allclose(oa_model.coriolis(q, dq), dh_model.coriolis(q, dq),
                               rtol=1e-10, atol=1e-11)
    np.testing.assert_allclose(oa_model.gravity(q), dh_model.gravity(q), rtol=1e-10,
                               atol=1e-11)


# --------------------------------------------------------------------------------------------
# 3. Energy conservation of the full elastic-joint model, u = 0
# --------------------------------------------------------------------------------------------


def _total_energy(model: RobotModel, x: np.ndarray, params: Any) -> np.ndarray:
    n = model.n
    q, dq, th, dth = x[:, :n], x[:, n:2 * n], x[:, 2 * n:3 * n], x[:, 3 * n:]
    k = np.diag(model.stiffness(params))
    j = np.diag(model.rotor_inertia(params))
    spring = 0.5 * np.sum(k * (q - th) ** 2, axis=1)
    rotor = 0.5 * np.sum(j * dth**2, axis=1)
    return (model.kinetic_energy(q, dq, params) + model.potential_energy(q, params)
            + spring + rotor)


def _simulate_energy_drift(model: RobotModel, x0: np.ndarray, horizon: float,
                           params: Any = None, rtol: float = 1e-11) -> float:
    n = model.n
    k = model.stiffness(params)
    jinv = np.linalg.inv(model.rotor_inertia(params))

    def rhs(_t: float, x: np.ndarray) -> np.ndarray:
        q, dq, th, dth = x[:n], x[n:2 * n], x[2 * n:3 * n], x[3 * n:]
        spring = k @ (q - th)
        ddq = np.linalg.solve(model.inertia(q, params), -model.bias(q, dq, params) - spring)
        ddth = jinv @ spring           # J θ̈ + K (θ − q) = u = 0
        return np.concatenate([dq, ddq, dth, ddth])

    sol = solve_ivp(rhs, (0.0, horizon), x0, method="DOP853", rtol=rtol, atol=0.1 * rtol,
                    dense_output=False, t_eval=np.linspace(0.0, horizon, 201))
    assert sol.success, sol.message
    e = _total_energy(model, sol.y.T, params)
    # Normalise by the exchangeable energy at t = 0 (kinetic + elastic + rotor), which does
    # not depend on the arbitrary datum of the potential energy.
    e0 = e[0] - float(model.potential_energy(x0[:n], params))
    assert e0 > 0
    # energy really moved between links, springs and rotors (the test could fail)
    ke = model.kinetic_energy(sol.y[:n].T, sol.y[n:2 * n].T, params)
    assert np.ptp(ke) > 0.1 * e0
    return float(np.abs(e - e[0]).max() / e0)


def test_energy_conserved_seed(seed: RobotModel) -> None:
    params = {"links[0].mass": 1.1, "links[1].mass": 0.9, "links[0].joint.stiffness": 1.2,
              "links[1].joint.stiffness": 0.8}
    x0 = np.array([2.5, -1.0, 0.5, 1.5, 2.0, -0.5, 0.0, 0.0])
    drift = _simulate_energy_drift(seed, x0, 5.0, params)
    assert drift < 1e-6


def test_energy_conserved_puma560(puma: RobotModel) -> None:
    # The spec's wrist springs with link 6's tiny inertia (4e-5 kg m^2) give link-side modes
    # near 3500 rad/s; conservation does not depend on K, so K is lowered here to keep an
    # explicit integrator fast (fastest mode about 50 rad/s). D, C, G, J are the spec's
    # nominal ones.
    params = {f"links[{i}].joint.stiffness": k
              for i, k in enumerate([50.0, 50.0, 20.0, 0.1, 0.1, 0.1])}
    rng = np.random.default_rng(6)
    q0 = np.array([0.0, np.pi / 4, np.pi, 0.0, np.pi / 4, 0.0]) + rng.uniform(-0.3, 0.3, 6)
    x0 = np.concatenate([q0, rng.uniform(-1, 1, 6), q0 + rng.uniform(-0.05, 0.05, 6),
                         rng.uniform(-1, 1, 6)])
    drift = _simulate_energy_drift(puma, x0, 2.0, params, rtol=1e-9)
    assert drift < 1e-6


# --------------------------------------------------------------------------------------------
# 4. PUMA 560 against independently published numbers
# --------------------------------------------------------------------------------------------


def test_puma560_against_robotics_toolbox(puma: RobotModel) -> None:
    """D + diag(Jm G²), G and C at qn as stated by the Robotics Toolbox for Python's tests
    (tests/data/README.md). The reference is printed to 4 decimals, so the tolerance is
    half a unit of the last printed digit (5e-5) plus floating-point slack: a model error
    larger than the rounding of the published value fails."""
    ref = json.loads((DATA / "puma560_toolbox_qn.json").read_text())
    # The toolbox's own parameter values where the spec had to differ (see specs/puma560.yaml)
    params = dict(ref["published_parameters_differing_from_spec"])
    q, dq = np.array(ref["q"]), np.array(ref["dq"])
    armature = np.array(ref["motor_inertia_Jm"]) * np.array(ref["gear_ratio_G"]) ** 2
    atol = 0.5 * 10.0 ** -ref["decimals"] + 1e-9
    np.testing.assert_allclose(puma.rotor_inertia().diagonal(), armature, rtol=0, atol=1e-5)
    d = puma.inertia(q, params) + np.diag(armature)
    np.testing.assert_allclose(d, ref["inertia_with_armature"], rtol=0, atol=atol)
    np.testing.assert_allclose(puma.gravity(q, params), ref["gravload"], rtol=0, atol=atol)
    np.testing.assert_allclose(puma.coriolis(q, dq, params), ref["coriolis"], rtol=0, atol=atol)
    # The spec's physical repair of link 3's inertia moves D by a visible, bounded amount.
    delta = np.abs(puma.inertia(q) - puma.inertia(q, params)).max()
    assert 1e-4 < delta <= 0.0075 + 1e-12


# --------------------------------------------------------------------------------------------
# 5. Shapes, broadcasting, errors, symmetry, positive definiteness, prismatic bounds
# --------------------------------------------------------------------------------------------


def test_shapes_and_broadcasting(puma: RobotModel) -> None:
    rng = np.random.default_rng(7)
    n = puma.n
    q1 = rng.uniform(-1, 1, n)
    qb = rng.uniform(-1, 1, (5, n))
    masses = np.linspace(0.081, 0.099, 5)
    p = {"links[5].mass": masses}
    assert puma.inertia(q1).shape == (n, n)
    assert puma.inertia(qb).shape == (5, n, n)
    assert puma.inertia(q1, p).shape == (5, n, n)
    assert puma.coriolis(q1, q1).shape == (n, n)
    assert puma.coriolis(qb, q1).shape == (5, n, n)
    assert puma.gravity(q1).shape == (n,)
    assert puma.gravity(q1, p).shape == (5, n)
    assert puma.bias(qb, qb).shape == (5, n)
    assert puma.kinetic_energy(q1, q1).shape == ()
    assert puma.potential_energy(qb).shape == (5,)
    assert puma.stiffness().shape == (n, n)
    assert puma.stiffness(p).shape == (5, n, n)
    assert puma.rotor_inertia().shape == (n, n)
    for out in (puma.inertia(qb), puma.coriolis(qb, qb), puma.gravity(qb)):
        assert out.dtype == np.float64
    # a parameter array with a single q equals evaluating each parameter value separately
    d_b = puma.gravity(q1, p)
    for i, m in enumerate(masses):
        np.testing.assert_allclose(d_b[i], puma.gravity(q1, {"links[5].mass": float(m)}),
                                   rtol=1e-14, atol=1e-14)
    # batch of q and batch of params pair up element by element
    d_qp = puma.inertia(qb, p)
    for i in range(5):
        np.testing.assert_allclose(d_qp[i], puma.inertia(qb[i], {"links[5].mass": masses[i]}),
                                   rtol=1e-14, atol=1e-14)
    # nominal equals params=None equals an explicit nominal mapping
    np.testing.assert_array_equal(puma.inertia(qb), puma.inertia(qb, dict(puma.nominal)))
    assert set(puma.resolve(None)) == set(puma.param_names)
    assert puma.param_names == tuple(p.name for p in load_spec(SPECS / "puma560.yaml")
                                     .parameters)


def test_chunking_does_not_change_results(random_oa: RobotModel,
                                          monkeypatch: pytest.MonkeyPatch) -> None:
    rng = np.random.default_rng(8)
    q = _configs(random_oa, rng, 50)
    dq = rng.uniform(-1, 1, q.shape)
    p = {"links[0].mass": rng.uniform(0.5, 2.0, 50), "gravity[2]": rng.uniform(-10, -9, 50)}
    whole = (random_oa.inertia(q, p), random_oa.coriolis(q, dq, p), random_oa.gravity(q, p))
    monkeypatch.setattr(model_mod, "CHUNK", 7)
    chunked = (random_oa.inertia(q, p), random_oa.coriolis(q, dq, p), random_oa.gravity(q, p))
    for a, b in zip(whole, chunked, strict=True):
        np.testing.assert_allclose(a, b, rtol=1e-13, atol=1e-13)


def test_every_parameter_reaches_the_dynamics(random_dh: RobotModel,
                                              random_oa: RobotModel) -> None:
    """Each geometric/inertial parameter changes D, G or both when perturbed (none is
    silently ignored); stiffness and rotor inertia change K and J."""
    # Invisible by physics: translating the whole arm (first joint's origin, or DH d1 along
    # the first axis) changes neither D nor G; in DH, link 1 turns about z0, which is
    # orthogonal to x1, so its inertia entries xx, xy, xz never enter D.
    invisible = {
        "dh": {"links[0].joint.dh.d", "links[0].inertia.xx", "links[0].inertia.xy",
               "links[0].inertia.xz"},
        "origin-axis": {f"links[0].joint.origin.xyz[{k}]" for k in range(3)},
    }
    # A prismatic joint's DH d is its joint variable; the spec's d field is unused (and 0).
    invisible["dh"] |= {f"links[{i}].joint.dh.d" for i, t in enumerate(random_dh.joint_types)
                        if t == "prismatic"}
    rng = np.random.default_rng(9)
    for model, conv in ((random_dh, "dh"), (random_oa, "origin-axis")):
        q = _configs(model, rng, 4)
        base = (model.inertia(q), model.gravity(q), model.stiffness(), model.rotor_inertia())
        for name in model.param_names:
            p = {name: model.nominal[name] + 0.1}
            moved = (model.inertia(q, p), model.gravity(q, p), model.stiffness(p),
                     model.rotor_inertia(p))
            change = max(np.abs(a - b).max() for a, b in zip(moved, base, strict=True))
            if name in invisible[conv]:
                assert change < 1e-12, f"{name} should not change D, G, K, J"
            else:
                assert change > 1e-9, f"{name} has no effect"


def test_unknown_and_bad_parameters(puma: RobotModel) -> None:
    q = np.zeros(puma.n)
    with pytest.raises(ModelError, match=r"links\[9\]\.mass"):
        puma.inertia(q, {"links[9].mass": 1.0})
    with pytest.raises(ModelError, match="did you mean 'links\\[1\\]\\.mass'"):
        puma.gravity(q, {"links[1].mas": 1.0})
    with pytest.raises(ModelError, match="finite"):
        puma.inertia(q, {"links[1].mass": np.nan})
    with pytest.raises(ModelError, match="shape"):
        puma.inertia(q, {"links[1].mass": np.ones((2, 2))})
    with pytest.raises(ModelError, match="lengths"):
        puma.inertia(q, {"links[1].mass": np.ones(3), "links[2].mass": np.ones(4)})
    with pytest.raises(ModelError, match="disagree"):
        puma.inertia(np.zeros((4, puma.n)), {"links[1].mass": np.ones(3)})
    with pytest.raises(ModelError, match=r"expected shape \(6,\) or \(B, 6\)"):
        puma.inertia(np.zeros(5))
    with pytest.raises(ModelError, match="real"):
        puma.inertia(np.zeros(6) + 0j)


def test_ambiguous_dh_fields_are_refused() -> None:
    """A DH field the joint type does not use (theta of a revolute joint, d of a prismatic
    one) is refused, by the spec loader or, failing that, by build_model."""
    robot = _random_dh_robot(np.random.default_rng(10), "RP")
    robot["links"][0]["joint"]["dh"]["theta"] = 0.3
    robot["links"][1]["joint"]["dh"]["d"] = 0.2
    with pytest.raises((SpecError, ModelError)) as info:
        _model_of(robot)
    text = str(info.value)
    assert "links[0].joint.dh.theta" in text and "links[1].joint.dh.d" in text


@pytest.mark.parametrize("name", MODELS)
def test_inertia_symmetric_positive_definite(name: str, request: pytest.FixtureRequest) -> None:
    model: RobotModel = request.getfixturevalue(name)
    rng = np.random.default_rng(13)
    q = _configs(model, rng, 500)
    d = model.inertia(q)
    np.testing.assert_array_equal(d, np.swapaxes(d, 1, 2))
    assert np.linalg.eigvalsh(d).min() > 0


def _rp_arm(c2: float = 0.1) -> RobotModel:
    """Revolute joint about the vertical z axis, then a radial prismatic joint along x."""
    robot = {
        "name": "RP", "convention": "origin-axis", "gravity": [0.0, 0.0, -9.81],
        "links": [
            {"joint": {"type": "revolute", "axis": [0, 0, 1], "stiffness": 100.0,
                       "rotor_inertia": 0.1},
             "mass": 2.0, "com": [0.2, 0.0, 0.0],
             "inertia": {"xx": 0.01, "yy": 0.02, "zz": 0.03}},
            {"joint": {"type": "prismatic", "axis": [1, 0, 0], "stiffness": 1000.0,
                       "rotor_inertia": 0.5, "range": [0.0, 0.8]},
             "mass": 1.5, "com": [c2, 0.0, 0.0],
             "inertia": {"xx": 0.004, "yy": 0.005, "zz": 0.006}},
        ],
    }
    return _model_of(robot, "rp")


def test_prismatic_inertia_closed_form_and_bounded_over_range() -> None:
    """RP arm: d11 = Izz1 + m1 c1² + Izz2 + m2 (q2 + c2)², d12 = 0, d22 = m2. Over the
    declared stroke [0, 0.8] D is bounded by its value at the end of the stroke; outside the
    stroke it grows without bound, which is why the range is required."""
    model = _rp_arm()
    rng = np.random.default_rng(14)
    q = np.column_stack([rng.uniform(-np.pi, np.pi, 400), rng.uniform(0.0, 0.8, 400)])
    d = model.inertia(q)
    d11 = 0.03 + 2.0 * 0.2**2 + 0.006 + 1.5 * (q[:, 1] + 0.1) ** 2
    np.testing.assert_allclose(d[:, 0, 0], d11, rtol=1e-12)
    np.testing.assert_allclose(d[:, 0, 1], 0.0, atol=1e-12)
    np.testing.assert_allclose(d[:, 1, 1], 1.5, rtol=1e-12)
    bound11 = 0.03 + 2.0 * 0.2**2 + 0.006 + 1.5 * 0.9**2     # d11 at the end of the stroke
    lam_max = np.linalg.eigvalsh(d).max()
    assert lam_max <= max(bound11, 1.5) * (1 + 1e-12)
    assert d[:, 0, 0].max() >= 0.98 * bound11   # the samples reach near the end of the stroke
    far = model.inertia(np.array([[0.0, 10.0], [0.0, 100.0]]))
    assert far[1, 0, 0] / far[0, 0, 0] > 50   # quadratic growth beyond the stroke
    # gravity acts along the vertical joint axis only: no gravity torque
    np.testing.assert_allclose(model.gravity(q), 0.0, atol=1e-12)


def test_the_memo_of_small_evaluations_changes_no_number(seed_spec):
    """D and C q̇ + G of small batches are kept by their exact inputs: a repeated call returns
    the same numbers as a fresh model, as a copy (a caller that writes into it changes
    nothing), and a copy of the model with other nominal values does not share them."""
    import dataclasses
    from types import MappingProxyType

    from fjm_verify import build_model

    rng = np.random.default_rng(5)
    q, dq = rng.normal(size=(6, 2)), rng.normal(size=(6, 2))
    params = {"links[1].mass": 1.1}   # per-row parameters are not kept (compiled: not worth it)
    model, fresh = build_model(seed_spec), build_model(seed_spec)
    first = model.inertia(q, params)
    first[0, 0, 0] = 1e9                     # written into by a caller
    again = model.inertia(q, params)
    assert len(model._memo) > 0
    np.testing.assert_array_equal(again, fresh.inertia(q, params))
    np.testing.assert_array_equal(model.bias(q, dq, params), fresh.bias(q, dq, params))
    np.testing.assert_array_equal(model.bias(q, dq, params), fresh.bias(q, dq, params))
    other = dataclasses.replace(model, nominal=MappingProxyType(
        {**model.nominal, "links[1].mass": 2.0}))
    assert other._memo is not model._memo
    assert not np.array_equal(other.inertia(q), model.inertia(q))
