"""Tests of fjm_verify/lyapunov.py: Lyapunov equations, condition (54), bounds, synthesis."""

from __future__ import annotations

import json
import math

import cvxpy as cp
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from fjm_verify.errors import EXIT_INVALID, FjmError, SolverError
from fjm_verify.lyapunov import (
    STATUS_MAP,
    BoundaryLayers,
    CouplingBound,
    GainBudget,
    GainLimits,
    Gains,
    LyapunovError,
    analyse,
    best_tau1,
    closed_loop_matrix,
    condition_54,
    lyapunov_from_p,
    map_status,
    reaching_time,
    recheck,
    search_gains,
    solve_lyapunov,
    synthesise,
)

# --------------------------------------------------------------------------------------------
# Fixtures
# --------------------------------------------------------------------------------------------

SEED_GAINS = Gains((1.0, 1.0), (2.0, 2.0), (1.0, 1.0), (2.0, 2.0))
#: eps1 = eps2 = 150 as in section V; lambda_E2 = (0.5 - 0.25)/0.25 = 1 for J = 0.5, Jbar = 0.25.
SEED_LAYERS = BoundaryLayers(eps1=150.0, eps2=150.0, lambda_E2=1.0)
#: Made-up coupling constants: with Q = I the seed gains satisfy (54) for beta = 0.5 ...
EASY = CouplingBound("tight", beta=0.5)
#: ... and violate it for beta = 1.79 (about what the paper's D, K give; see docs).
HARD = CouplingBound("tight", beta=1.79)


def per_joint_blocks(M: np.ndarray, j: int) -> np.ndarray:
    """Joint j's 2 x 2 block (e_j, de_j) of a 2n x 2n matrix."""
    n = M.shape[0] // 2
    idx = [j, n + j]
    return M[np.ix_(idx, idx)]


def from_blocks(blocks: list[np.ndarray]) -> np.ndarray:
    """Assemble a 2n x 2n matrix from per-joint 2 x 2 blocks."""
    n = len(blocks)
    M = np.zeros((2 * n, 2 * n))
    for j, b in enumerate(blocks):
        idx = [j, n + j]
        M[np.ix_(idx, idx)] = b
    return M


@pytest.fixture(scope="module")
def seed_design():
    return analyse(SEED_GAINS, EASY, SEED_LAYERS, Q1=np.eye(4), Q2=np.eye(4), r0=2.0)


@pytest.fixture(scope="module")
def seed_budget(seed_design):
    return GainBudget.from_design(seed_design.P1, seed_design.P2)


# --------------------------------------------------------------------------------------------
# Lyapunov equations (25), (37)
# --------------------------------------------------------------------------------------------


def test_lyapunov_matches_per_joint_closed_form():
    # For A = [[0, 1], [-l1, -l2]] and Q = [[q11, q12], [q12, q22]], A^T P + P A = -Q gives
    # p12 = q11 / (2 l1), p22 = (q22 + 2 p12) / (2 l2), p11 = l1 p22 + l2 p12 - q12.
    rng = np.random.default_rng(7)
    n = 3
    l1 = rng.uniform(0.3, 5.0, n)
    l2 = rng.uniform(0.3, 5.0, n)
    q_blocks, p_blocks = [], []
    for j in range(n):
        R = rng.normal(size=(2, 2))
        q = R @ R.T + 0.5 * np.eye(2)
        p12 = q[0, 0] / (2 * l1[j])
        p22 = (q[1, 1] + 2 * p12) / (2 * l2[j])
        p11 = l1[j] * p22 + l2[j] * p12 - q[0, 1]
        q_blocks.append(q)
        p_blocks.append(np.array([[p11, p12], [p12, p22]]))
    A = closed_loop_matrix(l1, l2, "A1")
    sol = solve_lyapunov(A, from_blocks(q_blocks), "1")
    np.testing.assert_allclose(sol.P, from_blocks(p_blocks), rtol=1e-12, atol=1e-12)
    assert sol.residual < 1e-14
    assert sol.given == "Q" and np.all(sol.eig_P > 0)


