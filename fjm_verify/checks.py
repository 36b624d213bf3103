"""The checks of the certificate: each assumption and condition against its limit, with the
evidence it rests on (docs/proof.md), and the verdict they give.

A check holds as 'proven' when a sound bound is within its limit, fails as 'proven' when an
attained value is beyond it, and in between rests on a clean sample ('probabilistic', with
its scenario bound eps) or on an estimate. The verdict's evidence is the weakest among the
checks that hold (the simulation excluded: it can refute, never raise the level).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from . import limits
from .assumption_constants import ConfigurationSet, Constants
from .bounding_functions import BoundCheck
from .results import EVIDENCE_LEVELS, Check, check, weakest_evidence
from .spec import RobotSpec

#: Evidence levels, strongest first; 'simulated' and 'not-run' never set the verdict's level.
EVIDENCE_RANK = {level: rank for rank, level in enumerate(EVIDENCE_LEVELS)}


def _sampled(samples: int) -> str:
    return (f"probabilistic: {samples} samples, none beyond it, so the set beyond has "
            f"probability <= eps = {limits.scenario_eps(samples):.2g} with confidence "
            f"1 - {limits.SCENARIO_BETA:g}")


def near_singular(c: Constants) -> str | None:
    cond = c.alpha.max_condition
    if cond > limits.MAX_CONDITION_D:
        return (f"D is near-singular on the configuration set (condition number up to "
                f"{cond:.3g} > {limits.MAX_CONDITION_D:.0e}): a solve with D loses its "
                "precision there, and no verdict rests on one (docs/limits.md)")
    return None


def assumption_checks(spec: RobotSpec, c: Constants) -> list[Check]:
    """Assumptions 2, 3 and 4 against their limits, each with its evidence level.

    A check holds as 'proven' when the proven end of its constant's bracket is within the
    limit; it fails as 'proven' when the attained estimate is already beyond it; in between
    (the bracket straddles the limit, or no proof) it rests on the samples: 'probabilistic'.

    Parameters
    ----------
    spec
        The validated spec (n, for the limit 1/sqrt(n)).
    c
        The assumption constants, with their proven brackets where the proof ran.

    Returns
    -------
    list of Check
        The checks 'assumption-2', 'assumption-3' and 'assumption-4', in that order.
    """
    n = spec.n
    rho = c.rho_E1_applicable
    limit2 = c.rho_E1_limit(n)
    variant = ("D known (Remark after (18)): E1 = Kbar^-1 dK, limit 1" if c.d_known
               else f"D uncertain: E1 = Kbar^-1 Dbar D^-1 K - I, limit 1/sqrt({n})")
    singular = None if c.d_known else near_singular(c)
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
    holds3 = lam.sound_min > -1.0   # the proven lower end (the closed form widened by rounding)
    msg3 = (f"lambda_E2 = {lam.value:.6g} > -1 (E2 = Jbar J^-1 - I, exact over the box)"
            if holds3 else f"lambda_E2 = {lam.value:.6g} <= -1: the nominal rotor inertia is "
            "too small relative to the true one")
    a = c.alpha
    where = "; ".join(c.configuration.describe())
    eps4 = None
    if a.value <= 0.0:
        holds4, ev4, value4 = False, "proven", a.value
        msg4 = f"alpha = {a.value:.6g}: D is not positive definite at the witness"
    elif near_singular(c) is not None:   # a lambda_min below its round-off decides nothing
        holds4, ev4, value4 = False, "proven", a.value
        msg4 = f"alpha is not decided: {near_singular(c)}"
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
        check("assumption-2", "rho_E1 below its limit (Assumption 2)", "(18)", holds2,
              value2, limit2, "<", rho.method, msg2, ev2, eps2),
        check("assumption-3", "lambda_E2 above -1 (Assumption 3)", "(33)", holds3,
              lam.value, -1.0, ">", lam.method, msg3, "proven"),
        check("assumption-4", "D(q, sigma) >= alpha I with alpha > 0 (Assumption 4)", "(38)",
              holds4, value4, 0.0, ">", a.method, msg4, ev4, eps4),
    ]


def verdict_evidence(checks: list[Check]) -> tuple[str | None, str]:
    """The weakest evidence among the checks that hold (the simulation excluded: it can
    refute, never raise the level), and the verdict line's words for it."""
    level = weakest_evidence(checks)
    if level is None:
        return None, ""
    weakest = [c for c in checks if c.holds and c.evidence == level]
    if level == "proven":
        return level, "proven"
    eps = [c.eps for c in weakest if c.eps is not None]
    stated = (f": eps = {max(eps):.2g}, beta = {limits.SCENARIO_BETA:g}"
              if level == "probabilistic" and eps else "")
    return level, f"{level}{stated} on {', '.join(c.id for c in weakest)}"


