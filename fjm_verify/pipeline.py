"""The verification pipeline: spec -> model -> constants -> checks -> certificate data.

Each stage is called in the order data flows; this module only sequences them and assembles
the :class:`~fjm_verify.report.certificate.Certificate`. It computes nothing of its own
beyond comparing values with their limits.
"""

from __future__ import annotations

import contextlib
import dataclasses
import itertools
import math
import warnings
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np

from . import __version__, limits
from . import lyapunov as lyap
from .bounding import BoundCheck, bound_rho1, bound_rho2, not_run
from .bounds import Constants, compute_constants, configuration_set, rho_k, suggest_nominal
from .control import (
    RhoFunction,
    RobustController,
    build_controller,
    initial_states,
    link_acceleration,
    rho_from_spec,
)
from .errors import FjmError
from .model import build_model
from .results import Certificate, Check, Provenance
from .results import check as make_check
from .spec import RobotSpec

Progress = Callable[[str], None]


@dataclass(frozen=True)
class RunOptions:
    """How one verification run is configured (command line over spec)."""

    seed: int | None = None
    """Seed of every random draw; None: the spec's verification.seed."""
    quick: bool = False
    """Reduced sample counts for CI (recorded in the certificate)."""
    command: str = "fjm-verify"
    """The command line, for the provenance."""
    simulate: bool = True
    """Run the worst-case simulation, the monitors and the comparison with feedback
    linearisation (check 'simulation-uub'); False leaves the certificate analytic only and
    says so."""
    require: str = "probabilistic"
    """The weakest evidence a certificate may rest on: 'proven', 'probabilistic' or
    'estimate' (docs/proof.md); below it the run is not certified."""


@dataclass(frozen=True)
class Budget:
    """Sample counts actually used."""

    constants: int
    optimizer_starts: int
    seed: int


