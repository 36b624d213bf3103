"""The design space ``fjm-verify design`` explores, and the evaluation of one candidate.

A candidate is the spec's robot with the searched nominal model, the structure and gains, and
four numbers: the operating radius ``z_radius`` on which rho1, rho2 are fitted and verified,
the boundary layers ``eps1``, ``eps2``, and ``q2_scale`` (Q2 = q2_scale I; Q1 = I fixes the
scale, THEORY.md pitfall 1: scaling P1, P2 with the layers fixed is the same as thinning the
layers, so one of the two must be held). Its analytic evaluation is
:func:`fjm_verify.pipeline.analyse_controller`, the stages ``fjm-verify`` runs, at the
screening sample counts; the quick worst-case search then measures its peak torque.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from ..assumption_constants import Constants
from ..errors import SpecError
from ..model import RobotModel
from ..profile import RunProfile
from ..spec import LineMap, RobotSpec

#: The controller's gains, in the spec's order.
GAIN_NAMES = ("L11", "L21", "L12", "L22")

#: Subsystem-1 bandwidths [rad/s] a design tries when the spec gives no gains (the first one
#: fills the gains a spec leaves out).
BANDWIDTHS = (1.0, 3.0, 10.0, 30.0, 100.0)


def bandwidth_gains(w: float, n: int) -> dict[str, list[float]]:
    """Critically damped gains: subsystem 1 at ``w`` rad/s, subsystem 2 five times faster.

    Parameters
    ----------
    w
        Subsystem 1's bandwidth [rad/s].
    n
        Number of joints.

    Returns
    -------
    dict
        L11, L21, L12, L22 (n entries each).
    """
    w2 = 5.0 * w
    return {"L11": [w * w] * n, "L21": [2.0 * w] * n, "L12": [w2 * w2] * n,
            "L22": [2.0 * w2] * n}


def gains_text(w: float) -> str:
    """The gains of :func:`bandwidth_gains` in words."""
    return (f"critically damped, subsystem 1 at {w:g} rad/s (L11 = {w * w:g}, L21 = {2 * w:g}), "
            f"subsystem 2 at {5 * w:g} rad/s (L12 = {25 * w * w:g}, L22 = {10 * w:g})")

#: d̄_z as fractions of the operating radius the layers are sized for.
BALL_FRACTIONS = (0.95, 0.7, 0.5, 0.35, 0.25, 0.15)

#: Share of eps_bar carried by eps1 (n eps1 / 2) in the layer splits explored. eps1 is the
#: one that matters most: the initial ||z(0)|| grows like 1/eps1 (u̇1 holds the layer gain
#: rho1^2 ||B̄1' P1|| / eps1 times the initial link acceleration), eps2 only stiffens the loop.
EPS1_SHARES = (0.98, 0.8)

#: Operating radii explored, as fractions of the spec's (its radius is the largest allowed).
RADIUS_FRACTIONS = (1.0, 0.5, 0.25, 0.1)

#: Q2 scales explored, as multiples of rho_k^2 (the least (54) needs with Q1 = I).
Q2_MULTIPLES = tuple(float(v) for v in np.geomspace(1.05, 1000.0, 25))


@dataclass(frozen=True)
class Candidate:
    """One point of the design space and what its evaluation found."""

    index: int
    z_radius: float
    eps1: float
    eps2: float
    q2_scale: float
    d_z: float | None = None
    eps_bar: float | None = None
    uniform_bound: float | None = None
    r0: float | None = None
    layer_gain: float | None = None
    """rho2(r)^2 / eps2 at r = the smaller of the operating radius and the uniform bound:
    how stiff the loop is (the order in which candidates are simulated)."""
    analytic: bool = False
    fails: str | None = None
    reason: str = "not evaluated"
    simulated: bool = False
    peak_torque: tuple[float | None, ...] | None = None
    torque_ratio: float | None = None
    uub: bool | None = None
    pareto: bool = False
    chosen: bool = False
    extra: Mapping[str, Any] = field(default_factory=dict, repr=False, compare=False)

    def as_dict(self) -> dict[str, Any]:
        """The certificate's entry (``fjm_verify.results.DesignCandidate``)."""
        return {k: getattr(self, k) for k in (
            "index", "z_radius", "eps1", "eps2", "q2_scale", "d_z", "eps_bar", "uniform_bound",
            "r0", "layer_gain",
            "analytic", "fails", "reason", "simulated", "torque_ratio", "uub", "pareto",
            "chosen")} | {"peak_torque": None if self.peak_torque is None
                          else list(self.peak_torque)}


