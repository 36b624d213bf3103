"""``fjm-verify design``: from a robot, its uncertainty and its sets to a controller the tool
certifies, or the reason there is none (docs/design.md).

The search, in order:

1. **Assumption 2 for every nominal model.** rho_E1 >= max_j (r_j - 1)/(r_j + 1), r_j the
   stiffness range ratio K_max/K_min of joint j (:func:`stiffness_lower_bound`); at or above
   the limit no nominal model satisfies Assumption 2: a proof, exit 1.
2. **The nominal model.** :func:`fjm_verify.assumption_constants.suggest_nominal` (K̄ and
   the nominal inertial parameters minimising rho_E1), kept when it lowers rho_E1; the
   constants are then computed (and proven) once for the robot.
3. **Q2.** Q1 = I fixes the scale; Q2 = s I with the s minimising d̄_z.
4. **Operating radius, layers.** For each operating radius of
   :data:`~fjm_verify.design.space.RADIUS_FRACTIONS` of the spec's (the largest allowed), the
   layers that put d̄_z at fractions of it; each candidate through the analytic stages of
   ``fjm-verify`` (rho1, rho2 fitted and verified on that radius, r0, (54), the uniform bound
   against the radius: the fixed point between the operating radius and the rho's holds
   when that bound lies inside the radius the rho's were fitted on).
5. **Simulation.** The analytically feasible candidates (the least stiff first, by the
   layer gain rho2^2/eps2, at most ``max_simulations``, stopping after three failures in a
   row) through the quick worst-case search (with the full run's step budget): peak
   torque, simulation-uub.
6. **Choice.** ``target_radius``: the cheapest (smallest peak torque) with d̄_z <= it; else
   the smallest d̄_z within ``u_max`` (or among all, without limits). The chosen spec is then
   verified by the full pipeline (the command line does that).
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from ..errors import SpecError, UsageError
from ..spec import LineMap, RobotSpec
from .space import (
    BANDWIDTHS,
    GAIN_NAMES,
    RADIUS_FRACTIONS,
    Candidate,
    Screen,
    bandwidth_gains,
    controller_data,
    gains_text,
    layer_grid,
    pareto,
)

Progress = Callable[[str], None]


@dataclass(frozen=True)
class DesignOptions:
    """How one design search is configured (the command line)."""

    structure: str | None = None
    """The controller structure; None: the spec's, else computed-torque+robust."""
    target_radius: float | None = None
    """Choose the cheapest design whose d̄_z is at most this; None: the smallest d̄_z."""
    seed: int | None = None
    max_simulations: int = 8
    """Analytically feasible candidates the quick search simulates at most (the least stiff
    first, stopping after three in a row that fail)."""


@dataclass
class DesignOutcome:
    """What the search found: the certificate part, and the specs to verify in order."""

    part: dict[str, Any]
    """The certificate's ``design_search`` (``fjm_verify.results.DesignSearch``)."""
    choices: list[tuple[int, dict[str, Any], list[str]]] = field(default_factory=list)
    """(candidate index, spec data, design.yaml's comment lines: where each number came
    from) of the designs to verify, best first."""


def read_partial(path: str) -> tuple[dict[str, Any], LineMap, str]:
    """The spec at ``path`` as data, its line map and SHA-256; the controller section may
    be partial or absent.

    Parameters
    ----------
    path
        The YAML file.

    Returns
    -------
    tuple
        (data, line map, SHA-256 of the bytes).

    Raises
    ------
    SpecError
        An unreadable file, not YAML, or not a mapping.
    """
    from ..spec.loader import read_text
    from ..spec.yaml_reader import _compose

    text, raw = read_text(path)
    data, lines = _compose(text, path)
    if not isinstance(data, dict):
        raise SpecError(path, [f"{path}: expected a mapping of sections (format, name, robot, "
                               "controller, ...)"])
    ctl = data.get("controller")
    if ctl is None:
        data["controller"] = {}
    elif not isinstance(ctl, dict):
        raise SpecError(path, [f"{path}: controller: expected a mapping (or leave it out)"])
    return data, lines, hashlib.sha256(raw).hexdigest()