def budget(spec: RobotSpec, options: RunOptions) -> Budget:
    """Sample counts from the spec, reduced tenfold under --quick, but never below the
    evidence minimum (docs/limits.md) nor above the spec's own count."""
    s = spec.doc.verification.samples
    seed = spec.doc.verification.seed if options.seed is None else options.seed
    if options.quick:
        return Budget(constants=min(s.constants,
                                    max(limits.MIN_SAMPLES_CONSTANTS, s.constants // 10)),
                      optimizer_starts=min(2, s.optimizer_starts), seed=seed)
    return Budget(constants=s.constants, optimizer_starts=s.optimizer_starts, seed=seed)


#: Evidence levels, strongest first; 'simulated' and 'not-run' never set the verdict's level.
EVIDENCE_RANK = {"proven": 0, "probabilistic": 1, "estimate": 2}


def _sampled(samples: int) -> str:
    return (f"probabilistic: {samples} samples, none beyond it, so the set beyond has "
            f"probability <= eps = {limits.scenario_eps(samples):.2g} with confidence "
            f"1 - {limits.SCENARIO_BETA:g}")


def _near_singular(c: Constants) -> str | None:
    cond = c.alpha.max_condition
    if cond > limits.MAX_CONDITION_D:
        return (f"D is near-singular on the configuration set (condition number up to "
                f"{cond:.3g} > {limits.MAX_CONDITION_D:.0e}): a solve with D loses its "
                "precision there, and no verdict rests on one (docs/limits.md)")
    return None


def rho_e1_used(c: Constants) -> float:
    """The rho_E1 the checks use: its proven upper bound when proven, else the estimate."""
    return c.rho_E1_applicable.sound_max


def assumption_checks(spec: RobotSpec, c: Constants) -> list[Check]:
    """Assumptions 2, 3 and 4 against their limits, each with its evidence level.

    A check holds as 'proven' when the proven end of its constant's bracket is within the
    limit; it fails as 'proven' when the attained estimate is already beyond it; in between
    (the bracket straddles the limit, or no proof) it rests on the samples: 'probabilistic'.
    """
    n = spec.n
    rho = c.rho_E1_applicable
    limit2 = c.rho_E1_limit(n)
    variant = ("D known (Remark after (18)): E1 = Kbar^-1 dK, limit 1" if c.d_known
               else f"D uncertain: E1 = Kbar^-1 Dbar D^-1 K - I, limit 1/sqrt({n})")
    singular = None if c.d_known else _near_singular(c)
    bracket = rho.bound
    eps2 = None
    if singular is not None:
        holds2, ev2, value2 = False, "proven", rho.value
        msg2 = f"rho_E1 is not decided: {singular}"
    elif rho.proven and rho.sound_max < limit2:
        assert bracket is not None
        holds2, ev2, value2 = True, "proven", rho.sound_max
        msg2 = (f"rho_E1 <= {rho.sound_max:.6g} < {limit2:.6g} ({variant}); proven bound, "
                f"{bracket.boxes} boxes, attained {rho.value:.6g}")
    elif rho.value >= limit2:
        holds2, ev2, value2 = False, "proven", rho.value
        msg2 = (f"rho_E1 = {rho.value:.6g} is not below {limit2:.6g} ({variant}), attained "
                "at the witness: the nominal model (Kbar, Dbar) is too far from the true one; "
                "see repairs")
    else:
        holds2, ev2, value2 = True, "probabilistic", rho.value
        eps2 = limits.scenario_eps(rho.samples)
        why = ("no proof was run (verification.brackets.boxes: 0, or none under --quick)"
               if bracket is None else
               f"the proven bound {rho.sound_max:.6g} is not below the limit "
               f"({bracket.note or 'gap ' + format(bracket.gap, '.3g')})")
        msg2 = (f"rho_E1 = {rho.value:.6g} < {limit2:.6g} ({variant}) on the samples; {why}; "
                + _sampled(rho.samples))
    lam = c.lambda_E2
    holds3 = lam.value > -1.0
    msg3 = (f"lambda_E2 = {lam.value:.6g} > -1 (E2 = Jbar J^-1 - I, exact over the box)"
            if holds3 else f"lambda_E2 = {lam.value:.6g} <= -1: the nominal rotor inertia is "
            "too small relative to the true one")
    a = c.alpha
    where = "; ".join(c.configuration.describe())
    eps4 = None
    if a.value <= 0.0:
        holds4, ev4, value4 = False, "proven", a.value
        msg4 = f"alpha = {a.value:.6g}: D is not positive definite at the witness"
    elif _near_singular(c) is not None:   # a lambda_min below its round-off decides nothing
        holds4, ev4, value4 = False, "proven", a.value
        msg4 = f"alpha is not decided: {_near_singular(c)}"
    elif a.proven and a.sound_min > 0.0:
        assert a.bound is not None
        holds4, ev4, value4 = True, "proven", a.sound_min
        msg4 = (f"alpha >= {a.sound_min:.6g} > 0 over {where}; proven bound "
                f"({a.bound.boxes} boxes), attained {a.value:.6g}")
    else:
        holds4, ev4, value4 = True, "probabilistic", a.value
        eps4 = limits.scenario_eps(a.samples)
        why4 = ("no proof was run (verification.brackets.boxes: 0)" if a.bound is None else
                f"the proven lower bound {a.bound.lower:.6g} is not above 0"
                + (f" ({a.bound.note})" if a.bound.note else ""))
        msg4 = (f"alpha = {a.value:.6g} > 0 over {where} on the samples; {why4}; "
                + _sampled(a.samples))
    return [
        make_check("assumption-2", "rho_E1 below its limit (Assumption 2)", "(18)", holds2,
              value2, limit2, "<", rho.method, msg2, ev2, eps2),
        make_check("assumption-3", "lambda_E2 above -1 (Assumption 3)", "(33)", holds3,
              lam.value, -1.0, ">", lam.method, msg3, "proven"),
        make_check("assumption-4", "D(q, sigma) >= alpha I with alpha > 0 (Assumption 4)", "(38)",
              holds4, value4, 0.0, ">", a.method, msg4, ev4, eps4),
    ]


def verdict_evidence(checks: list[Check]) -> tuple[str | None, str]:
    """The weakest evidence among the checks that hold (the simulation excluded: it can
    refute, never raise the level), and the verdict line's words for it."""
    ranked = [c for c in checks if c.holds and c.evidence in EVIDENCE_RANK]
    if not ranked:
        return None, ""
    worst = max(EVIDENCE_RANK[c.evidence] for c in ranked)
    level = next(k for k, v in EVIDENCE_RANK.items() if v == worst)
    weakest = [c for c in ranked if c.evidence == level]
    if level == "proven":
        return level, "proven"
    eps = [c.eps for c in weakest if c.eps is not None]
    stated = (f": eps = {max(eps):.2g}, beta = {limits.SCENARIO_BETA:g}"
              if level == "probabilistic" and eps else "")
    return level, f"{level}{stated} on {', '.join(c.id for c in weakest)}"


def coverage(spec: RobotSpec, c: Constants, bounding_samples: int | None = None
             ) -> dict[str, Any]:
    """What region the certificate covers, and how each part was established.

    ``scenario_bound`` states what a clean sample shows (shared/PROOF.md, the scenario
    approach): with N independent samples none of which violates a check, the violating set
    has probability at most eps = ln(1/beta)/N under the sampling distribution, with
    confidence 1 - beta. It is a statement about that distribution, not about the worst case.
    """
    scenario: dict[str, Any] = {
        "beta": limits.SCENARIO_BETA,
        "constants": {"samples": c.alpha.samples,
                      "eps": limits.scenario_eps(c.alpha.samples),
                      "distribution": "q uniform in the configuration set, sigma half uniform "
                                      "in its box, half at its vertices"},
    }
    if bounding_samples is not None:
        scenario["bounding"] = {
            "samples": bounding_samples, "eps": limits.scenario_eps(bounding_samples),
            "distribution": "z in the operating ball (a quarter each uniform in volume, "
                            "uniform in radius, on the sphere and within 5 % of the centre), "
                            "sigma and its rate half uniform, half at vertices; fresh samples, "
                            "not those of an 'auto' fit"}
    box = {
        p.name: {"nominal": p.param.nominal, "min": p.param.min, "max": p.param.max,
                 "time_varying": p.param.is_time_varying, "rate": p.param.rate,
                 "variation": p.param.variation}
        for p in spec.uncertain
    }
    region = spec.doc.controller.region
    return {
        "configuration": c.configuration.describe(),
        "prismatic_note": (
            "D is bounded over the declared prismatic joint range only; the constants hold "
            "there, not for all q" if any(s == "declared range" for s in c.configuration.source)
            else None
        ),
        "parameters": box,
        "initial_set": region.initial.model_dump(),
        "operating_set": region.operating.model_dump(),
        "sampled_not_proven": _not_proven(c),
        "scenario_bound": scenario,
    }


def _not_proven(c: Constants) -> list[str]:
    """What of the constants rests on samples only (docs/proof.md)."""
    out = []
    for name, const, side in (("alpha", c.alpha, "lower"), ("max ||D^-1 K||", c.beta, "upper"),
                              ("rho_E1", c.rho_E1, "upper")):
        if name == "rho_E1" and c.d_known:
            continue
        if not const.proven:
            out.append(f"{name}: no finite proven {side} bound"
                       + (f" ({const.bound.note})" if const.bound and const.bound.note else
                          " (verification.brackets.boxes: 0)" if const.bound is None else "")
                       + "; the checks use the sampled estimate")
    out.append("the dominance of rho1 and rho2 over the operating set: a clean sample of "
               "fresh points (scenario_bound), not a proof")
    return out


def _matrix(raw: Any, n: int) -> np.ndarray | None:
    """A spec matrix field (identity, diagonal list or full) as an array."""
    if raw is None:
        return None
    if raw == "identity":
        return np.eye(2 * n)
    a = np.asarray(raw, dtype=float)
    return np.diag(a) if a.ndim == 1 else a


def _lyapunov(a: np.ndarray, q: np.ndarray | None, p: np.ndarray | None, tag: str
              ) -> lyap.LyapunovSolution:
    """(25)/(37) from the spec's Q (or its P: the validated spec gives exactly one)."""
    if q is not None:
        return lyap.solve_lyapunov(a, q, tag)
    assert p is not None
    return lyap.lyapunov_from_p(a, p, tag)


def initial_radius(spec: RobotSpec, ctrl: RobustController, *, seed: int = 0,
                   samples: int = limits.MIN_SAMPLES_BOUNDING
                   ) -> tuple[float, list[float], np.ndarray, dict[str, float]]:
    """max ||z(0)|| over the initial box and the parameter box.

    z(0) = (q0 - q_d, dq0, theta0 - u1, dtheta0 - du1/dt): u1 is the controller's (nominal
    model), but du1/dt contains the TRUE link acceleration q''(0) = D^-1 (K (theta - q) - C dq
    - G) of the true parameters, which is not 0 when the springs, pre-deflected for the
    nominal model (:func:`~fjm_verify.control.initial_states`), do not hold the true arm. So
    the points are the vertices and the centre of the initial box, each at every vertex of the
    parameter box (at most 64, random ones beyond) and at the nominal values, plus ``samples``
    uniform initial states each with a random parameter point (half uniform in the box, half
    at a vertex). ||z(0)|| is not convex in either box, so the maximum is a sample maximum
    (probabilistic). Returns the radius, the worst initial offsets, every z(0) (one row per
    point) and the parameter values of the worst point.
    """
    n = spec.n
    init = spec.doc.controller.region.initial
    half = np.concatenate([np.asarray(getattr(init, f) or [0.0] * n, dtype=float)
                           for f in ("q_error", "dq", "deflection", "dtheta")])
    free = np.flatnonzero(half > 0)
    vert = free[:12]  # at most 4096 vertices
    corners = np.array(list(itertools.product((-1.0, 1.0), repeat=vert.size))) \
        if vert.size else np.zeros((1, 0))
    x = np.zeros((corners.shape[0] + 1, 4 * n))
    x[1:, vert] = corners * half[vert]
    rng = np.random.default_rng([seed, 7])
    box = [p for p in spec.uncertain if p.param.max > p.param.min]
    lo = np.array([p.param.min for p in box], dtype=float)
    hi = np.array([p.param.max for p in box], dtype=float)
    nominal = np.array([p.param.nominal for p in box], dtype=float)
    if len(box) <= 6:
        pick = np.array(list(itertools.product((0.0, 1.0), repeat=len(box))))
    else:
        pick = (rng.random((64, len(box))) < 0.5).astype(float)
    sig_vertices = np.concatenate([nominal[None, :], lo + pick * (hi - lo)])
    xs = np.repeat(x, sig_vertices.shape[0], axis=0)
    sig = np.tile(sig_vertices, (x.shape[0], 1))
    if free.size or box:
        extra = np.zeros((samples, 4 * n))
        extra[:, free] = (2 * rng.random((samples, free.size)) - 1) * half[free]
        s_uniform = lo + (hi - lo) * rng.random((samples, len(box)))
        s_vertex = lo + (hi - lo) * (rng.random((samples, len(box))) < 0.5)
        s_extra = np.where((np.arange(samples) % 2 == 1)[:, None], s_vertex, s_uniform)
        xs = np.concatenate([xs, extra])
        sig = np.concatenate([sig, s_extra])
    params = {p.name: sig[:, k] for k, p in enumerate(box)} or None
    q, dq, theta, dtheta = initial_states(spec, ctrl.model, xs)
    ddq = link_acceleration(ctrl.model, q, dq, theta, params)
    z = np.concatenate([ctrl.z1(q, dq), ctrl.z2(q, dq, theta, dtheta, ddq)], axis=1)
    norms = np.linalg.norm(z, axis=1)
    k = int(np.argmax(norms))
    return float(norms[k]), [float(v) for v in xs[k]], z, \
        {p.name: float(sig[k, j]) for j, p in enumerate(box)}


def verify(spec: RobotSpec, options: RunOptions, progress: Progress | None = None
           ) -> Certificate:
    """Run every stage on ``spec`` and assemble the certificate data."""
    say = progress or (lambda msg: None)
    b = budget(spec, options)
    n = spec.n
    ctl = spec.doc.controller
    say(f"model: building the dynamics of {n} links")
    model = build_model(spec)
    constants = compute_constants(
        spec, model, samples=b.constants, starts=b.optimizer_starts, seed=b.seed,
        boxes=spec.doc.verification.brackets.budget(n, options.quick), progress=say)
    checks = assumption_checks(spec, constants)
    if not constants.alpha.value > 0 or \
            constants.alpha.max_condition > limits.MAX_CONDITION_D:
        # D is singular or near-singular somewhere on the set: every later stage solves with D
        return _degenerate(spec, options, b, constants, checks)
    repairs: list[str] = []
    sections: dict[str, Any] = {}
    if not checks[0].holds:
        say("repair: recomputing rho_E1 with suggested nominal values")
        fix = suggest_nominal(spec, model, constants, samples=b.constants, seed=b.seed,
                              boxes=spec.doc.verification.brackets.budget(n, options.quick),
                              gap=spec.doc.verification.brackets.gap)
        sections["repair_nominal"] = fix.as_dict()
        values = ", ".join(f"{k} = {v:.6g}" for k, v in fix.nominal.items())
        proven = ("" if fix.proven_upper is None else
                  f" (proven bound {fix.proven_upper:.6g})")
        if fix.holds:
            tail = ""
        elif fix.rho_E1 < fix.limit:
            tail = ("; below the limit on the samples, not proven: raise "
                    "verification.brackets.boxes, or narrow the ranges")
        else:
            tail = "; no nominal model does: the parameter ranges themselves must shrink"
        repairs.append(
            f"Assumption 2: with nominal values {values} ({fix.rule}), rho_E1 = "
            f"{fix.rho_E1:.6g}{proven} {'<' if fix.rho_E1 < fix.limit else '>='} "
            f"{fix.limit:.6g}" + tail)

    # ---- Lyapunov equations (25), (37) for the spec's gains -------------------------------
    gains = lyap.Gains(tuple(ctl.L11), tuple(ctl.L21), tuple(ctl.L12), tuple(ctl.L22))
    q1, q2 = _matrix(ctl.Q1, n), _matrix(ctl.Q2, n)
    p1, p2 = _matrix(ctl.P1, n), _matrix(ctl.P2, n)
    sol1 = _lyapunov(gains.A1(), q1, p1, "1")
    sol2 = _lyapunov(gains.A2(), q2, p2, "2")
    layers = lyap.BoundaryLayers(ctl.eps1, ctl.eps2, constants.lambda_E2.value)
    rk = rho_k(constants, sol1.P)
    if constants.beta.proven:
        est = (f"proven bound of max ||D^-1 K|| (branch and bound, "
               f"{constants.beta.bound.boxes if constants.beta.bound else 0} boxes)")
    else:
        est = f"sampled/optimised, {b.constants} points, seed {b.seed}"
    # the proven ends where proven; beta widened by the rounding of ||P1 [0; I]||
    alpha_used = constants.alpha.sound_min if constants.alpha.sound_min > 0 else \
        constants.alpha.value
    coupling = lyap.CouplingBound(
        "tight", k_max=constants.k_max.sound_max, alpha=alpha_used,
        beta=constants.beta.sound_max * (1.0 + 128 * n * 2.0**-53), method=est)

    # ---- bounding functions (17)-(19), (32)-(34) ------------------------------------------
    c1 = 1.0 - (constants.rho_E1_known_D.sound_max if constants.d_known
                else math.sqrt(n) * rho_e1_used(constants))
    c2 = 1.0 + constants.lambda_E2.value
    given1, given2 = rho_from_spec(spec, 1), rho_from_spec(spec, 2)
    samples_b = spec.doc.verification.samples.bounding
    if options.quick:
        samples_b = min(samples_b, max(limits.MIN_SAMPLES_BOUNDING, samples_b // 10))
    placeholder = RhoFunction("norm2-polynomial", 2, (1.0,), n)

    def make_ctrl(r1: RhoFunction, r2: RhoFunction = placeholder) -> RobustController:
        return build_controller(spec, model, sol1.P, sol2.P, r1, r2)

    say(f"rho1: {'fitting and ' if given1 is None else ''}verifying over {samples_b} samples")
    rho1, chk1 = bound_rho1(spec, make_ctrl, c1, samples=samples_b, starts=b.optimizer_starts,
                            seed=b.seed, given=given1)
    if chk1.soundness is not None and not chk1.soundness.get("holds"):
        # u1 is built from rho1: where rho1 is undefined, so are u1, z2 and h2
        say("rho2: not verified (rho1 is not a bounding function on the operating set)")
        rho2 = given2 or RhoFunction("norm-polynomial", 2, (1.0,), n)
        chk2 = not_run(chk1, "rho2", rho2, c2, "auto" if given2 is None else "spec")
    else:
        say(f"rho2: {'fitting and ' if given2 is None else ''}verifying over {samples_b} "
            "samples (h2 with the second derivative of u1)")
        rho2, chk2 = bound_rho2(spec, make_ctrl(rho1), c2, samples=samples_b,
                                starts=b.optimizer_starts, seed=b.seed, given=given2)
    ctrl = make_ctrl(rho1, rho2)
    sections["bounding"] = {"structure": ctl.structure, "rho1": chk1.as_dict(),
                            "rho2": chk2.as_dict()}

    # ---- condition (54) and the ultimate bound, as specified ------------------------------
    r0_points = max(limits.MIN_SAMPLES_BOUNDING, samples_b)
    r0, x0, z0, sigma0 = initial_radius(spec, ctrl, seed=b.seed, samples=r0_points)
    r0_samples = z0.shape[0]
    say("lyapunov: condition (54) and the ultimate bound for the controller as specified")
    result = lyap.analyse(gains, coupling, layers, r0=r0,
                          Q1=sol1.Q if q1 is not None else None,
                          P1=sol1.P if q1 is None else None,
                          Q2=sol2.Q if q2 is not None else None,
                          P2=sol2.P if q2 is None else None)
    sections["lyapunov"] = result.to_dict()
    sections["lyapunov"]["rho_k_forms"] = rk.as_dict()
    sections["lyapunov"]["initial_state_of_r0"] = x0
    sections["lyapunov"]["parameters_of_r0"] = sigma0
    cond = result.condition
    verified = result.solver.verified
    definite = bool(min(np.linalg.eigvalsh(sol1.P).min(), np.linalg.eigvalsh(sol2.P).min()) > 0
                    and result.gamma1 > 0)
    # a margin inside its round-off bound neither certifies nor fails: exit 3 unless another
    # check already fails (then the verdict does not depend on it)
    undecided54 = cond.status == "undecided" and verified and definite
    holds54 = bool(cond.holds and verified and definite)
    msg54 = cond.explanation + ("" if verified else "; the independent re-check failed") + (
        "" if definite else f"; P1, P2 are not numerically positive definite (smallest "
        f"eigenvalue {result.gamma1:.3g}, largest {result.gamma2:.3g}): the gains spread the "
        "Lyapunov solution beyond floating point, so no bound rests on it")
    ev54 = "proven" if not rk.estimate else "probabilistic"
    checks.append(make_check("condition-54", "condition (54): gamma3 > 0 at the best tau1", "(54)",
                        holds54, float(cond.gamma3), 0.0, ">", "closed form + numpy re-check",
                        msg54, ev54,
                        limits.scenario_eps(constants.beta.samples)
                        if holds54 and ev54 == "probabilistic" else None))
    checks.append(_bounding_check("bounding-rho1", "(17), (19)", chk1))
    checks.append(_bounding_check("bounding-rho2", "(32), (34)", chk2))
    z_op = float(ctl.region.operating.z_radius)
    d_all, how = _uniform_bound(result, z0) if holds54 else (math.inf, "")
    sections["lyapunov"]["uniform_bound"] = {"value": d_all if math.isfinite(d_all) else None,
                                             "rule": how, "r0": r0}
    ev_r0 = "proven" if r0_samples == 1 else "probabilistic"  # one point, no uncertainty
    ev_op = max(ev_r0, ev54, key=lambda e: EVIDENCE_RANK[e])
    checks.append(make_check(
        "operating-region", "the guaranteed ball stays inside the operating set", "(57)",
        d_all <= z_op, d_all if math.isfinite(d_all) else None, z_op, "<=",
        "derived: V0 over the initial box x the parameter box (vertices x vertices, and "
        f"{r0_points} uniform points)" if r0_samples > 1 else
        "derived: the initial set is one point",
        (f"||z(t)|| <= {d_all:.6g} for all t ({how}), "
         f"{'inside' if d_all <= z_op else 'outside'} the operating ball ||z|| <= {z_op:g} on "
         "which rho1, rho2 were verified") if holds54 else
        "no guaranteed bound (condition (54) fails), so the trajectories are not shown to stay "
        "in the operating set", ev_op,
        limits.scenario_eps(r0_samples) if ev_op == "probabilistic" else None))

    measured = ctl.link_acceleration == "measured"
    checks.append(make_check(
        "information-model", "the controller has what the theorem assumes", "(11), (31)",
        measured, None, None, "=", "by construction",
        "the controller uses the measured link acceleration in du1/dt, as the analysis "
        "assumes" if measured else
        "the controller estimates the link acceleration from its nominal model; the mismatch "
        "(du1/d(dq)) (q'' - estimate) enters subsystem 2 unmatched and Theorem 1 does not "
        "cover it: measure q'' (link_acceleration: measured) or treat this certificate as "
        "not covering the controller", "proven"))

    # ---- synthesis under the spec's gain budget -------------------------------------------
    synth: lyap.LyapunovResult | None = None
    if not definite:
        why = ("not run: P1, P2 of the spec are not numerically positive definite, so they "
               "give no gain budget")
        sections["synthesis"] = {"status": "not run", "message": why}
        sections["gain_search"] = {"status": "not run", "message": why}
    else:
        say("synthesis: SDP (cvxpy + Clarabel) for P1, P2, tau1 under the spec's gain budget")
        budget_p = lyap.GainBudget.from_design(sol1.P, sol2.P)
        try:
            with _quiet_numpy():
                synth = lyap.synthesise(gains, coupling, layers, budget_p, r0=r0)
            sections["synthesis"] = synth.to_dict()
        except FjmError as exc:
            sections["synthesis"] = {"status": "failed", "message": str(exc)}
        say("gain search: diagonal L11, L21, L12, L22 under the spec's pole budget")
        try:
            with _quiet_numpy():
                gs = lyap.search_gains(gains, coupling, layers, budget_p, seed=b.seed,
                                       max_evals=60 if options.quick else 150,
                                       time_limit=math.inf, r0=r0)
            sections["gain_search"] = {
                "gains": gs.gains.to_dict(), "improvement": gs.improvement,
                "objective": gs.objective, "evaluations": gs.evaluations,
                "starts": gs.starts, "seed": gs.seed, "stopped_by": gs.stopped_by,
                "design": gs.design.to_dict(),
                "note": "the Lyapunov part only: rho1 and rho2 depend on the gains and must "
                        "be re-derived before a searched design is certified",
            }
        except FjmError as exc:
            sections["gain_search"] = {"status": "failed", "message": str(exc)}
    if not holds54:
        if cond.repair is not None:
            repairs.append("Condition (54): " + cond.repair.describe())
        if synth is not None and synth.passed:
            repairs.append(
                f"Condition (54): the synthesised P1, P2 (same gain budget lambda_max(P_i) <= "
                f"the spec's) satisfy it with gamma3 = {synth.gamma3:.6g}, d_z = "
                f"{synth.d_z:.6g}; use Q1, Q2 of the 'synthesis' section")
    for chk in (chk1, chk2):
        sound = chk.soundness
        if not chk.holds and sound is not None and not sound.get("holds"):
            repairs.append(f"{chk.name}: {sound.get('message')}; " + (
                "the uncertainty it has to dominate is that large on the operating set: "
                "shrink controller.region.operating.z_radius or the parameter ranges"
                if chk.source == "auto" else
                "rewrite it so that it is evidently finite and >= 0 (docs/limits.md)"))
        elif chk.method == "not run" and chk.samples == 0 and chk.factor > 0:
            repairs.append(f"{chk.name}: repair rho1 first (u1 is built from it), then "
                           "re-verify")
        elif not chk.holds and chk.factor > 0 and chk.source == "auto":
            repairs.append(f"{chk.name}: the 'auto' fit still falls short by {chk.ratio:.4g}x "
                           "on fresh samples; give it explicitly (scaled up) or raise "
                           "verification.samples.bounding")
        elif not chk.holds and chk.factor > 0:
            repairs.append(f"{chk.name}: scale it up by at least {chk.ratio:.4g} (or use "
                           "'auto'), then re-verify")
        elif not chk.holds:
            repairs.append(f"{chk.name}: repair the failing assumption first ({chk.message})")

    sections["figures"] = {
        "lambda_min_D": lambda_min_d_figure(spec, model, constants.alpha.value, b.seed),
    }

    # ---- simulation: try to break the guarantee ----------------------------------------------
    if options.simulate:
        sim_section, sim_figures, sim_check = _simulation(
            spec, model, ctrl, result, gains, c1, c2, holds54, options, b.seed, say)
        sections["simulation"] = sim_section
        sections["figures"].update(sim_figures)
        checks.append(sim_check)
    const = {
        "alpha": constants.alpha.as_dict(),
        "rho_E1": constants.rho_E1.as_dict(),
        "rho_E1_known_D": constants.rho_E1_known_D.as_dict(),
        "lambda_E2": constants.lambda_E2.as_dict(),
        "rho_k": {**rk.as_dict(), "value": rk.value, "samples": constants.beta.samples,
                  "witness": {"alpha": dict(constants.alpha.witness),
                              "beta": dict(constants.beta.witness)}},
        "k_max": constants.k_max.as_dict(),
        "beta_DinvK": constants.beta.as_dict(),
        "d_known": constants.d_known,
    }
    floors = {"assumption-2": (b.constants, limits.MIN_SAMPLES_CONSTANTS, "samples per constant"),
              "assumption-4": (b.constants, limits.MIN_SAMPLES_CONSTANTS, "samples per constant"),
              "condition-54": (b.constants, limits.MIN_SAMPLES_CONSTANTS,
                               "samples per constant (rho_k rests on max ||D^-1 K||)"),
              "bounding-rho1": (chk1.samples, limits.MIN_SAMPLES_BOUNDING, "samples of rho1"),
              "bounding-rho2": (chk2.samples, limits.MIN_SAMPLES_BOUNDING, "samples of rho2")}
    checks = [evidence_floor(c, *floors[c.id])
              if c.id in floors and c.evidence != "proven" else c for c in checks]
    failed = [c for c in checks if not c.holds]
    # operating-region fails with (54): it has no bound to check
    if undecided54 and not [c for c in failed if c.id not in ("condition-54",
                                                            "operating-region")]:
        say("lyapunov: condition (54) is within its round-off bound")
        raise lyap.Condition54Undecided(cond)  # the verdict would rest on round-off: exit 3
    level, detail = verdict_evidence(checks)
    verdict = "certified" if not failed else "not-certified"
    if failed:
        reason = "fails: " + ", ".join(c.id for c in failed) + " - " + failed[0].message
    elif level is not None and EVIDENCE_RANK[level] > EVIDENCE_RANK[options.require]:
        verdict = "not-certified"
        reason = (f"every check holds, but the evidence is {detail}, weaker than the required "
                  f"'{options.require}' (--require); docs/proof.md says what each level means "
                  "and how to raise it")
    else:
        reason = "every assumption and condition holds for the controller as specified"
    return Certificate.model_validate(dict(
        verdict=verdict,
        reason=reason,
        evidence=level,
        evidence_detail=detail,
        required=options.require,
        quick=options.quick,
        simulation_skipped=not options.simulate,
        spec={"path": spec.path, "name": spec.name, "sha256": spec.sha256},
        coverage=coverage(spec, constants, chk1.samples),
        constants=const,
        checks=checks,
        **sections,
        repairs=repairs,
        provenance=Provenance.collect(version=__version__, seed=b.seed,
                                      command=options.command),
    ))


def _degenerate(spec: RobotSpec, options: RunOptions, b: Budget, constants: Constants,
                checks: list[Check]) -> Certificate:
    """The certificate of a robot whose D is singular or near-singular somewhere on the
    configuration set x parameter box (Assumption 4 fails or cannot be decided there): every
    later stage solves with D, so nothing after the assumptions is evaluated, and the
    certificate says so."""
    why = ("not evaluated: D(q, sigma) is singular or near-singular (condition number "
           f"{constants.alpha.max_condition:.3g} > {limits.MAX_CONDITION_D:.0e}) at a point of "
           "the configuration set x parameter box, and this stage solves with D")
    for cid, title, eq in (("condition-54", "condition (54): gamma3 > 0 at the best tau1",
                            "(54)"),
                           ("bounding-rho1", "rho1 dominates the uncertainty", "(17), (19)"),
                           ("bounding-rho2", "rho2 dominates the uncertainty", "(32), (34)"),
                           ("operating-region", "the guaranteed ball stays inside the "
                            "operating set", "(57)")):
        checks.append(make_check(cid, title, eq, False, None, None, "=", "not run", why, "not-run"))
    failed = [c for c in checks if not c.holds]
    reason = "fails: " + ", ".join(c.id for c in failed) + " - " + failed[0].message
    const = {name: getattr(constants, attr).as_dict() for name, attr in (
        ("alpha", "alpha"), ("rho_E1", "rho_E1"), ("rho_E1_known_D", "rho_E1_known_D"),
        ("lambda_E2", "lambda_E2"), ("k_max", "k_max"), ("beta_DinvK", "beta"))}
    const["d_known"] = constants.d_known
    return Certificate.model_validate({
        "verdict": "not-certified", "reason": reason, "evidence": None, "evidence_detail": "",
        "required": options.require, "quick": options.quick,
        "simulation_skipped": not options.simulate,
        "spec": {"path": spec.path, "name": spec.name, "sha256": spec.sha256},
        "coverage": coverage(spec, constants, None), "constants": const, "checks": checks,
        "repairs": ["Assumption 4: D must be positive definite on the whole set: give every "
                    "link a positive mass and inertia about its joint axes, or restrict the "
                    "joint ranges and parameter ranges away from the singular point (see the "
                    "witness of alpha)"],
        "provenance": Provenance.collect(version=__version__, seed=b.seed,
                                         command=options.command)})


def lambda_min_d_figure(spec: RobotSpec, model: Any, alpha: float, seed: int
                        ) -> dict[str, Any]:
    """Figure data: lambda_min(D) over the configuration space (docs/certificate.md).

    n <= 2: a band over the last joint coordinate (the others at 0), min and max over the
    vertices of the box of the parameters that enter D (at most 64, random beyond); n > 2: a
    sample of values at random q and random vertices.
    """
    n = spec.n
    box = [p for p in spec.uncertain
           if not (p.name.endswith("rotor_inertia") or p.name.startswith("gravity"))]
    rng = np.random.default_rng([seed, 99])
    if len(box) <= 6:
        verts = np.array(list(itertools.product((0, 1), repeat=len(box))), dtype=float)
    else:
        verts = (rng.random((64, len(box))) < 0.5).astype(float)
    lo = np.array([p.param.min for p in box])
    hi = np.array([p.param.max for p in box])
    sigma = lo + verts * (hi - lo) if box else np.zeros((1, 0))
    cfg = configuration_set(spec)
    if n <= 2:
        grid = np.linspace(cfg.lower[-1], cfg.upper[-1], 181)
        q = np.zeros((grid.size * sigma.shape[0], n))
        q[:, -1] = np.repeat(grid, sigma.shape[0])
        params = {p.name: np.tile(sigma[:, k], grid.size) for k, p in enumerate(box)}
        lam = np.linalg.eigvalsh(model.inertia(q, params or None))[:, 0]
        lam = lam.reshape(grid.size, sigma.shape[0])
        unit = "m" if spec.doc.robot.links[-1].joint.type == "prismatic" else "rad"
        return {"axis": f"q{n}", "unit": unit, "q": grid.tolist(), "min": lam.min(1).tolist(),
                "max": lam.max(1).tolist(), "alpha": alpha}
    m = 2000
    lo_q, hi_q = np.array(cfg.lower), np.array(cfg.upper)
    q = lo_q + (hi_q - lo_q) * rng.random((m, n))
    pick = rng.integers(0, sigma.shape[0], m)
    params = {p.name: sigma[pick, k] for k, p in enumerate(box)}
    lam = np.linalg.eigvalsh(model.inertia(q, params or None))[:, 0]
    return {"samples": [float(v) for v in lam], "alpha": alpha}


@contextlib.contextmanager
def _quiet_numpy() -> Iterator[None]:
    """Silence numpy RuntimeWarnings that cvxpy raises while evaluating candidate points of
    badly scaled problems (every answer is re-checked; the warnings only flood the terminal)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        with np.errstate(all="ignore"):
            yield


def _simulation(spec: RobotSpec, model: Any, ctrl: RobustController,
                result: lyap.LyapunovResult, gains: lyap.Gains, c1: float, c2: float,
                holds54: bool, options: RunOptions, seed: int, say: Progress
                ) -> tuple[dict[str, Any], dict[str, Any], Check]:
    """Worst-case search, monitors and the section V comparison (fjm_verify.simulate).

    No wall-clock limit is passed: the certificate must not depend on machine speed.
    """
    from . import simulate as sim

    guarantee = sim.Guarantee(
        d_z=float(result.d_z) if holds54 else math.inf,
        T_z=float(result.T_z) if holds54 else math.inf,
        R_z=float(result.R_z) if holds54 else math.inf,
        gamma1=float(result.gamma1), gamma2=float(result.gamma2),
        gamma3=float(result.condition.gamma3), eps_bar=float(result.eps_bar), c1=c1, c2=c2,
        z_radius=float(spec.doc.controller.region.operating.z_radius),
        source="lyapunov stage, controller as specified (young-46)",
        time_constant=gains.slowest_time_constant())
    budget = sim.SearchBudget(time_limit=None, confirm_time_limit=None)
    total = int(spec.doc.verification.samples.scenarios)
    if options.quick:
        budget = dataclasses.replace(budget, vertex_cap=16, initial_vertex_cap=4,
                                     population=8, generations=1, max_steps=600,
                                     confirm_rtol=0.0)
        total = min(total, max(limits.MIN_SCENARIOS, total // 8))
    budget = budget.sized(spec, total)
    found = sim.search(spec, ctrl, guarantee, model=model, budget=budget, seed=seed,
                       progress=say)
    comparison = None
    unresolved = sum(v for k, v in found.statuses.items() if k in sim.UNRESOLVED_STATUSES)
    if unresolved:
        say(f"comparison with feedback linearisation skipped: {unresolved} search scenario(s) "
            "could not be resolved within the step budget")
    else:
        try:
            tol = (1e-3, 1e-5) if options.quick else (1e-4, 1e-6)
            opts = sim.IntegratorOptions(rtol=tol[0], atol=tol[1],
                                         max_steps=8 * budget.max_steps)
            src = {1: _rho_source(spec, 1), 2: _rho_source(spec, 2)}
            comparison = sim.compare_with_baseline(
                spec, ctrl, model=model, options=opts, progress=say,
                assumptions=[f"rho1 = {ctrl.rho1.describe()} ({src[1]}), rho2 = "
                             f"{ctrl.rho2.describe()} ({src[2]}); the paper states rho1 (65)-(67) "
                             "but not rho2"])
        except FjmError as exc:
            say(f"comparison with feedback linearisation skipped: {exc}")
    variants = []
    if comparison is not None and ctrl.structure == "robust-only":
        # the paper's title scheme: the same design plus the nominal compensation
        variant = dataclasses.replace(ctrl, structure="computed-torque+robust")
        say("comparison: the same design with the computed-torque structure")
        try:
            opts = sim.IntegratorOptions(rtol=1e-3, atol=1e-5, max_steps=8 * budget.max_steps)
            corners, _ = sim.initial_box(spec, model).vertices(4, np.random.default_rng(0))
            cmp2 = sim.compare_with_baseline(
                spec, variant, model=model, options=opts, progress=say,
                initial=(corners[[0, -1]] if corners.shape[0] > 1 else corners).tolist(),
                assumptions=["a VARIANT, not the design under test and not certified: the "
                             "spec's gains, P1, P2, rho1 and rho2 with the computed-torque "
                             "structure (u1 and u add -h1bar, -h2bar of the nominal model), "
                             "the scheme of the paper's title; from the first and last vertex "
                             "of the initial set, integrated at rtol 1e-3"])
            variants.append({"structure": "computed-torque+robust", **cmp2.as_dict()})
        except FjmError as exc:
            say(f"computed-torque variant of the comparison skipped: {exc}")
    section = sim.simulation_section(found, comparison)
    if variants:
        section["baseline_variants"] = variants
    figs = sim.figures(found, comparison)
    c = sim.uub_check(found)
    check = make_check(c["id"], c["title"], c["equation"], c["holds"], c["value"], c["limit"],
                  c["relation"], c["method"], c["message"], "simulated")
    return section, figs, check


def _rho_source(spec: RobotSpec, i: int) -> str:
    """Where bounding function ``i`` of the run came from, in words."""
    given = getattr(spec.doc.controller, f"rho{i}")
    return "fitted by the tool over the operating set ('auto')" if given == "auto" else \
        "as the spec gives it"


def _uniform_bound(result: lyap.LyapunovResult, z0: np.ndarray) -> tuple[float, str]:
    """sup_t ||z(t)|| from the initial states: V never exceeds max(V(z0), its ultimate level).

    Young (55): V̇ < 0 outside ||z|| <= R_z, so V(t) <= max(V0, γ2 R_z²); joint certificate:
    V̇ <= −κ V + ε̄, so V(t) <= max(V0, ε̄/κ). Then ||z||² <= V/γ1. The smaller is reported.
    """
    n2 = z0.shape[1] // 2
    p1, p2 = result.P1, result.P2
    v0 = float(np.max(np.einsum("bi,ij,bj->b", z0[:, :n2], p1, z0[:, :n2])
                      + np.einsum("bi,ij,bj->b", z0[:, n2:], p2, z0[:, n2:])))
    g1 = float(result.gamma1)
    young = math.sqrt(max(v0, float(result.gamma2) * float(result.R_z) ** 2) / g1)
    best, how = young, "Young (55): V(t) <= max(V0, gamma2 R_z^2)"
    kappa = float(result.joint.rate) if result.joint.holds else 0.0
    if kappa > 0:
        joint = math.sqrt(max(v0, float(result.eps_bar) / kappa) / g1)
        if joint < best:
            best, how = joint, "joint certificate: V(t) <= max(V0, eps_bar/kappa)"
    return best, how + f", V0 = {v0:.6g} (max over the initial states and parameters sampled)"


def evidence_floor(check: Check, count: int, minimum: int, what: str) -> Check:
    """``check``, failed when it rests on fewer samples than ``minimum`` (docs/limits.md).

    A sampled check that holds on a handful of samples shows nothing: with N clean samples
    the violating set is only bounded by eps = ln(1/beta)/N in probability.
    """
    if count >= minimum or not check.holds:
        return check
    return check.model_copy(update={"holds": False, "message": (
        f"too few samples to hold: {count} {what}, fewer than the minimum {minimum} "
        f"(docs/limits.md; raise verification.samples); what was found: {check.message}")})


def _bounding_check(cid: str, eq: str, chk: BoundCheck) -> Check:
    """A dominance check: a clean sample of fresh points of the operating set (its scenario
    bound), or a sampled point where it fails."""
    if chk.holds:
        ev, eps = "probabilistic", limits.scenario_eps(chk.samples)
    else:
        ev, eps = ("not-run" if chk.method == "not run" else "estimate"), None
    return make_check(cid, f"{chk.name} dominates the uncertainty ({chk.source})", eq, chk.holds,
                 chk.ratio if math.isfinite(chk.ratio) else None, 1.0, "<=", chk.method,
                 chk.message, ev, eps)
