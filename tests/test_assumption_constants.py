"""Assumption constants against closed forms and independent grids."""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest

from fjm_verify import assumption_constants
from fjm_verify.model import build_model
from fjm_verify.spec import load_spec_text

ROOT = Path(__file__).resolve().parent.parent


def _seed_D(q2, m1, m2):
    """(61) with l1 = 1, l2 = lc2 = 0.5, lc1 = 0.5, I1 = I2 = 1: written out independently."""
    a11 = m2 * 0.5
    a12 = m2 * (1 + 0.25) + m1 * 0.25 + 2.0
    a22 = m2 * 0.25 + 1.0
    c = np.cos(q2)
    return np.array([[2 * a11 * c + a12, a11 * c + a22], [a11 * c + a22, a22]])


@pytest.fixture(scope="module")
def seed_constants(seed_spec, seed_model):
    return assumption_constants.compute_constants(seed_spec, seed_model, samples=4000, starts=4,
                                                  seed=3)


def test_exact_constants_of_the_seed(seed_constants):
    c = seed_constants
    # Kbar = 0.5, K in [0.8, 1.2]: max |K/Kbar - 1| = 1.4; Jbar = 0.25, J = 0.5: Jbar/J - 1.
    assert c.rho_E1_known_D.value == pytest.approx(1.4, abs=1e-12)
    assert c.rho_E1_known_D.method == "rigorous" and not c.rho_E1_known_D.estimate
    assert c.lambda_E2.value == pytest.approx(-0.5, abs=1e-12)
    assert c.k_max.value == pytest.approx(1.2, abs=1e-12)
    assert not c.d_known  # masses are uncertain


def test_sampled_constants_match_an_independent_grid(seed_constants):
    # The extremes over (q2, m1, m2, K1, K2): D depends on q2 only; grid the box vertices.
    q2 = np.linspace(-math.pi, math.pi, 721)
    alphas, rhos, betas = [], [], []
    for m1 in (0.8, 1.2):
        for m2 in (0.8, 1.2):
            for k1 in (0.8, 1.2):
                for k2 in (0.8, 1.2):
                    k = np.diag([k1, k2])
                    for x in q2:
                        d = _seed_D(x, m1, m2)
                        dbar = _seed_D(x, 1.0, 1.0)
                        alphas.append(np.linalg.eigvalsh(d)[0])
                        dik = np.linalg.solve(d, k)
                        rhos.append(np.linalg.norm(np.diag([2.0, 2.0]) @ dbar @ dik
                                                   - np.eye(2), 2))
                        betas.append(np.linalg.norm(dik, 2))
    c = seed_constants
    assert c.alpha.value == pytest.approx(min(alphas), rel=1e-4)
    assert c.rho_E1.value == pytest.approx(max(rhos), rel=1e-4)
    assert c.beta.value == pytest.approx(max(betas), rel=1e-4)
    # an estimate never beats the true extreme by more than the grid's resolution
    assert c.rho_E1.value <= max(rhos) * (1 + 1e-4)
    for est in (c.alpha, c.rho_E1, c.beta):
        assert est.estimate and est.method in ("sampled", "optimised")
        assert est.samples == 4000 and est.seed == 3
        assert len(est.witness["q"]) == 2


def test_witness_reproduces_the_value(seed_spec, seed_model, seed_constants):
    w = seed_constants.rho_E1.witness
    q = np.array([w["q"]])
    params = {k: np.array([v]) for k, v in w["sigma"].items()}
    d = seed_model.inertia(q, params)[0]
    dbar = seed_model.inertia(q, None)[0]
    k = seed_model.stiffness(params)[0] if seed_model.stiffness(params).ndim == 3 \
        else seed_model.stiffness(params)
    e1 = np.diag(1 / np.array([0.5, 0.5])) @ dbar @ np.linalg.solve(d, k) - np.eye(2)
    assert np.linalg.norm(e1, 2) == pytest.approx(seed_constants.rho_E1.value, rel=1e-10)


def test_deterministic_and_seed_dependent(seed_spec, seed_model):
    a = assumption_constants.compute_constants(seed_spec, seed_model, samples=500, starts=1, seed=5)
    b = assumption_constants.compute_constants(seed_spec, seed_model, samples=500, starts=1, seed=5)
    c = assumption_constants.compute_constants(seed_spec, seed_model, samples=500, starts=0, seed=6)
    assert a.rho_E1.value == b.rho_E1.value and a.rho_E1.witness == b.rho_E1.witness
    assert c.rho_E1.witness != a.rho_E1.witness


def test_single_link_closed_form(link_spec, link_model):
    c = assumption_constants.compute_constants(link_spec, link_model, samples=2000, starts=2,
                                               seed=0)
    izz, lc = 1.0 / 12.0, 0.5
    d = lambda m: m * lc**2 + izz  # noqa: E731
    assert c.alpha.value == pytest.approx(d(0.9), rel=1e-9)
    worst = max(abs(d(1.0) / d(m) * k / 100.0 - 1) for m in (0.9, 1.1) for k in (80, 120))
    assert c.rho_E1.value == pytest.approx(worst, rel=1e-6)
    assert c.beta.value == pytest.approx(120.0 / d(0.9), rel=1e-6)