def validator(sha: str, equations: bool = True
              ) -> Callable[[dict[str, Any], LineMap, str], RobotSpec]:
    """The spec validation of ``fjm-verify`` for data derived from one file.

    Parameters
    ----------
    sha
        The SHA-256 of the file the data came from.
    equations
        With the Lyapunov equations (25), (37) of the controller section solved, as
        ``fjm-verify`` does; False: the fields are validated as given only.

    Returns
    -------
    callable
        ``run(data, lines, path)``: the validated spec, or a SpecError.
    """
    from ..spec.loader import _validate

    def run(data: dict[str, Any], lines: LineMap, path: str) -> RobotSpec:
        return _validate(data, lines, path, sha, equations)

    return run


def stiffness_lower_bound(spec: RobotSpec) -> tuple[float, int]:
    """A lower bound of rho_E1 over every nominal model, from the stiffness ranges alone.

    E1 + I = K̄⁻¹ D̄ D⁻¹ K (16). Hold the inertial parameters at any value: M = K̄⁻¹ D̄ D⁻¹
    is then fixed while K = diag(k) ranges over its box, and ||E1|| >= |(M K)_jj - 1| =
    |M_jj k_j - 1|. Over k_j in [a, b] the largest of |m k_j - 1| is smallest at m = 2/(a + b),
    where it is (b - a)/(b + a) = (r - 1)/(r + 1), r = b/a. So no K̄, D̄ gives a smaller rho_E1
    than the largest of these over the joints (with D known, E1 = K̄⁻¹ K - I: the same).

    Parameters
    ----------
    spec
        The validated spec.

    Returns
    -------
    tuple
        (the bound, the joint index attaining it).
    """
    best, at = 0.0, 0
    for j in range(spec.n):
        p = spec.parameter(f"links[{j}].joint.stiffness")
        lo, hi = float(p.min), float(p.max)
        value = (hi - lo) / (hi + lo)
        if value > best:
            best, at = value, j
    return best, at


def assumption2_proof(spec: RobotSpec) -> tuple[float, str | None]:
    """The stiffness bound of :func:`stiffness_lower_bound` against Assumption 2's limit.

    Parameters
    ----------
    spec
        The validated spec.

    Returns
    -------
    tuple
        (the bound, the statement that no nominal model satisfies Assumption 2, or None when
        the bound does not decide it). The limit is 1/sqrt(n), or 1 when D is known (E1 is
        then diagonal, (18)), which the bound never reaches.
    """
    from ..assumption_constants import inertia_is_known

    n = spec.n
    limit = 1.0 if inertia_is_known(spec) else 1.0 / math.sqrt(n)
    lb, j = stiffness_lower_bound(spec)
    if lb < limit:
        return lb, None
    kp = spec.parameter(f"links[{j}].joint.stiffness")
    ratio = float(kp.max) / float(kp.min)
    need = (math.sqrt(n) + 1.0) / max(math.sqrt(n) - 1.0, 1e-300)
    return lb, (f"Assumption 2 (the paper's form (18), limit 1/sqrt(n), as fjm-verify checks "
                f"it) cannot hold for any nominal model: joint {j + 1}'s stiffness range "
                f"ratio max/min = {ratio:.4g} makes rho_E1 >= (r - 1)/(r + 1) = {lb:.4g} >= "
                f"1/sqrt({n}) = {limit:.4g} for every Kbar and Dbar (a ratio below "
                f"{need:.4g} is necessary; docs/design.md)")


def _apply_nominal(data: dict[str, Any], nominal: dict[str, float]) -> None:
    """Set each spec path's nominal value in ``data`` (in place); drop 'biased'."""
    from ..sweep import _set, parse_vary

    for name, value in nominal.items():
        path = parse_vary(f"robot.{name}.nominal=0").path
        _set(data, path, float(value), name)
        node = data["robot"]
        for key in path[1:-1]:
            node = node[key]
        if isinstance(node, dict):
            node.pop("biased", None)


