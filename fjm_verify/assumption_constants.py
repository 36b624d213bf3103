"""The assumption constants alpha, rho_E1, lambda_E2 and rho_k, with their witnesses.

Each constant is the extreme of a matrix function over the configuration set and the
parameter box Sigma. Where the extreme has a closed form over the box (the diagonal E1 of the
known-D variant, lambda_E2, max ||K||) it is computed exactly and labelled ``rigorous``.
Elsewhere it is estimated: vectorised sampling of (q, sigma) (uniform points and random box
vertices, where such extremes usually sit), then local optimisation within the box (batched
gradient ascent, :func:`fjm_verify.optimise.maximise_batch`) started from the worst samples.
A sampled or optimised maximum is a LOWER estimate of the true maximum (a minimum an upper
estimate); every such result says so (``estimate=True``).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, cast

import numpy as np
from numpy.typing import NDArray

from . import brackets as br
from . import limits
from .errors import BoundsError
from .optimise import maximise_batch
from .spec import RobotSpec

if TYPE_CHECKING:
    from .model import RobotModel

#: Objective of a search: (q of shape (B, n), params mapping of (B,) arrays) -> (B,) values
#: to MAXIMISE.
Objective = Callable[[NDArray[np.float64], Mapping[str, NDArray[np.float64]]], NDArray[np.float64]]


@dataclass(frozen=True)
class ConfigurationSet:
    """The set of link positions q over which the constants are taken."""

    lower: tuple[float, ...]
    """Lower end of each joint's interval [rad or m]."""
    upper: tuple[float, ...]
    """Upper end of each joint's interval."""
    source: tuple[str, ...]
    """Per joint: 'full turn' (revolute without a range) or 'declared range'."""

    def declared(self) -> list[int]:
        """The joints whose interval is a declared range (0-based)."""
        return [i for i, src in enumerate(self.source) if src == "declared range"]

    def describe(self) -> list[str]:
        return [
            f"q{i + 1} in [{lo:.6g}, {hi:.6g}] ({src})"
            for i, (lo, hi, src) in enumerate(zip(self.lower, self.upper, self.source, strict=True))
        ]


@dataclass(frozen=True)
class ConstantEstimate:
    """One assumption constant with the provenance of its value."""

    name: str
    """Identifier, e.g. 'rho_E1'."""
    value: float
    """The value used by the checks."""
    method: str
    """'rigorous' (closed form over the box), 'sampled', or 'optimised' (sampling + local
    optimisation improved on the best sample)."""
    estimate: bool
    """True when the value is a sampled/optimised extreme: a lower estimate of a maximum, an
    upper estimate of a minimum."""
    witness: Mapping[str, Any]
    """The (q, sigma) that produced the value: {'q': [...], 'sigma': {name: value}}."""
    samples: int
    """Number of sampled points (0 for rigorous values)."""
    seed: int
    """Seed of the sampler."""
    optimizer_starts: int = 0
    """Number of local optimisations run."""
    best_sample: float | None = None
    """The best value among the samples alone, before optimisation."""
    note: str = ""
    """What the value means, where it is not obvious."""
    bound: br.Bracket | None = None
    """The proven bracket (fjm_verify.brackets), None where no proof was attempted."""
    max_condition: float = 1.0
    """Largest condition number of D met where the value was computed (samples, boxes)."""

    @property
    def proven(self) -> bool:
        """Whether the side of the constant that the checks need is proven (finite)."""
        return self.bound is not None and self.bound.finite and \
            self.max_condition <= limits.MAX_CONDITION_D

    @property
    def sound_max(self) -> float:
        """The proven upper end when proven, else the (sampled) value."""
        return self.bound.upper if self.proven and self.bound is not None else self.value

    @property
    def sound_min(self) -> float:
        """The proven lower end when proven, else the (sampled) value."""
        return self.bound.lower if self.proven and self.bound is not None else self.value