def evidence_floor(chk: Check, count: int, minimum: int, what: str) -> Check:
    """``chk``, failed when it rests on fewer samples than ``minimum`` (docs/limits.md).

    A sampled check that holds on a handful of samples shows nothing: with N clean samples
    the violating set is only bounded by eps = ln(1/beta)/N in probability.

    Parameters
    ----------
    chk
        The check as computed.
    count
        Samples it rests on.
    minimum
        The evidence minimum (``limits.MIN_SAMPLES_*``).
    what
        What was sampled, for the message (e.g. 'samples of the operating set').

    Returns
    -------
    Check
        ``chk`` unchanged, or a copy that fails with the reason in front of its message.
    """
    if count >= minimum or not chk.holds:
        return chk
    return chk.model_copy(update={"holds": False, "message": (
        f"too few samples to hold: {count} {what}, fewer than the minimum {minimum} "
        f"(docs/limits.md; raise verification.samples); what was found: {chk.message}")})


def bounding_check(cid: str, eq: str, chk: BoundCheck) -> Check:
    """A dominance check: a clean sample of fresh points of the operating set (its scenario
    bound), or a sampled point where it fails.

    Parameters
    ----------
    cid
        Check id ('bounding-rho1' or 'bounding-rho2').
    eq
        The equations it checks, e.g. '(17), (19)'.
    chk
        The stage's result (:func:`fjm_verify.bounding_functions.bound_rho1` / ``bound_rho2``).

    Returns
    -------
    Check
        Evidence 'probabilistic' with its eps when it holds, else 'estimate' ('not-run' when
        the check was not run); value None when the ratio is not finite.
    """
    if chk.holds:
        ev, eps = "probabilistic", limits.scenario_eps(chk.samples)
    else:
        ev, eps = ("not-run" if chk.method == "not run" else "estimate"), None
    return check(cid, f"{chk.name} dominates the uncertainty ({chk.source})", eq, chk.holds,
                 chk.ratio if math.isfinite(chk.ratio) else None, 1.0, "<=", chk.method,
                 chk.message, ev, eps)


def condition54_check(holds: bool, gamma3: float, explanation: str,
                      verified: bool, definite: bool, gamma1: float, gamma2: float,
                      estimate: bool, samples: int) -> Check:
    """Condition (54) at the best tau1: closed form, re-checked in numpy; 'proven' unless
    rho_k rests on a sampled max ||D^-1 K|| (then 'probabilistic' with that sample's eps).

    Parameters
    ----------
    holds, gamma3, explanation
        The Lyapunov stage's condition (54): whether it holds, gamma3 and the explanation.
    verified
        Whether the independent re-check passed.
    definite
        Whether P1 and P2 are numerically positive definite.
    gamma1, gamma2
        Smallest and largest eigenvalue of P1, P2 (named when not definite).
    estimate
        Whether rho_k rests on a sampled constant.
    samples
        Samples of that constant.

    Returns
    -------
    Check
        The check 'condition-54'; it holds only when (54) holds, the re-check passed and
        P1, P2 are definite.
    """
    ok = bool(holds and verified and definite)
    msg = explanation + ("" if verified else "; the independent re-check failed") + (
        "" if definite else f"; P1, P2 are not numerically positive definite (smallest "
        f"eigenvalue {gamma1:.3g}, largest {gamma2:.3g}): the gains spread the "
        "Lyapunov solution beyond floating point, so no bound rests on it")
    ev = "proven" if not estimate else "probabilistic"
    return check("condition-54", "condition (54): gamma3 > 0 at the best tau1", "(54)", ok,
                 float(gamma3), 0.0, ">", "closed form + numpy re-check", msg, ev,
                 limits.scenario_eps(samples) if ok and ev == "probabilistic" else None)