def design(path: str, options: DesignOptions, say: Progress,
           ready: Callable[[], None] | None = None) -> DesignOutcome:
    """Search a controller for the spec at ``path`` (see the module docstring).

    Parameters
    ----------
    path
        The spec (robot, uncertainty, initial and operating set; controller optional).
    options
        Structure, target radius, seed, simulation budget.
    say
        Progress messages.
    ready
        Called once the spec and the options are validated, before any work (the command
        line checks its output folder there: an invalid spec leaves no folder behind).

    Returns
    -------
    DesignOutcome
        The certificate part and the designs to verify, best first (none when impossible).

    Raises
    ------
    SpecError
        An invalid spec (exit 2).
    UsageError
        Options the spec contradicts (exit 2).
    """
    import time

    from .. import checks as chk
    from ..assumption_constants import compute_constants, suggest_nominal
    from ..model import build_model
    from ..profile import RunProfile

    started = time.perf_counter()
    data, lines, sha = read_partial(path)
    validate = validator(sha)
    ctl = data["controller"]

    def at(loc: tuple[str, ...]) -> str:
        """``path:line`` of the nearest part of ``loc`` the file has (its parent's line)."""
        from ..spec.messages import _line_of

        line = _line_of(loc, lines)
        return f"{path}:{line}" if line else path

    if "setpoint" not in ctl:
        raise SpecError(path, [f"{at(('controller', 'setpoint'))}: controller.setpoint: the "
                               "design needs the desired link position q_d (numbers or "
                               "constant expressions)"])
    region = ctl.get("region")
    if not isinstance(region, dict) or not isinstance(region.get("operating"), dict) \
            or "z_radius" not in region["operating"]:
        where = at(("controller", "region", "operating", "z_radius"))
        raise SpecError(path, [f"{where}: controller.region.operating.z_radius: the design "
                               "needs the largest operating radius (the set where the model is "
                               "trusted), as controller: {region: {operating: {z_radius: R}}}"])
    from ..spec.loader import translate_urdf

    data, urdf = translate_urdf(data, lines, path)
    if urdf is not None:
        # the nominal values are set per link: the design is written as the links the URDF
        # translates to (the URDF's hash goes into the header)
        data.pop("constants", None)
    if options.seed is not None:   # design.yaml re-verifies with the seed it was found with
        verification = data.get("verification")
        data["verification"] = {**(verification if isinstance(verification, dict) else {}),
                                "seed": int(options.seed)}
    robot = data.get("robot")
    links = robot.get("links") if isinstance(robot, dict) else None
    n = len(links) if isinstance(links, list) and links else 1
    structure = options.structure or ctl.get("structure") or "computed-torque+robust"
    # the spec's controller fields are validated as given (defaults only where absent), so a
    # bad value is reported, not silently replaced
    defaults: dict[str, Any] = {"structure": structure, "link_acceleration": "measured",
                                **bandwidth_gains(BANDWIDTHS[0], n),
                                "eps1": 1.0, "eps2": 1.0, "rho1": "auto", "rho2": "auto"}
    for q, pm in (("Q1", "P1"), ("Q2", "P2")):
        if q not in ctl and pm not in ctl:
            defaults[q] = "identity"
    say("design: validating the spec")
    # the spec's own fields as given, but not (25), (37) with its P1, P2 or Q1, Q2, which the
    # search replaces (and whose gains may be defaults the file does not contain)
    spec0 = validator(sha, equations=False)({**data, "controller": {**defaults, **ctl}},
                                            lines, path)
    ctl.setdefault("link_acceleration", "measured")
    ctl0 = spec0.doc.controller
    given = [k for k in GAIN_NAMES if k in ctl]
    gains = {k: [float(x) for x in getattr(ctl0, k)] for k in GAIN_NAMES}
    gains_source = ("the spec's" if len(given) == len(GAIN_NAMES) else
                    (f"{', '.join(given)} from the spec, the rest " if given else "")
                    + "defaults: " + gains_text(BANDWIDTHS[0]))
    replaced = [k for k in ("eps1", "eps2", "Q1", "Q2", "P1", "P2", "rho1", "rho2") if k in ctl]
    if replaced:
        say(f"design: the spec's {', '.join(replaced)} are replaced by the search's")
    if options.structure and "structure" in ctl and ctl["structure"] != options.structure:
        say(f"design: --structure {options.structure} replaces the spec's {ctl['structure']}")
    z_limit = float(ctl0.region.operating.z_radius)
    if urdf is not None:   # the translated links as plain data (the section holds models)
        data["robot"] = spec0.doc.robot.model_dump(mode="json", exclude_none=True)
    options = replace(options, structure=structure)
    probe = Candidate(-1, z_limit, 1.0, 1.0, 1.0)
    if options.target_radius is not None and not 0 < options.target_radius < math.inf:
        raise UsageError(f"--target-radius: expected a finite number > 0, got "
                         f"{options.target_radius}")
    if ready is not None:
        ready()
    u_max = spec0.u_max
    lb, proof = assumption2_proof(spec0)
    part: dict[str, Any] = {
        "source": path, "structure": structure, "gains": gains,
        "gains_source": gains_source, "nominal": {}, "nominal_rule": "not searched",
        "rho_E1_before": None, "rho_E1_after": None, "assumption2_lower_bound": lb,
        "operating_limit": z_limit, "target_radius": options.target_radius,
        "u_max": None if u_max is None else [None if not math.isfinite(v) else float(v)
                                             for v in u_max],
        "q2_rule": "not searched", "candidates": [], "chosen": None,
        "choice": "no design", "impossible": None, "proven_impossible": False}

    def impossible(text: str, proven: bool) -> DesignOutcome:
        say(f"design: {text}")
        part.update(impossible=text, proven_impossible=proven,
                    choice="no design: " + ("proven impossible" if proven
                                            else "none found within the budgets"))
        part["wall_s"] = time.perf_counter() - started
        return DesignOutcome(part)

    if proof is not None:
        return impossible(proof, proven=True)

    p = RunProfile.of(spec0, quick=True, seed=options.seed)
    part["seed"] = p.seed
    say(f"design: constants of the robot as specified ({n} links)")
    model0 = build_model(spec0)
    const0 = compute_constants(spec0, model0, samples=p.constants_samples,
                               starts=p.optimizer_starts, seed=p.seed, boxes=p.bracket_boxes,
                               progress=lambda msg: None)
    if const0.degenerate:
        return impossible(
            "Assumption 4 fails for the robot itself: D(q, sigma) is singular or "
            f"near-singular on the configuration set (alpha = {const0.alpha.value:.4g}, "
            f"condition number {const0.alpha.max_condition:.3g}); no controller changes D",
            proven=bool(const0.alpha.proven and not const0.alpha.value > 0))
    rho_before = float((const0.rho_E1_known_D if const0.d_known else const0.rho_E1).value)
    part["rho_E1_before"] = rho_before
    say("design: the nominal model minimising rho_E1")
    fix = suggest_nominal(spec0, model0, const0, samples=p.constants_samples, seed=p.seed,
                          boxes=p.bracket_boxes, gap=p.bracket_gap)
    spec1, model1, const1 = spec0, model0, const0
    if fix.nominal and fix.rho_E1 < rho_before:
        _apply_nominal(data, dict(fix.nominal))
        part["nominal"] = {k: float(v) for k, v in fix.nominal.items()}
        part["nominal_rule"] = fix.rule
        spec1 = validate(controller_data(data, n, structure, gains, probe), lines, path)
        model1 = build_model(spec1)
        say("design: constants with the searched nominal model")
        const1 = compute_constants(spec1, model1, samples=p.constants_samples,
                                   starts=p.optimizer_starts, seed=p.seed,
                                   boxes=p.bracket_boxes, progress=lambda msg: None)
    else:
        part["nominal_rule"] = ("the spec's nominal model kept (" + (
            f"the search found no lower rho_E1 than {rho_before:.4g})" if fix.nominal
            else f"{fix.rule})"))
    a2, a3, a4 = chk.assumption_checks(spec1, const1)
    part["rho_E1_after"] = float(a2.value) if a2.value is not None else None
    if not a2.holds:
        return impossible(
            f"Assumption 2 fails for the best nominal model found: {a2.message}; the "
            f"stiffness ranges alone prove only rho_E1 >= {lb:.4g} (below the limit), so a "
            "better nominal model may exist: narrow the parameter ranges or give the nominal "
            "values", proven=False)
    for a in (a3, a4):
        if not a.holds:
            return impossible(f"{a.id} fails for the robot itself: {a.message}",
                              proven=a.evidence == "proven")

    from ..as_specified import specified_design

    def q2_for(gains_: dict[str, list[float]]
               ) -> tuple[Screen, float | None, str, float, float]:
        """The screen of one gain set, its Q2 scale, and d_z and eps_bar at unit layers."""
        scr = Screen(data, lines, path, n, structure, gains_, model1, const1, p, validate, say)
        s_, rule_ = scr.q2_scale(z_limit, (1.0, 1.0))
        if s_ is None:
            return scr, None, rule_, math.inf, math.nan
        # q2_scale kept only an s where (54) holds with a finite d_z
        res_ = specified_design(scr.spec(Candidate(-1, z_limit, 1.0, 1.0, s_)), const1,
                                p.constants_samples, p.seed).analyse(1.0)
        return scr, s_, rule_, float(res_.d_z), float(res_.eps_bar)

    say("design: Q2 minimising d_z (Q1 = I)")
    if given:
        screen, s_found, q2_rule, d_unit, eps_unit = q2_for(gains)
    else:
        # no gains in the spec: the bandwidth too, by the closed forms alone (cheap): the
        # slowest subsystem-1 bandwidth whose d_z at unit layers is within twice the best
        tried = [(w, *q2_for(bandwidth_gains(w, n))) for w in BANDWIDTHS]
        viable = [t for t in tried if t[2] is not None]
        best_d = min((t[4] for t in viable), default=math.inf)
        w, screen, s_found, q2_rule, d_unit, eps_unit = next(
            (t for t in viable if t[4] <= 2.0 * best_d), tried[0])
        if viable:
            gains = bandwidth_gains(w, n)
            gains_source = (f"searched: {gains_text(w)}, the slowest of "
                            f"{', '.join(f'{b:g}' for b in BANDWIDTHS)} rad/s whose d_z at "
                            "unit layers is within twice the best")
            part.update(gains=gains, gains_source=gains_source)
    part["q2_rule"] = q2_rule
    if s_found is None:
        return impossible(q2_rule, proven=False)
    s = s_found
    lam_e2 = float(const1.lambda_E2.value)

    candidates: list[Candidate] = []
    for frac in RADIUS_FRACTIONS:
        z = float(f"{z_limit * frac:.12g}")
        for e1, e2 in layer_grid(z, d_unit, eps_unit, n, lam_e2):
            e1, e2 = float(f"{e1:.12g}"), float(f"{e2:.12g}")
            c = Candidate(len(candidates), z, e1, e2, s)
            say(f"design: candidate {c.index + 1}: ||z|| <= {z:.4g}, eps1 = {e1:.3g}, "
                f"eps2 = {e2:.3g}")
            try:
                c = screen.analyse(c)
            except SpecError:   # a layer beyond the spec format's magnitude limits
                c = replace(c, fails="spec-limits", reason=(
                    f"the layers this radius needs (eps1 = {e1:.3g}, eps2 = {e2:.3g}) are "
                    "beyond the magnitudes the spec format accepts (docs/limits.md)"))
            candidates.append(c)
    # the least stiff loop first (layer gain rho2^2/eps2): once three in a row cannot be
    # resolved (or fail), stiffer ones are not simulated
    feasible = sorted((c for c in candidates if c.analytic),
                      key=lambda c: (float(c.layer_gain or math.inf), c.index))
    simulated: list[Candidate] = []
    misses = 0
    for c in feasible:
        if len(simulated) >= options.max_simulations or misses >= 3:
            break
        say(f"design: quick worst-case search of candidate {c.index + 1} (d_z = {c.d_z:.4g})")
        done = screen.simulate(c, u_max)
        candidates[c.index] = done
        simulated.append(done)
        misses = 0 if done.uub else misses + 1
    ok = [c for c in simulated if c.uub and c.peak_torque is not None
          and all(v is not None for v in c.peak_torque)]
    front = pareto([(float(c.d_z or math.inf), max(float(v or 0.0) for v in c.peak_torque or ()))
                    for c in ok])
    for c, on in zip(ok, front, strict=True):
        candidates[c.index] = replace(candidates[c.index], pareto=on)
    within = [c for c in ok if c.torque_ratio is None or c.torque_ratio <= 1.0]

    def peak(c: Candidate) -> float:
        return max(float(v or 0.0) for v in c.peak_torque or ())

    if options.target_radius is not None:
        pool = [c for c in within if c.d_z is not None and c.d_z <= options.target_radius]
        order = sorted(pool, key=lambda c: (peak(c), c.d_z, c.index))
        rule = (f"the smallest simulated peak torque among the designs with d_z <= "
                f"{options.target_radius:g} (--target-radius)"
                + (" within u_max" if u_max is not None else ""))
    else:
        order = sorted(within, key=lambda c: (c.d_z, peak(c), c.index))
        rule = ("the smallest d_z" + (" within u_max" if u_max is not None else "")
                + " among the designs whose quick search held")
    part["candidates"] = [c.as_dict() for c in candidates]
    part["wall_s"] = time.perf_counter() - started
    if not order:
        return impossible(_binding(candidates, simulated, ok, within, options, u_max,
                                   z_limit, d_unit, eps_unit), proven=False)
    part["choice"] = rule
    choices = [(c.index, controller_data(screen.base, n, structure, gains, c),
                _header(part, candidates, c, sha, urdf)) for c in order[:3]]
    return DesignOutcome(part, choices)