def controller_data(base: Mapping[str, Any], n: int, structure: str,
                    gains: Mapping[str, Sequence[float]], c: Candidate) -> dict[str, Any]:
    """The spec data of candidate ``c``: ``base`` with its controller section set.

    Parameters
    ----------
    base
        The spec data (robot with the searched nominal model, region, verification).
    n
        Number of joints.
    structure
        The controller structure.
    gains
        L11, L21, L12, L22 (n numbers each).
    c
        The candidate.

    Returns
    -------
    dict
        A complete spec's data (a deep copy).
    """
    data = copy.deepcopy(dict(base))
    ctl = data.setdefault("controller", {})
    for key in ("P1", "P2"):
        ctl.pop(key, None)
    ctl.update({"structure": structure, **{k: [float(x) for x in v] for k, v in gains.items()},
                "eps1": float(c.eps1), "eps2": float(c.eps2), "Q1": "identity",
                "Q2": [float(c.q2_scale)] * (2 * n), "rho1": "auto", "rho2": "auto"})
    region = ctl.setdefault("region", {})
    region["operating"] = {"z_radius": float(c.z_radius)}
    return data


@dataclass
class Screen:
    """Evaluates candidates on one robot: the spec data they share, the model, the
    constants (which do not depend on the controller) and the screening budgets."""

    base: dict[str, Any]
    lines: LineMap
    path: str
    n: int
    structure: str
    gains: Mapping[str, Sequence[float]]
    model: RobotModel
    constants: Constants
    profile: RunProfile
    validate: Callable[[dict[str, Any], LineMap, str], RobotSpec]
    say: Callable[[str], None]
    rho1_of: dict[tuple[float, float], tuple[Any, Any]] = field(default_factory=dict)
    """rho1 and its check per (operating radius, Q2 scale): candidates that differ only in
    their boundary layers share them (rho1 bounds ||w1||, which does not depend on the
    layers), so each is fitted and verified once."""

    def spec(self, c: Candidate) -> RobotSpec:
        """The validated spec of candidate ``c``."""
        return self.validate(controller_data(self.base, self.n, self.structure, self.gains, c),
                             self.lines, self.path)

    def analyse(self, c: Candidate) -> Candidate:
        """The analytic stages of ``c`` (:func:`fjm_verify.pipeline.analyse_controller`)."""
        from ..pipeline import analyse_controller, quiet_numpy

        spec = self.spec(c)
        key = (c.z_radius, c.q2_scale)
        with quiet_numpy():
            an = analyse_controller(spec, self.model, self.constants, self.profile,
                                    lambda msg: None, rho1=self.rho1_of.get(key))
        self.rho1_of.setdefault(key, (an.ctrl.rho1, an.bound1))
        res = an.result
        holds54 = bool(an.c54.holds)
        d_z = float(res.d_z) if holds54 and math.isfinite(float(res.d_z)) else None
        ub = float(an.uniform_bound) if math.isfinite(an.uniform_bound) else None
        failing = [ch for ch in an.checks if not ch.holds]
        fails, reason = None, "every analytic check holds"
        if failing:
            fails, reason = failing[0].id, failing[0].message
        elif d_z is None or d_z > c.z_radius:
            fails = "ball-inside-operating-set"
            reason = (f"d_z = {d_z:.4g} exceeds the operating radius {c.z_radius:.4g}: the "
                      "guaranteed ball must lie inside the set on which rho1, rho2 hold"
                      if d_z is not None else "no finite d_z")
        # how stiff the loop is: the layer gain rho2^2 / eps2 where the motion goes
        r = min(c.z_radius, ub if ub is not None else c.z_radius)
        z1 = np.zeros((1, 2 * self.n))
        z1[0, 0] = r
        rho2 = float(an.ctrl.rho2(z1, np.zeros((1, 2 * self.n)))[0])
        stiffness = rho2 ** 2 / c.eps2 if math.isfinite(rho2) else math.inf
        return replace(c, d_z=d_z, eps_bar=float(res.eps_bar), uniform_bound=ub,
                       layer_gain=stiffness,
                       r0=float(an.r0.radius), analytic=fails is None, fails=fails, reason=reason,
                       extra={"analysis": an, "spec": spec})

    def simulate(self, c: Candidate, u_max: np.ndarray | None) -> Candidate:
        """The quick worst-case search of an analytically feasible ``c``: its peak torque
        per joint and whether its trajectories stayed in the ball.

        Parameters
        ----------
        c
            A candidate :meth:`analyse` found feasible.
        u_max
            The joints' torque limits (inf: none), or None.

        Returns
        -------
        Candidate
            ``c`` with its simulated peak torque, ratio to u_max and search outcome.
        """
        peak, holds, why = self.quick_search(c)
        return within_limits(replace(c, simulated=True, peak_torque=peak, uub=holds,
                                     reason=c.reason if holds else why), u_max)

    def quick_search(self, c: Candidate) -> tuple[tuple[float | None, ...], bool, str]:
        """The quick worst-case search of ``c`` (the torque limits play no part in it).

        Returns
        -------
        tuple
            The peak |u_i| per joint (None: not finite), whether the trajectories stayed
            in the ball, and the search's reason when they did not.
        """
        from ..pipeline import quiet_numpy
        from ..simulate import stage
        from ..simulate.search import SearchBudget, search

        an, spec = c.extra["analysis"], c.extra["spec"]
        n = self.n
        guarantee = stage.guarantee_of(spec, an.result, an.design.gains,
                                       self.constants.c1(n), self.constants.c2, True,
                                       an.uniform_bound)
        # the quick scenario counts, but the full run's step budget: a loop the full
        # verification can resolve must not be screened out as too stiff
        budget = replace(self.profile.search_budget(spec), max_steps=SearchBudget().max_steps)
        with quiet_numpy():
            found = search(spec, an.ctrl, guarantee, model=self.model, budget=budget,
                           seed=self.profile.seed)
        peak = tuple(None if not math.isfinite(float(v)) else float(v)
                     for v in found.peak_torque)
        return peak, bool(found.uub_holds), str(found.uub_reason)

    def q2_scale(self, z_radius: float, eps: tuple[float, float]) -> tuple[float | None, str]:
        """Q2 = s I minimising d̄_z (with Q1 = I) over :data:`Q2_MULTIPLES` of rho_k^2.

        d̄_z = sqrt(eps_bar / gamma3) sqrt(gamma2 / gamma1) scales with sqrt(eps_bar) at any
        s, so the best s does not depend on the layers: it is found once, by the Lyapunov
        stage's closed forms (no bounding function is needed for it).

        Parameters
        ----------
        z_radius
            An operating radius (the closed forms do not depend on it).
        eps
            Boundary layers (eps1, eps2) of the probe.

        Returns
        -------
        tuple
            (s, the rule in words), or (None, why no s was found).
        """
        from ..as_specified import specified_design

        probe = Candidate(-1, z_radius, eps[0], eps[1], 1.0)
        design = specified_design(self.spec(probe), self.constants,
                                  self.profile.constants_samples, self.profile.seed)
        rho_k = float(design.rho_k.value)
        best = (math.inf, 0.0)
        beyond = 0
        for m in Q2_MULTIPLES:
            s = m * max(rho_k, 1e-12) ** 2
            try:
                spec = self.spec(replace(probe, q2_scale=s))
            except SpecError:   # beyond the spec format's magnitudes
                beyond += 1
                continue
            res = specified_design(spec, self.constants, self.profile.constants_samples,
                                   self.profile.seed).analyse(1.0)
            if res.condition.holds and math.isfinite(float(res.d_z)):
                best = min(best, (float(res.d_z), s))
        if not math.isfinite(best[0]):
            why = (f"; {beyond} of them beyond the largest magnitude the spec format accepts "
                   "(docs/limits.md)" if beyond else "")
            return None, (f"condition (54) needs lam_min(Q1) lam_min(Q2) > rho_k^2 = "
                          f"{rho_k ** 2:.4g} (rho_k = {rho_k:.4g}); with Q1 = I it held at no "
                          f"Q2 = s I, s in [1.05, 1000] rho_k^2{why}")
        return best[1], (f"Q1 = I; Q2 = s I with s = {best[1]:.4g} = "
                         f"{best[1] / max(rho_k, 1e-12) ** 2:.3g} rho_k^2 (rho_k = {rho_k:.4g}): "
                         "the smallest d_z over s in [1.05, 1000] rho_k^2 (25 log-spaced "
                         "values)")