def test_seed_example_and_printed_77():
    sol = solve_lyapunov(SEED_GAINS.A1(), np.eye(4), "1")
    expected = np.kron(np.array([[1.5, 0.5], [0.5, 0.5]]), np.eye(2))
    np.testing.assert_allclose(sol.P, expected, rtol=1e-13, atol=1e-13)
    # The paper's (77) prints 9 times that: it is the solution for Q = 9 I, not for Q = I.
    printed_77 = np.array(
        [[13.5, 0, 4.5, 0], [0, 13.5, 0, 4.5], [4.5, 0, 4.5, 0], [0, 4.5, 0, 4.5]]
    )
    back = lyapunov_from_p(SEED_GAINS.A1(), printed_77, "1")
    np.testing.assert_allclose(back.Q, 9.0 * np.eye(4), rtol=1e-13, atol=1e-12)


def test_p_given_round_trip():
    rng = np.random.default_rng(3)
    R = rng.normal(size=(4, 4))
    Q = R @ R.T + np.eye(4)
    A = SEED_GAINS.A2()
    P = solve_lyapunov(A, Q, "2").P
    back = lyapunov_from_p(A, P, "2")
    np.testing.assert_allclose(back.Q, Q, rtol=1e-11, atol=1e-11)
    assert back.given == "P"


def test_p_that_is_not_a_lyapunov_matrix_is_explained():
    A = closed_loop_matrix([1.0], [2.0], "A1")
    with pytest.raises(LyapunovError, match=r"not a Lyapunov matrix for A1") as info:
        lyapunov_from_p(A, np.diag([1.0, 10.0]), "1")
    # Q = [[0, 9], [9, 40]] is indefinite: its smallest eigenvalue is named.
    lam = np.linalg.eigvalsh(np.array([[0.0, 9.0], [9.0, 40.0]]))[0]
    assert f"{lam:.6g}" in str(info.value)


@pytest.mark.parametrize(
    ("L_pos", "L_vel", "bad"),
    [([1.0, -1.0], [2.0, 2.0], "joint 2"), ([1.0, 1.0], [0.0, 2.0], "joint 1")],
)
def test_not_hurwitz_names_matrix_joint_and_eigenvalues(L_pos, L_vel, bad):
    with pytest.raises(LyapunovError) as info:
        closed_loop_matrix(L_pos, L_vel, "A2", ("L12", "L22"))
    msg = str(info.value)
    assert "A2 is not Hurwitz" in msg and bad in msg and "eigenvalues [" in msg
    assert isinstance(info.value, FjmError) and info.value.exit_code == EXIT_INVALID


def test_q_not_positive_definite_is_an_error():
    with pytest.raises(LyapunovError, match="Q1: must be positive definite"):
        solve_lyapunov(SEED_GAINS.A1(), np.diag([1.0, 1.0, 1.0, -1e-3]), "1")


# --------------------------------------------------------------------------------------------
# Coupling bound and condition (54)
# --------------------------------------------------------------------------------------------


def test_rho_k_forms_on_the_seed_p():
    P1 = np.kron(np.array([[1.5, 0.5], [0.5, 0.5]]), np.eye(2))
    paper = CouplingBound("paper-47", k_max=1.2, alpha=0.5)
    tight = CouplingBound("tight", beta=1.2 / 0.5)
    # ||P1|| = 1 + 1/sqrt(2); ||P1 [0; I]|| = ||(0.5, 0.5)|| = 1/sqrt(2).
    assert paper.rho_k(P1) == pytest.approx((1 + 2**-0.5) * 2.4, rel=1e-13)
    assert tight.rho_k(P1) == pytest.approx(2**-0.5 * 2.4, rel=1e-13)


