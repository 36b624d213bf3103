"""Worst-case search: try hard to push ||z(t)|| out of the guaranteed ball.

Five methods, all seeded from one numpy Generator (the spec's seed): ``vertex``,
``spec-variation``, ``piecewise`` and ``smooth`` (:mod:`fjm_verify.simulate.scenarios`), and
``optimiser`` (:mod:`fjm_verify.simulate.optimiser`): differential evolution over piecewise
signals (levels at fixed knots, ramps at the rate bound) and the initial state, maximising the
violation measure, every generation one batched simulation. Its random initial members are
simulated in the same batch as the other four, and the worst vertex scenarios join its first
population (so the optimiser starts from the vertex search's best).

The violation measure of a trajectory is m = max_{t >= T_ref} ||z(t)|| / d̄_z with T_ref = T_z
(the guaranteed entry time); without a finite T_z < horizon, T_ref is the start of the last
quarter of the horizon and, without a finite d̄_z, m is the plain tail maximum of ||z||. A
diverged trajectory scores :data:`DIVERGED_SCORE`. The peak ||z|| over the whole horizon is
reported alongside, with its own worst case. The worst scenarios are simulated again at tight
tolerance (``confirmed``) so that a search-tolerance artefact cannot pass for a finding.
"""

from __future__ import annotations

import math
import time
import warnings
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from .. import limits
from ..control import RobustController
from ..spec import RobotSpec
from . import signals as sg
from .core import IntegratorInfo, Scenarios, Trajectories, combine, initial_box
from .core import plain_number as _num
from .distribute import simulate as run_batch
from .integrator import STATUS_NAMES, UNRESOLVED, IntegratorOptions
from .monitors import Guarantee, MonitorReport, MonitorResult, monitor, where_of
from .optimiser import DE_CR, evolve
from .scenarios import Layout, initial_scenarios, latin

if TYPE_CHECKING:
    from ..model import RobotModel

Array = NDArray[np.float64]
Progress = Callable[[str], None]

#: Score of a trajectory that diverged or produced NaN (the worst possible outcome).
DIVERGED_SCORE = 1e6
#: Statuses that are a failure of the closed loop (not of the integrator's resolution).
FAILURE_STATUSES = ("diverged", "non-finite")
#: Worst trajectories kept (||z||, V) for the certificate's figures.
CASES = 6
#: Scenarios of the first batch that go first (the integrator's ``pilot``): if one of them
#: cannot be resolved, the others are not started and the search stops there.
PILOT = 4
#: Statuses of a trajectory the integrator could not resolve (not a failure of the loop).
UNRESOLVED_STATUSES = tuple(STATUS_NAMES[code] for code in UNRESOLVED)