def _binding(candidates: list[Candidate], simulated: list[Candidate], ok: list[Candidate],
             within: list[Candidate], options: DesignOptions, u_max: np.ndarray | None,
             z_limit: float, d_unit: float, eps_unit: float) -> str:
    """Which requirement stopped every candidate, with its deciding number."""
    if not any(c.analytic for c in candidates):
        counts: dict[str, int] = {}
        for c in candidates:
            counts[c.fails or "?"] = counts.get(c.fails or "?", 0) + 1
        top = max(counts, key=lambda k: (counts[k], k))
        finite = [(float(c.uniform_bound) / c.z_radius, c) for c in candidates
                  if c.uniform_bound is not None and c.fails == top]
        best = min(finite, key=lambda x: x[0])[1] if finite else None
        text = (f"no candidate passed the analytic checks ({len(candidates)} explored; "
                f"{', '.join(f'{k}: {v}' for k, v in sorted(counts.items()))}); most often "
                f"'{top}'")
        if best is not None and best.uniform_bound is not None and top == "operating-region":
            text += (f": the smallest ratio of the uniform bound to the operating radius "
                     f"found was {best.uniform_bound / best.z_radius:.4g} (bound "
                     f"{best.uniform_bound:.4g} on ||z|| <= {best.z_radius:.4g}, sampled r0 = "
                     f"{best.r0:.4g}): for every candidate tried the initial set is too large "
                     "for the ball the rho's hold on; shrink the initial set or allow an "
                     f"operating radius above {z_limit:g}")
        else:
            example = next(c for c in candidates if c.fails == top)
            text += f", e.g. candidate {example.index + 1}: {example.reason}"
        if top == "spec-limits":
            text += (f"; at eps_bar = {eps_unit:.3g} the ball is d_z = {d_unit:.4g}: condition "
                     "(54) forces Q2 >= rho_k^2 (with Q1 = I), and the spread of P1, P2 "
                     "(sqrt(gamma2/gamma1) in d_z) leaves no realisable layer that puts the "
                     f"ball inside ||z|| <= {z_limit:g}")
        return text
    if not ok and simulated:
        gains = [c.layer_gain for c in candidates if c.analytic and c.layer_gain is not None]
        stiff = (f"; the least stiff of the {len(gains)} analytically feasible candidates has "
                 f"a layer gain rho2^2/eps2 = {min(gains):.3g} (rho2 fitted on the operating "
                 "ball), far beyond what an integrator or a digital controller resolves"
                 if gains else "")
        return ("every simulated candidate failed its quick worst-case search: "
                + simulated[0].reason + stiff)
    if not ok:
        return "no candidate was simulated (the simulation budget is 0)"
    if not within:
        best = min(ok, key=lambda c: c.torque_ratio or math.inf)
        return (f"no design within u_max: the smallest peak torque / u_max found was "
                f"{best.torque_ratio:.4g} (candidate {best.index + 1}, d_z = {best.d_z:.4g}); "
                "outside its boundary layer u carries the whole rho2, so the torque falls only "
                "with the uncertainty (smaller ranges) or the initial set; or raise u_max")
    return (f"no design reaches d_z <= {options.target_radius:g} (--target-radius): the "
            f"smallest d_z found was {min(c.d_z or math.inf for c in within):.4g}")