def test_best_tau1_is_the_optimum_and_equals_lambda_min_m():
    rng = np.random.default_rng(11)
    taus = np.geomspace(1e-3, 1e3, 200001)
    for _ in range(20):
        l1, l2, r = rng.uniform(0.05, 5.0, 3)
        tau, g3 = best_tau1(l1, l2, r)
        grid = np.minimum(l1 - taus * r, l2 - r / taus).max()
        assert g3 >= grid - 1e-12
        assert g3 == pytest.approx(grid, abs=1e-4 * max(1.0, abs(grid)))
        M = np.array([[l1, -r], [-r, l2]])
        assert g3 == pytest.approx(np.linalg.eigvalsh(M)[0], rel=1e-12, abs=1e-14)
        assert l1 - tau * r == pytest.approx(l2 - r / tau, rel=1e-12, abs=1e-14)


def test_condition_54_infeasible_with_repair():
    c = condition_54(1.0, 1.0, 1.5)
    assert not c.holds and len(c.failed) == 2
    assert "no tau1 > 0 satisfies (54)" in c.explanation
    assert c.repair is not None and c.repair.tau1_interval is None
    assert c.repair.rho_k_max == pytest.approx(1.0, rel=1e-14)
    assert c.repair.Q2_scale_min == pytest.approx(2.25, rel=1e-14)
    assert c.repair.Q1_scale_max == pytest.approx(1 / 2.25, rel=1e-14)


def test_condition_54_feasible_and_wrong_given_tau():
    c = condition_54(2.0, 1.0, 0.5)
    assert c.holds and c.failed == () and c.repair is None
    assert c.gamma3 == pytest.approx(1.5 - math.sqrt(0.25 + 0.25), rel=1e-13)
    bad = condition_54(2.0, 1.0, 0.5, tau1=0.1)  # rho/tau1 = 5 > lam_min(Q2)
    assert not bad.holds and "fails at the given tau1" in bad.explanation
    assert bad.repair is not None and bad.repair.tau1_interval == pytest.approx((0.5, 4.0))


def test_repair_numbers_really_repair_the_design():
    base = analyse(SEED_GAINS, HARD, SEED_LAYERS, Q1=np.eye(4), Q2=np.eye(4))
    assert not base.condition.holds and math.isinf(base.d_z)
    rep = base.condition.repair
    assert rep is not None
    for factor, holds in ((1.01, True), (0.99, False)):
        s = factor * rep.Q2_scale_min
        res = analyse(SEED_GAINS, HARD, SEED_LAYERS, Q1=np.eye(4), Q2=s * np.eye(4))
        assert res.condition.holds is holds
    for factor, holds in ((0.99, True), (1.01, False)):
        s = factor * rep.Q1_scale_max
        res = analyse(SEED_GAINS, HARD, SEED_LAYERS, Q1=s * np.eye(4), Q2=np.eye(4))
        assert res.condition.holds is holds


def test_analysis_of_a_feasible_design(seed_design):
    r = seed_design
    assert r.passed and r.condition.holds and r.condition.tau1_rule == "optimal"
    assert r.gamma1 == pytest.approx(1 - 2**-0.5, rel=1e-12)
    assert r.gamma2 == pytest.approx(1 + 2**-0.5, rel=1e-12)
    assert r.eps_bar == pytest.approx(2 * 150 / 2 + 150 * 2 / 2, rel=1e-15)
    rho = 0.5 * 2**-0.5
    assert r.rho_k == pytest.approx(rho, rel=1e-12)
    assert r.gamma3 == pytest.approx(1 - rho, rel=1e-12)  # l1 = l2: tau1 = 1
    assert r.R_z == pytest.approx(math.sqrt(r.eps_bar / r.gamma3), rel=1e-14)
    assert r.d_z == pytest.approx(r.R_z * math.sqrt(r.gamma2 / r.gamma1), rel=1e-14)
    # The same design given by P instead of Q.
    by_p = analyse(SEED_GAINS, EASY, SEED_LAYERS, P1=r.P1, P2=r.P2, r0=2.0)
    assert by_p.lyap1.given == "P" and by_p.d_z == pytest.approx(r.d_z, rel=1e-12)


# --------------------------------------------------------------------------------------------
# Ultimate bound, joint certificate, reaching time
# --------------------------------------------------------------------------------------------