def operating_region_check(d_all: float, rule: str, z_radius: float, holds54: bool,
                           points: int, uniform_points: int, ev54: str,
                           eps54: float | None = None) -> Check:
    """The guaranteed ball sup_t ||z(t)|| <= d_all inside the operating ball (57), on which
    rho1, rho2 were verified.

    Parameters
    ----------
    d_all, rule
        The uniform bound and the rule it came from (inf when (54) fails).
    z_radius
        Radius of the operating ball.
    holds54
        Whether condition (54) holds.
    points
        Initial points V0 was maximised over (1: the initial set is one point, exact).
    uniform_points
        Of those, the uniform samples.
    ev54
        The evidence of condition (54), which the bound rests on too.
    eps54
        The scenario bound of condition (54) when it is probabilistic (its constant's sample).

    Returns
    -------
    Check
        The check 'operating-region', with the weaker of the evidence of r0 and of (54).
    """
    ev_r0 = "proven" if points == 1 else "probabilistic"  # one point, no uncertainty
    ev = max(ev_r0, ev54, key=lambda e: EVIDENCE_RANK[e]) if holds54 else ev54
    # the eps of each probabilistic part it rests on, the largest being the check's: of r0,
    # the i.i.d. uniform samples only (the vertices are deterministic extra points); none
    # when (54) fails (there is no bound, and no sample decides that)
    parts = ([limits.scenario_eps(uniform_points)] if ev_r0 == "probabilistic" else []) + \
        ([eps54] if ev54 == "probabilistic" and eps54 is not None else [])
    inside = d_all <= z_radius
    return check(
        "operating-region", "the guaranteed ball stays inside the operating set", "(57)",
        inside, d_all if math.isfinite(d_all) else None, z_radius, "<=",
        "derived: V0 over the initial box x the parameter box (vertices x vertices, and "
        f"{uniform_points} uniform points)" if points > 1 else
        "derived: the initial set is one point",
        (f"||z(t)|| <= {d_all:.6g} for all t ({rule}), "
         f"{'inside' if inside else 'outside'} the operating ball ||z|| <= {z_radius:g} on "
         "which rho1, rho2 were verified") if holds54 else
        "no guaranteed bound (condition (54) fails), so the trajectories are not shown to stay "
        "in the operating set", ev,
        max(parts) if holds54 and ev == "probabilistic" and parts else None)


