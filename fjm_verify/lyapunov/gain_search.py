"""The outer search over the diagonal gains L11, L21, L12, L22 of (64).

:class:`GainLimits` is the budget of the search: each joint's closed-loop poles inside
|s| <= omega_max and its damping in [zeta_min, zeta_max], so that every A_i of (14), (30) in
the search space is Hurwitz. :func:`search_gains` runs a bounded Nelder-Mead
(``scipy.optimize.minimize``) over the normalised pole placement from the spec's gains and
seeded random starts, each candidate scored by the d_z of (59) of the inner synthesis;
:class:`GainSearchResult` compares the best design with the synthesis at the spec's gains.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
import scipy.optimize

from .analysis import LyapunovResult
from .design import BoundaryLayers, CouplingBound, GainBudget, Gains
from .errors import LyapunovError
from .synthesis import _optimise, _SynthesisSDP, synthesise
from .tolerances import FloatArray


@dataclass(frozen=True)
class GainLimits:
    """The gain budget of the search: for joint j of subsystem i, L_pos = w^2 and
    L_vel = 2 zeta w with both closed-loop poles inside |s| <= omega_max_i[j] and damping
    zeta in [zeta_min, zeta_max].

    Without a bound on the closed-loop bandwidth the search would raise the gains without end:
    at a fixed P budget, gamma3 grows with the decay rate of A_i while the price (larger
    rho1, rho2 through L in h1, h2, less separation from the joint resonance) is not in d_z.
    """

    omega_max_1: tuple[float, ...]
    """Largest closed-loop pole magnitude of each joint's block of A1 [rad/s]."""
    omega_max_2: tuple[float, ...]
    """The same for A2."""
    zeta_min: float = 0.2
    """Smallest damping ratio searched."""
    zeta_max: float = 2.0
    """Largest damping ratio searched (above 1 the fast pole is what omega_max bounds)."""
    u_min: float = 0.05
    """Smallest pole magnitude searched, as a fraction of omega_max."""
    source: str = "given"
    """Where omega_max comes from."""

    def __post_init__(self) -> None:
        for f in ("omega_max_1", "omega_max_2"):
            v = tuple(float(x) for x in np.atleast_1d(getattr(self, f)))
            if not v or min(v) <= 0:
                raise LyapunovError(f"gain limits: {f} must be > 0, got {v}")
            object.__setattr__(self, f, v)
        if not 0 < self.zeta_min <= self.zeta_max:
            raise LyapunovError(
                f"gain limits: need 0 < zeta_min <= zeta_max, got {self.zeta_min}, "
                f"{self.zeta_max}"
            )
        if not 0 < self.u_min <= 1:
            raise LyapunovError(f"gain limits: need 0 < u_min <= 1, got {self.u_min}")

    @classmethod
    def from_gains(cls, gains: Gains, **kw: Any) -> GainLimits:
        """omega_max_i[j] = the largest closed-loop pole magnitude of joint j's gains."""
        f1 = _pole_factor(np.array(gains.L21) / (2.0 * np.sqrt(gains.L11)))
        f2 = _pole_factor(np.array(gains.L22) / (2.0 * np.sqrt(gains.L12)))
        gains.A1(), gains.A2()  # Hurwitz check with a clear message
        kw.setdefault(
            "source", "the spec's gains (no closed-loop pole faster than the spec's, per joint)"
        )
        return cls(
            omega_max_1=tuple(np.sqrt(gains.L11) * f1),
            omega_max_2=tuple(np.sqrt(gains.L12) * f2),
            **kw,
        )


def _pole_factor(zeta: FloatArray) -> FloatArray:
    """Largest pole magnitude of s^2 + 2 zeta w s + w^2, divided by w."""
    return np.where(zeta > 1.0, zeta + np.sqrt(np.maximum(zeta**2 - 1.0, 0.0)), 1.0)