def test_joint_certificate_equals_young_for_equal_lam_max_and_beats_it_otherwise(seed_design):
    r = seed_design
    assert r.joint.rate == pytest.approx(r.gamma3 / r.gamma2, rel=1e-12)
    assert r.joint.d_z == pytest.approx(r.d_z, rel=1e-12)
    rng = np.random.default_rng(5)
    strictly_better = 0
    for _ in range(10):
        s1, s2 = rng.uniform(0.2, 5.0, 2)
        res = analyse(SEED_GAINS, EASY, SEED_LAYERS, Q1=s1 * np.eye(4), Q2=s2 * np.eye(4))
        if not res.condition.holds:
            continue
        assert res.joint.rate >= res.gamma3 / res.gamma2 * (1 - 1e-12)
        assert res.joint.d_z <= res.d_z * (1 + 1e-12)
        strictly_better += res.joint.d_z < 0.99 * res.d_z
    assert strictly_better >= 5


def test_reaching_time_against_integration_of_the_comparison_equation():
    g1, g2, rate, ebar, r0 = 0.3, 1.7, 0.25, 2.0, 8.0
    d_z = math.sqrt(ebar / rate / g1)
    for d in (1.05 * d_z, 1.5 * d_z, 3.0 * d_z):
        target = g1 * d**2

        def hit(t, v, target=target):
            return v[0] - target

        hit.terminal = True
        sol = solve_ivp(lambda t, v: -rate * v + ebar, (0, 1e4), [g2 * r0**2],
                        events=hit, rtol=1e-11, atol=1e-12)
        t_num = sol.t_events[0][0]
        t_cmp = float(reaching_time(d, r0, gamma1=g1, gamma2=g2, rate=rate, eps_bar=ebar))
        t_lin = float(reaching_time(d, r0, gamma1=g1, gamma2=g2, rate=rate, eps_bar=ebar,
                                    form="linear"))
        assert t_cmp == pytest.approx(t_num, rel=1e-7)
        assert t_lin >= t_cmp
    # (58) diverges at d_z; beyond the initial level T = 0; below d_z nothing is guaranteed.
    t = reaching_time(np.array([0.9 * d_z, d_z * (1 + 1e-9), r0 * math.sqrt(g2 / g1)]), r0,
                      gamma1=g1, gamma2=g2, rate=rate, eps_bar=ebar, form="linear")
    assert math.isinf(t[0]) and t[1] > 1e6 and t[2] == 0.0


def test_result_reaching_times_and_curve(seed_design):
    r = seed_design
    assert r.d_target == pytest.approx(1.5 * r.d_z, rel=1e-14)
    # Corrected (58) at d: (gamma2 r0^2 - gamma1 d^2) / (gamma1 gamma3 d^2 / gamma2 - eps_bar),
    # zero here because r0 = 2 is far inside d_z.
    assert r.T_z == 0.0
    # (57): the ball ||z|| <= d(r0) contains the whole trajectory; here it is d_z itself.
    assert r.d_uniform == pytest.approx(r.d_z, rel=1e-14)
    far = analyse(SEED_GAINS, EASY, SEED_LAYERS, Q1=np.eye(4), Q2=np.eye(4), r0=500.0)
    d = far.d_target
    expected = (far.gamma2 * 500.0**2 - far.gamma1 * d**2) / (
        far.gamma1 * far.gamma3 * d**2 / far.gamma2 - far.eps_bar
    )
    assert far.T_z == pytest.approx(expected, rel=1e-12)
    assert 0 < far.T_z_comparison <= far.T_z
    assert far.d_uniform == pytest.approx(500.0 * math.sqrt(far.gamma2 / far.gamma1), rel=1e-14)
    c = far.curve
    assert c.d.size == 64 and np.all(np.diff(c.d) > 0)
    assert np.all(np.diff(c.T_58) <= 0) and c.T_58[-1] == 0.0


# --------------------------------------------------------------------------------------------
# Solver statuses and the independent re-check
# --------------------------------------------------------------------------------------------


class _Stub:
    def __init__(self, status):
        self.status = status