@dataclass(frozen=True)
class Constants:
    """The constants of Assumptions 2-4 and the ingredients of rho_k (47)."""

    alpha: ConstantEstimate
    """alpha = min lambda_min(D(q, sigma)), Assumption 4 (38)."""
    rho_E1: ConstantEstimate
    """max ||E1|| with E1 = Kbar^-1 Dbar D^-1 K - I, Assumption 2 (18), D uncertain."""
    rho_E1_known_D: ConstantEstimate
    """max ||Kbar^-1 K - I||, the Remark after (18) (D known)."""
    lambda_E2: ConstantEstimate
    """min lambda_min(E2) with E2 = Jbar J^-1 - I, Assumption 3 (33) (see seed-errata)."""
    k_max: ConstantEstimate
    """max ||K(sigma)||, used by rho_k of (47)."""
    beta: ConstantEstimate
    """max ||D^-1 K|| over q and sigma, used by the tighter rho_k."""
    d_known: bool
    """Whether D is known exactly (no inertial or geometric parameter is uncertain and the
    nominal equals the true value), so that the Remark after (18) applies."""
    configuration: ConfigurationSet
    """The set of q the constants cover."""
    seed: int
    """Seed of every draw."""

    @property
    def rho_E1_applicable(self) -> ConstantEstimate:
        """The rho_E1 that Assumption 2 uses for this robot."""
        return self.rho_E1_known_D if self.d_known else self.rho_E1

    def rho_E1_limit(self, n: int) -> float:
        """Limit of Assumption 2: 1/sqrt(n), or 1 when D is known (E1 diagonal)."""
        return 1.0 if self.d_known else 1.0 / math.sqrt(n)

    @property
    def degenerate(self) -> bool:
        """D is singular or near-singular somewhere on the configuration set x parameter box
        (alpha <= 0 or condition number > limits.MAX_CONDITION_D): no stage that solves with
        D can be trusted there."""
        return not self.alpha.value > 0 or self.alpha.max_condition > limits.MAX_CONDITION_D

    def c1(self, n: int) -> float:
        """c1 of (17): 1 - ||E1||-bound, with the proven upper end of rho_E1 where proven
        (D known: rho_E1 itself; D uncertain: sqrt(n) rho_E1, the bound on the norm of the
        n coupled rows)."""
        return 1.0 - (self.rho_E1_known_D.sound_max if self.d_known
                      else math.sqrt(n) * self.rho_E1_applicable.sound_max)

    @property
    def c2(self) -> float:
        """c2 of (32): 1 + lambda_E2 at its proven lower end (the closed form over the box,
        widened by its rounding), so that c2 is never overestimated."""
        return 1.0 + self.lambda_E2.sound_min


@dataclass(frozen=True)
class RhoK:
    """rho_k >= ||P1 B1|| for a given P1, in the paper's form (47) and the tighter form."""

    value: float
    """The value used: the smaller of the two valid bounds."""
    paper_47: float
    """||P1|| ||K||max / alpha."""
    tight: float
    """||P1 [0; I]|| max ||D^-1 K||."""
    form: str
    """Which of the two is used ('paper-47' or 'tight')."""
    estimate: bool
    """True: rests on sampled alpha / beta (lower estimates of the true extremes)."""
    method: str = "derived from alpha, k_max, beta"
    """How it was computed."""


# --------------------------------------------------------------------------------------------
# Sets and sampling
# --------------------------------------------------------------------------------------------


def configuration_set(spec: RobotSpec) -> ConfigurationSet:
    """Joint intervals: the declared range, or a full turn for a revolute joint without one."""
    lo, hi, src = [], [], []
    for link in spec.doc.robot.links:
        j = link.joint
        if j.range is not None:
            lo.append(float(j.range[0]))
            hi.append(float(j.range[1]))
            src.append("declared range")
        else:  # validated: only revolute joints may omit the range
            lo.append(-math.pi)
            hi.append(math.pi)
            src.append("full turn")
    return ConfigurationSet(tuple(lo), tuple(hi), tuple(src))


@dataclass(frozen=True)
class _Box:
    names: tuple[str, ...]
    lower: NDArray[np.float64]
    upper: NDArray[np.float64]


