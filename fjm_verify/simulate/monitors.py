"""Monitors along simulated trajectories, evaluated with the TRUE σ(t) and dσ/dt.

The analysis rests on three inequalities; a simulation can catch each one failing:

* ``h1-bound``: ||w1|| <= c1 ρ1(z1), the condition (17)/(19) on ρ1 (w1 = h1 for the paper's
  robust-only structure, the residual h1 − (I + E1)h̄1 with computed torque);
* ``h2-bound``: ||w2|| <= c2 ρ2(z), the condition (32)/(34) on ρ2, with ü1 and dσ/dt;
* ``lyapunov-decrease``: V̇ <= −γ3 ||z||² + ε̄, inequality (55), with V̇ computed along the true
  motion (V̇ = 2 z1ᵀP1 ż1 + 2 z2ᵀP2 ż2, ż from the plant and the torque actually applied);
* ``operating-set``: ||z(t)|| <= z_radius, the region where the bounding functions are claimed
  (THEORY.md pitfall 4); outside it the first two monitors prove nothing either way;
* ``level-set``: V(z(t)) <= the level the certificate says V never exceeds from the initial
  set (its uniform bound ||z(t)|| <= d and the joints' reach in 'configuration-range' follow
  from it), at every point wherever it is.

The first three count a violation only inside the operating set. A violation is a finding
(scenario, time, state, σ), never an exception. The monitors are evaluated at the output
points of the trajectories (the integrator lands on them exactly); a violation between two
output points can be missed, the certificate says so.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from ..bounding_functions import w1_norm, w2_norm
from ..control import RobustController, link_jerk
from ..errors import ModelError
from .closedloop import lyapunov_value
from .core import POST_CHUNK, InitialBox, Trajectories
from .signals import rows_of

if TYPE_CHECKING:
    from ..model import RobotModel

Array = NDArray[np.float64]

#: Relative slack of the V̇ monitor: V̇ comes from finite-difference derivatives of u1.
VDOT_RTOL = 1e-5

#: Relative slack of the level-set monitor (V is a quadratic form of the simulated state).
LEVEL_RTOL = 1e-9

#: The monitors evaluated at every simulated point (the others inside the operating set only).
EVERYWHERE = frozenset({"operating-set", "level-set"})


def where_of(name: str) -> str:
    """Where the monitor ``name`` counts its points, as its note says it."""
    return "simulated" if name in EVERYWHERE else "inside the operating set"


@dataclass(frozen=True)
class Guarantee:
    """What Theorem 1 promises for the design simulated (inputs from the bounds and Lyapunov
    stages; P1 and P2 are the controller's own)."""

    d_z: float
    """Ultimate bound d̄_z of (59) on ||z||; inf when no bound is certified."""
    T_z: float
    """Time after which ||z(t)|| <= d̄_z is guaranteed from the initial set; inf if none."""
    R_z: float = math.inf
    """R_z = sqrt(ε̄/γ3) of (59)."""
    gamma1: float = math.nan
    """γ1 = min λ_min(P1, P2)."""
    gamma2: float = math.nan
    """γ2 = max λ_max(P1, P2)."""
    gamma3: float = 0.0
    """γ3 of (55); <= 0 when (54) fails."""
    eps_bar: float = 0.0
    """ε̄ of (56)."""
    c1: float = 1.0
    """Factor of the ρ1 condition: 1 − √n ρ_E1 (1 − ρ_E1 when D is known)."""
    c2: float = 1.0
    """Factor of the ρ2 condition: 1 + λ_E2."""
    z_radius: float = math.inf
    """Radius of the operating set ||z|| <= z_radius."""
    v_level: float = math.inf
    """The level V = z1'P1 z1 + z2'P2 z2 never exceeds from the initial set (gamma1 times the
    square of the uniform bound that 'operating-region' and 'configuration-range' rest on);
    inf when none is claimed."""
    source: str = "given"
    """Where the numbers come from (e.g. 'lyapunov stage, young-46')."""
    time_constant: float = 0.0
    """Slowest closed-loop time constant of the nominal design [s]
    (:meth:`~fjm_verify.lyapunov.Gains.slowest_time_constant`); the horizon must cover
    :data:`~fjm_verify.limits.MIN_HORIZON_TIME_CONSTANTS` of them for 'simulation-uub' to
    hold (0: no requirement)."""


@dataclass(frozen=True)
class Finding:
    """One monitored point: where an inequality failed (or came closest to failing)."""

    scenario: int
    """Index of the scenario in the simulated batch."""
    method: str
    """How the scenario was generated."""
    t: float
    """Time [s]."""
    value: float
    """Left-hand side (||w||, or V̇)."""
    bound: float
    """Right-hand side (c ρ, or −γ3||z||² + ε̄)."""
    state: dict[str, list[float]]
    """x = (q, q̇, θ, θ̇) at t."""
    sigma: dict[str, float]
    """True σ(t)."""
    znorm: float
    """||z(t)||."""


@dataclass(frozen=True)
class MonitorResult:
    """One inequality checked along every trajectory."""

    name: str
    """'h1-bound', 'h2-bound', 'lyapunov-decrease' or 'operating-set'."""
    inequality: str
    """The inequality, in words."""
    points: int
    """Points evaluated (finite output points of every scenario)."""
    inside: int
    """Of those, points inside the operating set (where the inequality is claimed)."""
    violations: int
    """Points inside the operating set where the inequality fails."""
    scenarios: int
    """Scenarios with at least one violation."""
    worst_ratio: float
    """Largest value/bound (bound-monitors) or largest excess value − bound (V̇), inside."""
    holds: bool
    """No violation inside the operating set (and the bound is meaningful)."""
    first: Finding | None
    """The earliest violation (None when it holds)."""
    worst: Finding | None
    """The point of :attr:`worst_ratio`."""
    note: str
    """What was found, in one sentence."""
    applicable: bool = True
    """False when the inequality cannot hold by construction (its factor c <= 0)."""


@dataclass(frozen=True)
class MonitorReport:
    """All monitors of one batch of trajectories."""

    monitors: tuple[MonitorResult, ...]
    """The monitors, in the order of the module docstring."""
    sampling: str
    """Where the monitors were evaluated."""

    @property
    def holds(self) -> bool:
        return all(m.holds for m in self.monitors)

    def get(self, name: str) -> MonitorResult:
        for m in self.monitors:
            if m.name == name:
                return m
        raise KeyError(name)


def _undefined_as_nan(fn: Callable[[NDArray[np.intp]], Array], size: int) -> Array:
    """``fn(rows)`` for rows 0..size-1, where a row whose evaluation meets a non-finite
    intermediate (the model refuses it: a bounding function that overflows, u1 undefined
    there) gives NaN, which the monitors count as a violation; the rows are found by
    bisection, so a few such rows cost a few extra evaluations."""
    def go(sel: NDArray[np.intp]) -> Array:
        try:
            return np.asarray(fn(sel), dtype=float)
        except ModelError:
            if sel.size <= 1:
                return np.full(sel.size, np.nan)
            half = sel.size // 2
            return np.concatenate([go(sel[:half]), go(sel[half:])])

    return go(np.arange(size))


def _w1_rows(ctrl: RobustController, z1: Array, params: Mapping[str, Any], size: int,
             k: NDArray[np.intp]) -> Array:
    return w1_norm(ctrl, z1[k], rows_of(params, k, size))


def _w2_rows(ctrl: RobustController, z: Array, params: Mapping[str, Any],
             rates: Mapping[str, Any], size: int, k: NDArray[np.intp]) -> Array:
    return w2_norm(ctrl, z[k], rows_of(params, k, size), rows_of(rates, k, size))


def _vdot_of(ctrl: RobustController, mdl: Any, x: Array, z: Array, u: Array, ddq: Array,
             params: Mapping[str, Any], rates: Mapping[str, Any], size: int,
             k: NDArray[np.intp]) -> Array:
    return _vdot_rows(ctrl, mdl, x[k], z[k], u[k], ddq[k], rows_of(params, k, size),
                      rows_of(rates, k, size))


def _finding(traj: Trajectories, box: InitialBox | None, row: int, value: float, bound: float,
             sigma_names: tuple[str, ...], sigma: Array, znorm: float) -> Finding:
    n_out = traj.t.size
    s, k = divmod(int(row), n_out)
    x = traj.state()[s, k]
    n = x.size // 4
    state = (box.describe(x) if box is not None else
             {"q": x[:n].tolist(), "dq": x[n:2 * n].tolist(), "theta": x[2 * n:3 * n].tolist(),
              "dtheta": x[3 * n:].tolist()})
    return Finding(scenario=s, method=traj.scenarios.method[s], t=float(traj.t[k]),
                   value=float(value), bound=float(bound), state=state,
                   sigma={nm: float(v) for nm, v in zip(sigma_names, sigma, strict=True)},
                   znorm=float(znorm))


def _summarise(name: str, text: str, traj: Trajectories, box: InitialBox | None,
               rows: NDArray[np.int64], inside: NDArray[np.bool_], value: Array, bound: Array,
               ratio: Array, violated: NDArray[np.bool_], sig: Array,
               znorm: Array, meaningful: bool, why_not: str) -> MonitorResult:
    names = traj.scenarios.signals.box.names
    n_out = traj.t.size
    bad = violated & inside
    nv = int(bad.sum())
    scen = np.unique(rows[bad] // n_out) if nv else np.zeros(0, dtype=np.int64)
    r_in = np.where(inside & np.isfinite(ratio), ratio, -math.inf)
    worst = first = None
    worst_ratio = float(r_in.max()) if r_in.size and np.isfinite(r_in.max()) else math.nan
    if r_in.size and np.isfinite(r_in.max()):
        i = int(np.argmax(r_in))
        worst = _finding(traj, box, int(rows[i]), value[i], bound[i], names, sig[i], znorm[i])
    if nv:
        times = traj.t[rows[bad] % n_out]
        j = np.flatnonzero(bad)[int(np.argmin(times))]
        first = _finding(traj, box, int(rows[j]), value[j], bound[j], names, sig[j], znorm[j])
    holds = meaningful and nv == 0
    if not meaningful:
        note = why_not
    elif nv:
        assert first is not None
        note = (f"violated at {nv} of {int(inside.sum())} points in {scen.size} scenario(s); "
                f"first at t = {first.t:.4g} s in scenario {first.scenario} "
                f"({first.method})")
    else:
        note = f"holds at all {int(inside.sum())} points {where_of(name)}"
    return MonitorResult(name, text, int(rows.size), int(inside.sum()), nv, int(scen.size),
                         worst_ratio, holds, first, worst, note, meaningful)


def _vdot_rows(ctrl: RobustController, mdl: Any, x: Array, z: Array, u: Array, ddq: Array,
               params: Mapping[str, Array], rates: Mapping[str, Array]) -> Array:
    """V̇ = 2 z1ᵀP1 ż1 + 2 z2ᵀP2 ż2 along the true motion at rows of states ``x``.

    ż1 = (q̇, q̈); ż2 = (θ̇ − u̇1, θ̈ − ü1) with θ̈ from the torque actually applied and the true
    K, J, and ü1 along the true motion (q⃛ including dσ/dt).
    """
    n = x.shape[1] // 4
    q, dq, th, dth = x[:, :n], x[:, n:2 * n], x[:, 2 * n:3 * n], x[:, 3 * n:]
    b = x.shape[0]
    k = np.broadcast_to(np.diagonal(mdl.stiffness(params), axis1=-2, axis2=-1), (b, n))
    j = np.broadcast_to(np.diagonal(mdl.rotor_inertia(params), axis1=-2, axis2=-1), (b, n))
    ddth = (u - k * (th - q)) / j
    jerk = link_jerk(mdl, q, dq, th, dth, ddq, params, rates)
    u1d = ctrl.u1_dot(q, dq, ddq)
    u1dd = ctrl.u1_ddot(q, dq, ddq, jerk)
    z1, z2 = z[:, :2 * n], z[:, 2 * n:]
    dz1 = np.concatenate([dq, ddq], axis=1)
    dz2 = np.concatenate([dth - u1d, ddth - u1dd], axis=1)
    return 2.0 * (np.einsum("bi,ij,bj->b", z1, ctrl.P1, dz1)
                  + np.einsum("bi,ij,bj->b", z2, ctrl.P2, dz2))


def lyapunov_derivative(traj: Trajectories, ctrl: RobustController, model: RobotModel | None = None
                        ) -> Array:
    """V̇ along the trajectories at their output points, (S, T) (NaN where not finite).

    Parameters
    ----------
    traj
        Trajectories simulated with ``ctrl``, with z.
    ctrl
        The robust controller (P1, P2, u1 and its derivatives).
    model
        The dynamics; None: the controller's.

    Returns
    -------
    ndarray
        V̇ per scenario and output time, shape (S, T).
    """
    if traj.z is None:
        raise ValueError("lyapunov_derivative: the trajectories carry no error coordinates z")
    mdl = model if model is not None else ctrl.model
    s_count, n_out, n = traj.q.shape
    x = traj.state().reshape(-1, 4 * n)
    z = traj.z.reshape(-1, 4 * n)
    u = traj.u.reshape(-1, n)
    ddq = traj.ddq.reshape(-1, n)
    rows = np.flatnonzero(np.isfinite(x).all(axis=1) & np.isfinite(z).all(axis=1)
                          & np.isfinite(u).all(axis=1) & np.isfinite(ddq).all(axis=1))
    tt = np.tile(traj.t, s_count)[rows]
    idx = np.repeat(np.arange(s_count), n_out)[rows]
    out = np.full(s_count * n_out, np.nan)
    bank = traj.scenarios.signals
    with np.errstate(all="ignore"):
        for start in range(0, rows.size, POST_CHUNK):
            sl = slice(start, min(rows.size, start + POST_CHUNK))
            r = rows[sl]
            out[r] = _vdot_rows(ctrl, mdl, x[r], z[r], u[r], ddq[r],
                                bank.params(tt[sl], idx[sl]), bank.param_rates(tt[sl], idx[sl]))
    return out.reshape(s_count, n_out)


def monitor(traj: Trajectories, ctrl: RobustController, guarantee: Guarantee, *,
            model: RobotModel | None = None, box: InitialBox | None = None,
            progress: Callable[[str], None] | None = None) -> MonitorReport:
    """Evaluate the five monitors along ``traj`` (simulated with the robust controller ``ctrl``).

    Parameters
    ----------
    traj
        Trajectories from :func:`fjm_verify.simulate.simulate` with z available.
    ctrl
        The robust controller of the design (its u1, ρ1, ρ2, P1, P2).
    guarantee
        c1, c2, γ3, ε̄ and the operating-set radius.
    model
        The dynamics (default: the controller's).
    box
        The initial box, only to describe states in findings.
    progress
        Progress messages.

    Returns
    -------
    MonitorReport
        The five monitors with their worst findings, and where they were evaluated.
    """
    if traj.z is None:
        raise ValueError("monitor: the trajectories carry no error coordinates z")
    say = progress or (lambda msg: None)
    mdl = model if model is not None else ctrl.model
    s_count, n_out = traj.q.shape[:2]
    n = traj.q.shape[-1]
    x = traj.state().reshape(-1, 4 * n)
    z = traj.z.reshape(-1, 4 * n)
    u = traj.u.reshape(-1, n)
    ddq = traj.ddq.reshape(-1, n)
    ok = (np.isfinite(x).all(axis=1) & np.isfinite(z).all(axis=1) & np.isfinite(u).all(axis=1)
          & np.isfinite(ddq).all(axis=1))
    rows = np.flatnonzero(ok)
    tt = np.tile(traj.t, s_count)[rows]
    idx = np.repeat(np.arange(s_count), n_out)[rows]
    bank = traj.scenarios.signals
    m = rows.size
    w1 = np.full(m, np.nan)
    w2 = np.full(m, np.nan)
    r1 = np.full(m, np.nan)
    r2 = np.full(m, np.nan)
    vdot = np.full(m, np.nan)
    sig = np.zeros((m, bank.box.size))
    zn = np.sqrt(np.einsum("bi,bi->b", z[rows], z[rows]))
    say(f"monitors: {m} points of {s_count} trajectories")
    with np.errstate(all="ignore"):
        for start in range(0, m, POST_CHUNK):
            sl = slice(start, min(m, start + POST_CHUNK))
            r = rows[sl]
            params = bank.params(tt[sl], idx[sl])
            rates = bank.param_rates(tt[sl], idx[sl])
            sig[sl] = bank.values(tt[sl], idx[sl])
            zz = z[r]
            z1, z2 = zz[:, :2 * n], zz[:, 2 * n:]
            b = r.size
            w1[sl] = _undefined_as_nan(functools.partial(_w1_rows, ctrl, z1, params, b), b)
            r1[sl] = ctrl.rho1(z1)
            w2[sl] = _undefined_as_nan(functools.partial(_w2_rows, ctrl, zz, params, rates, b),
                                       b)
            r2[sl] = ctrl.rho2(z1, z2)
            vdot[sl] = _undefined_as_nan(functools.partial(
                _vdot_of, ctrl, mdl, x[r], zz, u[r], ddq[r], params, rates, b), b)
    zr = z[rows]
    v = lyapunov_value(ctrl.P1, ctrl.P2, zr[:, :2 * n], zr[:, 2 * n:])
    g = guarantee
    inside = zn <= g.z_radius
    c1, c2 = g.c1, g.c2
    b1 = c1 * r1
    b2 = c2 * r2
    with np.errstate(all="ignore"):
        ratio1 = np.where(c1 > 0, w1 / b1, w1 / r1)
        ratio2 = np.where(c2 > 0, w2 / b2, w2 / r2)
    viol1 = ~(w1 <= b1)
    viol2 = ~(w2 <= b2)
    with np.errstate(all="ignore"):      # inf/NaN where u1 is undefined: violations
        vbound = -g.gamma3 * zn**2 + g.eps_bar
        slack = VDOT_RTOL * (np.abs(vdot) + np.abs(g.gamma3) * zn**2 + abs(g.eps_bar)) + 1e-12
        excess = vdot - vbound
        violv = ~(excess <= slack)
    names = ("h1-bound", "h2-bound")
    with np.errstate(invalid="ignore"):   # V = inf against no claimed level (inf): NaN
        level_ratio = v / g.v_level if g.v_level > 0 else v
    out = [
        _summarise(names[0], "||w1|| <= c1 rho1(z1) (17), (19)", traj, box, rows, inside, w1,
                   b1, ratio1, viol1, sig, zn, c1 > 0,
                   f"cannot hold: c1 = 1 - sqrt(n) rho_E1 = {c1:.6g} <= 0 (Assumption 2 "
                   "fails); worst_ratio is ||w1|| / rho1"),
        _summarise(names[1], "||w2|| <= c2 rho2(z) (32), (34)", traj, box, rows, inside, w2,
                   b2, ratio2, viol2, sig, zn, c2 > 0,
                   f"cannot hold: c2 = 1 + lambda_E2 = {c2:.6g} <= 0 (Assumption 3 fails); "
                   "worst_ratio is ||w2|| / rho2"),
        _summarise("lyapunov-decrease", "dV/dt <= -gamma3 ||z||^2 + eps_bar (55)", traj, box,
                   rows, inside, vdot, vbound, excess, violv, sig, zn, True, ""),
        _summarise("operating-set", f"||z(t)|| <= z_radius = {g.z_radius:g}", traj, box, rows,
                   np.ones(m, dtype=bool), zn, np.full(m, g.z_radius),
                   zn / g.z_radius if g.z_radius > 0 else zn, ~inside, sig, zn, True, ""),
        _summarise("level-set", f"V(z(t)) <= {g.v_level:.6g}, the level of the uniform bound"
                   if math.isfinite(g.v_level) else
                   "V(z(t)) <= inf: no uniform bound is claimed (condition (54) fails)",
                   traj, box, rows, np.ones(m, dtype=bool), v, np.full(m, g.v_level),
                   level_ratio, ~(v <= g.v_level * (1.0 + LEVEL_RTOL)), sig, zn, True, ""),
    ]
    sampling = (f"at the {n_out} output points of each of {s_count} trajectories "
                f"(every {traj.t[1] - traj.t[0]:.4g} s); not between them")
    return MonitorReport(tuple(out), sampling)
