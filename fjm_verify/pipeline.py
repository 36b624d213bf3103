"""The verification pipeline: spec -> model -> constants -> checks -> certificate.

:func:`verify` is the list of stages in the order data flows. Each stage lives in the module
that owns its concept and returns its result; this module only sequences them and fills the
:class:`~fjm_verify.results.Certificate`:

===================  ===================================================================
stage                module
===================  ===================================================================
budgets              :mod:`fjm_verify.profile` (RunProfile: every count and budget)
model                :mod:`fjm_verify.model` (D, C, G of the chain)
constants            :mod:`fjm_verify.assumption_constants` (alpha, rho_E1, lambda_E2, ...; c1, c2),
                     proven by :mod:`fjm_verify.brackets`
assumption checks    :mod:`fjm_verify.checks`
nominal repair       :func:`fjm_verify.assumption_constants.suggest_nominal`,
                     :mod:`fjm_verify.repairs`
Lyapunov equations   :mod:`fjm_verify.as_specified` (the spec's gains, P1, P2, rho_k)
bounding functions   :mod:`fjm_verify.bounding_functions` (rho1, rho2)
initial radius r0    :mod:`fjm_verify.region`
condition (54)       :mod:`fjm_verify.lyapunov` (analysis, ultimate bound, reaching time)
synthesis            :mod:`fjm_verify.lyapunov` (SDP, gain search)
figure data          :mod:`fjm_verify.figure_data`
simulation           :mod:`fjm_verify.simulate.stage`
coverage             :mod:`fjm_verify.coverage`
verdict              :func:`fjm_verify.checks.verdict`
===================  ===================================================================
"""

from __future__ import annotations

import contextlib
import math
import warnings
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np

from . import __version__, limits, repairs
from . import checks as chk
from . import lyapunov as lyap
from .as_specified import SpecifiedDesign, specified_design
from .assumption_constants import Constants, NominalRepair, compute_constants, suggest_nominal
from .background import Pending
from .bounding_functions import BoundCheck, bound_rho1, bound_rho2, not_run
from .control import RhoFunction, RobustController, build_controller, rho_from_spec
from .coverage import coverage
from .errors import FjmError
from .figure_data import lambda_min_d_figure
from .model import RobotModel, build_model
from .profile import RunProfile
from .region import initial_radius
from .results import PARTS, SCHEMA, Certificate, Check, Provenance, RhoKForms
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
    scenarios: int | None = None
    """Scenarios of the worst-case search; None: the spec's verification.samples.scenarios
    (``--quick`` then takes an eighth)."""
    pdf_ahead: bool = False
    """A PDF follows, paged by the run's worker: the worker draws the figures whose data it
    has before the search ends (comparison, lambda_min(D)) right after its comparison job
    (fjm_verify.report.figures.draw_ahead). Changes no number."""


