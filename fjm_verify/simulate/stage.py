"""The simulation stage of a verification: the worst-case search against the guarantee, the
monitors, and the section V comparison with feedback linearisation (and its computed-torque
variant), as the parts of the certificate they fill.

No wall-clock limit is passed anywhere: the certificate must not depend on machine speed.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from ..background import Pending, after_job
from ..errors import FjmError
from ..results import Check, check
from .compare import Comparison, compare_with_baseline
from .core import initial_box
from .integrator import IntegratorOptions
from .monitors import Guarantee
from .search import UNRESOLVED_STATUSES, search
from .section import figures, simulation_section, torque_check, uub_check

if TYPE_CHECKING:
    from ..control import RobustController
    from ..lyapunov import Gains, LyapunovResult
    from ..model import RobotModel
    from ..profile import RunProfile
    from ..spec import RobotSpec


@dataclass(frozen=True)
class SimulationStage:
    """What the stage adds to the certificate."""

    section: dict[str, Any]
    """The ``simulation`` part."""
    figures: dict[str, Any]
    """The figures it draws (worst_z, V, violation, comparison)."""
    check: Check
    """The check 'simulation-uub'."""
    torque: Check | None = None
    """The check 'torque-limit' (None when the spec states no u_max)."""


def guarantee_of(spec: RobotSpec, result: LyapunovResult, gains: Gains, c1: float, c2: float,
                 holds54: bool, uniform_bound: float = math.inf) -> Guarantee:
    """The guarantee the trajectories are compared with: (55)-(59) of the controller as
    specified, infinite when condition (54) does not hold.

    Parameters
    ----------
    spec
        The validated spec (operating radius).
    result
        The Lyapunov stage's result for the controller as specified.
    gains
        The spec's gains (the slowest closed-loop time constant).
    c1, c2
        The factors of (17) and (32).
    holds54
        Whether condition (54) holds; False makes d̄_z, T_z and R_z infinite.
    uniform_bound
        sup ||z(t)|| from the initial set (inf: none claimed); the level-set monitor checks
        V(z(t)) <= gamma1 times its square.

    Returns
    -------
    Guarantee
        What the monitors and the worst-case search compare the trajectories with.
    """
    return Guarantee(
        d_z=float(result.d_z) if holds54 else math.inf,
        T_z=float(result.T_z) if holds54 else math.inf,
        R_z=float(result.R_z) if holds54 else math.inf,
        gamma1=float(result.gamma1), gamma2=float(result.gamma2),
        gamma3=float(result.condition.gamma3), eps_bar=float(result.eps_bar), c1=c1, c2=c2,
        z_radius=float(spec.doc.controller.region.operating.z_radius),
        v_level=(float(result.gamma1) * uniform_bound ** 2 if holds54
                 and math.isfinite(uniform_bound) else math.inf),
        source="lyapunov stage, controller as specified (young-46)",
        time_constant=gains.slowest_time_constant())


def run(spec: RobotSpec, model: RobotModel, ctrl: RobustController, guarantee: Guarantee,
        profile: RunProfile, say: Callable[[str], None],
        ahead: Mapping[str, Mapping[str, Any]] | None = None) -> SimulationStage:
    """Search for the worst case, run the monitors, compare with feedback linearisation.

    Parameters
    ----------
    spec, model, ctrl
        The spec, its model and the controller under test.
    guarantee
        What the trajectories must satisfy (:func:`guarantee_of`).
    profile
        The run's budgets (scenarios, search settings, comparison tolerances, seed).
    say
        Progress messages.
    ahead
        When a PDF follows (None: none, or not in the run's worker): the data of PDF figures
        (certificate field -> its value) that the run's worker draws after its comparison
        job, as it then draws the comparison's (:func:`fjm_verify.report.figures.draw_ahead`).

    Returns
    -------
    SimulationStage
        The certificate's simulation section, its figures and the check 'simulation-uub'.
    """
    budget = profile.search_budget(spec)
    # the comparison needs nothing of the search: a second process runs it meanwhile
    pending = Pending(_comparisons_ahead, spec, model, ctrl, profile, budget.max_steps,
                      None if ahead is None else dict(ahead))
    if pending.in_worker:
        say("comparison: feedback linearisation (and the computed-torque variant) in a second "
            "process, meanwhile")
    from .. import control_kernel

    if not control_kernel.in_cache():
        say("search: compiling the closed loop (numba; not in its cache yet, as on the first "
            "run after an install: this takes a while once, the next runs load it)")
    found = search(spec, ctrl, guarantee, model=model, budget=budget, seed=profile.seed,
                   progress=say)
    comparison = None
    variants: list[dict[str, Any]] = []
    unresolved = sum(v for k, v in found.statuses.items() if k in UNRESOLVED_STATUSES)
    if unresolved:
        pending.cancel()
        say(f"comparison with feedback linearisation skipped: {unresolved} search scenario(s) "
            "could not be resolved within the step budget")
    else:
        done = pending.result() if pending.in_worker else _comparisons(
            spec, model, ctrl, profile, budget.max_steps, say)    # in-process: with progress
        for line in done.skipped:
            say(line)
        comparison, variants = done.comparison, done.variants
    section = simulation_section(found, comparison)
    if variants:
        section["baseline_variants"] = variants
    def simulated(c: dict[str, Any]) -> Check:
        return check(c["id"], c["title"], c["equation"], c["holds"], c["value"], c["limit"],
                     c["relation"], c["method"], c["message"], "simulated")

    u_max = spec.u_max
    return SimulationStage(
        section=section, figures=figures(found, comparison), check=simulated(uub_check(found)),
        torque=None if u_max is None else simulated(torque_check(found, u_max)))


@dataclass(frozen=True)
class _Comparisons:
    """The section V comparison and its computed-torque variant, or why each was skipped."""

    comparison: Comparison | None
    variants: list[dict[str, Any]]
    skipped: tuple[str, ...]


def _comparisons(spec: RobotSpec, model: RobotModel, ctrl: RobustController,
                 profile: RunProfile, max_steps: int,
                 say: Callable[[str], None] | None = None) -> _Comparisons:
    """The robust controller against feedback linearisation (section V) and, for a
    robust-only design, the same design with the computed-torque structure.

    Parameters
    ----------
    spec, model, ctrl
        The spec, its model and the controller under test.
    profile
        The run's tolerances (comparison and variant).
    max_steps
        The search's step budget per scenario (the comparison allows eight times as many).
    say
        Progress messages (None: none, as in a worker process).

    Returns
    -------
    _Comparisons
        The comparison (None when skipped), the variant's part of the certificate, and the
        progress lines that say what was skipped and why.
    """
    say = say or (lambda msg: None)
    skipped: list[str] = []
    comparison = None
    try:
        rtol, atol = profile.comparison_tolerance
        opts = IntegratorOptions(rtol=rtol, atol=atol, max_steps=8 * max_steps)
        src = {1: _rho_source(spec, 1), 2: _rho_source(spec, 2)}
        comparison = compare_with_baseline(
            spec, ctrl, model=model, options=opts, progress=say,
            assumptions=[f"rho1 = {ctrl.rho1.describe()} ({src[1]}), rho2 = "
                         f"{ctrl.rho2.describe()} ({src[2]}); the paper states rho1 (65)-(67) "
                         "but not rho2"])
    except FjmError as exc:
        skipped.append(f"comparison with feedback linearisation skipped: {exc}")
    variants = []
    if comparison is not None and ctrl.structure == "robust-only":
        # the paper's title scheme: the same design plus the nominal compensation
        variant = dataclasses.replace(ctrl, structure="computed-torque+robust")
        say("comparison: the same design with the computed-torque structure")
        try:
            rtol, atol = profile.variant_tolerance
            opts = IntegratorOptions(rtol=rtol, atol=atol, max_steps=8 * max_steps)
            corners, _ = initial_box(spec, model).vertices(4, np.random.default_rng(0))
            cmp2 = compare_with_baseline(
                spec, variant, model=model, options=opts, progress=say,
                initial=(corners[[0, -1]] if corners.shape[0] > 1 else corners).tolist(),
                assumptions=["a VARIANT, not the design under test and not certified: the "
                             "spec's gains, P1, P2, rho1 and rho2 with the computed-torque "
                             "structure (u1 and u add -h1bar, -h2bar of the nominal model), "
                             "the scheme of the paper's title; from the first and last vertex "
                             "of the initial set, integrated at rtol "
                             + f"{rtol:.0e}".replace("e-0", "e-")])
            variants.append({"structure": "computed-torque+robust", **cmp2.as_dict()})
        except FjmError as exc:
            skipped.append(f"computed-torque variant of the comparison skipped: {exc}")
    return _Comparisons(comparison, variants, tuple(skipped))


def _comparisons_ahead(spec: RobotSpec, model: RobotModel, ctrl: RobustController,
                       profile: RunProfile, max_steps: int,
                       ahead: dict[str, Mapping[str, Any]] | None) -> _Comparisons:
    """:func:`_comparisons` as the run's worker computes it: then, when a PDF follows
    (``ahead`` not None), before its next job (the PDF), it draws the comparison's figures
    and those of ``ahead`` for the PDF while the main process still searches
    (:func:`fjm_verify.report.figures.draw_ahead`; nothing is drawn in-process)."""
    done = _comparisons(spec, model, ctrl, profile, max_steps)
    if ahead is None:
        return done
    figures = dict(ahead)
    if done.comparison is not None:
        figures = {"figures.comparison": done.comparison.figure(), **figures}
    for source, data in figures.items():
        after_job(_draw_ahead, source, data)
    return done


def _draw_ahead(source: str, data: Mapping[str, Any]) -> None:
    from ..report.figures import draw_ahead

    draw_ahead(source, data)


def _rho_source(spec: RobotSpec, i: int) -> str:
    """Where bounding function ``i`` of the run came from, in words."""
    given = getattr(spec.doc.controller, f"rho{i}")
    return "fitted by the tool over the operating set ('auto')" if given == "auto" else \
        "as the spec gives it"