def configuration_range_check(spec: RobotSpec, config: ConfigurationSet,
                              reach: Sequence[float] | None, region: Check) -> Check | None:
    """The guaranteed ball inside the declared joint ranges, on which the constants were
    computed (None when no joint declares one: a full turn covers every q).

    ``reach[i]`` bounds |q_i(t) - q_d,i| along every trajectory (from the level that V never
    exceeds), so the constants (alpha, rho_E1, max ||D^-1 K|| over the configuration set)
    hold where the motion goes when q_d,i +- reach[i] lies in each declared range.

    Parameters
    ----------
    spec
        The validated spec (its setpoint).
    config
        The configuration set of the constants.
    reach
        Per joint the bound on |q_i(t) - q_d,i|; None without condition (54).
    region
        The check 'operating-region', whose bound and evidence this one shares.

    Returns
    -------
    Check or None
        The check 'configuration-range': the largest reach / room over the joints with a
        declared range (room: the distance from q_d,i to the nearer end), limit 1.
    """
    declared = config.declared()
    if not declared:
        return None
    qd = [float(v) for v in spec.setpoint]
    ranges = ", ".join(f"q{i + 1} in [{config.lower[i]:g}, {config.upper[i]:g}]"
                       for i in declared)
    title = "the guaranteed ball stays inside the joints' declared ranges"
    if reach is None:
        return check("configuration-range", title, "(18), (38)", False, None, 1.0, "<=",
                     region.method, "no guaranteed bound (condition (54) fails), so the motion "
                     f"is not shown to stay in the declared ranges ({ranges}) on which the "
                     "constants hold", region.evidence, None)
    room = {i: min(qd[i] - config.lower[i], config.upper[i] - qd[i]) for i in declared}
    ratio = {i: reach[i] / room[i] if room[i] > 0 else
             (0.0 if reach[i] == 0 else math.inf) for i in declared}
    worst = max(declared, key=lambda i: (ratio[i], -i))
    inside = ratio[worst] <= 1.0
    each = "; ".join(f"q{i + 1} in [{qd[i] - reach[i]:.6g}, {qd[i] + reach[i]:.6g}] of "
                     f"[{config.lower[i]:g}, {config.upper[i]:g}]" for i in declared)
    message = (f"along every trajectory {each} (|q_i - q_d,i| from the level V never exceeds); "
               + ("inside the declared ranges" if inside else
                  f"joint {worst + 1} leaves its declared range")
               + ", where alpha, rho_E1 and max ||D^-1 K|| were computed"
               + ("" if inside else ": widen the range, narrow the initial set, or shrink the "
                  "guaranteed ball"))
    value = ratio[worst]
    return check("configuration-range", title, "(18), (38)", inside,
                 value if math.isfinite(value) else None, 1.0, "<=", region.method, message,
                 region.evidence, region.eps)


def information_model_check(spec: RobotSpec) -> Check:
    """Whether the controller measures q'' as the analysis of (11), (31) assumes."""
    measured = spec.doc.controller.link_acceleration == "measured"
    return check(
        "information-model", "the controller has what the theorem assumes", "(11), (31)",
        measured, None, None, "=", "by construction",
        "the controller uses the measured link acceleration in du1/dt, as the analysis "
        "assumes" if measured else
        "the controller estimates the link acceleration from its nominal model; the mismatch "
        "(du1/d(dq)) (q'' - estimate) enters subsystem 2 unmatched and Theorem 1 does not "
        "cover it: measure q'' (link_acceleration: measured) or treat this certificate as "
        "not covering the controller", "proven")


def not_run_checks(why: str) -> list[Check]:
    """The checks after the assumptions, failed as 'not-run' with the reason."""
    return [check(cid, title, eq, False, None, None, "=", "not run", why, "not-run")
            for cid, title, eq in (
                ("condition-54", "condition (54): gamma3 > 0 at the best tau1", "(54)"),
                ("bounding-rho1", "rho1 dominates the uncertainty", "(17), (19)"),
                ("bounding-rho2", "rho2 dominates the uncertainty", "(32), (34)"),
                ("operating-region", "the guaranteed ball stays inside the operating set",
                 "(57)"))]


def verdict(checks: list[Check], require: str) -> tuple[str, str, str | None, str]:
    """(verdict, reason, evidence level, evidence in words) of a list of checks.

    Not certified when a check fails, or when every check holds on evidence weaker than
    ``require`` ('proven', 'probabilistic' or 'estimate').

    Parameters
    ----------
    checks
        Every check of the certificate.
    require
        The weakest evidence accepted ('proven', 'probabilistic' or 'estimate'; --require).

    Returns
    -------
    tuple
        ('certified' or 'not-certified', the reason, the weakest evidence level among the
        checks that hold (None when none holds), that level in words for the verdict line).
    """
    failed = [c for c in checks if not c.holds]
    level, detail = verdict_evidence(checks)
    if failed:
        reason = "fails: " + ", ".join(c.id for c in failed) + " - " + failed[0].message
        return "not-certified", reason, level, detail
    if level is not None and EVIDENCE_RANK[level] > EVIDENCE_RANK[require]:
        return ("not-certified",
                f"every check holds, but the evidence is {detail}, weaker than the required "
                f"'{require}' (--require); docs/proof.md says what each level means and how "
                "to raise it", level, detail)
    return ("certified", "every assumption and condition holds for the controller as "
            "specified", level, detail)