def verify(spec: RobotSpec, options: RunOptions, progress: Progress | None = None
           ) -> Certificate:
    """Run every stage on ``spec`` and return its certificate.

    Parameters
    ----------
    spec
        The validated spec.
    options
        Seed, quick mode, simulation on/off, the evidence required.
    progress
        Receives one line per stage ("stage: what it does").

    Returns
    -------
    Certificate
        The certificate of the run (verdict, checks, every stage's numbers); nothing is
        written to disk here.

    Raises
    ------
    fjm_verify.lyapunov.Condition54Undecided
        When the verdict would rest on a condition (54) margin within its round-off bound.
    """
    say = progress or (lambda msg: None)
    p = RunProfile.of(spec, quick=options.quick, seed=options.seed,
                      scenarios=options.scenarios)
    n = spec.n
    say(f"model: building the dynamics of {n} links")
    model = build_model(spec)
    constants = compute_constants(spec, model, samples=p.constants_samples,
                                  starts=p.optimizer_starts, seed=p.seed,
                                  boxes=p.bracket_boxes, progress=say)
    checks = chk.assumption_checks(spec, constants)
    if constants.degenerate:   # every later stage solves with D
        return _degenerate(spec, options, p, constants, checks)
    parts: dict[str, Any] = {}
    fixes: list[str] = []
    repair: Pending[NominalRepair] | None = None
    if not checks[0].holds:
        # nothing below depends on it: a second process computes it meanwhile
        repair = Pending(suggest_nominal, spec, model, constants, samples=p.constants_samples,
                         seed=p.seed, boxes=p.bracket_boxes, gap=p.bracket_gap)
        say("repair: recomputing rho_E1 with suggested nominal values"
            + (" (in a second process, meanwhile)" if repair.in_worker else ""))
        if not repair.in_worker:
            fixes.append(_nominal_fix(repair, parts))

    an = analyse_controller(spec, model, constants, p, say)
    design, result, ctrl, cond, c54 = an.design, an.result, an.ctrl, an.cond, an.c54
    bound1, bound2, r0 = an.bound1, an.bound2, an.r0
    undecided54 = an.undecided54
    checks += an.checks
    parts["bounding"], parts["lyapunov"] = an.bounding_part, an.lyapunov_part

    synth = _synthesis(design, r0.radius, p, parts, say)
    if not c54.holds:
        fixes += repairs.condition54(cond, synth)
    fixes += repairs.bounding(bound1) + repairs.bounding(bound2, after=bound1)

    parts["figures"] = {"lambda_min_D": lambda_min_d_figure(spec, model,
                                                            constants.alpha.value, p.seed)}
    if options.simulate:
        from .simulate import stage as simulation

        found = simulation.run(
            spec, model, ctrl, simulation.guarantee_of(
                spec, result, design.gains, constants.c1(n), constants.c2, c54.holds,
                an.uniform_bound),
            p, say, ahead={"figures.lambda_min_D": parts["figures"]["lambda_min_D"]}
            if options.pdf_ahead else None)
        parts["simulation"] = found.section
        parts["figures"].update(found.figures)
        checks.append(found.check)
        if found.torque is not None:
            checks.append(found.torque)

    if repair is not None and repair.in_worker:
        say("repair: collecting the suggested nominal values from the second process")
        fixes.insert(0, _nominal_fix(repair, parts))
    checks = _evidence_floors(checks, p, bound1.samples, bound2.samples)
    others = [c for c in checks if not c.holds and c.id not in (
        "condition-54", "operating-region", "configuration-range")]
    if undecided54 and not others:   # operating-region fails with (54): it has no bound
        say("lyapunov: condition (54) is within its round-off bound")
        raise lyap.Condition54Undecided(cond)  # the verdict would rest on round-off: exit 3
    return _certificate(spec, options, p, constants, checks, parts, fixes,
                        bounding_samples=max(bound1.samples, bound2.samples))


@dataclass(frozen=True)
class ControllerAnalysis:
    """The analytic stages of one controller on a fixed robot and constants: its Lyapunov
    equations, rho1 and rho2, the initial radius r0, condition (54), the ultimate and the
    uniform bound, and their checks (what :func:`verify` and ``fjm-verify design`` share)."""

    design: SpecifiedDesign
    ctrl: RobustController
    bound1: BoundCheck
    bound2: BoundCheck
    r0: Any
    """The initial radius (:func:`fjm_verify.region.initial_radius`)."""
    result: lyap.LyapunovResult
    cond: lyap.Condition54
    c54: Check
    uniform_bound: float
    """sup ||z(t)|| over the initial set (inf without (54))."""
    undecided54: bool
    checks: list[Check]
    """condition-54, bounding-rho1, bounding-rho2, operating-region, configuration-range (when
    a joint declares a range), information-model."""
    bounding_part: dict[str, Any]
    lyapunov_part: dict[str, Any]


