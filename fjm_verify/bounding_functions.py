"""Bounding functions rho1 (19) and rho2 (34): fit ('auto') and verification.

The uncertainty the robust terms must dominate is

    robust-only:              w1 = h1,                  w2 = h2
    computed-torque+robust:   w1 = h1 − (I + E1) h̄1,    w2 = h2 − (I + E2) h̄2

(docs/theory.md). With c1 = 1 − √n ρ_E1 (1 − ρ_E1 when D is known) and c2 = 1 + λ_E2, the
conditions (17)-(19) and (32)-(34) read ||w1|| <= c1 ρ1(z1) and ||w2|| <= c2 ρ2(z).

Both are checked over the spec's operating set (the ball ||z|| <= z_radius), the parameter box
and, for h2, the rate box of time-varying parameters, by vectorised sampling and a local
maximisation of the ratio ||w|| / (c ρ) started from the worst samples. The result is a sampled
estimate of the largest ratio (a lower estimate of the true one), with its witness.

'auto' fits the smallest bound of the form c0 + c1 ||z||² + c2 ||z||⁴ + c3 ||z||⁶ (C∞, as
(19) wants C²) by linear programming on samples, inflates it by the largest ratio found on
fresh samples plus a margin, and verifies the result on another fresh set (re-inflating, on
new samples each time, while a check still finds a ratio above 1).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import linprog

from . import interval, limits
from .control import (
    RhoFunction,
    RobustController,
    h2,
    h2_nominal,
    state_from_z,
)
from .errors import BoundsError, NonFiniteError
from .optimise import maximise_batch
from .spec import RobotSpec

Array = NDArray[np.float64]

#: Safety factor applied on top of the largest ratio observed when fitting 'auto'.
AUTO_MARGIN = 1.10
#: Highest power of ||z|| in the 'auto' form c0 + c1 ||z|| + ... + c6 ||z||^6. Odd powers
#: matter: an uncertainty that grows about linearly in ||z|| forces an even-only fit to put
#: its whole far-field value into c0, which makes rho huge at the equilibrium (a thin,
#: very stiff boundary layer that no simulation, and no digital controller, resolves).
AUTO_DEGREE = 6


@dataclass(frozen=True)
class BoundCheck:
    """Verification of one bounding function."""

    name: str
    """'rho1' or 'rho2'."""
    rho: Mapping[str, Any]
    """The function checked (kind, data, text)."""
    source: str
    """'spec' or 'auto' (fitted here)."""
    factor: float
    """c1 = 1 − √n ρ_E1 (or 1 − ρ_E1) for rho1, c2 = 1 + λ_E2 for rho2."""
    ratio: float
    """Largest ||w|| / (c ρ) found; the condition needs <= 1. A sampled estimate."""
    holds: bool
    """ratio <= 1 and c > 0."""
    witness: Mapping[str, Any]
    """State, parameters (and rates) of the largest ratio."""
    samples: int
    """Samples drawn for the verification."""
    seed: int
    method: str
    """'sampled' or 'optimised'."""
    region: str
    """The set the check covers."""
    message: str
    """What was found, in one sentence."""
    soundness: Mapping[str, Any] | None = None
    """Whether the bounding function itself is finite and >= 0 on the set
    (:class:`RhoSoundness`); None when the check did not run."""

    def as_dict(self) -> dict[str, Any]:
        return {
            "name": self.name, "rho": dict(self.rho), "source": self.source,
            "factor": self.factor,
            "ratio": None if self.method == "not run" else self.ratio,   # not computed
            "holds": self.holds,
            "witness": dict(self.witness), "samples": self.samples, "seed": self.seed,
            "method": self.method, "estimate": True, "region": self.region,
            "message": self.message,
            "soundness": None if self.soundness is None else dict(self.soundness),
        }


# --------------------------------------------------------------------------------------------
# Sampling the region
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Space:
    """The sampled space: z in a ball, sigma in its box, sigma-dot in its rate box."""

    dim_z: int
    radius: float
    names: tuple[str, ...]
    lower: Array
    upper: Array
    rate_names: tuple[str, ...]
    rate_max: Array

    @property
    def dim(self) -> int:
        return self.dim_z + len(self.names) + len(self.rate_names)


def _space(spec: RobotSpec, dim_z: int, with_rates: bool) -> _Space:
    unc = spec.uncertain
    rates = [p for p in unc if p.param.is_time_varying] if with_rates else []
    return _Space(
        dim_z=dim_z,
        radius=float(spec.doc.controller.region.operating.z_radius),
        names=tuple(p.name for p in unc),
        lower=np.array([p.param.min for p in unc], dtype=float),
        upper=np.array([p.param.max for p in unc], dtype=float),
        rate_names=tuple(p.name for p in rates),
        rate_max=np.array([p.param.rate or 0.0 for p in rates], dtype=float),
    )


def _draw(rng: np.random.Generator, sp: _Space, count: int) -> Array:
    """Rows (z, sigma, sigma-dot): z uniform in the ball, uniform in radius, on the sphere, or
    near the centre (radius up to 5 % of the ball's: the uncertainty at the equilibrium sets
    a bounding function's constant term, and a ball in 4n dimensions has almost no volume
    there); sigma and sigma-dot half uniform, half at box vertices."""
    d = rng.standard_normal((count, sp.dim_z))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    u = rng.random(count)
    kind = np.arange(count) % 4
    r = np.select([kind == 0, kind == 1, kind == 2], [u ** (1.0 / sp.dim_z), u, 1.0],
                  0.05 * u) * sp.radius
    z = d * r[:, None]
    w = sp.upper - sp.lower
    vert = np.arange(count) % 2 == 1
    s = sp.lower + w * np.where(vert[:, None], rng.random((count, w.size)) < 0.5,
                                rng.random((count, w.size)))
    rm = sp.rate_max
    rr = rm * np.where(vert[:, None], np.sign(rng.random((count, rm.size)) - 0.5),
                       2 * rng.random((count, rm.size)) - 1)
    return np.concatenate([z, s, rr], axis=1)


def _project(sp: _Space, x: Array) -> Array:
    """Clip a row into the space (z into the ball, the rest into their boxes)."""
    x = x.copy()
    z = x[:, : sp.dim_z]
    nz = np.linalg.norm(z, axis=1, keepdims=True)
    x[:, : sp.dim_z] = z * np.minimum(1.0, sp.radius / np.maximum(nz, 1e-300))
    a = sp.dim_z
    b = a + len(sp.names)
    x[:, a:b] = np.clip(x[:, a:b], sp.lower, sp.upper)
    x[:, b:] = np.clip(x[:, b:], -sp.rate_max, sp.rate_max)
    return x


def _unpack(sp: _Space, x: Array) -> tuple[Array, dict[str, Array], dict[str, Array]]:
    a = sp.dim_z
    params = {nm: x[:, a + k] for k, nm in enumerate(sp.names)}
    b = a + len(sp.names)
    rates = {nm: x[:, b + k] for k, nm in enumerate(sp.rate_names)}
    return x[:, :a], params, rates


def _witness(sp: _Space, x: Array, n: int) -> dict[str, Any]:
    z, params, rates = _unpack(sp, x[None, :])
    out: dict[str, Any] = {"z": [float(v) for v in z[0]],
                           "sigma": {k: float(v[0]) for k, v in params.items()}}
    if rates:
        out["sigma_rate"] = {k: float(v[0]) for k, v in rates.items()}
    return out


# --------------------------------------------------------------------------------------------
# The uncertainty each robust term must dominate
# --------------------------------------------------------------------------------------------


def w1_norm(ctrl: RobustController, z1: Array, params: Mapping[str, Array]) -> Array:
    """||w1||: ||h1|| (robust-only) or ||h1 − (I + E1) h̄1|| (computed torque + robust).

    Parameters
    ----------
    ctrl
        The controller (its nominal model, gains and structure).
    z1
        Error coordinates of subsystem 1, shape (B, 2n).
    params
        True parameter values by name, arrays of shape (B,).

    Returns
    -------
    ndarray
        ||w1|| per row, shape (B,) [rad or m].
    """
    n = ctrl.n
    q = z1[:, :n] + ctrl.qd
    dq = z1[:, n:]
    w = ctrl.h1(q, dq, params)
    if ctrl.structure == "computed-torque+robust":
        hbar = ctrl.h1(q, dq, ctrl.nominal)
        m = ctrl.model
        d = m.inertia(q, params)
        dbar = m.inertia(q, ctrl.nominal)
        k = np.diagonal(m.stiffness(params), axis1=-2, axis2=-1)
        kh = np.broadcast_to(k, hbar.shape) * hbar
        ie1h = np.einsum("bij,bj->bi", dbar, np.linalg.solve(d, kh[..., None])[..., 0])
        w = w - ie1h / ctrl.kbar
    return np.sqrt(np.einsum("bi,bi->b", w, w))


def w2_norm(ctrl: RobustController, z: Array, params: Mapping[str, Array],
            rates: Mapping[str, Array]) -> Array:
    """||w2||: ||h2|| or ||h2 − (I + E2) h̄2||, h2 with ü1 and dσ/dt (pitfall 2).

    Parameters
    ----------
    ctrl
        The controller.
    z
        Error coordinates z = (z1, z2), shape (B, 4n).
    params
        True parameter values by name, arrays of shape (B,).
    rates
        dσ/dt of the time-varying parameters by name, arrays of shape (B,) [per s].

    Returns
    -------
    ndarray
        ||w2|| per row, shape (B,) [N m or N].
    """
    n2 = 2 * ctrl.n
    z1, z2 = z[:, :n2], z[:, n2:]
    s = state_from_z(ctrl, z1, z2, params, rates)
    w = h2(ctrl, s, z2, params)
    if ctrl.structure == "computed-torque+robust":
        hbar = h2_nominal(ctrl, s, z2)
        j = np.diagonal(ctrl.model.rotor_inertia(params), axis1=-2, axis2=-1)
        w = w - ctrl.jbar / np.broadcast_to(j, hbar.shape) * hbar
    return np.sqrt(np.einsum("bi,bi->b", w, w))


# --------------------------------------------------------------------------------------------
# Search, fit, verify
# --------------------------------------------------------------------------------------------

Ratio = Callable[[Array], Array]


def finite_rows(f: Ratio, x: Array) -> Array:
    """``f(x)`` per row, +inf for the rows where the model meets a value that is not finite
    (a state and a rate at which h1 or h2 overflows: no bounding function bounds it there).

    The model refuses a batch with any non-finite input (:class:`NonFiniteError`); the
    batch is then halved until the rows that fail are alone, so a
    failure costs about 2 log2(B) calls per failing row. Any other refusal is raised.

    Parameters
    ----------
    f
        Rows (B, d) -> values (B,).
    x
        The rows.

    Returns
    -------
    ndarray
        Shape (B,).
    """
    try:
        return np.asarray(f(x), dtype=float)
    except NonFiniteError:      # any other ModelError (shapes, names) is a bug: raised
        if x.shape[0] == 1:
            return np.array([math.inf])
        half = x.shape[0] // 2
        return np.concatenate([finite_rows(f, x[:half]), finite_rows(f, x[half:])])

#: A bounding function that a local maximisation drives past this factor of its largest
#: sampled value is taken to have a pole (or a spike that no sample resolves) on the set.
POLE_FACTOR = 100.0
#: Iterations of that maximisation (ρ is cheap next to ||w||; a pole is approached slowly).
POLE_ITERS = 200


def dominance(w: Array, c: float, rho: Array) -> Array:
    """||w|| / (c |ρ|): the controller uses |ρ| (u1 (23) and u (36) are odd in ρ), so that
    is what has to dominate; 0 where ||w|| = 0, +inf where ρ = 0 < ||w||.

    Parameters
    ----------
    w
        ||w|| per point, shape (B,).
    c
        The factor c1 (17) or c2 (32).
    rho
        The bounding function at the same points, shape (B,).

    Returns
    -------
    ndarray
        The ratio per point, shape (B,); the bound holds where it is <= 1.
    """
    with np.errstate(divide="ignore", invalid="ignore"):
        r = np.asarray(w, dtype=float) / (c * np.abs(np.asarray(rho, dtype=float)))
    return np.where(np.asarray(w) == 0, 0.0, r)


@dataclass(frozen=True)
class RhoSoundness:
    """Whether a bounding function is finite and >= 0 on the set it is checked on."""

    holds: bool
    status: str
    """'proven' (interval arithmetic over the whole set), 'refuted' (a point where ρ < 0 or is
    not finite) or 'undecided' (neither: the check cannot hold)."""
    low: float
    """Proven lower bound ('proven'); else the smallest value found."""
    high: float
    """Proven upper bound ('proven'); else the largest value found."""
    boxes: int
    """Boxes of the interval branch and bound."""
    witness: Mapping[str, Any]
    """Where it fails (empty when it holds)."""
    message: str

    def as_dict(self) -> dict[str, Any]:
        return {"holds": self.holds, "status": self.status, "lower": self.low,
                "upper": self.high, "boxes": self.boxes,
                "method": "interval arithmetic (outward rounded), branch and bound over "
                          "boxes covering the operating ball; samples and local search "
                          "for a counterexample",
                "message": self.message}


#: Budget of the interval branch and bound that proves a bounding function finite and >= 0.
PROOF_BOXES = 20000


def rho_soundness(name: str, rho: RhoFunction, sp: _Space, rng: np.random.Generator,
                  samples: int, starts: int) -> RhoSoundness:
    """Prove ρ finite and >= 0 over the operating ball, or find where it is not.

    The proof: interval enclosures of ρ (:meth:`RhoFunction.enclose`) on boxes that cover the
    ball ||z|| <= radius, split where they cannot decide (:func:`~fjm_verify.interval.
    branch_and_bound_lower`, at most :data:`PROOF_BOXES` boxes). The counterexample hunt:
    the box centres, ``samples`` fresh samples, a local minimisation of ρ from the lowest (a
    sign change) and a maximisation from the highest (a pole: ρ driven past
    :data:`POLE_FACTOR` times its sampled maximum). A ρ neither proven nor refuted is
    'undecided', and the check cannot hold: the certificate does not rest on a bounding
    function it could not show to be one. ρ = 0 is allowed (an exactly known model has
    nothing to dominate); where ||w|| > 0 there the dominance ratio is infinite and fails.

    Parameters
    ----------
    name
        'rho1' or 'rho2', for messages.
    rho
        The bounding function.
    sp
        The sampled space (operating ball of z, parameter box, rate box).
    rng
        Generator of the samples.
    samples
        Fresh samples of the counterexample hunt.
    starts
        Local searches started from the lowest and from the highest samples.

    Returns
    -------
    RhoSoundness
        'proven' (with proven lower and upper bounds), 'refuted' (with a witness) or
        'undecided'; ``holds`` only when proven and below ``limits.MAX_RHO``.
    """
    d = sp.dim_z
    n = d // 2 if rho.subsystem == 1 else d // 4
    radius = sp.radius

    def at(z: Array) -> Array:
        z = np.atleast_2d(z)
        return np.asarray(rho(z[:, : 2 * n], z[:, 2 * n:] if d > 2 * n else None),
                          dtype=float)

    def witness(z: Array) -> dict[str, Any]:
        return {"z": [float(v) for v in z]}

    def fail(status: str, low: float, high: float, boxes: int, z: Array | None, what: str
             ) -> RhoSoundness:
        return RhoSoundness(False, status, low, high, boxes,
                            {} if z is None else witness(z), what)

    # 1. samples (with sigma, as the dominance check draws them; rho depends on z only)
    x = _draw(rng, sp, samples)
    v = at(x[:, :d])
    bad = ~np.isfinite(v) | (v < 0)
    if np.any(bad):
        i = int(np.flatnonzero(bad)[0])
        what = "not finite" if not np.isfinite(v[i]) else f"negative ({v[i]:.6g})"
        return fail("refuted", math.nan, math.nan, 0, x[i, :d],
                    f"{name} must be finite and >= 0 on the whole operating set (it bounds a "
                    f"norm), but it is {what} at a sampled point (witness)")
    high_s = float(v.max())
    if high_s > limits.MAX_RHO:
        i = int(np.argmax(v))
        return fail("refuted", float(v.min()), high_s, 0, x[i, :d],
                    f"{name} reaches {high_s:.6g} on the operating set (witness), beyond the "
                    f"limit {limits.MAX_RHO:g} (docs/limits.md): no actuator realises it"
                    + (" and floating point loses the derivatives of u1" if rho.subsystem == 1
                       else ""))

    # 2. the proof, which also hunts at the box centres
    def inside(lo: Array, hi: Array) -> NDArray[np.bool_]:
        return interval.norm(lo, hi)[0] <= radius

    def contains(z: Array) -> NDArray[np.bool_]:
        return np.sqrt(np.sum(z**2, axis=1)) <= radius

    proof = interval.branch_and_bound_lower(
        rho.enclose, at, -radius * np.ones(d), radius * np.ones(d), inside, contains,
        max_boxes=PROOF_BOXES)
    if proof.status == "proven" and proof.upper > limits.MAX_RHO:
        return fail("undecided", proof.lower, proof.upper, proof.boxes, None,
                    f"{name} is proven finite and >= 0, but only below {proof.upper:.6g}, "
                    f"beyond the limit {limits.MAX_RHO:g} (docs/limits.md; the largest value "
                    f"sampled is {high_s:.6g}): no actuator realises such a bound")
    if proof.status == "proven":
        return RhoSoundness(True, "proven", proof.lower, proof.upper, proof.boxes, {},
                            f"{name} is proven finite and >= 0 on the whole operating set: "
                            f"between {proof.lower:.6g} and {proof.upper:.6g} (interval "
                            f"arithmetic, {proof.boxes} boxes)")
    if proof.status == "refuted":
        assert proof.witness is not None
        return fail("refuted", math.nan, math.nan, proof.boxes, proof.witness,
                    f"{name} must be finite and >= 0 on the whole operating set (it bounds a "
                    f"norm), but it is {proof.value:.6g} at the witness (found by interval "
                    "branch and bound)")

    # 3. undecided: look for a counterexample locally before giving up
    lo = np.concatenate([-radius * np.ones(d), sp.lower, -sp.rate_max])
    hi = np.concatenate([radius * np.ones(d), sp.upper, sp.rate_max])
    k = max(starts, 1)
    order = np.argsort(v, kind="stable")
    nv, nx = maximise_batch(lambda y: -at(_project(sp, y)[:, :d]), x[order[:k]], lo, hi)
    j = int(np.argmax(nv))
    if np.isfinite(nv[j]) and -nv[j] < 0:
        return fail("refuted", float(-nv[j]), high_s, proof.boxes, _project(
            sp, nx[j][None, :])[0, :d], f"{name} must be >= 0 on the whole operating set (it "
            f"bounds a norm), but a local minimisation finds {name} = {-nv[j]:.6g} (witness)")
    pv, px = maximise_batch(lambda y: at(_project(sp, y)[:, :d]), x[order[::-1][:k]], lo, hi,
                            iters=POLE_ITERS)
    j = int(np.argmax(pv))
    if np.isfinite(pv[j]) and pv[j] > POLE_FACTOR * high_s:
        return fail("refuted", math.nan, float(pv[j]), proof.boxes, _project(
            sp, px[j][None, :])[0, :d], f"{name} has a pole or a spike on the operating set: "
            f"a local maximisation drives it to {pv[j]:.6g}, over {POLE_FACTOR:g} times its "
            f"largest sampled value {high_s:.6g} (witness); the theorem needs a continuous "
            f"{name}")
    return fail("undecided", math.nan, math.nan, proof.boxes, None,
                f"{name} could not be shown finite and >= 0 on the whole operating set: "
                f"interval arithmetic did not decide within {proof.boxes} boxes and no "
                f"counterexample was found ({samples} samples, local search); write it so "
                "that each term is evidently >= 0 and finite (norms, squares, abs, sqrt of "
                "such, positive constants), or as a norm_polynomial")


def _max_ratio(ratio: Ratio, sp: _Space, rng: np.random.Generator, samples: int, starts: int,
               chunk: int = 10000) -> tuple[float, Array, bool]:
    """Largest ratio over samples, polished by batched gradient ascent (maximise_batch) from the
    worst ones."""
    best_v = -math.inf
    tops: list[tuple[float, Array]] = []
    done = 0
    while done < samples:
        m = min(chunk, samples - done)
        x = _draw(rng, sp, m)
        v = ratio(x)
        if np.any(np.isnan(v)):
            bad = int(np.flatnonzero(np.isnan(v))[0])
            raise BoundsError("bounding function check: the uncertainty ||w|| is not finite at "
                              f"{_witness(sp, x[bad], 0)}")
        order = np.argsort(-v, kind="stable")[: max(starts, 1)]
        tops.extend((float(v[i]), x[i]) for i in order)
        done += m
    tops.sort(key=lambda t: -t[0])
    tops = tops[: max(starts, 1)]
    best_v, best_x = tops[0]
    sampled_best = best_v
    lo = np.concatenate([-sp.radius * np.ones(sp.dim_z), sp.lower, -sp.rate_max])
    hi = np.concatenate([sp.radius * np.ones(sp.dim_z), sp.upper, sp.rate_max])

    def batch(x: Array) -> Array:
        return ratio(_project(sp, x))

    if starts > 0:
        pv, px = maximise_batch(batch, np.array([t[1] for t in tops[:starts]]), lo, hi)
        k = int(np.argmax(pv))
        if np.isfinite(pv[k]) and pv[k] > best_v:
            best_v, best_x = float(pv[k]), _project(sp, px[k][None, :])[0]
    return best_v, best_x, best_v > sampled_best * (1 + 1e-12)


def _fit_norm_poly(r: Array, target: Array) -> Array:
    """Smallest c >= 0 with sum_k c_k r^k >= target on the samples (LP), or a cruder
    envelope when the LP cannot be solved; ``r`` = ||z||.

    The LP divides each constraint by its target and each column by its largest entry and
    minimises the mean relative overestimate ρ(z_s)/target_s: the raw numbers can span dozens
    of decades (h2 grows like a high power of ||z||). When even the scaled LP fails (HiGHS
    drops entries below its tolerance), the envelope c0 = max target on ||z|| <= 1 and
    c_top = max target / r^top beyond is used: valid on every sample, looser.
    """
    powers = np.stack([r**k for k in range(AUTO_DEGREE + 1)], axis=1)
    keep = (target > 0) & np.isfinite(target)   # where it is not finite, nothing bounds it
    if not np.any(keep):
        return np.zeros(powers.shape[1])
    rows = powers[keep] / target[keep, None]
    col = np.max(rows, axis=0)
    col = np.where(col > 0, col, 1.0)
    a = rows / col
    res = linprog(c=a.mean(axis=0), A_ub=-a, b_ub=-np.ones(a.shape[0]),
                  bounds=[(0, None)] * a.shape[1], method="highs")
    if res.status == 0:
        coeffs = np.asarray(res.x) / col
    else:
        coeffs = np.zeros(powers.shape[1])
        inner = r <= 1.0
        coeffs[0] = float(np.max(target[inner], initial=0.0))
        outer = ~inner
        if np.any(outer):
            coeffs[-1] = float(np.max(target[outer] / r[outer] ** AUTO_DEGREE))
    # the LP is solved to a tolerance: restore exact feasibility on the samples
    fit = powers @ coeffs
    worst = float(np.max(target[keep] / np.maximum(fit[keep], 1e-300)))
    if not np.isfinite(worst):
        raise BoundsError("no 'auto' bounding function of the form sum c_k ||z||^k covers "
                          "the samples (the uncertainty is not finite on the operating set)")
    return coeffs * max(1.0, worst)


def _check(name: str, rho: RhoFunction, source: str, factor: float, ratio: Ratio,
           sp: _Space, *, samples: int, starts: int, seed: int, n: int,
           region: str) -> BoundCheck:
    rng = np.random.default_rng([seed, 7, 1 if name == "rho1" else 2])
    # whether rho is a function fit to bound a norm at all: also when the factor fails (the
    # later stages build u1 from rho1 and must know where it is undefined)
    sound = rho_soundness(name, rho, sp, np.random.default_rng([seed, 7, 9]), samples, starts)
    if factor <= 0:
        msg = (f"{name} cannot satisfy its condition: the factor "
               f"{'1 - sqrt(n) rho_E1' if name == 'rho1' else '1 + lambda_E2'} = {factor:.6g} "
               "is not positive (an assumption fails, at least at the proven end of its "
               "constant's bracket, which the factor uses)")
        if not sound.holds:
            msg += f"; besides, {sound.message}"
        return BoundCheck(name, rho.as_dict(), source, factor, math.inf, False,
                          dict(sound.witness), 0, seed, "not run", region, msg,
                          sound.as_dict())
    if not sound.holds:
        return BoundCheck(name, rho.as_dict(), source, factor, math.inf, False,
                          dict(sound.witness), samples, seed, "not run", region,
                          sound.message + "; the dominance check is not run",
                          sound.as_dict())
    value, x, polished = _max_ratio(ratio, sp, rng, samples, starts)
    holds = value <= 1.0
    msg = (f"max ||w||/(c {name}) = {value:.6g} over {samples} samples"
           + (" and local maximisation" if polished else "")
           + (" <= 1: the bound holds where sampled" if holds
              else f" > 1: {name} is too small at the witness"))
    if not math.isfinite(value):
        msg += (f" (||w{name[-1]}|| is not finite there, or {name} is 0 where it is not: "
                f"no {name} bounds the uncertainty at that state"
                + (" and rate of sigma; a smaller rate bound, or a smaller operating set, "
                   "would change that" if sp.rate_names and name == "rho2" else "") + ")")
    return BoundCheck(name, rho.as_dict(), source, factor, value, holds, _witness(sp, x, n),
                      samples, seed, "optimised" if polished else "sampled", region, msg,
                      sound.as_dict())


def not_run(cause: BoundCheck, name: str, rho: RhoFunction, factor: float, source: str
            ) -> BoundCheck:
    """The check of ``name``, not run because the bounding function of ``cause`` is not one
    (u1 is built from rho1: where rho1 is undefined, so are u1, z2 and h2).

    Parameters
    ----------
    cause
        The failed check of the bounding function the other one depends on (rho1).
    name
        The check that is not run ('rho2').
    rho
        Its bounding function.
    factor
        Its factor (c2).
    source
        'auto' or 'spec'.

    Returns
    -------
    BoundCheck
        A failing check (ratio inf, no samples) whose message names the cause.
    """
    return BoundCheck(name, rho.as_dict(), source,
                      factor, math.inf, False, {}, 0, cause.seed, "not run", cause.region,
                      f"{name} is not verified: {cause.name} is not a bounding function on the "
                      f"operating set ({cause.message})")


def bound_rho1(spec: RobotSpec, ctrl_factory: Callable[[RhoFunction], RobustController],
               factor: float, *, samples: int, starts: int, seed: int,
               given: RhoFunction | None) -> tuple[RhoFunction, BoundCheck]:
    """Fit (when ``given`` is None) and verify rho1 >= ||w1|| / c1 over the operating set.

    ``ctrl_factory(rho1)`` builds the controller with that rho1 (only h1, which does not depend
    on rho1, is evaluated here).

    Parameters
    ----------
    spec
        The validated spec (operating radius, parameter box).
    ctrl_factory
        Builds the controller with a given rho1.
    factor
        c1 = 1 − √n ρ_E1 (17) (1 − ρ_E1 when D is known); <= 0 fails the check unrun.
    samples, starts, seed
        Samples of the fit and of each verification round, local ascents from the worst
        samples, and the seed.
    given
        The spec's rho1; None: fit one ('auto').

    Returns
    -------
    tuple
        The rho1 used (fitted, and re-inflated when a round fails) and its check.
    """
    n = spec.n
    sp = _space(spec, 2 * n, with_rates=False)
    probe = ctrl_factory(given or RhoFunction("norm2-polynomial", 1, (1.0,), n))

    def one(x: Array) -> Array:
        z1, params, _ = _unpack(sp, x)
        return w1_norm(probe, z1, params)

    def wnorm(x: Array) -> Array:
        return finite_rows(one, x)

    region = f"||z1|| <= {sp.radius:g}, sigma in its box"
    if given is None:
        rho, source = _fit(sp, wnorm, 1, n, factor, samples, starts, seed), "auto"
    else:
        rho, source = given, "spec"
    c = factor

    def ratio_of(r: RhoFunction) -> Ratio:
        return lambda x: dominance(wnorm(x), c, r(x[:, : sp.dim_z]))

    return _verify_rounds("rho1", rho, source, factor, ratio_of, sp, samples=samples,
                          starts=starts, seed=seed, n=n, region=region)


def bound_rho2(spec: RobotSpec, ctrl: RobustController, factor: float, *, samples: int,
               starts: int, seed: int, given: RhoFunction | None
               ) -> tuple[RhoFunction, BoundCheck]:
    """Fit (when ``given`` is None) and verify rho2 >= ||w2|| / c2 over the operating set,
    with the rates of time-varying parameters in their rate box.

    Parameters
    ----------
    spec
        The validated spec (operating radius, parameter and rate boxes).
    ctrl
        The controller with the verified rho1.
    factor
        c2 = 1 + λ_E2 (32); <= 0 fails the check unrun.
    samples, starts, seed
        Samples of the fit and of each verification round, local ascents from the worst
        samples, and the seed.
    given
        The spec's rho2; None: fit one ('auto').

    Returns
    -------
    tuple
        The rho2 used (fitted, and re-inflated when a round fails) and its check.
    """
    n = spec.n
    sp = _space(spec, 4 * n, with_rates=True)

    def one(x: Array) -> Array:
        z, params, rates = _unpack(sp, x)
        return w2_norm(ctrl, z, params, rates)

    def wnorm(x: Array) -> Array:
        return finite_rows(one, x)

    region = (f"||z|| <= {sp.radius:g}, sigma in its box"
              + (", |dsigma/dt| <= rate" if sp.rate_names else ""))
    if given is None:
        rho, source = _fit(sp, wnorm, 2, n, factor, samples, starts, seed), "auto"
    else:
        rho, source = given, "spec"
    n2 = 2 * n

    def ratio_of(r: RhoFunction) -> Ratio:
        return lambda x: dominance(wnorm(x), factor, r(x[:, : sp.dim_z][:, :n2],
                                                       x[:, : sp.dim_z][:, n2:]))

    return _verify_rounds("rho2", rho, source, factor, ratio_of, sp, samples=samples,
                          starts=starts, seed=seed, n=n, region=region)


#: Rounds of re-inflation an 'auto' bound gets when a fresh verification set still finds a
#: ratio above 1 (each round draws new samples; the reported check is the last round's).
AUTO_ROUNDS = 3


def _verify_rounds(name: str, rho: RhoFunction, source: str, factor: float,
                   ratio_of: Callable[[RhoFunction], Ratio], sp: _Space, *, samples: int,
                   starts: int, seed: int, n: int, region: str
                   ) -> tuple[RhoFunction, BoundCheck]:
    """Verify ``rho`` on fresh samples; an 'auto' rho that fails is inflated and re-verified
    on new samples, at most :data:`AUTO_ROUNDS` times. A spec's rho is verified once."""
    rounds = AUTO_ROUNDS if source == "auto" else 1
    for k in range(rounds):
        chk = _check(name, rho, source, factor, ratio_of(rho), sp, samples=samples,
                     starts=starts, seed=seed + 1000 * (k + 1), n=n, region=region)
        if chk.holds or k == rounds - 1 or not math.isfinite(chk.ratio):
            break
        rho = RhoFunction(rho.kind, rho.subsystem,
                          tuple(float(v) * chk.ratio * AUTO_MARGIN for v in rho.data), rho.n,
                          rho.constants)
    if source == "auto" and k > 0:
        chk = BoundCheck(chk.name, rho.as_dict(), chk.source, chk.factor, chk.ratio, chk.holds,
                         chk.witness, chk.samples, chk.seed, chk.method, chk.region,
                         chk.message + f" (after {k} re-inflation(s) on fresh samples)",
                         chk.soundness)
    return rho, chk