def layer_grid(z_radius: float, d_unit: float, eps_unit: float, n: int, lam_e2: float
               ) -> list[tuple[float, float]]:
    """Boundary layers (eps1, eps2) that put d̄_z at :data:`BALL_FRACTIONS` of ``z_radius``
    with eps_bar split by :data:`EPS1_SHARES`.

    d̄_z grows with sqrt(eps_bar), eps_bar = n eps1 / 2 + eps2 (1 + lambda_E2) / 2 (56):
    ``d_unit`` is d̄_z at eps_bar = ``eps_unit``.

    Parameters
    ----------
    z_radius
        The operating radius.
    d_unit, eps_unit
        d̄_z at one eps_bar (any layers with that eps_bar).
    n
        Number of joints.
    lam_e2
        lambda_E2 of Assumption 3.

    Returns
    -------
    list of (eps1, eps2)
        The layers, largest ball first.
    """
    out = []
    for frac in BALL_FRACTIONS:
        eps_bar = eps_unit * (frac * z_radius / d_unit) ** 2
        for share in EPS1_SHARES:
            out.append((2.0 * share * eps_bar / n, 2.0 * (1.0 - share) * eps_bar
                        / (1.0 + lam_e2)))
    return out


def pareto(points: Sequence[tuple[float, float]]) -> list[bool]:
    """Which points are not dominated (smaller is better in both coordinates).

    Parameters
    ----------
    points
        (d̄_z, peak torque) pairs.

    Returns
    -------
    list of bool
        True for each point no other point is at least as good in both and better in one.
    """
    flags = []
    for i, (a, b) in enumerate(points):
        flags.append(not any((c <= a and d <= b) and (c < a or d < b)
                             for j, (c, d) in enumerate(points) if j != i))
    return flags


def within_limits(c: Candidate, u_max: np.ndarray | None) -> Candidate:
    """``c`` (simulated) with its peak torque's ratio to the torque limits.

    Parameters
    ----------
    c
        A simulated candidate (its peak torque per joint, None where not finite).
    u_max
        The joints' torque limits (inf: no limit on that joint), or None (no limits).

    Returns
    -------
    Candidate
        ``c`` with ``torque_ratio`` (the largest peak / u_max over the limited joints; None
        without limits or without a finite peak) and, when its search held but a limit is
        exceeded, that as its reason.
    """
    peak = c.peak_torque or ()
    ratio = None
    if u_max is not None and peak and all(v is not None for v in peak):
        lim = np.isfinite(u_max)
        ratio = float(np.max(np.where(lim, np.array(peak, dtype=float)
                                      / np.where(lim, u_max, 1.0), 0.0)))
    reason = c.reason
    if c.uub and ratio is not None and ratio > 1.0:
        reason = f"peak torque / u_max = {ratio:.4g} > 1 in the quick search"
    return replace(c, torque_ratio=ratio, reason=reason)
