"""Build the TEST FIXTURE certificates of tests/test_report_html.py (synthetic data).

Run from the repository root:  python tests/gold/make_fixtures.py

Inputs: ``seed_2link_snapshot.json``, a real certificate.json of specs/seed_2link.yaml written by
``fjm-verify specs/seed_2link.yaml --out DIR`` at commit 0244043 (no simulation stage yet, no
``figures``). Outputs, both marked as fixtures in ``spec.description`` and
``figures.fixture_note``:

* ``fixture_not_certified.json``: the snapshot unchanged, plus a synthetic
  ``figures.lambda_min_D`` (every other figure stays absent, so the "not computed" notes are
  exercised).
* ``fixture_certified.json``: the snapshot turned into a certified certificate: the synthesised
  design takes the place of the specified one, every check holds, a synthetic ``simulation``
  section, a ``simulation-uub`` check and every figure filled with synthetic curves (damped
  oscillations, not a simulation of anything). It also carries the optional fields
  docs/certificate.md proposes (``spec.robot``, ``spec.description``, ``controller``,
  ``coverage.parameters.*.unit``, ``checks[].witness``/``estimate``).

The numbers are deterministic (a seeded generator); regenerate the gold HTML afterwards
(tests/gold/README.md).
"""

from __future__ import annotations

import copy
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

HERE = Path(__file__).resolve().parent
NOTE = "TEST FIXTURE: synthetic figure data, not the output of a simulation"


def _r(a: Any, digits: int = 6) -> Any:
    """Round for a compact JSON file."""
    if isinstance(a, np.ndarray):
        a = a.tolist()
    if isinstance(a, list):
        return [_r(v, digits) for v in a]
    if isinstance(a, float):
        return float(f"{a:.{digits}g}")
    return a


def lambda_min_d() -> dict[str, Any]:
    """λ_min(D) against q2 for a seed-like 2-link arm: D = [[a1 + 2 a2 c2, a3 + a2 c2],
    [a3 + a2 c2, a3]] with masses in [0.8, 1.2] (the band is min/max over the masses)."""
    q = np.linspace(-math.pi, math.pi, 181)
    lo = np.full_like(q, np.inf)
    hi = np.full_like(q, -np.inf)
    for m1 in (0.8, 1.0, 1.2):
        for m2 in (0.8, 1.0, 1.2):
            a1 = m1 * 0.25 + m2 * (1.0 + 0.25) + 2.0
            a2 = m2 * 0.5
            a3 = m2 * 0.25 + 1.0
            c = np.cos(q)
            d11, d12, d22 = a1 + 2 * a2 * c, a3 + a2 * c, np.full_like(q, a3)
            mean = 0.5 * (d11 + d22)
            rad = np.sqrt((0.5 * (d11 - d22)) ** 2 + d12**2)
            lam = mean - rad
            lo, hi = np.minimum(lo, lam), np.maximum(hi, lam)
    return {"axis": "q2", "unit": "rad", "q": _r(q), "min": _r(lo), "max": _r(hi),
            "alpha": _r(float(lo.min()))}


def _response(t: np.ndarray, amp: float, rate: float, omega: float, offset: float
              ) -> np.ndarray:
    return offset + (amp - offset) * np.exp(-rate * t) * np.cos(omega * t)


def comparison(t: np.ndarray) -> dict[str, Any]:
    """Robust (fast, small offset) against baseline (slow, steady-state error)."""

    def run(rate: float, offset: float, torque: float) -> dict[str, Any]:
        q_err = np.stack([_response(t, 0.5, rate, 1.3, offset),
                          _response(t, -0.5, rate * 1.2, 1.7, -offset * 0.6)])
        dq = np.gradient(q_err, t, axis=1)
        theta_err = q_err * 1.05 + 0.02 * np.exp(-rate * t) * np.sin(6.0 * t)
        dtheta = np.gradient(theta_err, t, axis=1)
        u = torque * np.stack([np.exp(-rate * t) * np.cos(1.3 * t) + 0.1,
                               -0.6 * np.exp(-rate * t) * np.cos(1.7 * t) + 0.05])
        return {k: _r(v, 5) for k, v in (("q_err", q_err), ("dq", dq), ("theta_err", theta_err),
                                         ("dtheta", dtheta), ("u", u))}

    return {
        "t": _r(t),
        "scenario": "the spec's own time variation 1 + 0.2 sin t, x0 = (0.5, -0.5, 0, ...)",
        "robust": {"label": "robust control (23), (36)", **run(0.9, 0.002, 6.0)},
        "baseline": {"label": "feedback linearisation (nominal model)", **run(0.35, 0.08, 4.0)},
    }