@pytest.mark.parametrize(
    ("raw", "word"),
    [
        ("optimal", "optimal"),
        ("optimal_inaccurate", "inaccurate"),
        ("infeasible", "infeasible"),
        ("infeasible_inaccurate", "inaccurate"),
        ("unbounded", "unbounded"),
        ("unbounded_inaccurate", "inaccurate"),
        ("infeasible_or_unbounded", "error"),
        ("user_limit", "inaccurate"),
        ("solver_error", "error"),
        ("something new", "error"),
        (None, "error"),
    ],
)
def test_status_mapping(raw, word):
    assert map_status(_Stub(raw)) == word
    assert map_status(raw) == word


def test_status_map_covers_every_cvxpy_status():
    from cvxpy import settings as s

    statuses = {s.OPTIMAL, s.OPTIMAL_INACCURATE, s.INFEASIBLE, s.INFEASIBLE_INACCURATE,
                s.UNBOUNDED, s.UNBOUNDED_INACCURATE, s.INFEASIBLE_OR_UNBOUNDED,
                s.USER_LIMIT, s.SOLVER_ERROR}
    assert statuses <= set(STATUS_MAP)
    assert {STATUS_MAP[k] for k in s.INACCURATE} == {"inaccurate"}


def test_inaccurate_solver_answer_never_passes(monkeypatch, seed_budget):
    original = cp.Problem.solve

    def inaccurate(self, *args, **kwargs):
        out = original(self, *args, **kwargs)
        self._status = "optimal_inaccurate"
        return out

    monkeypatch.setattr(cp.Problem, "solve", inaccurate)
    res = synthesise(SEED_GAINS, EASY, SEED_LAYERS, seed_budget)
    assert res.solver.status == "inaccurate" and res.solver.raw_status == "optimal_inaccurate"
    assert not res.passed


def test_infeasible_solver_answer_raises(monkeypatch, seed_budget):
    original = cp.Problem.solve

    def infeasible(self, *args, **kwargs):
        out = original(self, *args, **kwargs)
        self._status = "infeasible"
        return out

    monkeypatch.setattr(cp.Problem, "solve", infeasible)
    with pytest.raises(SolverError, match="infeasible"):
        synthesise(SEED_GAINS, EASY, SEED_LAYERS, seed_budget)


def test_recheck_catches_corrupted_solutions(seed_budget):
    good = synthesise(SEED_GAINS, HARD, SEED_LAYERS, seed_budget)
    assert good.passed and good.recheck.passed
    A1, A2 = SEED_GAINS.A1(), SEED_GAINS.A2()
    P1, P2, Q1, Q2 = good.P1, good.P2, good.Q1, good.Q2
    claimed = {"gamma1": good.gamma1, "gamma3": good.condition.gamma3_best}
    ok = recheck(A1, A2, P1, P2, HARD, Q1=Q1, Q2=Q2, claimed=claimed)
    assert ok.passed, ok.problems

    indefinite = P1 - 1.01 * good.gamma1 * np.eye(4)
    bad = recheck(A1, A2, indefinite, P2, HARD, Q1=Q1, Q2=Q2)
    assert not bad.passed and any("P1 is not positive definite" in p for p in bad.problems)

    bad = recheck(A1, A2, P1, P2, HARD, Q1=Q1 + 1e-3 * np.eye(4), Q2=Q2)
    assert not bad.passed and any("violate A^T P + P A = -Q" in p for p in bad.problems)

    bad = recheck(A1, A2, P1, P2, HARD, Q1=Q1, Q2=Q2,
                  claimed={"gamma3": 1.01 * claimed["gamma3"]})
    assert not bad.passed and any("claimed gamma3" in p for p in bad.problems)

    # P1 ten times larger: rho_k and lam_min(Q1) grow tenfold, (54) breaks.
    bad = recheck(A1, A2, 10 * P1, P2, HARD)
    assert not bad.passed and any("(54) does not hold" in p for p in bad.problems)

    skew = P2.copy()
    skew[0, 2] += 1e-3
    bad = recheck(A1, A2, P1, skew, HARD)
    assert not bad.passed and any("P2 is not symmetric" in p for p in bad.problems)