def test_rho_k_forms(seed_constants):
    p1 = np.kron(np.array([[1.5, 0.5], [0.5, 0.5]]), np.eye(2))
    rk = assumption_constants.rho_k(seed_constants, p1)
    alpha, beta = seed_constants.alpha, seed_constants.beta
    assert alpha.proven and beta.proven and not rk.estimate
    # the proven ends: alpha's lower bound, beta's upper bound, rounded up, never the estimate
    paper = np.linalg.norm(p1, 2) * 1.2 / alpha.bound.lower
    tight = np.linalg.norm(p1[:, 2:], 2) * beta.bound.upper
    assert paper <= rk.paper_47 <= paper * (1 + 1e-13)
    assert tight <= rk.tight <= tight * (1 + 1e-13)
    assert rk.tight > np.linalg.norm(p1[:, 2:], 2) * beta.value
    assert rk.value == min(rk.tight, rk.paper_47) and rk.tight <= rk.paper_47


def test_suggested_nominal_is_rechecked(seed_spec, seed_model, seed_constants):
    fix = assumption_constants.suggest_nominal(seed_spec, seed_model, seed_constants,
                                               samples=2000, seed=1,
                                 boxes=20000)
    nom = {k: fix.nominal.get(k, seed_spec.parameter(k).nominal)
           for k in ("links[0].mass", "links[1].mass", "links[0].joint.stiffness",
                     "links[1].joint.stiffness")}
    kbar = np.diag([nom["links[0].joint.stiffness"], nom["links[1].joint.stiffness"]])

    def worst(kb, m1bar, m2bar):
        q2 = np.linspace(-math.pi, math.pi, 361)
        return max(
            np.linalg.norm(np.linalg.inv(kb) @ _seed_D(x, m1bar, m2bar) @ np.linalg.solve(
                _seed_D(x, m1, m2), np.diag([k1, k2])) - np.eye(2), 2)
            for x in q2 for m1 in (0.8, 1.2) for m2 in (0.8, 1.2) for k1 in (0.8, 1.2)
            for k2 in (0.8, 1.2))

    # independent recomputation with the closed form D of (61) at the suggested nominal model
    mine = worst(kbar, nom["links[0].mass"], nom["links[1].mass"])
    assert fix.rho_E1 == pytest.approx(mine, rel=2e-3)
    # the proven bound contains it, and the suggestion beats the midpoints of the ranges
    assert fix.proven_upper is not None and mine <= fix.proven_upper <= mine * 1.02
    assert mine < worst(np.eye(2), 1.0, 1.0)
    assert fix.holds == (fix.proven_upper < 1 / math.sqrt(2))


def test_suggested_stiffness_with_known_d_is_the_midpoint():
    """max |K/Kbar - 1| over [K_min, K_max] is least at the midpoint, not the harmonic mean:
    a rotary flexible joint with K in [0.533, 3.032] satisfies Assumption 2 (limit 1) with
    Kbar = 1.7825, while the harmonic mean 0.9066 gives 2.34."""
    text = (ROOT / "specs" / "single_link_ct.yaml").read_text()
    text = text.replace("stiffness: {nominal: 1.0, min: 0.9, max: 1.1}",
                        "stiffness: {nominal: 0.5, min: 0.533, max: 3.032, biased: true}")
    text = re.sub(r"(mass: )\{[^}]*\}", r"\1 1.0", text)
    spec = load_spec_text(text, "rotary.yaml")
    model = build_model(spec)
    const = assumption_constants.compute_constants(spec, model, samples=1000, starts=0, seed=0,
                                                   boxes=0)
    assert const.d_known and const.rho_E1_known_D.value > 1
    fix = assumption_constants.suggest_nominal(spec, model, const, samples=1000, seed=0)
    assert fix.nominal["links[0].joint.stiffness"] == pytest.approx((0.533 + 3.032) / 2)
    assert fix.rho_E1 == pytest.approx((3.032 - 0.533) / (3.032 + 0.533))
    assert fix.holds


def test_suggest_nominal_with_nothing_uncertain_changes_nothing() -> None:
    text = (ROOT / "specs" / "single_link_ct.yaml").read_text()
    text = text.replace("stiffness: {nominal: 1.0, min: 0.9, max: 1.1}", "stiffness: 1.0")
    text = re.sub(r"(mass: )\{[^}]*\}", r"\1 1.0", text)
    spec = load_spec_text(text, "exact.yaml")
    model = build_model(spec)
    const = assumption_constants.compute_constants(spec, model, samples=1000, starts=0, seed=0,
                                                   boxes=0)
    fix = assumption_constants.suggest_nominal(spec, model, const, samples=1000, seed=0)
    assert fix.nominal == {} and fix.holds and fix.rho_E1 == pytest.approx(0.0, abs=1e-12)