def _fit(sp: _Space, wnorm: Ratio, subsystem: int, n: int, factor: float, samples: int,
         starts: int, seed: int) -> RhoFunction:
    """'auto': LP fit of ||w||/c on samples, inflated by the worst ratio on fresh samples."""
    c = factor if factor > 0 else 1.0
    rng = np.random.default_rng([seed, 11, subsystem])
    x = _draw(rng, sp, samples)
    z = x[:, : sp.dim_z]
    r = np.sqrt(np.einsum("bi,bi->b", z, z))
    coeffs = _fit_norm_poly(r, wnorm(x) / c)
    rho = RhoFunction("norm-polynomial", subsystem, tuple(float(v) for v in coeffs), n)

    def ratio(x: Array) -> Array:
        zz = x[:, : sp.dim_z]
        if subsystem == 1:
            return dominance(wnorm(x), c, rho(zz))
        return dominance(wnorm(x), c, rho(zz[:, : 2 * n], zz[:, 2 * n:]))

    worst, _, _ = _max_ratio(ratio, sp, np.random.default_rng([seed, 13, subsystem]),
                             samples, starts)
    # where ||w|| is not finite no inflation helps: the verification reports it
    scale = AUTO_MARGIN * (max(1.0, worst) if math.isfinite(worst) else 1.0)
    return RhoFunction("norm-polynomial", subsystem, tuple(float(v) * scale for v in coeffs), n)