def worst_cases(t: np.ndarray, rng: np.random.Generator, d_z: float, r_z: float,
                t_z: float, v_inf: float) -> tuple[dict[str, Any], dict[str, Any]]:
    labels = ["optimiser #1", "vertex (0.8, 1.2, 0.8, 1.2)", "piecewise-constant #17",
              "smooth #4", "spec variation"]
    z_cases, v_cases = [], []
    for i, label in enumerate(labels):
        z0 = 6.2 - 0.4 * i
        z = z0 * np.exp(-(0.6 + 0.1 * i) * t) + 0.03 * (1 + i) * (1 + 0.3 * np.sin(3 * t + i))
        z = z * (1 + 0.02 * rng.standard_normal(t.size))
        z_cases.append({"label": label, "z_norm": _r(np.abs(z), 5)})
        v_cases.append({"label": label, "V": _r(0.9 * z**2, 5)})
    worst = {"t": _r(t), "cases": z_cases, "d_z": _r(d_z), "R_z": _r(r_z), "T_z": _r(t_z)}
    v = {"t": _r(t), "cases": v_cases, "V_inf": _r(v_inf)}
    return worst, v


def violation(rng: np.random.Generator) -> dict[str, Any]:
    methods = (["vertex"] * 16 + ["spec variation"] + ["piecewise-constant"] * 96
               + ["smooth"] * 96 + ["optimiser"] * 47)
    base = {"vertex": 0.0025, "spec variation": 0.002, "piecewise-constant": 0.0022,
            "smooth": 0.0021, "optimiser": 0.0029}
    values = [base[m] * (1 + 0.15 * rng.standard_normal()) for m in methods]
    return {"values": _r(values, 4), "methods": methods, "limit": 1.0,
            "label": "max_{t >= T_z} ||z(t)|| / d̄_z"}


def not_certified(snapshot: dict[str, Any]) -> dict[str, Any]:
    cert = copy.deepcopy(snapshot)
    cert["figures"] = {"fixture_note": NOTE, "lambda_min_D": lambda_min_d()}
    return cert