def _sigma_box(spec: RobotSpec, names: list[str] | None = None) -> _Box:
    infos = [p for p in spec.uncertain if names is None or p.name in names]
    return _Box(
        tuple(p.name for p in infos),
        np.array([p.param.min for p in infos], dtype=float),
        np.array([p.param.max for p in infos], dtype=float),
    )


def _sample(
    rng: np.random.Generator, cfg: ConfigurationSet, box: _Box, count: int
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Uniform q; sigma half uniform in the box, half at random box vertices."""
    lo, hi = np.array(cfg.lower), np.array(cfg.upper)
    q = lo + (hi - lo) * rng.random((count, lo.size))
    width = box.upper - box.lower
    s_uniform = box.lower + width * rng.random((count, width.size))
    s_vertex = box.lower + width * (rng.random((count, width.size)) < 0.5)
    pick_vertex = (np.arange(count) % 2 == 1)[:, None]
    sigma = np.where(pick_vertex, s_vertex, s_uniform)
    return q, sigma


def _params(box: _Box, sigma: NDArray[np.float64]) -> dict[str, NDArray[np.float64]]:
    return {name: sigma[:, k] for k, name in enumerate(box.names)}


def _witness(cfg: ConfigurationSet, box: _Box, q: NDArray[np.float64],
             sigma: NDArray[np.float64]) -> dict[str, Any]:
    return {
        "q": [float(v) for v in q],
        "sigma": {name: float(sigma[k]) for k, name in enumerate(box.names)},
    }


def search_extreme(
    objective: Objective,
    spec: RobotSpec,
    *,
    name: str,
    maximise: bool,
    samples: int,
    starts: int,
    seed: int,
    box_names: list[str] | None = None,
    chunk: int = 20000,
    note: str = "",
) -> ConstantEstimate:
    """Sample (q, sigma) over the configuration set and Sigma, then polish by local search.

    Parameters
    ----------
    objective
        Vectorised function of (q (B, n), params {name: (B,)}) returning (B,) values.
    maximise
        Search for the maximum (True) or the minimum (False).
    samples, starts, seed
        Sample count, number of local ascents (maximise_batch) from the best samples, seed of
        the generator.
    box_names
        Restrict sigma to these parameters (others stay nominal); default all uncertain ones.

    Returns
    -------
    ConstantEstimate
        The extreme found (a lower estimate of a maximum, an upper estimate of a minimum) with
        its witness (q, sigma); value ±inf and method 'undefined' when the objective is NaN
        (D singular) at every sample.
    """
    sign = 1.0 if maximise else -1.0
    cfg = configuration_set(spec)
    box = _sigma_box(spec, box_names)
    rng = np.random.default_rng([seed, _stable_hash(name)])
    best_vals: list[NDArray[np.float64]] = []
    best_q: list[NDArray[np.float64]] = []
    best_s: list[NDArray[np.float64]] = []
    keep = max(starts, 1)
    done = 0
    undefined = 0
    while done < samples:
        m = min(chunk, samples - done)
        q, sigma = _sample(rng, cfg, box, m)
        with np.errstate(all="ignore"):
            vals = sign * np.asarray(objective(q, _params(box, sigma)), dtype=float)
        bad = np.isnan(vals)   # D singular or beyond MAX_CONDITION_D there: no value
        undefined += int(np.count_nonzero(bad))
        vals = np.where(bad, -np.inf, vals)
        if np.any(np.isinf(vals) & (vals > 0)):
            i = int(np.flatnonzero(np.isinf(vals) & (vals > 0))[0])
            raise BoundsError(
                f"{name}: the objective is not finite at q = {q[i].tolist()}, "
                f"sigma = {dict(zip(box.names, sigma[i].tolist(), strict=True))}"
            )
        top = np.argsort(-vals, kind="stable")[:keep]
        best_vals.append(vals[top])
        best_q.append(q[top])
        best_s.append(sigma[top])
        done += m
    vals = np.concatenate(best_vals)
    if not np.any(np.isfinite(vals)):   # D singular or near-singular at every sample
        q0, s0 = _sample(np.random.default_rng([seed, _stable_hash(name)]), cfg, box, 1)
        return ConstantEstimate(
            name=name, value=math.inf if maximise else -math.inf, method="undefined",
            estimate=True, witness=_witness(cfg, box, q0[0], s0[0]), samples=samples,
            seed=seed, note="D is singular or near-singular at every sample: no value",
            max_condition=math.inf)
    qs = np.concatenate(best_q)
    ss = np.concatenate(best_s)
    order = np.argsort(-vals, kind="stable")[:keep]
    vals, qs, ss = vals[order], qs[order], ss[order]
    best_sample = float(vals[0])
    best = (best_sample, qs[0], ss[0])
    n = qs.shape[1]
    lo = np.concatenate([np.array(cfg.lower), box.lower])
    hi = np.concatenate([np.array(cfg.upper), box.upper])

    def batch(x: NDArray[np.float64]) -> NDArray[np.float64]:
        pp = {nm: x[:, n + k] for k, nm in enumerate(box.names)}
        with np.errstate(all="ignore"):
            v = sign * np.asarray(objective(x[:, :n], pp), dtype=float)
        return np.where(np.isnan(v), -1e300, v)

    m = min(starts, len(vals))
    if m > 0:
        pv, px = maximise_batch(batch, np.concatenate([qs[:m], ss[:m]], axis=1), lo, hi)
        k = int(np.argmax(pv))
        if np.isfinite(pv[k]) and pv[k] > best[0]:
            best = (float(pv[k]), px[k, :n], px[k, n:])
    improved = best[0] > best_sample + 1e-12 * max(1.0, abs(best_sample))
    return ConstantEstimate(
        name=name,
        value=sign * best[0],
        method="optimised" if improved else "sampled",
        estimate=True,
        witness=_witness(cfg, box, best[1], best[2]),
        samples=samples,
        seed=seed,
        optimizer_starts=min(starts, len(vals)),
        best_sample=sign * best_sample,
        note=note,
        max_condition=math.inf if undefined else 1.0,
    )


def _stable_hash(text: str) -> int:
    """A seed component derived from a name, stable across runs (unlike hash())."""
    return int.from_bytes(text.encode()[:8].ljust(8, b"\0"), "little")


# --------------------------------------------------------------------------------------------
# The constants
# --------------------------------------------------------------------------------------------


def _stiffness_names(spec: RobotSpec) -> list[str]:
    return [f"links[{i}].joint.stiffness" for i in range(spec.n)]


def _rotor_names(spec: RobotSpec) -> list[str]:
    return [f"links[{i}].joint.rotor_inertia" for i in range(spec.n)]


def _d_k_names(spec: RobotSpec) -> list[str]:
    """Uncertain parameters that enter D or K (rotor inertias and gravity enter neither)."""
    return [p.name for p in spec.uncertain if p.role not in ("rotor_inertia", "gravity")]


def inertia_is_known(spec: RobotSpec) -> bool:
    """True when no parameter that enters D is uncertain (the Remark after (18) applies)."""
    return all(p.role in ("stiffness", "rotor_inertia", "gravity") for p in spec.uncertain)


def _diag_ratio_extreme(
    spec: RobotSpec, names: list[str], fn: Callable[[float, float], float], maximise: bool,
    name: str, seed: int, note: str,
) -> ConstantEstimate:
    """Extreme over the box of fn(true, nominal) per joint, attained at an interval end
    because fn is monotone in the true value: exact."""
    best: tuple[float, str, float] | None = None
    for pname in names:
        p = spec.parameter(pname)
        for v in (p.min, p.max):
            val = fn(v, p.nominal)
            if best is None or (val > best[0] if maximise else val < best[0]):
                best = (val, pname, v)
    assert best is not None
    v = float(best[0])
    widen = 4 * 2.0**-53 * abs(v)   # one or two roundings of the closed form
    return ConstantEstimate(
        name=name, value=v, method="rigorous", estimate=False,
        witness={"q": None, "sigma": {best[1]: best[2]},
                 "nominal": {best[1]: spec.parameter(best[1]).nominal}},
        samples=0, seed=seed, note=note,
        bound=br.Bracket(lower=v - widen, upper=v + widen, method="closed form over the box "
                         "(each entry is monotone in its parameter), widened by its rounding",
                         boxes=0, gap=br.relative_gap(v + widen, v), target_gap=0.0,
                         max_condition=1.0),
    )


def compute_constants(
    spec: RobotSpec,
    model: RobotModel,
    *,
    samples: int | None = None,
    starts: int | None = None,
    seed: int | None = None,
    boxes: int | None = None,
    progress: Callable[[str], None] | None = None,
) -> Constants:
    """Compute alpha, rho_E1 (both variants), lambda_E2 and the ingredients of rho_k.

    Parameters
    ----------
    spec, model
        The validated spec and its dynamics (:func:`fjm_verify.build_model`).
    samples, starts, seed
        Override the spec's verification block.
    boxes
        Box budget per constant of the proof (fjm_verify.brackets); default the spec's
        ``verification.brackets``; 0 skips it.
    progress
        Called with a short line before each long step.

    Returns
    -------
    Constants
        alpha, rho_E1, rho_E1_known_D, lambda_E2, k_max and beta, each with its witness and,
        where the proof ran, its proven bracket.
    """
    ver = spec.doc.verification
    samples = ver.samples.constants if samples is None else samples
    starts = ver.samples.optimizer_starts if starts is None else starts
    seed = ver.seed if seed is None else seed
    boxes = ver.brackets.budget(spec.n) if boxes is None else boxes
    gap = ver.brackets.gap
    say = progress or (lambda msg: None)
    worst_cond = [1.0]

    def lam_min_d(q: NDArray[np.float64], params: Mapping[str, NDArray[np.float64]]
                  ) -> NDArray[np.float64]:
        ev = np.linalg.eigvalsh(model.inertia(q, params))
        with np.errstate(all="ignore"):
            cond = np.where(ev[..., 0] > 0, ev[..., -1] / ev[..., 0], np.inf)
        worst_cond[0] = max(worst_cond[0], float(np.max(cond)))
        return cast(NDArray[np.float64], ev[..., 0])

    def d_inv_k(q: NDArray[np.float64], params: Mapping[str, NDArray[np.float64]]
                ) -> NDArray[np.float64]:
        d = model.inertia(q, params)
        k = model.stiffness(params)
        return br.trusted_solve(d, np.broadcast_to(k, d.shape))

    e1_norm = _e1_norm_fn(spec, model)

    def dinvk_norm(q: NDArray[np.float64], params: Mapping[str, NDArray[np.float64]]
                   ) -> NDArray[np.float64]:
        return br.norm2(d_inv_k(q, params))

    link_names = _d_k_names(spec)
    say(f"alpha: min eig D over {samples} samples + {starts} local searches")
    alpha = search_extreme(lam_min_d, spec, name="alpha", maximise=False, samples=samples,
                           starts=starts, seed=seed, box_names=link_names,
                           note="sampled minimum: an upper estimate of the true minimum")
    say(f"rho_E1: max ||E1|| over {samples} samples + {starts} local searches")
    rho_e1 = search_extreme(e1_norm, spec, name="rho_E1", maximise=True, samples=samples,
                            starts=starts, seed=seed, box_names=link_names,
                            note="sampled maximum: a lower estimate of the true maximum")
    say(f"beta: max ||D^-1 K|| over {samples} samples + {starts} local searches")
    beta = search_extreme(dinvk_norm, spec, name="beta", maximise=True, samples=samples,
                          starts=starts, seed=seed, box_names=link_names,
                          note="sampled maximum: a lower estimate of the true maximum")
    rho_known = _diag_ratio_extreme(
        spec, _stiffness_names(spec), lambda k, kb: abs(k / kb - 1.0), True, "rho_E1_known_D",
        seed, "exact: E1 = Kbar^-1 K - I is diagonal and each entry is monotone in K_i",
    )
    lam_e2 = _diag_ratio_extreme(
        spec, _rotor_names(spec), lambda j, jb: jb / j - 1.0, False, "lambda_E2", seed,
        "exact: E2 = Jbar J^-1 - I is diagonal and each entry is monotone in J_i",
    )
    k_max = _diag_ratio_extreme(
        spec, _stiffness_names(spec), lambda k, kb: k, True, "k_max", seed,
        "exact: ||K|| = max_i K_i for diagonal K > 0",
    )
    d_known = inertia_is_known(spec)
    degenerate = not alpha.value > 0 or not math.isfinite(worst_cond[0])
    if boxes > 0 and not degenerate:
        say(f"alpha: proving the lower bound (branch and bound, at most {boxes} boxes)")
        b_alpha = br.prove_alpha(spec, model, link_names, alpha.value, None, gap=gap,
                                 max_boxes=boxes)
        b_beta = b_e1 = None
        why = br.stiffness_proof_refused(spec)
        if why:
            say(f"beta, rho_E1: {why}")
            beta = dataclasses.replace(beta, note=f"{beta.note}; {why}")
            rho_e1 = dataclasses.replace(rho_e1, note=f"{rho_e1.note}; {why}")
        else:
            say(f"beta: proving the upper bound (at most {boxes} boxes)")
            b_beta = br.prove_max("beta", spec, model, link_names, beta.value, gap=gap,
                                  max_boxes=boxes)
            if not d_known:
                say(f"rho_E1: proving the upper bound (at most {boxes} boxes)")
                b_e1 = br.prove_max("rho_E1", spec, model, link_names, rho_e1.value,
                                    gap=gap, max_boxes=boxes)
        cond = max([worst_cond[0], alpha.max_condition, beta.max_condition,
                    rho_e1.max_condition]
                   + [b.max_condition for b in (b_alpha, b_beta, b_e1) if b is not None])
        alpha = _with_bracket(alpha, b_alpha, cond, b_alpha.upper)
        beta = _with_bracket(beta, b_beta, cond, b_beta.lower if b_beta else beta.value)
        rho_e1 = _with_bracket(rho_e1, b_e1, cond, b_e1.lower if b_e1 else rho_e1.value)
    else:
        worst = max(worst_cond[0], alpha.max_condition, beta.max_condition,
                    rho_e1.max_condition)
        alpha = dataclasses.replace(alpha, max_condition=worst)
        beta = dataclasses.replace(beta, max_condition=worst)
        rho_e1 = dataclasses.replace(rho_e1, max_condition=worst)
    return Constants(
        alpha=alpha, rho_E1=rho_e1, rho_E1_known_D=rho_known, lambda_E2=lam_e2, k_max=k_max,
        beta=beta, d_known=d_known, configuration=configuration_set(spec),
        seed=seed,
    )


def _with_bracket(c: ConstantEstimate, bracket: br.Bracket | None, cond: float,
                  attained: float) -> ConstantEstimate:
    """``c`` with its proven bracket; where the branch and bound found a more extreme
    attained value than the samples, that value and its point become the estimate."""
    cond = max(cond, c.max_condition)
    if bracket is None:
        return dataclasses.replace(c, max_condition=cond)
    if bracket.witness is not None:
        return dataclasses.replace(c, bound=bracket, max_condition=cond, value=attained,
                                   witness=bracket.witness, method="branch and bound")
    return dataclasses.replace(c, bound=bracket, max_condition=cond)


def rho_k(constants: Constants, P1: NDArray[np.float64]) -> RhoK:
    """rho_k >= ||P1 B1|| with B1 = [0; D^-1 K] (46)-(47).

    Both valid bounds are computed: the paper's ||P1|| ||K|| / alpha (47) and the tighter
    ||P1 [0; I]|| max ||D^-1 K||; the smaller is used. Each takes the proven end of its
    constants where they are proven (the lower bound of alpha, the upper bound of
    max ||D^-1 K||), else their sampled estimates (then ``estimate`` is True).

    Parameters
    ----------
    constants
        The assumption constants (alpha, k_max, beta; proven ends where proven).
    P1
        Lyapunov matrix of (25), shape (2n, 2n).

    Returns
    -------
    RhoK
        Both bounds, the smaller as ``value``, rounded up for the norm's floating-point error.
    """
    n2 = P1.shape[0]
    n = n2 // 2
    lower_cols = P1[:, n:]
    up = 1.0 + 64 * n2 * 2.0**-53   # LAPACK's 2-norm and one product, rounded up
    alpha = constants.alpha.sound_min
    paper = float(np.linalg.norm(P1, 2) * constants.k_max.sound_max / alpha) * up
    tight = float(np.linalg.norm(lower_cols, 2) * constants.beta.sound_max) * up
    if alpha <= 0:
        paper = math.inf
    form = "tight" if tight <= paper else "paper-47"
    proven = constants.beta.proven if form == "tight" else constants.alpha.proven
    return RhoK(value=min(tight, paper), paper_47=paper, tight=tight, form=form,
                estimate=not proven)


@dataclass(frozen=True)
class NominalRepair:
    """Nominal values that would bring rho_E1 under its limit, re-checked by sampling."""

    nominal: Mapping[str, float]
    """Suggested nominal value per parameter (only those that change)."""
    rho_E1: float
    """rho_E1 recomputed with the suggested nominal values (sampled estimate)."""
    limit: float
    """The limit of Assumption 2 that applies."""
    holds: bool
    """Whether the recomputed rho_E1 is below the limit."""
    rule: str
    """How the values were chosen."""
    proven_upper: float | None = None
    """The proven upper bound of rho_E1 with the suggested values (D uncertain, when the
    proof ran); ``holds`` then rests on it."""


def _e1_norm_fn(spec: RobotSpec, model: RobotModel, nominal: Mapping[str, float] | None = None
                ) -> Objective:
    """||E1(q, sigma)||, E1 = Kbar^-1 Dbar(q) D(q, sigma)^-1 K(sigma) - I (16), (18).

    ``nominal`` overrides nominal values (to evaluate a suggested repair); Dbar is then D at
    those values.
    """
    n = spec.n
    eye = np.eye(n)
    nominal = dict(nominal or {})
    kbar = np.array([nominal.get(nm, spec.parameter(nm).nominal) for nm in _stiffness_names(spec)])

    def e1_norm(q: NDArray[np.float64], params: Mapping[str, NDArray[np.float64]]
                ) -> NDArray[np.float64]:
        d = model.inertia(q, params)
        dbar = model.inertia(q, nominal or None)
        k = model.stiffness(params)
        e1 = (dbar @ br.trusted_solve(d, np.broadcast_to(k, d.shape))) / kbar[:, None] - eye
        return br.norm2(e1)

    return e1_norm


def suggest_nominal(spec: RobotSpec, model: RobotModel, constants: Constants, *, samples: int,
                    seed: int, boxes: int = 0, gap: float = 0.01) -> NominalRepair:
    """The nominal model (Kbar and the nominal inertial parameters together) that minimises
    rho_E1, then rho_E1 re-checked with it.

    D known: E1 = Kbar^-1 K - I is diagonal, and max over [K_min, K_max] of |K/Kbar - 1| is
    smallest at the midpoint Kbar = (K_min + K_max)/2, where it is
    (K_max - K_min)/(K_max + K_min): exact. D uncertain: starting from the midpoints of the
    ranges, Nelder-Mead (scipy) minimises the largest ||E1|| over one fixed sample of (q, sigma)
    (common random numbers, so the search is deterministic); the result is re-checked on fresh
    samples and, with ``boxes`` > 0, by the proven bracket of fjm_verify.brackets.

    Parameters
    ----------
    spec, model
        The validated spec and its dynamics.
    constants
        The assumption constants (whether D is known, the limit of Assumption 2).
    samples, seed
        Sample count and seed of the re-check (the fixed search sample has at most 2000
        points).
    boxes
        Box budget of the proven re-check (D uncertain only); 0 skips it.
    gap
        Relative gap the proven bracket aims for.

    Returns
    -------
    NominalRepair
        The nominal values that change, rho_E1 with them and whether it is under the limit
        (by the proven upper end when the proof ran).
    """
    from scipy.optimize import minimize

    names = [info.name for info in spec.uncertain
             if info.role not in ("gravity", "rotor_inertia")
             and (info.role == "stiffness" or not constants.d_known)]
    limit = constants.rho_E1_limit(spec.n)
    if not names:   # nothing uncertain to fit: the nominal model stays as it is
        rho = constants.rho_E1_known_D if constants.d_known else constants.rho_E1
        return NominalRepair({}, float(rho.value), limit, bool(rho.value < limit),
                             "no uncertain stiffness or inertial parameter to fit")
    lo = np.array([spec.parameter(nm).min for nm in names], dtype=float)
    hi = np.array([spec.parameter(nm).max for nm in names], dtype=float)
    start = 0.5 * (lo + hi)
    proven: br.Bracket | None = None
    if constants.d_known:
        best = start
        value = max(abs(v / start[k] - 1.0) for k in range(len(names)) for v in (lo[k], hi[k]))
        rule = ("stiffness: the midpoint of its range, which minimises max |K/Kbar - 1| "
                "(exact: D is known)")
    else:
        cfg = configuration_set(spec)
        box = _sigma_box(spec, _d_k_names(spec))
        rng = np.random.default_rng([seed, _stable_hash("repair")])
        q, sigma = _sample(rng, cfg, box, min(samples, 2000))
        params = _params(box, sigma)
        # D^-1 K of the fixed sample does not depend on the nominal values: solved once, not
        # per evaluation (the same operations as _e1_norm_fn's, so the same numbers)
        d_true = model.inertia(q, params)
        dinv_k = br.trusted_solve(d_true, np.broadcast_to(model.stiffness(params), d_true.shape))
        eye = np.eye(spec.n)
        stiff = _stiffness_names(spec)

        def worst(x: NDArray[np.float64]) -> float:
            x = np.clip(x, lo, hi)
            nominal = dict(zip(names, x.tolist(), strict=True))
            kbar = np.array([nominal.get(nm, spec.parameter(nm).nominal) for nm in stiff])
            with np.errstate(all="ignore"):
                e1 = (model.inertia(q, nominal) @ dinv_k) / kbar[:, None] - eye
                v = br.norm2(e1)
            return float(np.max(v)) if np.all(np.isfinite(v)) else math.inf

        f0 = worst(start)
        res = minimize(worst, start, method="Nelder-Mead", bounds=list(zip(lo, hi, strict=True)),
                       options={"maxfev": 60 * len(names), "xatol": 1e-6, "fatol": 1e-9})
        best = np.clip(res.x, lo, hi) if res.fun < f0 else start
        changes = dict(zip(names, best.tolist(), strict=True))
        value = search_extreme(_e1_norm_fn(spec, model, changes), spec, name="rho_E1",
                               maximise=True, samples=samples, starts=0, seed=seed,
                               box_names=_d_k_names(spec)).value
        refused = br.stiffness_proof_refused(spec) if boxes > 0 else None
        if boxes > 0 and not refused:
            proven = br.prove_max("rho_E1", spec, model, _d_k_names(spec), value, gap=gap,
                                  max_boxes=boxes, nominal=changes)
        rule = ("Kbar and the nominal inertial parameters together, minimising the largest "
                "||E1|| over a fixed sample (Nelder-Mead from the midpoints of the ranges)")
        if refused:
            rule += f"; its rho_E1 {refused}"
    changes = {nm: float(v) for nm, v in zip(names, best.tolist(), strict=True)
               if not math.isclose(v, spec.parameter(nm).nominal, rel_tol=1e-12,
                                   abs_tol=1e-15)}
    sure = proven is not None and proven.finite and proven.upper < limit
    return NominalRepair(nominal=changes, rho_E1=float(value), limit=limit,
                         holds=(value < limit) if proven is None else sure, rule=rule,
                         proven_upper=None if proven is None else proven.upper)


__all__ = [
    "ConfigurationSet",
    "ConstantEstimate",
    "Constants",
    "NominalRepair",
    "RhoK",
    "compute_constants",
    "configuration_set",
    "inertia_is_known",
    "rho_k",
    "search_extreme",
    "suggest_nominal",
]