def _gains_to_x(
    lp: FloatArray, lv: FloatArray, wmax: FloatArray
) -> tuple[FloatArray, FloatArray]:
    w = np.sqrt(lp)
    zeta = lv / (2.0 * w)
    return w * _pole_factor(zeta) / wmax, zeta


def _x_to_gains(
    u: FloatArray, zeta: FloatArray, wmax: FloatArray
) -> tuple[FloatArray, FloatArray]:
    w = u * wmax / _pole_factor(zeta)
    return w**2, 2.0 * zeta * w


@dataclass(frozen=True)
class GainSearchResult:
    """The searched gains and what they buy, under the same normalisation as the spec's."""

    gains: Gains
    """The best gains found (the spec's own if nothing better was found)."""
    design: LyapunovResult
    """Synthesis at the best gains (re-checked)."""
    spec_synthesis: LyapunovResult
    """Synthesis at the spec's gains, same budget and objective: the fair baseline."""
    improvement: float
    """d_z(spec gains) / d_z(searched gains), both synthesised, for the objective's
    certificate; >= 1 by construction."""
    objective: Literal["young-46", "joint"]
    """Which certificate's d_z was minimised."""
    limits: GainLimits
    """The gain budget."""
    uniform: bool
    """Whether all joints share one normalised pole placement (u, zeta)."""
    evaluations: int
    """Gain candidates evaluated (each an inner synthesis)."""
    starts: int
    """Nelder-Mead starts used (the spec's gains first, then seeded random ones)."""
    seed: int
    """Seed of the random starts."""
    stopped_by: Literal["converged", "max_evals", "time_limit"]
    """Why the search ended ('max_evals' if any start ran out of evaluations); a time limit
    makes the result machine-dependent."""
    elapsed: float
    """Wall time [s]."""