@dataclass(frozen=True)
class SearchBudget:
    """How many scenarios each method gets, and the integration settings of the search."""

    vertex_cap: int = 64
    """Most (parameter vertex, initial vertex) pairs; beyond it, random distinct pairs."""
    initial_vertex_cap: int = 16
    """Most initial-box vertices combined with each parameter vertex / the spec variation."""
    piecewise: int = 52
    """Random piecewise-constant signals (with random initial states)."""
    smooth: int = 52
    """Random smooth signals."""
    knots: int = 3
    """Level changes per piecewise signal (random and optimiser)."""
    population: int = 64
    """Differential-evolution population (one batched simulation per generation)."""
    generations: int = 1
    """Differential-evolution generations after the initial population (0: no optimiser).
    One generation of 64 rather than two of 32: one integration fewer, and on the seed a
    worse worst case found (score 1.914 against 1.905; single_link_ct equal)."""
    outputs: int = 101
    """Output points per trajectory (the measure and the monitors are evaluated there)."""
    rtol: float = 1e-3
    """Relative tolerance of the search integrations."""
    atol: float = 1e-5
    """Absolute tolerance of the search integrations."""
    confirm_rtol: float = 1e-4
    """Relative tolerance of the confirmation runs of the worst scenarios (0: none)."""
    max_steps: int = 1000
    """Attempted steps per scenario (search and confirmation runs); a scenario that needs
    more ends as ``max-steps`` (unresolved). A count, not a clock: the result does not depend
    on the machine."""
    confirm_time_limit: float | None = None
    """Wall-clock limit [s] of the confirmation run (None: none; a limit makes the result
    depend on the machine's speed)."""
    time_limit: float | None = None
    """Wall-clock budget [s] of the whole search; the optimiser stops early to respect it
    (None: none, the default, for reproducible certificates)."""

    def sized(self, spec: RobotSpec, total: int) -> SearchBudget:
        """This budget with the random-signal counts (piecewise, smooth) set so that the
        search simulates about ``total`` scenarios on ``spec`` (at least 4 of each).

        Parameters
        ----------
        spec
            The validated spec (parameter and initial boxes).
        total
            Scenarios the whole search should simulate.

        Returns
        -------
        SearchBudget
            A copy with ``piecewise`` and ``smooth`` set.
        """
        box = sg.param_box(spec)
        ini = initial_box(spec)
        pv = min(2 ** int(box.free.sum()), max(2, self.vertex_cap))
        iv = min(2 ** int(ini.free.sum()), max(1, self.initial_vertex_cap))
        fixed = min(self.vertex_cap, pv * iv)
        if any(v is not None for v in box.variation):
            fixed += min(iv, self.initial_vertex_cap)
        if self.generations > 0 and self.population >= 4:
            # the first population holds up to population // 4 vertex scenarios already
            fixed += (self.population * (self.generations + 1)
                      - min(self.vertex_cap, pv * iv, self.population // 4))
        rest = max(8, total - fixed)
        return replace(self, piecewise=(rest + 1) // 2, smooth=rest // 2)

    @property
    def planned(self) -> int:
        """Upper estimate of the scenarios simulated."""
        return (self.vertex_cap + self.initial_vertex_cap + self.piecewise + self.smooth
                + self.population * (self.generations + 1))


@dataclass(frozen=True)
class Measure:
    """The violation measure of a batch of trajectories."""

    t_ref: float
    """Start of the window of the ultimate bound (T_z, or 0.75 horizon)."""
    rule: str
    """How t_ref was chosen."""
    after: Array
    """max_{t >= t_ref} ||z(t)|| per scenario (inf for a failed one)."""
    ratio: Array
    """after / d̄_z (NaN without a finite d̄_z)."""
    peak: Array
    """max_t ||z(t)|| per scenario."""
    t_entry: Array
    """First time after which ||z|| <= d̄_z at every later output point (inf: never; NaN:
    no finite d̄_z)."""
    score: Array
    """The optimiser's objective (ratio, or after without d̄_z; DIVERGED_SCORE on failure)."""
    torque: Array
    """max_t |u_i(t)| per scenario and joint (S, n) at the output times (NaN for a scenario
    that did not complete: its torque is not a property of the closed loop)."""


def measure(traj: Trajectories, guarantee: Guarantee) -> Measure:
    """The violation measure of every trajectory (see the module docstring).

    Parameters
    ----------
    traj
        Trajectories with ||z|| available.
    guarantee
        d̄_z and T_z of the design.

    Returns
    -------
    Measure
        Per scenario the largest ||z|| after t_ref, its ratio to d̄_z, the peak, the entry
        time and the optimiser's score.
    """
    t = traj.t
    horizon = float(t[-1])
    if math.isfinite(guarantee.T_z) and guarantee.T_z < horizon:
        t_ref, rule = float(guarantee.T_z), "T_z (guaranteed entry time)"
    else:
        t_ref = float(t[0] + 0.75 * (horizon - t[0]))
        rule = ("no finite T_z below the horizon: the last quarter of the horizon "
                f"(t >= {t_ref:g} s)")
    zn = traj.znorm
    assert zn is not None
    failed = np.array([s in FAILURE_STATUSES for s in traj.status])
    win = t >= t_ref - 1e-12
    with np.errstate(invalid="ignore"):
        after = np.nanmax(np.where(win, zn, -np.inf), axis=1)
        peak = np.nanmax(np.where(np.isfinite(zn), zn, -np.inf), axis=1)
    # no finite point in the window (a run that stopped early, unresolved): unknown, not 0
    after = np.where(failed, math.inf, np.where(np.isfinite(after), after, math.nan))
    peak = np.where(failed, math.inf, np.where(np.isfinite(peak), peak, math.nan))
    dz = guarantee.d_z
    if math.isfinite(dz) and dz > 0:
        ratio = after / dz
        outside = ~(zn <= dz)
        last = np.where(outside.any(axis=1), t.size - 1 - np.argmax(outside[:, ::-1], axis=1),
                        -1)
        t_entry = np.where(last < 0, t[0], np.where(last >= t.size - 1, math.inf,
                                                    t[np.minimum(last + 1, t.size - 1)]))
        t_entry = np.where(failed, math.inf, t_entry)
        score = ratio
    else:
        ratio = np.full(after.shape, math.nan)
        t_entry = np.full(after.shape, math.nan)
        score = after
    score = np.where(failed, DIVERGED_SCORE, np.where(np.isfinite(score), score, 0.0))
    done = np.array([s == "ok" for s in traj.status], dtype=bool)
    with np.errstate(invalid="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)     # all-NaN rows: NaN, as wanted
        torque = np.nanmax(np.abs(traj.u), axis=1) if traj.u.shape[1] else \
            np.full(traj.u.shape[::2], math.nan)
    torque = np.where(done[:, None], torque, math.nan)
    return Measure(t_ref, rule, after, ratio, peak, t_entry, score, torque)


@dataclass(frozen=True)
class WorstCase:
    """The worst scenario found for one criterion."""

    criterion: str
    """'max ||z|| after T_z relative to d_z' or 'peak ||z||'."""
    scenario: int
    """Index among all scenarios of the search (in the order they were simulated)."""
    method: str
    """How it was generated."""
    sigma: Mapping[str, Any]
    """σ(t), per parameter."""
    x0: Mapping[str, list[float]]
    """Initial state."""
    status: str
    """Integrator status of the search run."""
    max_z_after_T_z: float
    """max ||z(t)|| for t >= T_ref."""
    ratio_to_d_z: float
    """max_z_after_T_z / d̄_z (NaN without a finite d̄_z)."""
    t_entry: float
    """Entry time into the ball ||z|| <= d̄_z (inf: never)."""
    peak_z: float
    """max ||z(t)|| over the horizon."""
    confirmed: Mapping[str, Any] | None
    """The same numbers from a re-run at tight tolerance (None if not re-run)."""

    def as_dict(self) -> dict[str, Any]:
        return {"criterion": self.criterion, "scenario": self.scenario, "method": self.method,
                "sigma": dict(self.sigma), "x0": dict(self.x0), "status": self.status,
                "max_z_after_T_z": _num(self.max_z_after_T_z),
                "ratio_to_d_z": _num(self.ratio_to_d_z), "t_entry": _num(self.t_entry),
                "peak_z": _num(self.peak_z),
                "confirmed": None if self.confirmed is None else dict(self.confirmed)}


@dataclass(frozen=True)
class SearchResult:
    """Outcome of the worst-case search (the certificate's ``simulation`` section, without
    the baseline comparison)."""

    scenarios: int
    """Scenarios simulated."""
    horizon: float
    """Simulated time of every scenario [s] (the spec's verification.horizon)."""
    integrated: int
    """Scenarios integrated to the end of the horizon (status 'ok')."""
    steps: Mapping[str, int]
    """Integrator steps over the search: accepted and rejected in total, and the fewest and
    most accepted steps of one scenario."""
    methods: Mapping[str, Mapping[str, Any]]
    """Per method: how many scenarios, and notes (vertex caps, generations run)."""
    integrator: IntegratorInfo
    """Integrator of the search (of the first batch; every batch uses the same settings)."""
    guarantee: Guarantee
    """The numbers checked against."""
    t_ref: float
    """Start of the window of the observed ultimate bound."""
    t_ref_rule: str
    """How t_ref was chosen."""
    worst: WorstCase
    """Worst scenario by max ||z|| after T_ref (relative to d̄_z)."""
    worst_peak: WorstCase
    """Worst scenario by peak ||z||."""
    observed_bound: float
    """Largest max ||z|| after T_ref over the scenarios that completed (the observed ultimate
    bound)."""
    conservatism: float
    """observed_bound / d̄_z (NaN without a finite d̄_z): < 1 means the bound held with room."""
    t_entry_max: float
    """Latest entry time into the ball ||z|| <= d̄_z (inf: some trajectory never entered)."""
    statuses: Mapping[str, int]
    """Scenario count per integrator status."""
    monitors: MonitorReport
    """The monitors along every trajectory of the search."""
    uub_holds: bool
    """The check 'simulation-uub': a finite d̄_z, every scenario completed, none outside the
    ball after T_z, every monitor holds."""
    uub_reason: str
    """Why the check holds or fails, in one sentence."""
    seed: int
    """Seed of every random draw of the search."""
    budget: SearchBudget
    """The budget used."""
    wall: float
    """Wall time [s] of the search."""
    scores: Array = field(repr=False)
    """Violation score of every scenario, in simulation order."""
    scenario_methods: tuple[str, ...] = field(repr=False, default=())
    """How every scenario was generated, in simulation order."""
    series_t: Array = field(repr=False, default_factory=lambda: np.zeros(0))
    """Output times of the search trajectories."""
    cases: tuple[Mapping[str, Any], ...] = field(repr=False, default=())
    """The worst few trajectories: label, scenario, method, z_norm (T,), V (T,)."""
    peak_torque: Array = field(repr=False, default_factory=lambda: np.zeros(0))
    """Per joint the largest |u_i| over the completed scenarios at the output times (NaN
    when none completed): a sampled lower estimate of the peak torque."""
    peak_torque_scenario: tuple[int | None, ...] = ()
    """Per joint the scenario where :attr:`peak_torque` was seen."""

    def as_dict(self) -> dict[str, Any]:
        return {
            "scenarios": self.scenarios,
            "horizon": self.horizon,
            "integrated": self.integrated,
            "steps": dict(self.steps),
            "methods": {k: dict(v) for k, v in self.methods.items()},
            "integrator": self.integrator,
            "guarantee": self.guarantee,
            "t_ref": self.t_ref, "t_ref_rule": self.t_ref_rule,
            "worst": self.worst.as_dict(),
            "worst_peak": self.worst_peak.as_dict(),
            "observed_ultimate_bound": _num(self.observed_bound),
            "conservatism_ratio": _num(self.conservatism),
            "t_entry_max": _num(self.t_entry_max),
            "T_z": _num(self.guarantee.T_z), "d_z": _num(self.guarantee.d_z),
            "statuses": dict(self.statuses),
            "monitors": self.monitors,
            "uub": {"holds": self.uub_holds, "reason": self.uub_reason},
            "seed": self.seed, "budget": self.budget, "wall_s": self.wall,
            "peak_torque": {
                "per_joint": [_num(float(v)) for v in self.peak_torque],
                "scenario": list(self.peak_torque_scenario),
                "rule": "max |u_i(t)| over the output times of every scenario that completed "
                        "the horizon: a sampled lower estimate of the peak torque"},
        }


class _Accumulator:
    """Scenarios, scores and monitor results of every batch, in simulation order."""

    def __init__(self) -> None:
        self.batches: list[tuple[Scenarios, Trajectories, Measure]] = []
        self.monitors: list[MonitorReport] = []
        self.offset = 0

    def add(self, sc: Scenarios, traj: Trajectories, m: Measure, mon: MonitorReport) -> None:
        self.batches.append((sc, traj, m))
        self.monitors.append(_shift(mon, self.offset))
        self.offset += sc.count

    def cat(self, name: str) -> Array:
        return np.concatenate([getattr(m, name) for _, _, m in self.batches])

    @property
    def statuses(self) -> list[str]:
        return [s for _, tr, _ in self.batches for s in tr.status]

    def locate(self, i: int) -> tuple[Scenarios, int, Trajectories]:
        for sc, tr, _ in self.batches:
            if i < sc.count:
                return sc, i, tr
            i -= sc.count
        raise IndexError(i)


def _shift(rep: MonitorReport, offset: int) -> MonitorReport:
    """Scenario indices of findings moved by ``offset`` (batch-local to search-global)."""

    def fix(f: Any) -> Any:
        return None if f is None else replace(f, scenario=f.scenario + offset)

    return MonitorReport(tuple(replace(m, first=fix(m.first), worst=fix(m.worst))
                               for m in rep.monitors), rep.sampling)


def merge_monitors(reports: list[MonitorReport]) -> MonitorReport:
    """One report over several batches (counts added, earliest first violation, worst of
    worsts)."""
    if not reports:
        raise ValueError("merge_monitors: nothing to merge")
    out = []
    for k, m0 in enumerate(reports[0].monitors):
        ms = [r.monitors[k] for r in reports]
        firsts = [m.first for m in ms if m.first is not None]
        worsts = [(m.worst_ratio, m.worst) for m in ms
                  if m.worst is not None and np.isfinite(m.worst_ratio)]
        first = min(firsts, key=lambda f: f.t) if firsts else None
        wr, worst = max(worsts, key=lambda p: p[0]) if worsts else (math.nan, None)
        points = sum(m.points for m in ms)
        inside = sum(m.inside for m in ms)
        viol = sum(m.violations for m in ms)
        scen = sum(m.scenarios for m in ms)
        meaningful = all(m.applicable for m in ms)
        holds = meaningful and viol == 0
        if not meaningful:
            note = m0.note
        elif viol:
            assert first is not None
            note = (f"violated at {viol} of {inside} points in {scen} scenario(s); first at "
                    f"t = {first.t:.4g} s in scenario {first.scenario} ({first.method})")
        else:
            note = f"holds at all {inside} points {where_of(m0.name)}"
        out.append(MonitorResult(m0.name, m0.inequality, points, inside, viol, scen, wr, holds,
                                 first, worst, note, meaningful))
    return MonitorReport(tuple(out), reports[0].sampling.split(" of each of")[0]
                         + " of every trajectory; not between them")


def search(spec: RobotSpec, ctrl: RobustController, guarantee: Guarantee, *,
           model: RobotModel | None = None, budget: SearchBudget | None = None,
           seed: int | None = None,
           progress: Progress | None = None) -> SearchResult:
    """Search σ(t) in Σ (rate bounds respected) and initial states for the worst violation.

    Parameters
    ----------
    spec
        The spec (parameter box, rates, variations, initial set, horizon, seed).
    ctrl
        The robust controller of the design under test (P1, P2, ρ1, ρ2 are its own).
    guarantee
        d̄_z, T_z, γ3, ε̄, c1, c2, operating radius: what the certificate claims.
    model
        The dynamics (default: the controller's).
    budget
        Scenario counts and integration settings; default :class:`SearchBudget`.
    seed
        Seed of every draw; None: the spec's ``verification.seed``.
    progress
        Progress messages (stderr in the CLI).

    Returns
    -------
    SearchResult
        The worst cases, the observed ultimate bound against d̄_z, the monitors, and the
        check 'simulation-uub'. The same spec, design and seed give the same result.
    """
    say = progress or (lambda msg: None)
    bud = budget or SearchBudget()
    sd = int(spec.doc.verification.seed if seed is None else seed)
    rng = np.random.default_rng([sd, 4])
    mdl = model if model is not None else ctrl.model
    start = time.perf_counter()
    horizon = float(spec.doc.verification.horizon)
    ini = initial_box(spec)
    box = sg.param_box(spec)
    acc = _Accumulator()

    def remaining() -> float | None:
        if bud.time_limit is None:
            return None
        return max(0.0, bud.time_limit - (time.perf_counter() - start))

    def run(sc: Scenarios, label: str, pilot: int = 0) -> Measure:
        lim = remaining()
        o = IntegratorOptions(rtol=bud.rtol, atol=bud.atol, max_steps=bud.max_steps,
                              time_limit=None if lim is None else max(lim, 1.0))
        tr = run_batch(spec, sc, ctrl, model=mdl, options=o, outputs=bud.outputs,
                       progress=say, **({"pilot": pilot} if pilot else {}))
        if "stopped" in tr.status:   # held back behind an unresolved pilot: never started
            started = [i for i, st in enumerate(tr.status) if st != "stopped"]
            sc, tr = sc.take(started), tr.take(started)
            label = f"pilot ({pilot} scenarios)"
        m = measure(tr, guarantee)
        mon = monitor(tr, ctrl, guarantee, model=mdl, box=ini)
        acc.add(sc, tr, m, mon)
        say(f"search: {label}: {sc.count} scenarios in {tr.integrator.wall:.1f} s, worst "
            f"score {np.max(m.score):.4g}")
        return m

    first, methods = initial_scenarios(spec, bud, rng)
    layout = Layout(box, ini, bud.knots, horizon)
    use_de = bud.generations > 0 and bud.population >= 4 and layout.dim > 0
    vert = np.flatnonzero(np.array(first.method) == "vertex")
    n_seeded = min(vert.size, bud.population // 4) if use_de else 0
    n_random = bud.population - n_seeded if use_de else 0
    pop_x = latin(rng, n_random, layout.dim) if use_de else np.zeros((0, layout.dim))
    batch1 = combine([first, layout.scenarios(pop_x)]) if n_random else first
    say(f"search: {batch1.count} scenarios (vertices, variation, random signals, optimiser "
        f"start), horizon {horizon:g} s")
    # the first scenarios go first: a closed loop too stiff to resolve within the step
    # budget would otherwise spend the whole budget on every scenario of the batch
    n_pilot = min(PILOT, batch1.count)
    m1 = run(batch1, "first batch", pilot=n_pilot)
    ran = acc.batches[0][1].status
    unresolved = [st for st in ran[:n_pilot] if st in UNRESOLVED_STATUSES]
    stopped = ""
    if unresolved:
        upto = "the pilot" if len(ran) == n_pilot else "the first batch"
        why = ("the search's wall-clock budget ran out" if set(unresolved) == {"time-limit"}
               else f"within {bud.max_steps} steps: the closed loop is too stiff to resolve")
        stopped = (f"the pilot's {len(unresolved)} of {n_pilot} scenarios ended as "
                   f"{', '.join(sorted(set(unresolved)))} ({why}), so the search stopped "
                   f"after {upto}")
        say(f"search: {stopped}")
        use_de = False
        for name in methods:
            methods[name]["count"] = int(np.sum(np.array(first.method[:len(ran)]) == name)) \
                if name in set(first.method) else 0
    info = acc.batches[0][1].integrator

    # ---- optimiser: differential evolution, best/1/bin with dither, deferred updating -----
    if use_de:
        f1 = m1.score[: first.count]
        best_v = vert[np.argsort(-f1[vert], kind="stable")[:n_seeded]]
        seeded = layout.encode_constant(first.signals.const[best_v], first.x0[best_v])
        pop_x = np.concatenate([seeded, pop_x])
        pop_f = np.concatenate([f1[best_v], m1.score[first.count:]])

        def evaluate(trial: Array, g: int) -> Array:
            return run(layout.scenarios(trial), f"optimiser generation {g + 1}").score

        _, _, gens_done, n_trials = evolve(np.random.default_rng([sd, 5]), pop_x, pop_f,
                                           bud.generations, evaluate, remaining)
        methods["optimiser"] = {
            "count": n_random + n_trials,
            "algorithm": "differential evolution best/1/bin (F ~ U(0.5, 1) per generation, "
                         f"CR = {DE_CR:g}), vectorised: one batched simulation per generation",
            "population": bud.population, "seeded_from_vertices": int(n_seeded),
            "generations_planned": bud.generations, "generations_run": gens_done,
            "dimension": layout.dim, "knots": bud.knots,
            "note": "maximises the violation measure over piecewise signals at the rate bound "
                    "and the initial state; the first population holds the worst vertex "
                    "scenarios" + ("" if gens_done == bud.generations else
                                   "; stopped early by the time budget"),
        }
    else:   # its first population may have run in the first batch
        methods["optimiser"] = {"count": max(0, len(ran) - first.count), "note": stopped or
                                "disabled by the budget or nothing to vary"}

    # ---- summary ---------------------------------------------------------------------------
    scores = acc.cat("score")
    after = acc.cat("after")
    peak = acc.cat("peak")
    ratio = acc.cat("ratio")
    t_entry = acc.cat("t_entry")
    statuses = acc.statuses
    total = scores.size
    i_w = int(np.argmax(scores))
    pk = np.where(np.isfinite(peak), peak, DIVERGED_SCORE)
    i_p = int(np.argmax(pk))
    t_ref, rule = m1.t_ref, m1.rule

    picks = [i_w] if i_p == i_w else [i_w, i_p]
    located = [acc.locate(i) for i in picks]
    confirmed: list[dict[str, Any] | None] = [None] * len(picks)
    if bud.confirm_rtol and not stopped:
        say(f"search: confirming the worst scenario(s) at rtol {bud.confirm_rtol:g}")
        both = combine([sc.take([k]) for sc, k, _ in located])
        confirmed = list(_confirm(spec, ctrl, mdl, both, guarantee, bud))

    def worst_case(j: int, criterion: str) -> WorstCase:
        i = picks[j]
        sc, k, _ = located[j]
        return WorstCase(criterion, i, sc.method[k], sc.signals.describe(k),
                         ini.describe(sc.x0[k]), statuses[i], float(after[i]), float(ratio[i]),
                         float(t_entry[i]), float(peak[i]), confirmed[j])

    worst = worst_case(0, "max ||z|| after T_ref relative to d_z")
    worst_peak = worst if i_p == i_w else worst_case(1, "peak ||z||")
    done = np.array([s == "ok" for s in statuses])
    observed = float(np.max(after[done])) if done.any() else math.nan
    dz = guarantee.d_z
    conservatism = observed / dz if math.isfinite(dz) and dz > 0 else math.nan
    t_entry_max = float(np.max(t_entry)) if t_entry.size else math.nan
    counts: dict[str, int] = {}
    for s in statuses:
        counts[s] = counts.get(s, 0) + 1
    mon = merge_monitors(acc.monitors)
    accepted = np.concatenate([tr.steps for _, tr, _ in acc.batches])
    rejected = np.concatenate([tr.rejected for _, tr, _ in acc.batches])
    steps = {"accepted": int(accepted.sum()), "rejected": int(rejected.sum()),
             "fewest_per_scenario": int(accepted.min()) if accepted.size else 0,
             "most_per_scenario": int(accepted.max()) if accepted.size else 0}
    holds, reason = _uub(guarantee, counts, total, ratio, t_entry, t_ref, mon, worst, horizon)
    torque = acc.cat("torque")
    seen = np.isfinite(torque)
    peak_u = np.where(seen.any(axis=0), np.max(np.where(seen, torque, -np.inf), axis=0,
                                               initial=-np.inf), math.nan)
    peak_at = tuple(int(np.argmax(np.where(seen[:, j], torque[:, j], -np.inf)))
                    if seen[:, j].any() else None for j in range(torque.shape[1]))
    order = [int(i) for i in np.argsort(-scores, kind="stable")[:CASES]]
    if i_p not in order:
        order.append(i_p)
    cases = []
    for i in order:
        sc, k, tr = acc.locate(i)
        zn = tr.znorm
        assert zn is not None and tr.V is not None
        cases.append({"label": f"{sc.method[k]} #{i}", "scenario": i, "method": sc.method[k],
                      "z_norm": zn[k].copy(), "V": tr.V[k].copy()})
    return SearchResult(
        scenarios=total, horizon=horizon, integrated=counts.get("ok", 0), steps=steps,
        methods=methods, integrator=info, guarantee=guarantee, t_ref=t_ref,
        t_ref_rule=rule, worst=worst, worst_peak=worst_peak, observed_bound=observed,
        conservatism=conservatism, t_entry_max=t_entry_max, statuses=counts, monitors=mon,
        uub_holds=holds, uub_reason=reason, seed=sd, budget=bud,
        wall=time.perf_counter() - start, scores=scores,
        scenario_methods=tuple(m for sc, _, _ in acc.batches for m in sc.method),
        series_t=acc.batches[0][1].t.copy(), cases=tuple(cases), peak_torque=peak_u,
        peak_torque_scenario=peak_at,
    )


def _confirm(spec: RobotSpec, ctrl: RobustController, model: RobotModel, sc: Scenarios,
             guarantee: Guarantee, bud: SearchBudget) -> list[dict[str, Any]]:
    """The measure of a few scenarios re-simulated (in one batch) at tight tolerance."""
    opts = IntegratorOptions(rtol=bud.confirm_rtol, atol=bud.confirm_rtol * 1e-2,
                             max_steps=4 * bud.max_steps, time_limit=bud.confirm_time_limit)
    tr = run_batch(spec, sc, ctrl, model=model, options=opts, outputs=bud.outputs)
    m = measure(tr, guarantee)
    return [{"rtol": bud.confirm_rtol, "status": tr.status[i],
             "max_z_after_T_z": _num(float(m.after[i])),
             "ratio_to_d_z": _num(float(m.ratio[i])), "t_entry": _num(float(m.t_entry[i])),
             "peak_z": _num(float(m.peak[i])), "wall_s": tr.integrator.wall}
            for i in range(sc.count)]


def _uub(g: Guarantee, counts: Mapping[str, int], total: int, ratio: Array, t_entry: Array,
         t_ref: float, mon: MonitorReport, worst: WorstCase, horizon: float
         ) -> tuple[bool, str]:
    """The check 'simulation-uub' and its reason."""
    if not math.isfinite(g.d_z):
        return False, ("no finite ultimate bound d_z is certified, so there is no ball to "
                       "check the trajectories against")
    need = limits.MIN_HORIZON_TIME_CONSTANTS * g.time_constant
    if not horizon >= need:
        return False, (f"the simulated horizon {horizon:g} s is shorter than "
                       f"{limits.MIN_HORIZON_TIME_CONSTANTS:g} times the slowest closed-loop "
                       f"time constant of the nominal design ({g.time_constant:.4g} s): the "
                       "simulation has not exercised the closed loop; raise "
                       f"verification.horizon to at least {need:.4g} s (docs/limits.md)")
    not_ok = total - counts.get("ok", 0)
    if not_ok:
        bad = ", ".join(f"{k}: {v}" for k, v in sorted(counts.items()) if k != "ok")
        hint = ""
        if counts.get("step-underflow") or counts.get("max-steps"):
            hint = (" (step-underflow / max-steps: the closed loop is too stiff or too fast "
                    "to resolve within the step budget, typically a boundary layer whose gain "
                    "rho2^2/eps2 is far above the motion's bandwidth, which a digital "
                    "controller could not realise either: raise eps2 or use a smaller rho2; "
                    "or a parameter signal too fast for the budget (a variation of many "
                    "periods over the horizon, a large rate): see docs/simulation.md)")
        return False, (f"{not_ok} of {total} scenarios did not complete ({bad}); a diverged "
                       f"or unresolved trajectory cannot be shown to stay in the ball{hint}")
    if total < limits.MIN_SCENARIOS:
        return False, (f"only {total} scenario(s) simulated, fewer than the "
                       f"{limits.MIN_SCENARIOS} this check needs to hold; raise "
                       "verification.samples.scenarios (docs/limits.md)")
    out = int(np.sum(ratio > 1.0))
    if out:
        return False, (f"{out} of {total} trajectories exceed d_z = {g.d_z:.6g} after "
                       f"t = {t_ref:.4g} s (worst ratio {np.nanmax(ratio):.4g}, scenario "
                       f"{worst.scenario}, {worst.method})")
    failed = [m.name for m in mon.monitors if not m.holds]
    if failed:
        return False, ("every trajectory stays within d_z after T_z, but monitor(s) "
                       f"{', '.join(failed)} fail, so the premises of Theorem 1 do not hold "
                       "along the simulated motion")
    # what the test shows when the claim lies beyond it (a hostile test read "after T_z"
    # into a pass whose T_z was 60 times the horizon)
    beyond = ""
    if not g.T_z <= horizon:
        beyond = (f"; T_z = {g.T_z:.4g} s lies beyond the horizon, so the ball was checked "
                  f"from t = {t_ref:.4g} s, before T_z: a stronger test than the claim, whose "
                  "part after T_z is not simulated")
    if g.d_z >= g.z_radius:
        beyond += (f"; d_z is not inside the operating ball ||z|| <= {g.z_radius:g}, which "
                   "the operating-set monitor holds every point to: this check adds nothing "
                   "to it (the uniform bound of operating-region is the guarantee that binds)")
    return True, (f"all {total} trajectories, each integrated over the whole horizon of "
                  f"{horizon:g} s, stay within d_z = {g.d_z:.6g} after t = {t_ref:.4g} s "
                  f"(largest ratio {np.nanmax(ratio):.4g}) and every monitor holds{beyond}")