def analyse_controller(spec: RobotSpec, model: RobotModel, constants: Constants,
                       p: RunProfile, say: Progress,
                       rho1: tuple[RhoFunction, BoundCheck] | None = None
                       ) -> ControllerAnalysis:
    """The analytic stages of the spec's controller (see :class:`ControllerAnalysis`).

    Parameters
    ----------
    spec, model, constants
        The spec, its model and its assumption constants (these do not depend on the
        controller section).
    p
        The run's budgets (sample counts, seed).
    say
        Progress messages.
    rho1
        rho1 and its check from the analysis of a controller that differs from this one
        only in its boundary layers (``fjm-verify design``): rho1 bounds ||w1||, which does
        not depend on them (tests/test_design.py holds the two equal); None: fitted and
        verified here.

    Returns
    -------
    ControllerAnalysis
        Every result and check of the stages.
    """
    design = specified_design(spec, constants, p.constants_samples, p.seed)
    ctrl, bound1, bound2 = _bounding(spec, model, design, constants, p, say, rho1)
    bounding_part = {"structure": spec.doc.controller.structure,
                     "rho1": bound1.as_dict(), "rho2": bound2.as_dict()}

    r0 = initial_radius(spec, ctrl, seed=p.seed, samples=p.r0_samples)
    say("lyapunov: condition (54) and the ultimate bound for the controller as specified")
    result = design.analyse(r0.radius)
    cond = result.condition
    verified = result.solver.verified
    definite = design.definite and result.gamma1 > 0
    # a margin inside its round-off bound neither certifies nor fails: exit 3 unless another
    # check already fails (then the verdict does not depend on it)
    undecided54 = cond.status == "undecided" and verified and definite
    c54 = chk.condition54_check(cond.holds, cond.gamma3, cond.explanation, verified, definite,
                                result.gamma1, result.gamma2, design.rho_k.estimate,
                                constants.beta.samples)
    d_all, rule = (math.inf, "no bound: condition (54) does not hold")
    if c54.holds:
        d_all, rule = result.uniform_bound(result.initial_level(r0.z0))
        rule += " (max over the initial states and parameters sampled)"
    z_op = float(spec.doc.controller.region.operating.z_radius)
    region = chk.operating_region_check(d_all, rule, z_op, c54.holds, r0.points,
                                        p.r0_samples, c54.evidence, c54.eps)
    reach = None
    if math.isfinite(d_all):
        # V <= gamma1 d_all^2 along every trajectory and V >= z1' P1 z1, so |e_i| <=
        # sqrt(level (P1^-1)_ii); widened by the rounding of the level and of the inverse
        # (relative error up to about 2n u cond(P1) on its diagonal)
        p1 = np.asarray(result.P1, dtype=float)
        eig = np.linalg.eigvalsh(p1)
        slack = 1e-12 + 16 * p1.shape[0] * np.finfo(float).eps * float(eig[-1] / eig[0])
        level = d_all ** 2 * float(result.gamma1) * (1.0 + slack)
        inv = np.linalg.inv(p1)
        reach = [math.sqrt(level * max(float(inv[i, i]), 0.0) * (1.0 + slack))
                 for i in range(spec.n)]
    ranges = chk.configuration_range_check(spec, constants.configuration, reach, region)
    checks = [c54,
              chk.bounding_check("bounding-rho1", "(17), (19)", bound1),
              chk.bounding_check("bounding-rho2", "(32), (34)", bound2),
              region, *([ranges] if ranges is not None else []),
              chk.information_model_check(spec)]
    lyapunov_part = {**result.to_dict(), "rho_k_forms": design.rho_k,
                     "initial_state_of_r0": r0.initial_state,
                     "parameters_of_r0": r0.parameters,
                     "uniform_bound": {"value": d_all, "rule": rule, "r0": r0.radius}}

    return ControllerAnalysis(design, ctrl, bound1, bound2, r0, result, cond, c54, d_all,
                              undecided54, checks, bounding_part, lyapunov_part)


def _nominal_fix(repair: Pending[NominalRepair], parts: dict[str, Any]) -> str:
    """The nominal repair's result into ``parts``; its line of 'what would repair it'."""
    fix = repair.result()
    parts["repair_nominal"] = fix
    return repairs.nominal(fix)