def search_gains(
    spec_gains: Gains,
    coupling: CouplingBound,
    layers: BoundaryLayers,
    budget: GainBudget,
    *,
    limits: GainLimits | None = None,
    objective: Literal["young-46", "joint"] = "young-46",
    uniform: bool = True,
    seed: int = 0,
    starts: int = 3,
    max_evals: int = 300,
    time_limit: float = 60.0,
    r0: float = 0.0,
    d_target: float | None = None,
) -> GainSearchResult:
    """Choose diagonal L11, L21, L12, L22 minimising the synthesised d_z.

    Outer Nelder-Mead (scipy, bounded) over each joint's (pole magnitude u as a fraction of
    its omega_max, damping zeta) per subsystem, from the spec's gains and ``starts - 1``
    seeded random points; the inner problem is the synthesis of :func:`synthesise` (compiled
    once, gains as DPP parameters), its d_z recomputed with numpy. Every A_i in the search
    space is Hurwitz by construction. The best gains are synthesised again and re-checked.

    Parameters
    ----------
    spec_gains
        The spec's gains: the first start and the baseline.
    limits
        The gain budget; default :meth:`GainLimits.from_gains` of the spec's gains.
    uniform
        One (u, zeta) per subsystem shared by all joints (4 variables; joints with equal
        omega_max get equal gains); else 4n variables.
    seed, starts, max_evals, time_limit
        Determinism and effort: ``max_evals`` gain candidates in all, shared equally by the
        starts; the search stops early at ``time_limit`` seconds.

    Returns
    -------
    GainSearchResult
        The best gains with their synthesised (and re-checked) result, the evaluations spent
        and why the search stopped.
    """
    t_start = time.perf_counter()
    lim = limits or GainLimits.from_gains(spec_gains)
    n = spec_gains.n
    sdp = _SynthesisSDP(n, coupling, budget, objective, "per-joint")
    ebar = layers.eps_bar(n)
    evals = 0
    stopped: Literal["converged", "max_evals", "time_limit"] = "converged"
    k = 1 if uniform else n
    w1, w2 = (np.resize(np.array(w, dtype=float), n) for w in (lim.omega_max_1, lim.omega_max_2))

    class _Stop(Exception):
        pass

    def unpack(x: FloatArray) -> Gains:
        u1, z1, u2, z2 = (np.resize(x[i * k:(i + 1) * k], n) for i in range(4))
        L11, L21 = _x_to_gains(u1, z1, w1)
        L12, L22 = _x_to_gains(u2, z2, w2)
        return Gains(tuple(L11), tuple(L21), tuple(L12), tuple(L22))

    def f(x: FloatArray) -> float:
        nonlocal evals
        if evals >= max_evals:
            raise _Stop("max_evals")
        if time.perf_counter() - t_start > time_limit:
            raise _Stop("time_limit")
        evals += 1
        # Coarse: the search only ranks gains (5 grid points, no refinement at the grid's
        # ends; docs/lyapunov.md); the chosen gains are synthesised in full below.
        _, d, _ = _optimise(sdp, unpack(np.asarray(x, dtype=float)), ebar, grid=5,
                            coarse=True)
        return math.log(d) if math.isfinite(d) and d > 0 else 1e6

    u1, z1 = _gains_to_x(np.array(spec_gains.L11), np.array(spec_gains.L21), w1)
    u2, z2 = _gains_to_x(np.array(spec_gains.L12), np.array(spec_gains.L22), w2)
    parts = [u1, z1, u2, z2]
    if uniform:
        parts = [np.array([np.median(p)]) for p in parts]
    lo = np.concatenate([np.full(k, lim.u_min), np.full(k, lim.zeta_min)] * 2)
    hi = np.concatenate([np.ones(k), np.full(k, lim.zeta_max)] * 2)
    x0 = np.clip(np.concatenate(parts), lo, hi)
    rng = np.random.default_rng(seed)
    x_starts = [x0] + [lo + (hi - lo) * rng.random(lo.size) for _ in range(max(0, starts - 1))]

    best_x, best_f = x0, math.inf
    per_start = max(1, max_evals // len(x_starts))
    hit_limit = False
    used = 0
    for xs in x_starts:
        used += 1
        tracker: dict[str, Any] = {"x": xs, "f": math.inf}

        def tracked(x: FloatArray, _t: dict[str, Any] = tracker) -> float:
            val = f(x)
            if val < _t["f"]:
                _t["x"], _t["f"] = np.array(x, dtype=float), val
            return val

        try:
            res = scipy.optimize.minimize(
                tracked, xs, method="Nelder-Mead", bounds=list(zip(lo, hi, strict=True)),
                options={"xatol": 1e-3, "fatol": 1e-5, "maxfev": per_start},
            )
            if not res.success:
                hit_limit = True
        except _Stop as stop:
            stopped = str(stop)  # type: ignore[assignment]
        if tracker["f"] < best_f:
            best_x, best_f = tracker["x"], tracker["f"]
        if stopped != "converged":
            break

    if stopped == "converged" and hit_limit:
        stopped = "max_evals"
    best_gains = unpack(best_x)
    base = synthesise(spec_gains, coupling, layers, budget, objective=objective,
                      r0=r0, d_target=d_target)
    design = synthesise(best_gains, coupling, layers, budget, objective=objective,
                        r0=r0, d_target=d_target)

    def pick(res: LyapunovResult) -> float:
        return res.young.d_z if objective == "young-46" else res.joint.d_z

    if not (design.passed and pick(design) <= pick(base)):
        # The spec's own gains are always a candidate: never report a worse design.
        best_gains, design = spec_gains, base
    return GainSearchResult(
        gains=best_gains,
        design=design,
        spec_synthesis=base,
        improvement=pick(base) / pick(design),
        objective=objective,
        limits=lim,
        uniform=uniform,
        evaluations=evals,
        starts=used,
        seed=seed,
        stopped_by=stopped,
        elapsed=time.perf_counter() - t_start,
    )