# --------------------------------------------------------------------------------------------
# Synthesis
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("objective", ["young-46", "joint"])
def test_synthesis_does_not_worsen_the_spec_and_is_verified(seed_design, seed_budget, objective):
    res = synthesise(SEED_GAINS, EASY, SEED_LAYERS, seed_budget, objective=objective)
    assert res.passed and res.recheck.passed and res.solver.status == "optimal"
    assert res.solver.name.startswith("CLARABEL")
    d_new = res.d_z if objective == "young-46" else res.joint.d_z
    d_old = seed_design.d_z if objective == "young-46" else seed_design.joint.d_z
    assert d_new <= d_old * (1 + 1e-6)
    assert d_new < 0.95 * d_old  # Q = I is not optimal for this coupling
    # The budget is respected.
    assert np.linalg.eigvalsh(res.P1)[-1] <= seed_budget.lam_max_P1 * (1 + 1e-6)
    assert np.linalg.eigvalsh(res.P2)[-1] <= seed_budget.lam_max_P2 * (1 + 1e-6)


def test_synthesis_repairs_a_failing_design(seed_budget):
    spec = analyse(SEED_GAINS, HARD, SEED_LAYERS, Q1=np.eye(4), Q2=np.eye(4))
    assert not spec.condition.holds
    res = synthesise(SEED_GAINS, HARD, SEED_LAYERS, seed_budget)
    assert res.passed and math.isfinite(res.d_z)
    assert res.joint.d_z < res.d_z  # P1 shrinks below its budget, the joint bound gains


def test_synthesis_scales_with_the_budget_as_pitfall_1_says(seed_budget):
    # d_z^2 is homogeneous of degree -1 in P: without a budget the optimum is an artefact.
    base = synthesise(SEED_GAINS, EASY, SEED_LAYERS, seed_budget)
    big = GainBudget(100 * seed_budget.lam_max_P1, 100 * seed_budget.lam_max_P2)
    scaled = synthesise(SEED_GAINS, EASY, SEED_LAYERS, big)
    assert scaled.d_z == pytest.approx(base.d_z / 10, rel=1e-5)


@pytest.mark.parametrize("objective", ["young-46", "joint"])
def test_per_joint_structure_equals_dense(objective):
    gains = Gains((1.0, 3.0), (2.0, 1.5), (4.0, 1.0), (3.0, 2.5))
    layers = BoundaryLayers(1.0, 2.0, -0.3)
    coupling = CouplingBound("tight", beta=0.8)
    budget = GainBudget(2.2, 9.1)
    a = synthesise(gains, coupling, layers, budget, objective=objective, structure="per-joint")
    b = synthesise(gains, coupling, layers, budget, objective=objective, structure="dense")
    assert a.passed and b.passed
    pick = (lambda r: r.d_z) if objective == "young-46" else (lambda r: r.joint.d_z)
    assert pick(a) == pytest.approx(pick(b), rel=1e-5)


def test_result_serialises_to_strict_json(seed_budget):
    failing = analyse(SEED_GAINS, HARD, SEED_LAYERS, Q1=np.eye(4), Q2=np.eye(4))
    synth = synthesise(SEED_GAINS, HARD, SEED_LAYERS, seed_budget)
    from fjm_verify.results import Design, SynthesisedDesign

    for res, model in ((failing, Design), (synth, SynthesisedDesign)):
        # the certificate's typed part
        part = model.model_validate(res.to_dict(), from_attributes=True)
        data = json.loads(json.dumps(part.model_dump(mode="json"), allow_nan=False))
        assert {"P1", "P2", "Q1", "Q2", "tau1", "rho_k", "gamma1", "gamma2", "gamma3",
                "eps_bar", "R_z", "d_z", "T_z", "solver"} <= set(data)
        assert {"name", "status", "verified", "residual"} <= set(data["solver"])
        assert "solve_time" not in data["solver"]     # a measurement, not in the JSON
    # no finite bound when (54) fails: infinity, written as such
    typed = Design.model_validate(failing.to_dict(), from_attributes=True)
    assert typed.model_dump(mode="json")["d_z"] == "Infinity"


