"""Hostile tests of the proven brackets (fjm_verify.brackets, fjm_verify.interval_model).

Every claim is checked against something computed independently of the code under test:

* D evaluated by mpmath at 60 digits with the Jacobian formula
  D = sum_i m_i Jv_i^T Jv_i + Jw_i^T R_i I_i R_i^T Jw_i (not the composite-rigid-body chain
  that both the float model and the interval model use), from the numbers of the spec itself
  (real cosines of the DH twists and RPY angles, the real unit axis);
* the float model at many points of every box, and central finite differences;
* closed forms: the seed paper's (61), a single link, and a revolute-prismatic arm whose D is
  nearly singular in a tiny interval of q2 only;
* dense samples polished by local optimisation, with the stiffness and the masses drawn from
  their whole ranges (so the vertex arguments of the module are tested, not assumed).
"""

from __future__ import annotations

import math
from pathlib import Path

import mpmath
import numpy as np
import pytest
import yaml
from scipy.optimize import minimize
from test_model import _CONTROLLER_TAIL

from fjm_verify import assumption_constants, build_model, limits, load_spec
from fjm_verify import brackets as br
from fjm_verify.checks import assumption_checks
from fjm_verify.interval_model import I, inertia_enclosure
from fjm_verify.pipeline import RunOptions, verify
from fjm_verify.spec import load_spec_text

ROOT = Path(__file__).resolve().parent.parent
SPECS = ROOT / "specs"
SPEC_NAMES = ("seed_2link", "single_link", "single_link_ct", "puma560")
U = 2.0**-53

_TAIL = _CONTROLLER_TAIL   # the same minimal controller as the model tests


# --------------------------------------------------------------------------------------------
# Specs
# --------------------------------------------------------------------------------------------


def _spec(robot, name="arm", setpoint=None):
    n = len(robot["links"])
    head = yaml.safe_dump({"format": "fjm-verify/spec/1", "name": name, "robot": robot},
                          sort_keys=False)
    zeros = [0.0] * n if setpoint is None else setpoint
    return load_spec_text(head + _TAIL.format(ones=[1.0] * n, zeros=zeros), f"{name}.yaml")


def _unc(v, rel):
    w = abs(v) * rel + 1e-3 * rel
    return {"nominal": float(v), "min": float(v - w), "max": float(v + w)}


def _rotation(rng):
    qr, r = np.linalg.qr(rng.normal(size=(3, 3)))
    qr = qr * np.sign(np.diag(r))
    if np.linalg.det(qr) < 0:
        qr[:, 0] = -qr[:, 0]
    return qr


def _inertia(rng, mass, rel):
    """A rotated solid box (physical with a margin); the diagonal uncertain by a small amount."""
    a, b, c = rng.uniform(0.1, 0.4, size=3)
    principal = mass / 12 * np.array([b * b + c * c, a * a + c * c, a * a + b * b])
    r = _rotation(rng)
    t = r @ np.diag(principal) @ r.T
    out = {k: float(t[i, j]) for k, (i, j) in
           {"xx": (0, 0), "yy": (1, 1), "zz": (2, 2), "xy": (0, 1), "xz": (0, 2),
            "yz": (1, 2)}.items()}
    if rel:
        delta = 0.02 * rel * float(principal.min())
        for k in ("xx", "yy", "zz"):
            out[k] = {"nominal": out[k], "min": out[k] - delta, "max": out[k] + delta}
    return out


def _link(rng, joint, rel):
    mass = float(rng.uniform(0.5, 3.0))
    joint = dict(joint, stiffness={"nominal": 100.0, "min": 80.0, "max": 120.0},
                 rotor_inertia=0.1)
    if joint["type"] == "prismatic":
        joint["range"] = [-0.3, 0.4]
    com = [float(x) for x in rng.uniform(-0.2, 0.2, size=3)]
    if rel:
        com = [_unc(x, rel) if k != 1 else x for k, x in enumerate(com)]
    return {"joint": joint, "mass": _unc(mass, rel) if rel else mass, "com": com,
            "inertia": _inertia(rng, mass, rel)}


def _random_robot(seed, convention, types, rel=0.1):
    """A random serial arm: DH or origin-axis (with RPY and non-unit axes), revolute and
    prismatic joints, uncertain masses, centres of mass, inertias and link lengths."""
    rng = np.random.default_rng(seed)
    links = []
    for t in types:
        if convention == "dh":
            a = float(rng.uniform(-0.5, 0.5))
            dh = {"a": _unc(a, rel) if rel else a, "alpha": float(rng.uniform(-np.pi, np.pi)),
                  "offset": float(rng.uniform(-1, 1))}
            if t == "R":
                d = float(rng.uniform(-0.3, 0.3))
                dh["d"] = _unc(d, rel) if rel else d
            else:
                dh["theta"] = float(rng.uniform(-np.pi, np.pi))
            joint = {"type": "revolute" if t == "R" else "prismatic", "dh": dh}
        else:
            xyz = [float(x) for x in rng.uniform(-0.4, 0.4, size=3)]
            joint = {"type": "revolute" if t == "R" else "prismatic",
                     "origin": {"xyz": [_unc(x, rel) for x in xyz] if rel else xyz,
                                "rpy": [float(x) for x in rng.uniform(-np.pi, np.pi, 3)]},
                     "axis": [float(x) for x in rng.normal(size=3) * rng.uniform(0.5, 3.0)]}
        links.append(_link(rng, joint, rel))
    return {"name": f"random {convention} {types}", "convention": convention,
            "gravity": [0.0, 0.0, -9.81], "links": links}


RANDOM_ARMS = [(11, "dh", "RRR"), (12, "origin-axis", "RPR"), (13, "dh", "PRP"),
               (14, "origin-axis", "RRPR"), (15, "dh", "RP"), (16, "origin-axis", "PP")]


def _rp_arm(c_half, e=0.1, m2=(1.0, 1.0, 1.0), q2_range=(-3.7, 6.1)):
    """Revolute joint about z, then a prismatic joint along x1 carrying a point mass m2 at
    distance e off the slide: D(q2) = [[c + m2 (q2^2 + e^2), -m2 e], [-m2 e, m2]] with
    c = 2 c_half (the zz inertia of both links). det D = m2 (c + m2 q2^2): for small c, D is
    nearly singular only for |q2| below about sqrt(c / m2)."""
    inertia = {"xx": c_half, "yy": c_half, "zz": c_half}
    stiff = {"nominal": 1.0, "min": 0.9, "max": 1.1}
    mass2 = m2[0] if m2[1] == m2[2] == m2[0] else \
        {"nominal": m2[0], "min": m2[1], "max": m2[2]}
    links = [
        {"joint": {"type": "revolute", "origin": {"xyz": [0.0, 0.0, 0.0]},
                   "axis": [0.0, 0.0, 1.0], "stiffness": stiff, "rotor_inertia": 1.0},
         "mass": 1.0, "com": [0.0, 0.0, 0.0], "inertia": inertia},
        {"joint": {"type": "prismatic", "origin": {"xyz": [0.0, 0.0, 0.0]},
                   "axis": [1.0, 0.0, 0.0], "stiffness": stiff, "rotor_inertia": 1.0,
                   "range": list(q2_range)},
         "mass": mass2, "com": [0.0, e, 0.0], "inertia": inertia}]
    robot = {"name": "rp", "convention": "origin-axis", "gravity": [0.0, 0.0, -9.81],
             "links": links}
    setpoint = [0.0, 0.5 * (q2_range[0] + q2_range[1])]
    return robot, _spec(robot, "rp", setpoint)


def _yaml_robot(name):
    return yaml.safe_load((SPECS / f"{name}.yaml").read_text())["robot"]


@pytest.fixture(scope="module")
def specs():
    out = {}
    for name in SPEC_NAMES:
        spec = load_spec(SPECS / f"{name}.yaml")
        out[name] = (_yaml_robot(name), spec, build_model(spec))
    return out


@pytest.fixture(scope="module")
def arms():
    out = {}
    for seed, conv, types in RANDOM_ARMS:
        robot = _random_robot(seed, conv, types)
        spec = _spec(robot)
        out[(seed, conv, types)] = (robot, spec, build_model(spec))
    return out


def _d_names(spec):
    return [nm for nm in assumption_constants._d_k_names(spec)
            if not nm.endswith(".joint.stiffness")]


def _stiff_names(spec):
    return [f"links[{i}].joint.stiffness" for i in range(spec.n)]