def _bounding(spec: RobotSpec, model: RobotModel, design: SpecifiedDesign,
              constants: Constants, p: RunProfile, say: Progress,
              known1: tuple[RhoFunction, BoundCheck] | None = None
              ) -> tuple[RobustController, BoundCheck, BoundCheck]:
    """rho1 and rho2 (17)-(19), (32)-(34), fitted ('auto') or given, each verified on fresh
    samples (rho1: ``known1`` when given); rho2 only when rho1 is a bounding function (u1
    is built from it)."""
    n = spec.n
    c1, c2 = constants.c1(n), constants.c2
    given1, given2 = rho_from_spec(spec, 1), rho_from_spec(spec, 2)
    placeholder = RhoFunction("norm2-polynomial", 2, (1.0,), n)

    def make_ctrl(r1: RhoFunction, r2: RhoFunction = placeholder) -> RobustController:
        return build_controller(spec, model, design.lyap1.P, design.lyap2.P, r1, r2)

    m = p.bounding_samples
    if known1 is not None:
        rho1, chk1 = known1
    else:
        say(f"rho1: {'fitting and ' if given1 is None else ''}verifying over {m} samples")
        rho1, chk1 = bound_rho1(spec, make_ctrl, c1, samples=m, starts=p.optimizer_starts,
                                seed=p.seed, given=given1)
    if chk1.soundness is not None and not chk1.soundness.get("holds"):
        # u1 is built from rho1: where rho1 is undefined, so are u1, z2 and h2
        say("rho2: not verified (rho1 is not a bounding function on the operating set)")
        rho2 = given2 or RhoFunction("norm-polynomial", 2, (1.0,), n)
        chk2 = not_run(chk1, "rho2", rho2, c2, "auto" if given2 is None else "spec")
    else:
        say(f"rho2: {'fitting and ' if given2 is None else ''}verifying over {m} samples (h2 "
            "with the second derivative of u1)")
        rho2, chk2 = bound_rho2(spec, make_ctrl(rho1), c2, samples=m,
                                starts=p.optimizer_starts, seed=p.seed, given=given2)
    return make_ctrl(rho1, rho2), chk1, chk2


def _synthesis(design: SpecifiedDesign, r0: float, p: RunProfile, parts: dict[str, Any],
               say: Progress) -> lyap.LyapunovResult | None:
    """The SDP synthesis and the gain search under the spec's gain budget (the parts
    'synthesis' and 'gain_search'); the synthesised design, when the SDP gave one."""
    if not design.definite:
        why = ("not run: P1, P2 of the spec are not numerically positive definite, so they "
               "give no gain budget")
        parts["synthesis"] = parts["gain_search"] = {"status": "not run", "message": why}
        return None
    synth = None
    say("synthesis: SDP (cvxpy + Clarabel) for P1, P2, tau1 under the spec's gain budget")
    budget = lyap.GainBudget.from_design(design.lyap1.P, design.lyap2.P)
    try:
        with quiet_numpy():
            synth = lyap.synthesise(design.gains, design.coupling, design.layers, budget, r0=r0)
        parts["synthesis"] = synth.to_dict()
    except FjmError as exc:
        parts["synthesis"] = {"status": "failed", "message": str(exc)}
    say("gain search: diagonal L11, L21, L12, L22 under the spec's pole budget")
    try:
        with quiet_numpy():
            gs = lyap.search_gains(design.gains, design.coupling, design.layers, budget,
                                   seed=p.seed, max_evals=p.gain_search_evaluations,
                                   time_limit=math.inf, r0=r0)
        parts["gain_search"] = {
            "gains": gs.gains, "improvement": gs.improvement,
            "objective": gs.objective, "evaluations": gs.evaluations, "starts": gs.starts,
            "seed": gs.seed, "stopped_by": gs.stopped_by, "design": gs.design.to_dict(),
            "note": "the Lyapunov part only: rho1 and rho2 depend on the gains and must be "
                    "re-derived before a searched design is certified"}
    except FjmError as exc:
        parts["gain_search"] = {"status": "failed", "message": str(exc)}
    return synth