def _header(part: dict[str, Any], candidates: list[Candidate], c: Candidate, sha: str,
            urdf: Any) -> list[str]:
    """design.yaml's comment lines: where each number came from."""
    lines = [f"Written by 'fjm-verify design' from {part['source']} (SHA-256 {sha[:16]}...).",
             f"Structure: {part['structure']}. Gains: {part['gains_source']}."]
    if urdf is not None:
        lines.append(f"Robot: the links {urdf.path} (SHA-256 {urdf.sha256[:16]}...) translates "
                     f"to, joints {', '.join(urdf.chain)} (docs/urdf.md).")
    if part["nominal"]:
        lines.append("Nominal model (robot.*.nominal), searched: "
                     + ", ".join(f"{k} = {v:.6g}" for k, v in part["nominal"].items())
                     + f"; {part['nominal_rule']}; rho_E1 {part['rho_E1_before']:.4g} -> "
                       f"{part['rho_E1_after']:.4g}.")
    else:
        lines.append(f"Nominal model: {part['nominal_rule']}.")
    lines += [f"{part['q2_rule']}.",
              f"Operating radius {c.z_radius:.6g} (of at most {part['operating_limit']:g}) and "
              f"layers eps1 = {c.eps1:.6g}, eps2 = {c.eps2:.6g}: candidate {c.index + 1} of "
              f"{len(candidates)}, chosen as {part['choice']}; screening: d_z = {c.d_z:.4g}, "
              f"uniform bound {c.uniform_bound:.4g} (on sampled initial states), sampled "
              f"r0 = {c.r0:.4g}, quick-search peak torque "
              f"{', '.join(f'{v:.4g}' for v in c.peak_torque or ())} N m (a sampled lower "
              "estimate).",
              "rho1, rho2: auto (fitted by fjm-verify on the operating ball and checked on "
              "samples: probabilistic evidence, see the certificate).",
              f"Seed: verification.seed = {part['seed']} (every random draw of the search "
              "and of the certificate).",
              "The certificate of this spec (certificate.json/html/pdf beside it) holds the "
              "whole search: section 'design_search'."]
    return lines