# --------------------------------------------------------------------------------------------
# Gain search
# --------------------------------------------------------------------------------------------


def test_gain_search_improves_within_its_budget_and_is_deterministic(seed_budget):
    kw = {"max_evals": 60, "starts": 2, "seed": 4, "time_limit": 120.0}
    a = search_gains(SEED_GAINS, EASY, SEED_LAYERS, seed_budget, **kw)
    b = search_gains(SEED_GAINS, EASY, SEED_LAYERS, seed_budget, **kw)
    assert a.gains == b.gains
    assert a.design.passed and a.improvement >= 1.0
    assert a.improvement > 1.01  # the spec's gains are not optimal for this bound
    lim = GainLimits.from_gains(SEED_GAINS)
    assert lim.omega_max_1 == pytest.approx((1.0, 1.0)) and lim.omega_max_2 == lim.omega_max_1
    for A in (a.gains.A1(), a.gains.A2()):
        assert np.abs(np.linalg.eigvals(A)).max() <= 1.0 + 1e-9  # the budget: |s| <= 1
    assert a.design.d_z == pytest.approx(a.spec_synthesis.d_z / a.improvement, rel=1e-12)


def test_gain_limits_are_per_joint():
    gains = Gains((4.0, 9.0), (4.0, 10.0), (25.0, 1.0), (10.0, 1.0))
    lim = GainLimits.from_gains(gains)
    # Joint 2 of A1 is overdamped (zeta = 5/3): its fast pole is 9 rad/s, not sqrt(9).
    assert lim.omega_max_1 == pytest.approx((2.0, 9.0), rel=1e-12)
    assert lim.omega_max_2 == pytest.approx((5.0, 1.0), rel=1e-12)
    for A, w in ((gains.A1(), lim.omega_max_1), (gains.A2(), lim.omega_max_2)):
        assert np.abs(np.linalg.eigvals(A)).max() == pytest.approx(max(w), rel=1e-9)


def test_input_validation():
    with pytest.raises(LyapunovError, match="lambda_E2"):
        BoundaryLayers(1.0, 1.0, -1.0)
    with pytest.raises(LyapunovError, match="alpha"):
        CouplingBound("paper-47", k_max=1.0)
    with pytest.raises(LyapunovError, match="exactly one of Q1 and P1"):
        analyse(SEED_GAINS, EASY, SEED_LAYERS, Q1=np.eye(4), P1=np.eye(4), Q2=np.eye(4))
    with pytest.raises(LyapunovError, match="same length"):
        Gains((1.0,), (2.0, 2.0), (1.0,), (2.0,))


def test_coarse_level_search_agrees_with_the_full_one():
    """The gain search's inner 1-D search (5 levels, Brent to 1e-2 and only for an interior
    best level) scores gains as the full one (9 levels, Brent to 1e-4) does, with fewer
    solves; a best level at the grid's end costs the 5 grid solves alone."""
    from fjm_verify.lyapunov.synthesis import _optimise, _SynthesisSDP

    gains = Gains((4.0,), (4.0,), (25.0,), (10.0,))
    ebar = BoundaryLayers(eps1=1.0, eps2=2.0, lambda_E2=0.0).eps_bar(1)
    for c1, c2, interior in ((1.0, 1.5, False), (3.0, 0.5, True), (0.5, 3.0, True)):
        sdp = _SynthesisSDP(1, EASY, GainBudget(lam_max_P1=c1, lam_max_P2=c2), "young-46",
                            "per-joint")
        lo, hi = sdp.param_range(gains)
        full, d_full, n_full = _optimise(sdp, gains, ebar)
        coarse, d_coarse, n_coarse = _optimise(sdp, gains, ebar, grid=5, coarse=True)
        assert full is not None and coarse is not None
        assert d_coarse == pytest.approx(d_full, rel=1e-6)
        assert n_coarse < n_full
        if interior:
            assert lo < coarse.param < hi and n_coarse > 5
        else:
            assert coarse.param == pytest.approx(hi, rel=1e-12) and n_coarse == 5