# --------------------------------------------------------------------------------------------
# The exact oracle: D by the Jacobian formula in mpmath
# --------------------------------------------------------------------------------------------


def _mp(x):
    return mpmath.mpf(float(x))


def _rz(t):
    c, s = mpmath.cos(t), mpmath.sin(t)
    return mpmath.matrix([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def _rx(t):
    c, s = mpmath.cos(t), mpmath.sin(t)
    return mpmath.matrix([[1, 0, 0], [0, c, -s], [0, s, c]])


def _ry(t):
    c, s = mpmath.cos(t), mpmath.sin(t)
    return mpmath.matrix([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def _cross(a, b):
    return mpmath.matrix([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2],
                          a[0] * b[1] - a[1] * b[0]])


def _mp_inertia(robot, values, q):
    """D(q) at 60 digits for the spec's numbers (``values``: parameter name -> float)."""
    with mpmath.workdps(60):
        rot, pos = mpmath.eye(3), mpmath.matrix(3, 1)
        joints, bodies = [], []
        for i, link in enumerate(robot["links"]):
            j, base = link["joint"], f"links[{i}]"
            revolute = j["type"] == "revolute"
            qi = _mp(q[i])
            if robot["convention"] == "dh":
                dh = j["dh"]
                z, o = rot[:, 2], pos
                if revolute:
                    th, d = qi + _mp(dh.get("offset", 0.0)), _mp(values[f"{base}.joint.dh.d"])
                else:
                    th, d = _mp(dh.get("theta", 0.0)), qi + _mp(dh.get("offset", 0.0))
                r1 = rot * _rz(th)
                new_rot = r1 * _rx(_mp(dh["alpha"]))
                new_pos = pos + d * z + _mp(values[f"{base}.joint.dh.a"]) * r1[:, 0]
            else:
                origin = j.get("origin") or {}
                rpy = [_mp(v) for v in origin.get("rpy", [0.0, 0.0, 0.0])]
                rj = rot * _rz(rpy[2]) * _ry(rpy[1]) * _rx(rpy[0])
                xyz = mpmath.matrix([_mp(values[f"{base}.joint.origin.xyz[{k}]"])
                                     for k in range(3)]) if "origin" in j else \
                    mpmath.matrix(3, 1)
                pj = pos + rot * xyz
                axis = mpmath.matrix([_mp(v) for v in j["axis"]])
                axis = axis / mpmath.norm(axis)
                z, o = rj * axis, pj
                if revolute:
                    k = mpmath.matrix([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]],
                                       [-axis[1], axis[0], 0]])
                    new_rot = rj * (mpmath.eye(3) + mpmath.sin(qi) * k
                                    + (1 - mpmath.cos(qi)) * k * k)
                    new_pos = pj
                else:
                    new_rot, new_pos = rj, pj + qi * z
            joints.append((revolute, z, o))
            com = mpmath.matrix([_mp(values[f"{base}.com[{k}]"]) for k in range(3)])
            ic = mpmath.matrix(3, 3)
            for key, (r_, c_) in {"xx": (0, 0), "yy": (1, 1), "zz": (2, 2), "xy": (0, 1),
                                  "xz": (0, 2), "yz": (1, 2)}.items():
                ic[r_, c_] = ic[c_, r_] = _mp(values[f"{base}.inertia.{key}"])
            bodies.append((_mp(values[f"{base}.mass"]), new_pos + new_rot * com,
                           new_rot * ic * new_rot.T))
            rot, pos = new_rot, new_pos
        n = len(joints)
        d = mpmath.matrix(n, n)
        for i, (m, c, iw) in enumerate(bodies):
            jv, jw = mpmath.matrix(3, n), mpmath.matrix(3, n)
            for k in range(i + 1):
                revolute, z, o = joints[k]
                jv[:, k] = _cross(z, c - o) if revolute else z
                if revolute:
                    jw[:, k] = z
            d += m * jv.T * jv + jw.T * iw * jw
        return d


def _values(model, params, b):
    out = dict(model.nominal)
    out.update({k: float(v[b]) for k, v in params.items()})
    return out


def _seed_d_mp(q2, m1, m2):
    """(61) with l1 = 1, l2 = lc2 = 0.5, lc1 = 0.5, I1 = I2 = 1, at 60 digits."""
    with mpmath.workdps(60):
        m1, m2, c = _mp(m1), _mp(m2), mpmath.cos(_mp(q2))
        a11, a22 = m2 / 2, m2 / 4 + 1
        a12 = m2 * mpmath.mpf(5) / 4 + m1 / 4 + 2
        return mpmath.matrix([[2 * a11 * c + a12, a11 * c + a22], [a11 * c + a22, a22]])


def _seed_d(q2, m1, m2):
    """The same in numpy, vectorised (tests/test_assumption_constants.py::_seed_D)."""
    a11 = m2 * 0.5
    a12 = m2 * 1.25 + m1 * 0.25 + 2.0
    a22 = m2 * 0.25 + 1.0
    c = np.cos(q2)
    return np.stack([np.stack([2 * a11 * c + a12, a11 * c + a22], -1),
                     np.stack([a11 * c + a22, a22 + 0 * c], -1)], -2)


def _inside(lo, hi, exact):
    """Every entry of the mpmath matrix ``exact`` within [lo, hi] (exact comparisons)."""
    n = lo.shape[0]
    return all(mpmath.mpf(lo[i, j]) <= exact[i, j] <= mpmath.mpf(hi[i, j])
               for i in range(n) for j in range(n))


# --------------------------------------------------------------------------------------------
# 1. The enclosure of D and of its derivatives
# --------------------------------------------------------------------------------------------


def _param_box(spec, names):
    return (np.array([spec.parameter(nm).min for nm in names]),
            np.array([spec.parameter(nm).max for nm in names]))


def _random_q_param_boxes(spec, names, rng, count, scale):
    cfg = assumption_constants.configuration_set(spec)
    lo0 = np.concatenate([cfg.lower, _param_box(spec, names)[0]])
    hi0 = np.concatenate([cfg.upper, _param_box(spec, names)[1]])
    centre = lo0 + (hi0 - lo0) * rng.random((count, lo0.size))
    half = 0.5 * (hi0 - lo0) * scale * rng.random((count, lo0.size))
    return np.clip(centre - half, lo0, hi0), np.clip(centre + half, lo0, hi0)


def _split(spec, names, x):
    n = spec.n
    return x[..., :n], {nm: x[..., n + k] for k, nm in enumerate(names)}


def _check_enclosure(model, spec, names, rng, scale, boxes=12, points=24, h=1e-4):
    lo, hi = _random_q_param_boxes(spec, names, rng, boxes, scale)
    ders = [*range(spec.n), *names]
    (q_lo, p_lo), (q_hi, p_hi) = _split(spec, names, lo), _split(spec, names, hi)
    e_lo, e_hi, g_lo, g_hi = inertia_enclosure(
        model, (q_lo, q_hi), {nm: (p_lo[nm], p_hi[nm]) for nm in names}, ders)
    assert np.all(np.isfinite(e_lo)) and np.all(e_lo <= e_hi)
    assert np.all(np.isfinite(g_lo)) and np.all(g_lo <= g_hi)
    t = rng.random((points, *lo.shape))
    t[: points // 4] = np.round(t[: points // 4])          # box vertices too
    x = (lo + (hi - lo) * t).reshape(-1, lo.shape[1])
    q, p = _split(spec, names, x)
    d = model.inertia(q, p).reshape(points, boxes, spec.n, spec.n)
    big = 1.0 + np.abs(d).max()
    slack = 16 * U * big                                   # the float model's own rounding
    assert np.all(d >= e_lo - slack) and np.all(d <= e_hi + slack)
    # central differences: error <= h^2 |D'''| / 6 + rounding / h
    for k, var in enumerate(ders):
        xa, xb = x.copy(), x.copy()
        col = var if isinstance(var, int) else spec.n + names.index(var)
        xa[:, col] += h
        xb[:, col] -= h
        fd = (model.inertia(*_split(spec, names, xa)) - model.inertia(*_split(spec, names, xb)))
        fd = (fd / (2 * h)).reshape(points, boxes, spec.n, spec.n)
        tol = 20 * h * h * big + 64 * U * big / h
        assert np.all(fd >= g_lo[:, k] - tol), (var, float(np.max(g_lo[:, k] - fd)))
        assert np.all(fd <= g_hi[:, k] + tol), (var, float(np.max(fd - g_hi[:, k])))
    return e_lo, e_hi


@pytest.mark.parametrize("name", SPEC_NAMES)
@pytest.mark.parametrize("scale", [1.0, 1e-2, 1e-6])
def test_enclosure_contains_the_model_on_the_example_specs(specs, name, scale):
    _, spec, model = specs[name]
    rng = np.random.default_rng([7, SPEC_NAMES.index(name), int(-math.log10(scale))])
    _check_enclosure(model, spec, _d_names(spec), rng, scale)


@pytest.mark.parametrize("arm", RANDOM_ARMS, ids=lambda a: f"{a[1]}-{a[2]}")
@pytest.mark.parametrize("scale", [1.0, 1e-3])
def test_enclosure_contains_the_model_on_random_arms(arms, arm, scale):
    _, spec, model = arms[arm]
    names = _d_names(spec)
    assert any(nm.endswith(".mass") for nm in names) and any(".com[" in nm for nm in names)
    assert any(".inertia." in nm for nm in names)
    assert any(".dh." in nm or ".origin." in nm for nm in names)
    _check_enclosure(model, spec, names, np.random.default_rng(arm[0]), scale)


def _exact_cases(specs, arms):
    yield from specs.values()
    yield from arms.values()


def test_enclosure_contains_the_exact_d_at_60_digits(specs, arms):
    """Point boxes and small boxes, against mpmath at 60 digits (the real-number model): no
    tolerance. At a point box the enclosure is also tight (width below 1e-10 of the largest
    entry; measured up to 2e-11 on a 4-link origin-axis arm) and contains the float model
    within its own rounding."""
    rng = np.random.default_rng(2024)
    for robot, spec, model in _exact_cases(specs, arms):
        names = _d_names(spec)
        for scale in (0.0, 1e-4):
            lo, hi = _random_q_param_boxes(spec, names, rng, 3, scale)
            (q_lo, p_lo), (q_hi, p_hi) = _split(spec, names, lo), _split(spec, names, hi)
            e_lo, e_hi, _, _ = inertia_enclosure(
                model, (q_lo, q_hi), {nm: (p_lo[nm], p_hi[nm]) for nm in names})
            x = lo + (hi - lo) * rng.random(lo.shape)
            q, p = _split(spec, names, x)
            for b in range(lo.shape[0]):
                exact = _mp_inertia(robot, _values(model, p, b), q[b])
                assert _inside(e_lo[b], e_hi[b], exact), (spec.name, b, scale)
            if scale == 0.0:
                d = model.inertia(q, p)
                big = np.abs(d).max(axis=(-2, -1), keepdims=True)
                assert np.all(e_hi - e_lo <= 1e-10 * big)
                assert np.all(d >= e_lo - 16 * U * big) and np.all(d <= e_hi + 16 * U * big)


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(100, 124))
def test_enclosure_on_many_random_arms(seed):
    rng = np.random.default_rng(seed)
    types = "".join(rng.choice(list("RP"), size=int(rng.integers(1, 6))))
    robot = _random_robot(seed, "dh" if seed % 2 else "origin-axis", types)
    spec = _spec(robot)
    model = build_model(spec)
    names = _d_names(spec)
    for scale in (1.0, 1e-2, 1e-5):
        _check_enclosure(model, spec, names, rng, scale, boxes=20, points=30)
    lo, hi = _random_q_param_boxes(spec, names, rng, 4, 1e-6)
    (q_lo, p_lo), (q_hi, p_hi) = _split(spec, names, lo), _split(spec, names, hi)
    e_lo, e_hi, _, _ = inertia_enclosure(
        model, (q_lo, q_hi), {nm: (p_lo[nm], p_hi[nm]) for nm in names})
    x = lo + (hi - lo) * rng.random(lo.shape)
    q, p = _split(spec, names, x)
    for b in range(4):
        assert _inside(e_lo[b], e_hi[b], _mp_inertia(robot, _values(model, p, b), q[b]))


def test_seed_enclosure_and_derivatives_against_the_closed_form_61(specs):
    """(61) at 60 digits: D, dD/dq2 = [[-m2 s, -m2 s / 2], [., 0]],
    dD/dm1 = [[1/4, 0], [0, 0]], dD/dm2 = [[c + 5/4, c/2 + 1/4], [., 1/4]]."""
    _, spec, model = specs["seed_2link"]
    names = ["links[0].mass", "links[1].mass"]
    rng = np.random.default_rng(61)
    for scale in (0.0, 1e-5, 1e-2, 1.0):
        lo, hi = _random_q_param_boxes(spec, names, rng, 6, scale)
        (q_lo, p_lo), (q_hi, p_hi) = _split(spec, names, lo), _split(spec, names, hi)
        e_lo, e_hi, g_lo, g_hi = inertia_enclosure(
            model, (q_lo, q_hi), {nm: (p_lo[nm], p_hi[nm]) for nm in names},
            [1, *names, 0])
        assert np.all(g_lo[:, 3] <= 0) and np.all(g_hi[:, 3] >= 0)     # D does not see q1
        for b in range(lo.shape[0]):
            for t in (0.0, 1.0, *rng.random(3)):
                x = lo[b] + (hi[b] - lo[b]) * t
                q2, m1, m2 = x[1], x[2], x[3]
                assert _inside(e_lo[b], e_hi[b], _seed_d_mp(q2, m1, m2))
                with mpmath.workdps(60):
                    s, c, mm = mpmath.sin(_mp(q2)), mpmath.cos(_mp(q2)), _mp(m2)
                    dq = mpmath.matrix([[-mm * s, -mm * s / 2], [-mm * s / 2, 0]])
                    dm1 = mpmath.matrix([[mpmath.mpf(1) / 4, 0], [0, 0]])
                    dm2 = mpmath.matrix([[c + mpmath.mpf(5) / 4, c / 2 + mpmath.mpf(1) / 4],
                                         [c / 2 + mpmath.mpf(1) / 4, mpmath.mpf(1) / 4]])
                for k, exact in enumerate((dq, dm1, dm2)):
                    assert _inside(g_lo[b, k], g_hi[b, k], exact), (scale, b, k)


def test_enclosure_holds_for_the_real_rpy_rotation():
    """Regression: the RPY matrix of a joint origin is computed in floating point with
    cancellation (roll = yaw, pitch = pi/2 gives R[0, 1] = cy sp sr - sy cr, about 1e-33 in
    reals, 9.4e-18 in floats). Widening it relative to its float value did not cover that, and
    the enclosure of D_12 = m2 z1.z2 of this prismatic-prismatic arm excluded the real value."""
    rpy = [0.3, math.pi / 2, 0.3]
    inertia = {"xx": 0.1, "yy": 0.1, "zz": 0.1}
    joint = {"type": "prismatic", "stiffness": 1.0, "rotor_inertia": 1.0, "range": [-1, 1]}
    robot = {"name": "pp", "convention": "origin-axis", "gravity": [0.0, 0.0, -9.81],
             "links": [
                 {"joint": dict(joint, origin={"xyz": [0.0, 0.0, 0.0]}, axis=[1.0, 0, 0]),
                  "mass": 1.0, "com": [0.0, 0.0, 0.0], "inertia": inertia},
                 {"joint": dict(joint, origin={"xyz": [0.0, 0.0, 0.0], "rpy": rpy},
                                axis=[0, 1.0, 0]),
                  "mass": 2.0, "com": [0.0, 0.0, 0.0], "inertia": inertia}]}
    spec = _spec(robot, "pp")
    model = build_model(spec)
    q = np.zeros((1, 2))
    lo, hi, _, _ = inertia_enclosure(model, (q, q), {})
    exact = _mp_inertia(robot, dict(model.nominal), q[0])
    assert abs(exact[0, 1]) < 1e-30
    assert _inside(lo[0], hi[0], exact)


def test_sin_enclosure_holds_at_large_angles():
    """Regression: interval._sin locates the crests pi/2 + 2 k pi with the float 2 pi, which
    is off by |k| 2.4e-16; near |q| = 1e11 a real crest just inside [lo, hi] was missed and
    the upper bound stayed 2.5e-13 below 1 (more than its widening). Checked for sin (used by
    the chain for revolute joints) and cos at the real crests, with mpmath."""
    with mpmath.workdps(60):
        cases = 0
        for k in range(-15915492634 - 600, -15915492634 + 600):
            for shift, fn in ((math.pi / 2, I.sin), (0.0, I.cos)):
                crest = (mpmath.pi / 2 if shift else 0) + 2 * mpmath.pi * k
                top = np.nextafter(shift + 2 * math.pi * float(k), -np.inf)
                if not mpmath.mpf(top - 1e-2) <= crest <= mpmath.mpf(top):
                    continue
                cases += 1
                box = I(np.array([top - 1e-2]), np.array([top]))
                assert fn(box).hi[0] >= 1.0, (k, shift)
        assert cases > 10     # the case is exercised


def test_interval_operations_contain_the_exact_results():
    """I's +, -, *, scale, sin, cos and constants on float intervals, against mpmath: every
    operation must cover its own rounding (a product of two floats is rarely a float)."""
    rng = np.random.default_rng(12)
    x = rng.normal(size=(2, 400)) * 10.0 ** rng.uniform(-8, 8, size=(2, 400))
    y = rng.normal(size=(2, 400)) * 10.0 ** rng.uniform(-8, 8, size=(2, 400))
    a, b = I(x.min(0), x.max(0)), I(y.min(0), y.max(0))
    pa, pb = I(x[0], x[0]), I(y[0], y[0])        # point intervals: rounding only
    small = I(x[0] * 1e-8, x[0] * 1e-8)
    c = float(rng.normal())
    with mpmath.workdps(60):
        for k in range(400):
            xa, yb = mpmath.mpf(x[0, k]), mpmath.mpf(y[0, k])
            for box, exact in ((pa + pb, xa + yb), (pa - pb, xa - yb), (pa * pb, xa * yb),
                               (pa.scale(c), xa * mpmath.mpf(c)), (a * b, xa * yb),
                               (small.sin(), mpmath.sin(mpmath.mpf(small.lo[k]))),
                               (pa.sin(), mpmath.sin(xa)), (pa.cos(), mpmath.cos(xa))):
                assert mpmath.mpf(box.lo[k]) <= exact <= mpmath.mpf(box.hi[k]), (k, exact)
        third = I.const(1 / 3, 1)
        assert mpmath.mpf(third.lo[0]) <= mpmath.mpf(1) / 3 <= mpmath.mpf(third.hi[0])
    assert np.all(a.lo * 0 == 0) and I.const(2.0, 1).lo[0] == I.const(2.0, 1).hi[0] == 2.0


# --------------------------------------------------------------------------------------------
# The sound matrix operations
# --------------------------------------------------------------------------------------------


def _member(rng, mid, rad):
    """A float matrix X with |X - mid| <= rad (checked exactly: entries that round outside
    are put at the midpoint)."""
    t = rng.uniform(-0.999, 0.999, size=mid.shape)
    t[rng.random(mid.shape) < 0.3] = 0.0
    x = mid + rad * t
    with mpmath.workdps(60):
        for idx in np.ndindex(*mid.shape):
            if abs(mpmath.mpf(x[idx]) - mpmath.mpf(mid[idx])) > mpmath.mpf(rad[idx]):
                x[idx] = mid[idx]
    return x


def _mp_mat(x):
    return mpmath.matrix([[mpmath.mpf(float(v)) for v in row] for row in x])


def _exact_norm(x):
    s = mpmath.svd_r(x, compute_uv=False)
    return max(s[i] for i in range(s.rows))


def _contains(m, exact, b=0):
    n = m.mid.shape[-1]
    return all(abs(exact[i, j] - mpmath.mpf(m.mid[b, i, j])) <= mpmath.mpf(m.rad[b, i, j])
               for i in range(n) for j in range(n))


def _random_im(rng, n, scale=1.0, rad=1e-3, near_inverse=None):
    mid = rng.normal(size=(1, n, n)) * scale
    if near_inverse is not None:
        mid = np.linalg.inv(near_inverse)[None]
    return br.IM(mid, np.abs(rng.normal(size=(1, n, n))) * rad * scale)


def test_interval_matrix_products_contain_the_exact_products():
    rng = np.random.default_rng(3)
    with mpmath.workdps(50):
        for n in (1, 2, 3, 6):
            for _ in range(6):
                rad = 10.0 ** rng.uniform(-12, -1)
                a = _random_im(rng, n, 10.0 ** rng.uniform(-3, 3), rad)
                b = _random_im(rng, n, 10.0 ** rng.uniform(-3, 3), rad)
                # a run of midpoints that cancel: b then its inverse
                c = _random_im(rng, n, rad=rad, near_inverse=b.mid[0])
                d = _random_im(rng, n, rad=rad)
                for _ in range(3):
                    xa, xb, xc, xd = (_mp_mat(_member(rng, m.mid, m.rad)[0])
                                      for m in (a, b, c, d))
                    assert _contains(a @ b, xa * xb)
                    assert _contains(br.chain(a, b), xa * xb)
                    assert _contains(br.chain(a, b, c), xa * xb * xc)
                    assert _contains(br.chain(a, b, c, d), xa * xb * xc * xd)
                    assert _contains(br.chain(a, b) - br.chain(c, d), xa * xb - xc * xd)
                    s = rng.normal(size=n)
                    assert _contains(a.rows(s), _mp_mat(np.diag(s)) * xa)
                    assert _contains(a.cols(s), xa * _mp_mat(np.diag(s)))
                    assert (a @ b).norm()[0] >= _exact_norm(xa * xb)
            # intervals around 0: only the radius-times-radius terms bound the product
            z = [br.IM(np.zeros((1, n, n)), np.abs(rng.normal(size=(1, n, n))))
                 for _ in range(3)]
            xs = [_mp_mat(0.999 * m.rad[0]) for m in z]
            assert _contains(z[0] @ z[1], xs[0] * xs[1])
            assert _contains(br.chain(*z), xs[0] * xs[1] * xs[2])


def test_chain_covers_the_rounding_inside_a_run_of_midpoints():
    """chain multiplies runs of midpoints as point matrices: b c with c = fl(b^-1) and
    cond(b) = 1e12 is I + O(1e-4) exactly but its float product is another I + O(1e-4); a
    factor of radius 1 around 0 in front sees the difference, which only the g |b| |c| term of
    the run covers."""
    rng = np.random.default_rng(21)
    with mpmath.workdps(60):
        for n in (2, 3, 4):
            u, _ = np.linalg.qr(rng.normal(size=(n, n)))
            v, _ = np.linalg.qr(rng.normal(size=(n, n)))
            bm = u @ np.diag(np.logspace(0, -12, n)) @ v.T
            cm = np.linalg.inv(bm)
            a = br.IM(np.zeros((1, n, n)), np.ones((1, n, n)))
            b = br.IM(bm[None], np.zeros((1, n, n)))
            c = br.IM(cm[None], np.zeros((1, n, n)))
            bc = _mp_mat(bm) * _mp_mat(cm)
            for j in range(n):
                # every row of xa picks the signs of column j of the exact b c: then
                # (xa b c)_ij is the column's sum of |.|, a little more than the float one's
                # (the run b c ends the product), and likewise for b c xa with row j (the
                # run is followed by a factor at its radius)
                signs = [1 if bc[k, j] >= 0 else -1 for k in range(n)]
                xa = np.array([signs] * n, dtype=float)
                assert _contains(br.chain(a, b, c), _mp_mat(xa) * bc), (n, j)
                signs = [1 if bc[j, k] >= 0 else -1 for k in range(n)]
                xa = np.array([signs] * n, dtype=float).T
                assert _contains(br.chain(b, c, a), bc * _mp_mat(xa)), (n, j)


def test_inverse_enclosure_contains_every_inverse():
    rng = np.random.default_rng(4)
    with mpmath.workdps(50):
        for n in (1, 2, 3, 5):
            for _ in range(8):
                g = rng.normal(size=(n, n))
                dm = g @ g.T + 10.0 ** rng.uniform(-6, 0) * np.eye(n)
                r = np.abs(rng.normal(size=(n, n)))
                r = (r + r.T) * 10.0 ** rng.uniform(-12, -4) * np.abs(dm).max()
                lo, hi = (dm - r)[None], (dm + r)[None]
                inv = br._inverse(lo, hi)
                if not inv.ok[0]:
                    assert np.all(np.isinf(inv.y.rad))
                    continue
                for _ in range(4):
                    x = _member(rng, dm, r)
                    x = np.triu(x) + np.triu(x, 1).T        # D is symmetric
                    assert _contains(inv.y, mpmath.inverse(_mp_mat(x)))
        # a singular member: no claim
        eye = np.eye(2)[None]
        sing = br._inverse(eye - np.array([[[1.0, 0], [0, 0]]]), eye)
        assert not sing.ok[0] and np.all(np.isinf(sing.y.rad))


def test_norm_bounds_are_upper_bounds():
    rng = np.random.default_rng(8)
    with mpmath.workdps(40):
        for n in (1, 2, 4, 7):
            x = rng.normal(size=(5, n, n)) * 10.0 ** rng.uniform(-5, 5, size=(5, 1, 1))
            x[0] = np.outer(rng.normal(size=n), rng.normal(size=n))    # rank one
            up, lap = br.norm_up(np.abs(x)), br.lapack_norm_up(x)
            for b in range(5):
                exact = _exact_norm(_mp_mat(x[b]))
                assert up[b] >= exact and lap[b] >= exact
                assert lap[b] <= exact * (1 + 1e-12)


# --------------------------------------------------------------------------------------------
# The branch and bound itself
# --------------------------------------------------------------------------------------------


def test_maximise_keeps_every_box_and_treats_nan_as_no_claim():
    # f(x) = -(x - 0.3)^2 on [0, 1]: the exact range of f on a box is a valid bound
    def value(x):
        return -((x[:, 0] - 0.3) ** 2)

    def exact_bound(lo, hi):
        near = np.clip(0.3, lo[:, 0], hi[:, 0])
        return -((near - 0.3) ** 2) + 1e-300, np.ones(lo.shape[0]), np.ones(lo.shape)

    res = br.maximise(exact_bound, value, np.zeros(1), np.ones(1), gap=1e-3, max_boxes=200,
                      start=-1.0)
    assert res.upper >= 0.0 and res.best <= 0.0 and res.boxes <= 200

    def nan_at_half(lo, hi):
        ub, cond, smear = exact_bound(lo, hi)
        touch = (lo[:, 0] <= 0.5) & (hi[:, 0] >= 0.5)
        return np.where(touch, np.nan, ub), cond, smear

    res = br.maximise(nan_at_half, value, np.zeros(1), np.ones(1), gap=1e-3, max_boxes=200)
    assert res.upper == math.inf          # a NaN bound is no bound, never a small one

    def loose_away_from_the_peak(lo, hi):
        # exact where the box holds the maximiser, loose (but shrinking) elsewhere: the box
        # with the peak is split last, and must still count when the budget runs out
        ub, cond, smear = exact_bound(lo, hi)
        peak = (lo[:, 0] <= 0.3) & (hi[:, 0] >= 0.3)
        return np.where(peak, ub, ub + 10 * (hi[:, 0] - lo[:, 0]) ** 2), cond, smear

    for budget in (3, 5, 9, 17, 40):
        res = br.maximise(loose_away_from_the_peak, lambda x: value(x) - 1.0, np.zeros(1),
                          np.ones(1), gap=1e-3, max_boxes=budget, start=-5.0, per_round=1)
        assert res.upper >= 0.0, budget
    # a bound below the start value: the box is not split, its bound still counts
    res = br.maximise(exact_bound, value, np.zeros(1), np.ones(1), gap=1e-3, max_boxes=200,
                      start=5.0)
    assert res.boxes == 1 and res.upper == pytest.approx(1e-300) and res.best == 5.0


# --------------------------------------------------------------------------------------------
# 2. The bounds on one box, against dense samples and local optimisation
# --------------------------------------------------------------------------------------------


def _objectives(spec, model, lay, x, s_vert, k):
    """lambda_min(D), ||D^-1 K||, ||E1|| at box points x (B, d), the layout's vertex
    parameters at s_vert (B, v) and stiffness k (B, n)."""
    q, p = lay.split(x)
    for j, nm in enumerate(lay.vertex_params):
        p[nm] = s_vert[:, j]
    d = model.inertia(q, p or None)
    lam = np.linalg.eigvalsh(d)[:, 0]
    y = np.linalg.solve(d, k[:, None, :] * np.eye(spec.n))
    beta = np.linalg.norm(y, 2, axis=(-2, -1))
    kbar = np.array([spec.parameter(nm).nominal for nm in _stiff_names(spec)])
    e1 = model.inertia(q, None) @ y / kbar[:, None] - np.eye(spec.n)
    return lam, beta, np.linalg.norm(e1, 2, axis=(-2, -1))


def _polish(fn, start, lo, hi, maxiter=40):
    """L-BFGS-B on fn (points (B, m) -> values (B,)) within [lo, hi], with the gradient by
    central differences in one batched call: the least value found."""
    h = 1e-7 * np.maximum(1.0, hi - lo)

    def fun(z):
        pts = np.vstack([z, np.clip(z + np.diag(h), lo, hi), np.clip(z - np.diag(h), lo, hi)])
        v = fn(pts)
        m = z.size
        step = np.clip(z + h, lo, hi) - np.clip(z - h, lo, hi)
        return float(v[0]), (v[1:m + 1] - v[m + 1:]) / np.where(step > 0, step, 1.0)

    res = minimize(fun, start, jac=True, method="L-BFGS-B",
                   bounds=list(zip(lo, hi, strict=True)), options={"maxiter": maxiter})
    return min(float(res.fun), float(fn(start[None])[0]))


def _box_extremes(spec, model, lay, lo, hi, rng, samples, polish, maxima=True):
    """min lambda_min, max ||D^-1 K||, max ||E1|| over the box x the full ranges of the
    vertex parameters and of K: dense samples (with vertices), then L-BFGS-B from the best."""
    d, v = lo.size, len(lay.vertex_params)
    vlo = np.array([spec.parameter(nm).min for nm in lay.vertex_params])
    vhi = np.array([spec.parameter(nm).max for nm in lay.vertex_params])
    klo, khi = _param_box(spec, _stiff_names(spec))
    all_lo, all_hi = np.concatenate([lo, vlo, klo]), np.concatenate([hi, vhi, khi])
    t = rng.random((samples, all_lo.size))
    t[: samples // 4] = np.round(t[: samples // 4])
    pts = all_lo + (all_hi - all_lo) * t

    def fns(p):
        return _objectives(spec, model, lay, p[:, :d], p[:, d:d + v], p[:, d + v:])

    vals = fns(pts)
    out = []
    for which, sign in ((0, 1.0), (1, -1.0), (2, -1.0)):
        f = sign * vals[which]
        best = float(f.min())
        for start in pts[np.argsort(f)[:polish if maxima or which == 0 else 0]]:
            best = min(best, _polish(lambda z, w=which, s=sign: s * fns(z)[w], start,
                                     all_lo, all_hi))
        out.append(sign * best)
    return out


def _check_box_bounds(spec, model, lay, rng, scales, boxes=4, samples=400, polish=2):
    """alpha_lower, beta_upper, e1_upper on random boxes of ``lay`` against the extremes of
    the samples. beta_upper and e1_upper take the parameters of the layout's boxes only (the
    others at their nominal value), as prove_max calls them: with vertex parameters in the
    layout only alpha_lower is checked."""
    maxima = not lay.vertex_params
    for scale in scales:
        lo0, hi0 = lay.lower, lay.upper
        centre = lo0 + (hi0 - lo0) * rng.random((boxes, lo0.size))
        half = 0.5 * (hi0 - lo0) * scale * rng.random((boxes, lo0.size))
        lo, hi = np.clip(centre - half, lo0, hi0), np.clip(centre + half, lo0, hi0)
        out = [br.alpha_lower(lay, lo, hi)]
        if maxima:
            out += [br.beta_upper(lay, spec, lo, hi), br.e1_upper(lay, spec, lo, hi)]
        for arr in (a for triple in out for a in triple):
            assert not np.any(np.isnan(arr))
        if scale <= 1e-3 and spec.n <= 4:   # small boxes of a well-conditioned D: finite
            assert all(np.all(np.isfinite(t[0])) for t in out), (spec.name, out)
        for b in range(boxes):
            lam, bet, ee = _box_extremes(spec, model, lay, lo[b], hi[b], rng, samples, polish,
                                         maxima)
            assert out[0][0][b] <= lam, (spec.name, scale, b, out[0][0][b], lam)
            if maxima:
                assert out[1][0][b] >= bet, (spec.name, scale, b, out[1][0][b], bet)
                assert out[2][0][b] >= ee, (spec.name, scale, b, out[2][0][b], ee)
            if scale <= 1e-3 and spec.n <= 3:   # and tight on small boxes
                assert out[0][0][b] >= lam - 0.05 * abs(lam)
                assert not maxima or out[1][0][b] <= bet * 1.05


@pytest.mark.parametrize("name", SPEC_NAMES)
def test_box_bounds_against_samples_on_the_example_specs(specs, name):
    _, spec, model = specs[name]
    names = _d_names(spec)
    rng = np.random.default_rng([9, SPEC_NAMES.index(name)])
    # masses as box variables, and enumerated at their vertices (prove_alpha's layout)
    affine = [nm for nm in names if br._is_affine_in_d(spec.parameter_info(nm))]
    for vertex in ([], affine):
        lay = br.layout(spec, model, names, vertex)
        scales = (1.0, 1e-3) if spec.n < 6 else (0.05, 1e-3)
        _check_box_bounds(spec, model, lay, rng, scales, boxes=3 if spec.n < 6 else 2)


def test_box_bounds_with_a_nominal_model_far_from_the_true_one():
    """The seed arm with nominal masses 0.3 and 5 (biased) and Kbar = (1.6, 3): dDbar/dq2 is
    5 times dD/dq2, so the slope of E1 rests on both of its terms."""
    text = (SPECS / "seed_2link.yaml").read_text()
    text = text.replace("mass: {nominal: 1.0,", "mass: {nominal: 0.3, biased: true,", 1)
    text = text.replace("mass: {nominal: 1.0,", "mass: {nominal: 5.0, biased: true,", 1)
    text = text.replace("stiffness: {nominal: 0.5,", "stiffness: {nominal: 1.6,", 1)
    text = text.replace("stiffness: {nominal: 0.5,", "stiffness: {nominal: 3.0,", 1)
    spec = load_spec_text(text, "biased.yaml")
    model = build_model(spec)
    assert model.nominal["links[1].mass"] == 5.0
    lay = br.layout(spec, model, _d_names(spec))
    _check_box_bounds(spec, model, lay, np.random.default_rng(77), (1.0, 0.1, 1e-3, 1e-5),
                      boxes=4, samples=300, polish=1)


@pytest.mark.parametrize("arm", RANDOM_ARMS[:3], ids=lambda a: f"{a[1]}-{a[2]}")
def test_box_bounds_against_samples_on_random_arms(arms, arm):
    _, spec, model = arms[arm]
    names = _d_names(spec)
    rng = np.random.default_rng(arm[0] + 100)
    for vertex in ([], [nm for nm in names if br._is_affine_in_d(spec.parameter_info(nm))][:2]):
        lay = br.layout(spec, model, names, vertex)
        _check_box_bounds(spec, model, lay, rng, (0.3, 1e-3), boxes=2, samples=300, polish=1)


@pytest.mark.slow
@pytest.mark.parametrize("arm", RANDOM_ARMS, ids=lambda a: f"{a[1]}-{a[2]}")
def test_box_bounds_against_samples_on_random_arms_slow(arms, arm):
    _, spec, model = arms[arm]
    names = _d_names(spec)
    rng = np.random.default_rng(arm[0] + 200)
    for vertex in ([], [nm for nm in names if br._is_affine_in_d(spec.parameter_info(nm))][:6]):
        lay = br.layout(spec, model, names, vertex)
        _check_box_bounds(spec, model, lay, rng, (1.0, 0.1, 1e-3, 1e-6), boxes=6,
                          samples=1000, polish=3)


# --------------------------------------------------------------------------------------------
# 3. Brackets against independent values
# --------------------------------------------------------------------------------------------


def _budget(spec):
    return spec.doc.verification.brackets.budget(spec.n), spec.doc.verification.brackets.gap


def _seed_truth(kbar=(0.5, 0.5), mbar=(1.0, 1.0)):
    """alpha, beta, rho_E1 of the seed arm from (61): a grid over q2 (D depends on cos q2),
    the masses and the stiffness over their whole ranges (not only the vertices), polished by
    L-BFGS-B from the best grid points; ``kbar``, ``mbar``: the nominal model of E1."""
    q2 = np.linspace(0.0, math.pi, 361)
    m = np.linspace(0.8, 1.2, 9)
    k = np.linspace(0.8, 1.2, 5)
    g = np.stack(np.meshgrid(q2, m, m, k, k, indexing="ij"), -1).reshape(-1, 5)
    lo, hi = np.array([0.0, 0.8, 0.8, 0.8, 0.8]), np.array([math.pi, 1.2, 1.2, 1.2, 1.2])
    inv_kbar = np.diag(1.0 / np.asarray(kbar))

    def fns(x):
        d = _seed_d(x[:, 0], x[:, 1], x[:, 2])
        dbar = _seed_d(x[:, 0], np.full(len(x), mbar[0]), np.full(len(x), mbar[1]))
        y = np.linalg.solve(d, x[:, 3:, None] * np.eye(2))
        e1 = inv_kbar @ dbar @ y - np.eye(2)
        return (np.linalg.eigvalsh(d)[:, 0], np.linalg.norm(y, 2, axis=(-2, -1)),
                np.linalg.norm(e1, 2, axis=(-2, -1)))

    vals = fns(g)
    out = []
    for which, sign in ((0, 1.0), (1, -1.0), (2, -1.0)):
        f = sign * vals[which]
        best = float(f.min())
        for start in g[np.argsort(f)[:4]]:
            best = min(best, _polish(lambda z, w=which, s=sign: s * fns(z)[w], start, lo, hi,
                                     maxiter=200))
        out.append(sign * best)
    return out


def _sampled(spec, model, fn, count, seed):
    """A crude estimate from ``count`` uniform samples (what a small sampler would report)."""
    cfg = assumption_constants.configuration_set(spec)
    rng = np.random.default_rng(seed)
    names = [p.name for p in spec.uncertain if not p.name.startswith("gravity")
             and not p.name.endswith("rotor_inertia")]
    q = np.array(cfg.lower) + (np.array(cfg.upper) - np.array(cfg.lower)) * rng.random(
        (count, spec.n))
    lo, hi = _param_box(spec, names)
    p = lo + (hi - lo) * rng.random((count, len(names)))
    return fn(q, {nm: p[:, i] for i, nm in enumerate(names)})


def _beta_fn(model):
    def f(q, p):
        y = np.linalg.solve(model.inertia(q, p), model.stiffness(p))
        return np.linalg.norm(y, 2, axis=(-2, -1))
    return f


def _no_nan(b):
    assert not any(math.isnan(v) for v in (b.lower, b.upper, b.gap, b.max_condition))
    assert b.lower <= b.upper


@pytest.fixture(scope="module")
def seed_brackets(specs):
    _, spec, model = specs["seed_2link"]
    boxes, gap = _budget(spec)
    names = assumption_constants._d_k_names(spec)
    est = {"alpha": float(_sampled(spec, model, lambda q, p: np.linalg.eigvalsh(
               model.inertia(q, p))[:, 0], 200, 1).min()),
           "beta": float(_sampled(spec, model, _beta_fn(model), 200, 2).max()),
           "rho_E1": float(_sampled(spec, model, assumption_constants._e1_norm_fn(spec, model),
                           200, 3)
                           .max())}
    return {"alpha": br.prove_alpha(spec, model, names, est["alpha"], None, gap=gap,
                                    max_boxes=boxes),
            "beta": br.prove_max("beta", spec, model, names, est["beta"], gap=gap,
                                 max_boxes=boxes),
            "rho_E1": br.prove_max("rho_E1", spec, model, names, est["rho_E1"], gap=gap,
                                   max_boxes=boxes),
            "estimates": est}


def test_seed_brackets_contain_the_true_constants_and_close(seed_brackets):
    alpha, beta, rho = _seed_truth()
    a, b, e = seed_brackets["alpha"], seed_brackets["beta"], seed_brackets["rho_E1"]
    for x in (a, b, e):
        _no_nan(x)
        assert x.closed and x.gap <= 0.01 and x.boxes <= 20000 and x.note == ""
    tol = 1e-12
    assert a.lower <= alpha <= a.upper * (1 + tol) and a.upper <= alpha * 1.011
    assert b.lower <= beta * (1 + tol) and b.upper >= beta and b.upper <= beta * 1.011
    assert e.lower <= rho * (1 + tol) and e.upper >= rho and e.upper <= rho * 1.011
    assert a.vertices == 4 and b.vertices == 4 and e.vertices == 4
    # the branch and bound improved on the crude estimates, and says where
    est = seed_brackets["estimates"]
    assert a.upper <= est["alpha"] and b.lower >= est["beta"] and e.lower >= est["rho_E1"]
    assert b.witness is not None and len(b.witness["q"]) == 2


@pytest.mark.slow
def test_seed_brackets_at_a_tenth_of_the_gap(specs):
    _, spec, model = specs["seed_2link"]
    names = assumption_constants._d_k_names(spec)
    alpha, beta, rho = _seed_truth()
    a = br.prove_alpha(spec, model, names, 1.0, None, gap=1e-3, max_boxes=200000)
    b = br.prove_max("beta", spec, model, names, 0.0, gap=1e-3, max_boxes=200000)
    e = br.prove_max("rho_E1", spec, model, names, 0.0, gap=1e-3, max_boxes=200000)
    for x in (a, b, e):
        _no_nan(x)
        assert x.closed
    assert a.lower <= alpha <= a.upper * (1 + 1e-12) and a.upper <= alpha * (1 + 1.1e-3)
    assert b.lower <= beta * (1 + 1e-12) <= b.upper * (1 + 1e-12) <= beta * (1 + 1.1e-3)
    assert e.lower <= rho * (1 + 1e-12) <= e.upper * (1 + 1e-12) <= rho * (1 + 1.1e-3)


def test_a_repaired_nominal_model_is_bracketed_too(specs):
    """prove_max with ``nominal`` (suggest_nominal's Kbar and nominal masses) against the
    grid of (61) with that nominal model."""
    _, spec, model = specs["seed_2link"]
    boxes, gap = _budget(spec)
    # a nominal model far from the true one: dDbar/dq2 is 5 times dD/dq2, so the slope of
    # E1 rests on both terms of d(Dbar D^-1)/dq2 = dDbar D^-1 - Dbar D^-1 dD D^-1
    nominal = {"links[0].joint.stiffness": 1.6, "links[1].joint.stiffness": 3.0,
               "links[0].mass": 0.3, "links[1].mass": 5.0}
    rho = _seed_truth((1.6, 3.0), (0.3, 5.0))[2]
    e = br.prove_max("rho_E1", spec, model, assumption_constants._d_k_names(spec), 0.0, gap=gap,
                     max_boxes=boxes, nominal=nominal)
    _no_nan(e)
    assert e.lower <= rho * (1 + 1e-12) and e.upper >= rho and e.closed
    assert e.upper <= rho * 1.011


def _single_link_truth(spec):
    m = spec.parameter("links[0].mass")
    k = spec.parameter("links[0].joint.stiffness")
    izz = spec.parameter("links[0].inertia.zz").nominal
    with mpmath.workdps(40):
        d = [_mp(mm) * mpmath.mpf(1) / 4 + _mp(izz) for mm in (m.min, m.max)]
        dbar = _mp(m.nominal) / 4 + _mp(izz)
        alpha = min(d)
        beta = _mp(k.max) / min(d)
        rho = max(abs(_mp(kk) / _mp(k.nominal) * dbar / dd - 1) for kk in (k.min, k.max)
                  for dd in d)
    return float(alpha), float(beta), float(rho)


@pytest.mark.parametrize("name", ["single_link", "single_link_ct"])
def test_single_link_brackets_match_the_closed_forms(specs, name):
    """D = m lc^2 + Izz does not depend on q: alpha = D(m_min), beta = K_max / D(m_min),
    rho_E1 = max |(K/Kbar)(Dbar/D) - 1| over the ends of both ranges."""
    _, spec, model = specs[name]
    boxes, gap = _budget(spec)
    names = assumption_constants._d_k_names(spec)
    alpha, beta, rho = _single_link_truth(spec)
    a = br.prove_alpha(spec, model, names, 10.0, None, gap=gap, max_boxes=boxes)
    b = br.prove_max("beta", spec, model, names, 0.0, gap=gap, max_boxes=boxes)
    e = br.prove_max("rho_E1", spec, model, names, 0.0, gap=gap, max_boxes=boxes)
    for x in (a, b, e):
        _no_nan(x)
        assert x.closed
    assert a.lower <= alpha <= a.upper and a.upper == pytest.approx(alpha, rel=1e-14)
    assert a.lower >= alpha * (1 - 1e-10)          # the mass vertices are exact
    assert b.lower <= beta <= b.upper <= beta * 1.011
    assert e.lower <= rho <= e.upper <= rho * 1.011
    # with the mass known, D is one point: the bound is exact up to rounding
    known = load_spec_text((SPECS / f"{name}.yaml").read_text().replace(
        "mass: {nominal: 1.0, min: 0.9, max: 1.1}", "mass: 1.0"), "known.yaml")
    kmax = known.parameter("links[0].joint.stiffness").max
    exact = kmax / (0.25 + known.parameter("links[0].inertia.zz").nominal)
    bk = br.prove_max("beta", known, build_model(known), assumption_constants._d_k_names(known),
                      0.0,
                      gap=gap, max_boxes=boxes)
    assert bk.boxes == 1 and bk.lower <= exact <= bk.upper <= exact * (1 + 1e-12)


# --------------------------------------------------------------------------------------------
# 4. A sharp interior peak that sampling misses
# --------------------------------------------------------------------------------------------


def _rp_truth(c_half, e, m2s, kmax=1.1):
    """At q2 = 0 (D(q2) - D(0) = diag(m2 q2^2, 0) >= 0, so lambda_min is least there):
    alpha = min over m2 of lambda_min(D(0)), beta = K_max / lambda_min(D(0)) for the nominal
    m2 (with m2 fixed)."""
    with mpmath.workdps(60):
        lams = []
        for m2 in m2s:
            m2, e_, c = _mp(m2), _mp(e), 2 * _mp(c_half)
            d = mpmath.matrix([[c + m2 * e_ * e_, -m2 * e_], [-m2 * e_, m2]])
            ev = mpmath.eigsy(d, eigvals_only=True)
            lams.append(min(ev[i] for i in range(ev.rows)))
        return float(min(lams)), float(_mp(kmax) / lams[0])


@pytest.mark.parametrize("c_half", [5e-7, 5e-9])
def test_a_peak_of_width_1e_4_is_contained_though_sampling_misses_it(c_half):
    """||D^-1 K|| of the revolute-prismatic arm peaks at q2 = 0 in a window of width
    about 2 sqrt(c) (2e-3, 2e-4) of the range [-3.7, 6.1]: 200 uniform samples miss the peak
    by a factor of 10 to 1000, the proven bracket contains it."""
    robot, spec = _rp_arm(c_half)
    model = build_model(spec)
    q = np.array([[0.0, 0.0], [0.0, 0.37], [1.0, -2.0]])
    for b in range(3):   # the closed form of the docstring is the model's D
        exact = _mp_inertia(robot, dict(model.nominal), q[b])
        assert np.allclose(np.array(exact.tolist(), dtype=float), model.inertia(q[b]),
                           rtol=1e-14, atol=1e-18)
        assert float(exact[0, 0]) == pytest.approx(2 * c_half + q[b, 1] ** 2 + 0.01, rel=1e-14)
    _, beta = _rp_truth(c_half, 0.1, [1.0])
    est = float(_sampled(spec, model, _beta_fn(model), 200, 5).max())
    assert est < 0.1 * beta
    names = assumption_constants._d_k_names(spec)
    b = br.prove_max("beta", spec, model, names, est, gap=0.01, max_boxes=20000)
    _no_nan(b)
    # the attained end is a float evaluation: right to cond(D) u
    assert b.lower <= beta * (1 + 1e-15 * b.max_condition) and b.upper >= beta and b.closed
    assert b.max_condition > 1e5 and b.max_condition < limits.MAX_CONDITION_D
    assert abs(b.witness["q"][1]) < 1e-3
    # rho_E1: with m2 known, D = Dbar and E1 = Kbar^-1 K - I exactly (0.1); the bound through
    # D^-1 cannot see that D and Dbar cancel, so it does not close, but it contains 0.1
    e = br.prove_max("rho_E1", spec, model, names, 0.0, gap=0.01, max_boxes=2000)
    _no_nan(e)
    assert e.lower <= 0.1 * (1 + 1e-15 * e.max_condition) and e.upper >= 0.1


def test_a_dip_of_lambda_min_with_an_uncertain_mass_is_contained():
    robot, spec = _rp_arm(5e-9, m2=(1.0, 0.9, 1.1))
    model = build_model(spec)
    alpha, _ = _rp_truth(5e-9, 0.1, [0.9, 1.1])
    est = float(_sampled(spec, model, lambda q, p: np.linalg.eigvalsh(
        model.inertia(q, p))[:, 0], 200, 6).min())
    assert est > 10 * alpha
    a = br.prove_alpha(spec, model, assumption_constants._d_k_names(spec), est, None, gap=0.01,
                       max_boxes=20000)
    _no_nan(a)
    assert a.lower <= alpha <= a.upper * (1 + 1e-9) and a.closed and a.vertices == 2
    # the mass is uncertain: ||D^-1 K|| is no longer convex in it; the bound is an honest
    # infinity or contains the peak
    b = br.prove_max("beta", spec, model, assumption_constants._d_k_names(spec), 0.0, gap=0.01,
                     max_boxes=3000)
    _no_nan(b)
    assert b.upper >= _rp_truth(5e-9, 0.1, [0.9])[1]


# --------------------------------------------------------------------------------------------
# 5. D near-singular: nothing is claimed through D^-1, and nothing is certified
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("e, q2_range", [(0.1, (-3.7, 6.1)), (0.1, (-1.0, 1.0)),
                                         (0.5, (-1.0, 1.0))],
                         ids=["singular-inside", "singular-at-the-centre",
                              "float-singular-at-the-centre"])
def test_singular_d_gives_no_finite_bound_through_its_inverse(e, q2_range):
    """c = 0: D is singular at q2 = 0 (det D = m2^2 q2^2). Then sup ||D^-1 K|| = inf and
    alpha = 0; and Dbar D^-1 = (m2bar / m2) I for q2 != 0, so sup ||E1|| is
    1.1 / 0.9 - 1 = 0.2222 (E1 is undefined at q2 = 0). With a symmetric range the first box
    centre is q2 = 0. Regressions: with e = 0.1 the float D is not singular there
    (cond 4e16) and its float ||E1|| = 1.04 was taken as attained (a bracket [1.04, inf] of a
    constant whose supremum is 0.222); with e = 0.5 the float D is exactly singular there and
    the solve crashed (LinAlgError out of compute_constants)."""
    _, spec = _rp_arm(0.0, e=e, m2=(1.0, 0.9, 1.1), q2_range=q2_range)
    model = build_model(spec)
    names = assumption_constants._d_k_names(spec)
    b = br.prove_max("beta", spec, model, names, 1.0, gap=0.01, max_boxes=2000)
    r = br.prove_max("rho_E1", spec, model, names, 0.1, gap=0.01, max_boxes=2000)
    a = br.prove_alpha(spec, model, names, 1.0, None, gap=0.01, max_boxes=2000)
    for x in (a, b, r):
        _no_nan(x)
    assert b.upper == math.inf and not b.finite
    assert r.upper == math.inf or r.max_condition > limits.MAX_CONDITION_D
    assert r.lower <= 1.1 / 0.9 - 1 + 1e-9           # an attained value, not round-off
    assert a.lower <= 0.0
    if q2_range[0] == -1.0:
        return
    const = assumption_constants.compute_constants(spec, model,
                                                   samples=limits.MIN_SAMPLES_CONSTANTS,
                                     starts=0, seed=0, boxes=2000)
    assert not const.beta.proven and not const.rho_E1.proven
    assert not (const.alpha.proven and const.alpha.sound_min > 0)
    assert const.alpha.max_condition > limits.MAX_CONDITION_D
    checks = {c.id: c for c in assumption_checks(spec, const)}
    assert not checks["assumption-2"].holds and "near-singular" in checks["assumption-2"].message
    assert not (checks["assumption-4"].holds and checks["assumption-4"].evidence == "proven")


def test_nearly_singular_d_in_a_tiny_window_is_flagged():
    """c = 1e-14: cond D about 1e14 for |q2| < 1e-7 only (a window 200 uniform samples miss).
    The bracket of beta is infinite or flagged, and the pipeline does not decide
    Assumption 2 on it."""
    _, spec = _rp_arm(5e-15, m2=(1.0, 0.9, 1.1))
    model = build_model(spec)
    const = assumption_constants.compute_constants(spec, model,
                                                   samples=limits.MIN_SAMPLES_CONSTANTS,
                                     starts=0, seed=0, boxes=4000)
    for c in (const.alpha, const.beta, const.rho_E1):
        _no_nan(c.bound)
        assert not (c.bound.finite and c.bound.max_condition <= limits.MAX_CONDITION_D
                    and c.name != "alpha" and c.bound.upper < 1e13)
    assert not const.beta.proven and not const.rho_E1.proven
    checks = {c.id: c for c in assumption_checks(spec, const)}
    assert not checks["assumption-2"].holds


def test_the_pipeline_does_not_certify_a_singular_d():
    robot, _ = _rp_arm(0.0, m2=(1.0, 0.9, 1.1))
    head = yaml.safe_dump({"format": "fjm-verify/spec/1", "name": "rp", "robot": robot},
                          sort_keys=False)
    text = (head + _TAIL.format(ones=[1.0] * 2, zeros=[0.0, 1.2])
            + "verification:\n  samples: {constants: 1000, bounding: 1000, "
              "optimizer_starts: 0}\n  brackets: {boxes: 2000}\n")
    cert = verify(load_spec_text(text, "rp.yaml"), RunOptions(simulate=False))
    assert cert.verdict == "not-certified"
    a2 = next(c for c in cert.checks if c.id == "assumption-2")
    assert not a2.holds and "near-singular" in a2.message
    assert not any(c.holds and c.evidence == "proven" and c.id == "assumption-4"
                   for c in cert.checks)


# --------------------------------------------------------------------------------------------
# 6. Determinism
# --------------------------------------------------------------------------------------------


def test_the_same_inputs_give_identical_brackets(specs):
    _, spec, model = specs["seed_2link"]
    names = assumption_constants._d_k_names(spec)

    def run():
        return [br.prove_alpha(spec, model, names, 0.6, None, gap=0.01, max_boxes=300),
                br.prove_max("beta", spec, model, names, 2.0, gap=0.01, max_boxes=300),
                br.prove_max("rho_E1", spec, model, names, 1.0, gap=0.01, max_boxes=300)]

    first, second = run(), run()
    assert first == second
    lay = br.layout(spec, model, _d_names(spec))
    lo, hi = lay.lower[None], lay.upper[None]
    for fn in (lambda: br.alpha_lower(lay, lo, hi), lambda: br.beta_upper(lay, spec, lo, hi),
               lambda: br.e1_upper(lay, spec, lo, hi)):
        x, y = fn(), fn()
        assert all(np.array_equal(u, v) for u, v in zip(x, y, strict=True))


def _chain(n, stiffness):
    link = {"joint": {"type": "revolute", "dh": {"a": 0.3}, "stiffness": stiffness,
                      "rotor_inertia": 0.01},
            "mass": {"nominal": 1.0, "min": 0.9, "max": 1.1}, "com": [-0.15, 0.0, 0.0],
            "inertia": {"xx": 0.0, "yy": 0.01, "zz": 0.01}}
    return _spec({"name": f"chain {n}", "convention": "dh", "gravity": [0.0, -9.81, 0.0],
                  "links": [link] * n})


def test_known_stiffnesses_add_no_vertices():
    """A known stiffness is one value: 30 known joints give one vertex, at once (the product
    of 2^30 equal tuples was built before it was deduplicated: a 32-link spec hung)."""
    spec = _chain(30, 50.0)
    assert br.stiffness_vertices(spec) == 1
    model = build_model(spec)
    lay = br.layout(spec, model, [])
    verts, kbar = br._stiffness(lay, spec, 1)
    assert verts.shape == (1, 30) and (verts == 50.0).all() and (kbar == 50.0).all()
    mixed = _chain(3, {"nominal": 50.0, "min": 40.0, "max": 60.0})
    assert br.stiffness_vertices(mixed) == 8
    assert br._stiffness(br.layout(mixed, build_model(mixed), []), mixed, 1)[0].shape == (8, 3)


def test_too_many_uncertain_stiffnesses_skip_the_proof_and_say_so():
    """Nine uncertain stiffnesses make 512 vertices: beta and rho_E1 keep their sampled
    estimates, unproven, with the reason, and the run does not try to enumerate them."""
    spec = _chain(9, {"nominal": 50.0, "min": 40.0, "max": 60.0})
    assert br.stiffness_vertices(spec) == 512 > br.MAX_STIFFNESS_VERTICES
    with pytest.raises(ValueError, match="512 stiffness vertices"):
        br._stiffness(br.layout(spec, build_model(spec), []), spec, 1)
    said = []
    const = assumption_constants.compute_constants(
        spec, build_model(spec), samples=limits.MIN_SAMPLES_CONSTANTS, starts=0, seed=0,
        boxes=50, progress=said.append)
    assert not const.beta.proven and not const.rho_E1.proven
    for c in (const.beta, const.rho_E1):
        assert "not proven" in c.note and "512 vertices" in c.note
    assert any("512 vertices" in m for m in said)