def _evidence_floors(checks: list[Check], p: RunProfile, samples1: int, samples2: int
                     ) -> list[Check]:
    """Sampled checks that rest on fewer samples than docs/limits.md's minimums fail."""
    floors = {"assumption-2": (p.constants_samples, limits.MIN_SAMPLES_CONSTANTS,
                               "samples per constant"),
              "assumption-4": (p.constants_samples, limits.MIN_SAMPLES_CONSTANTS,
                               "samples per constant"),
              "condition-54": (p.constants_samples, limits.MIN_SAMPLES_CONSTANTS,
                               "samples per constant (rho_k rests on max ||D^-1 K||)"),
              "bounding-rho1": (samples1, limits.MIN_SAMPLES_BOUNDING, "samples of rho1"),
              "bounding-rho2": (samples2, limits.MIN_SAMPLES_BOUNDING, "samples of rho2")}
    return [chk.evidence_floor(c, *floors[c.id]) if c.id in floors and c.evidence != "proven"
            else c for c in checks]


def _constants_part(constants: Constants, rho_k: Any = None) -> dict[str, Any]:
    """The certificate's ``constants``."""
    out: dict[str, Any] = {name: getattr(constants, attr) for name, attr in (
        ("alpha", "alpha"), ("rho_E1", "rho_E1"), ("rho_E1_known_D", "rho_E1_known_D"),
        ("lambda_E2", "lambda_E2"))}
    if rho_k is not None:
        out["rho_k"] = rho_k
    out["k_max"] = constants.k_max
    out["beta_DinvK"] = constants.beta
    out["d_known"] = constants.d_known
    return out


def _certificate(spec: RobotSpec, options: RunOptions, p: RunProfile, constants: Constants,
                 checks: list[Check], parts: dict[str, Any], fixes: list[str],
                 bounding_samples: int | None) -> Certificate:
    """The certificate of the checks: verdict, evidence, coverage, provenance."""
    verdict, reason, level, detail = chk.verdict(checks, options.require)
    rho_k = None
    if "lyapunov" in parts:
        forms = parts["lyapunov"]["rho_k_forms"]
        rho_k = {**{k: getattr(forms, k) for k in RhoKForms.model_fields},
                 "samples": constants.beta.samples,
                 "witness": {"alpha": dict(constants.alpha.witness),
                             "beta": dict(constants.beta.witness)}}
    return Certificate.model_validate(dict(
        schema=SCHEMA, verdict=verdict, reason=reason, evidence=level, evidence_detail=detail,
        required=options.require, quick=options.quick,
        simulation_skipped=not options.simulate,
        spec={"path": spec.path, "name": spec.name, "sha256": spec.sha256,
              "urdf": None if spec.urdf is None else
              {"path": spec.urdf.path, "sha256": spec.urdf.sha256,
               "chain": list(spec.urdf.chain)},
              "robot": spec.doc.robot.name},
        coverage=coverage(spec, constants, bounding_samples, sampled=[
            (c.id, c.method) for c in checks if c.evidence == "probabilistic"
            and c.id not in ("bounding-rho1", "bounding-rho2")]),
        constants=_constants_part(constants, rho_k), checks=checks,
        **{k: parts.get(k) for k in PARTS}, repairs=fixes,
        provenance=Provenance.collect(version=__version__, seed=p.seed,
                                      command=options.command)), from_attributes=True)


def _degenerate(spec: RobotSpec, options: RunOptions, p: RunProfile, constants: Constants,
                checks: list[Check]) -> Certificate:
    """The certificate of a robot whose D is singular or near-singular somewhere on the
    configuration set x parameter box (Assumption 4 fails or cannot be decided there): every
    later stage solves with D, so nothing after the assumptions is evaluated, and the
    certificate says so."""
    why = ("not evaluated: D(q, sigma) is singular or near-singular (condition number "
           f"{constants.alpha.max_condition:.3g} > {limits.MAX_CONDITION_D:.0e}) at a point of "
           "the configuration set x parameter box, and this stage solves with D")
    return _certificate(spec, options, p, constants, checks + chk.not_run_checks(why), {},
                        [repairs.SINGULAR_D], bounding_samples=None)


@contextlib.contextmanager
def quiet_numpy() -> Iterator[None]:
    """Silence numpy RuntimeWarnings that cvxpy raises while evaluating candidate points of
    badly scaled problems (every answer is re-checked; the warnings only flood the terminal)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        with np.errstate(all="ignore"):
            yield