def certified(snapshot: dict[str, Any]) -> dict[str, Any]:
    rng = np.random.default_rng(20240501)
    cert = copy.deepcopy(snapshot)
    cert["verdict"] = "certified"
    cert["reason"] = ("every assumption and condition holds for the controller as specified "
                      "(sampled constants and bounding functions: estimates, see coverage)")
    cert["spec"] = {
        "path": "tests/gold/fixture_certified.yaml",
        "name": "fixture_certified",
        "sha256": "0" * 64,
        "robot": "TEST FIXTURE: seed-like 2-link flexible-joint arm",
        "description": NOTE + "; the certificate data are a transformed real run of "
                              "specs/seed_2link.yaml",
    }
    for p in cert["coverage"]["parameters"].values():
        p["min"], p["max"] = min(p["min"], p["nominal"]), max(p["max"], p["nominal"])
    units = {"mass": "kg", "stiffness": "N m/rad", "rotor_inertia": "kg m²"}
    for name, p in cert["coverage"]["parameters"].items():
        p["unit"] = units[name.rsplit(".", 1)[1]]
    syn = copy.deepcopy(cert["synthesis"])
    syn["method"] = "as-specified"
    cert["lyapunov"].update({k: v for k, v in syn.items() if k not in ("budget", "objective")})
    cert.pop("repair_nominal", None)
    cert["repairs"] = []
    cert["controller"] = {
        "structure": "robust-only", "link_acceleration": "measured",
        "L11": [1.0, 1.0], "L21": [2.0, 2.0], "L12": [1.0, 1.0], "L22": [2.0, 2.0],
        "eps1": 150.0, "eps2": 150.0, "P1": "synthesised", "P2": "synthesised",
        "setpoint": [math.pi, 0.0],
    }
    d_z, r_z = cert["lyapunov"]["d_z"], cert["lyapunov"]["R_z"]
    t_z = cert["lyapunov"]["T_z"]
    values = {"assumption-2": 0.4659, "bounding-rho1": 0.61}
    for chk in cert["checks"]:
        if chk["id"] in values:
            chk["value"] = values[chk["id"]]
        if chk["id"] == "condition-54":
            chk["value"] = cert["lyapunov"]["gamma3"]
        if chk["id"] == "operating-region":
            chk["value"] = 9.3
        if chk["id"] == "bounding-rho1":
            chk["method"] = "optimised"
        chk["holds"] = True
        lim, val = chk["limit"], chk["value"]
        chk["margin"] = (lim - val) if chk["relation"] in ("<", "<=") else (val - lim)
        chk["message"] = f"{chk['id']}: holds (fixture)"
    rho1 = cert["bounding"]["rho1"]
    rho1.update(factor=1.0 - math.sqrt(2.0) * 0.4659, ratio=0.61, holds=True,
                method="optimised", samples=20000,
                witness={"z": [0.1, -0.2, 0.0, 0.3], "sigma": {"links[0].mass": 1.2}},
                message="max ||h1||/(c rho1) = 0.61 over 20000 samples (fixture)")
    cert["checks"][0]["witness"] = {"q": [1.92, 0.0], "sigma": {"links[0].mass": 0.8}}
    cert["checks"][0]["estimate"] = True
    # schema 2: evidence levels (the not-certified fixture stays schema 1, the legacy path)
    cert["schema"] = "fjm-verify/certificate/2"
    levels = {"bounding-rho1": "probabilistic", "bounding-rho2": "probabilistic",
              "operating-region": "probabilistic"}
    for chk in cert["checks"]:
        chk["evidence"] = levels.get(chk["id"], "proven")
        chk["eps"] = 0.00069 if chk["evidence"] == "probabilistic" else None
    cert["evidence"] = "probabilistic"
    cert["evidence_detail"] = ("probabilistic: eps = 0.00069, beta = 1e-06 on bounding-rho1, "
                               "bounding-rho2, operating-region")
    cert["required"] = "probabilistic"
    sim_worst = {"method": "optimiser", "sigma": {"links[0].mass": 0.8, "links[1].mass": 1.2},
                 "x0": [0.5, -0.5, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
                 "max_z_after_T_z": 0.85, "ratio_to_d_z": 0.85 / d_z, "t_entry": 0.0}
    cert["simulation"] = {
        "scenarios": 256,
        "integrator": {"method": "fixture", "rtol": 1e-6, "atol": 1e-9},
        "methods": {"vertex": 16, "spec variation": 1, "piecewise-constant": 96,
                    "smooth": 96, "optimiser": 47},
        "worst": sim_worst,
        "baseline": {"steady_state_error": 0.08, "settling_time": 11.2},
        "robust": {"steady_state_error": 0.002, "settling_time": 4.1},
        "monitors": {"h1": {"violations": 0}, "h2": {"violations": 0},
                     "V_dot": {"violations": 0}},
    }
    cert["checks"].append({
        "id": "simulation-uub", "title": "no simulated trajectory leaves the guaranteed ball",
        "equation": "(57), (59)", "holds": True, "value": sim_worst["ratio_to_d_z"],
        "limit": 1.0, "relation": "<=", "margin": 1.0 - sim_worst["ratio_to_d_z"],
        "method": "sampled", "message": "simulation-uub: holds (fixture)",
    })
    t = np.linspace(0.0, 20.0, 401)
    gamma = cert["lyapunov"]
    v_inf = gamma["eps_bar"] * gamma["gamma2"] / gamma["gamma3"]
    worst, v = worst_cases(t, rng, d_z, r_z, t_z, v_inf)
    cert["figures"] = {
        "fixture_note": NOTE,
        "comparison": comparison(t),
        "worst_z": worst,
        "V": v,
        "violation": violation(rng),
        "lambda_min_D": lambda_min_d(),
    }
    return cert


def main() -> None:
    snapshot = json.loads((HERE / "seed_2link_snapshot.json").read_text(encoding="utf-8"))
    for name, cert in (("fixture_not_certified.json", not_certified(snapshot)),
                       ("fixture_certified.json", certified(snapshot))):
        (HERE / name).write_text(json.dumps(cert, indent=1, allow_nan=False) + "\n",
                                 encoding="utf-8")
        print(f"wrote {HERE / name}")


if __name__ == "__main__":
    main()
