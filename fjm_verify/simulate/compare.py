"""The seed paper's comparison (§V, Figs 2-7): robust control against feedback linearisation.

Both controllers run on the same true plant (the spec's own σ(t) when it has variations,
mid-range values otherwise) from the same initial states (the vertices of the spec's initial
set, at most :data:`MAX_INITIAL`). Reported per controller: the steady-state error (largest
|q_i − q_d,i| over the last 20 % of the horizon) and the settling time (first time after which
max_i |q_i − q_d,i| stays within 2 % of its initial value), with the worst over the initial
states. The paper's claim -- robust control gives a smaller settling time AND a smaller
steady-state error than feedback linearisation -- reproduces when both hold for the worst
initial state. The figure data (one initial state, the first vertex) follow the layout of
``figures.comparison`` in docs/certificate.md.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from ..bounding_functions import w2_norm
from ..control import RobustController, link_acceleration
from ..feedback_linearisation import FeedbackLinearisation, build_baseline
from ..spec import RobotSpec
from . import signals as sg
from .closedloop import error_coordinates
from .core import Scenarios, Trajectories, combine, initial_box, settle_metrics, simulate
from .core import plain_number as _num
from .integrator import IntegratorOptions

if TYPE_CHECKING:
    from ..model import RobotModel

Array = NDArray[np.float64]
Progress = Callable[[str], None]

#: Most initial states of the comparison.
MAX_INITIAL = 4
#: Points of the figure series (docs/certificate.md asks for at most 1000).
FIGURE_POINTS = 201
#: Settling band, relative to the initial error.
BAND_REL = 0.02
#: Fraction of the horizon over which the steady-state error is taken.
TAIL = 0.2


@dataclass(frozen=True)
class ControllerPerformance:
    """How one controller did on the comparison scenarios."""

    controller: str
    """'robust' or 'feedback-linearisation'."""
    label: str
    """Legend text."""
    status: tuple[str, ...]
    """Integrator status per initial state."""
    steady_state_error: float
    """Worst over the initial states of max_{t in the last 20 %} max_i |q_i − q_d,i| [rad]."""
    steady_state_errors: tuple[float, ...]
    """Per initial state."""
    settling_time: float
    """Worst settling time [s] (inf: some run did not settle within the horizon)."""
    settling_times: tuple[float, ...]
    """Per initial state."""
    bands: tuple[float, ...]
    """Settling band per initial state (2 % of max_i |e_i(0)|)."""
    peak_torque: float
    """max |u_i(t)| over the runs [N m]."""
    rms_torque: float
    """RMS of u over the runs [N m]."""
    wall: float
    """Integration wall time [s]."""

    def as_dict(self) -> dict[str, Any]:
        return {"controller": self.controller, "label": self.label, "status": list(self.status),
                "steady_state_error": _num(self.steady_state_error),
                "steady_state_errors": [_num(v) for v in self.steady_state_errors],
                "settling_time": _num(self.settling_time),
                "settling_times": [_num(v) for v in self.settling_times],
                "settling_band": [_num(v) for v in self.bands],
                "peak_torque": _num(self.peak_torque), "rms_torque": _num(self.rms_torque),
                "wall_s": self.wall}


@dataclass(frozen=True)
class Comparison:
    """Robust control against the feedback-linearisation baseline on one spec."""

    scenario: str
    """What was simulated (true σ(t), initial states), in words."""
    initial_states: tuple[Mapping[str, list[float]], ...]
    """The initial states."""
    assumptions: tuple[str, ...]
    """Choices the paper leaves open (ρ2, the initial state, gains of the baseline, ...)."""
    robust: ControllerPerformance
    """The robust controller (the design under test)."""
    baseline: ControllerPerformance
    """Feedback linearisation on the nominal model."""
    claim: str
    """The paper's claim, as tested."""
    reproduces: bool
    """Whether the claim holds here (smaller settling time and steady-state error)."""
    verdict: str
    """One paragraph: what was found, under which assumptions."""
    t: Array = field(repr=False)
    """Figure time grid (T,)."""
    series: Mapping[str, Mapping[str, Array]] = field(repr=False)
    """Per controller ('robust', 'baseline') the (n, T) series q_err, dq, theta_err, dtheta, u
    of the first initial state."""

    def as_dict(self) -> dict[str, Any]:
        """The certificate's ``simulation.baseline`` block (without the series)."""
        return {"scenario": self.scenario, "initial_states": [dict(x) for x in
                                                              self.initial_states],
                "assumptions": list(self.assumptions), "robust": self.robust.as_dict(),
                "baseline": self.baseline.as_dict(), "claim": self.claim,
                "reproduces": self.reproduces, "verdict": self.verdict}

    def figure(self) -> dict[str, Any]:
        """``figures.comparison`` of docs/certificate.md (plain lists, NaN as null)."""
        def lst(a: Array) -> list[Any]:
            return [[None if not math.isfinite(v) else float(v) for v in row] for row in a]

        out: dict[str, Any] = {
            "t": [float(v) for v in self.t], "scenario": self.scenario,
            "units": {"q_err": "rad", "dq": "rad/s", "theta_err": "rad", "dtheta": "rad/s",
                      "u": "N m"},
        }
        labels = {"robust": self.robust.label, "baseline": self.baseline.label}
        for name, s in self.series.items():
            out[name] = {"label": labels[name]} | {k: lst(v) for k, v in s.items()}
        return out


def _evaluate(traj: Trajectories, qd: Array, label: str) -> ControllerPerformance:
    err = traj.q - qd
    e_ss, t_s, band = settle_metrics(traj.t, err, band_rel=BAND_REL, tail=TAIL)
    failed = np.array([s != "ok" for s in traj.status])
    e_ss = np.where(failed, math.inf, e_ss)
    t_s = np.where(failed, math.inf, t_s)
    u = traj.u
    fin = np.isfinite(u)
    peak = float(np.max(np.abs(u[fin]))) if fin.any() else math.nan
    rms = float(np.sqrt(np.mean(u[fin] ** 2))) if fin.any() else math.nan
    return ControllerPerformance(
        controller=traj.controller, label=label, status=traj.status,
        steady_state_error=float(np.max(e_ss)), steady_state_errors=tuple(float(v) for v in e_ss),
        settling_time=float(np.max(t_s)), settling_times=tuple(float(v) for v in t_s),
        bands=tuple(float(v) for v in band), peak_torque=peak, rms_torque=rms,
        wall=traj.integrator.wall)


def _theta_d(spec: RobotSpec, model: RobotModel, traj: Trajectories) -> Array:
    """θ_d(t) = q_d + K(σ(t))⁻¹ G(q_d, σ(t)): the motor position holding q_d at rest with the
    true parameters, (S, T, n)."""
    s_count, n_out, n = traj.q.shape
    t = np.tile(traj.t, s_count)
    idx = np.repeat(np.arange(s_count), n_out)
    params = traj.scenarios.signals.params(t, idx)
    qd = np.broadcast_to(np.asarray(spec.setpoint, dtype=float), (t.size, n))
    g = model.gravity(qd, params)
    k = np.broadcast_to(np.diagonal(model.stiffness(params), axis1=-2, axis2=-1), (t.size, n))
    return (qd + g / k).reshape(s_count, n_out, n)


def compare_with_baseline(spec: RobotSpec, robust: RobustController, *,
                          model: RobotModel | None = None,
                          baseline: FeedbackLinearisation | None = None,
                          initial: Sequence[Sequence[float]] | None = None,
                          options: IntegratorOptions | None = None,
                          assumptions: Sequence[str] = (),
                          progress: Progress | None = None) -> Comparison:
    """Simulate the robust controller and the feedback-linearisation baseline (§V).

    Parameters
    ----------
    spec
        The spec (plant, σ(t), setpoint, initial set, horizon).
    robust
        The robust controller of the design under test.
    model
        The dynamics (default: the controller's).
    baseline
        The baseline; None: :func:`fjm_verify.feedback_linearisation.build_baseline` with
        its default poles.
    initial
        Initial states in the initial box's unit coordinates (each (4n,) in [-1, 1]); None:
        its vertices (at most :data:`MAX_INITIAL`).
    options
        Integrator settings (default rtol 1e-4, atol 1e-6).
    assumptions
        Extra statements for the report (e.g. how ρ2 was chosen); the function adds its own.
    progress
        Progress messages.

    Returns
    -------
    Comparison
        Both controllers' trajectories on the same scenarios, their measures, and the
        statements (``setup``, ``assumptions``) the report repeats.
    """
    say = progress or (lambda msg: None)
    mdl = model if model is not None else robust.model
    fl = baseline if baseline is not None else build_baseline(spec, mdl)
    box = sg.param_box(spec)
    ini = initial_box(spec)
    if initial is None:
        u0, _ = ini.vertices(MAX_INITIAL, np.random.default_rng(0))
        u0 = u0[:MAX_INITIAL]
    else:
        u0 = np.atleast_2d(np.asarray(initial, dtype=float))
    x0 = ini.state(u0)
    count = x0.shape[0]
    has_variation = any(v is not None for v in box.variation)
    bank = sg.concat([sg.spec_variation(box)] * count)
    sc = Scenarios(x0, bank, ("comparison",) * count)
    opts = options or IntegratorOptions(rtol=1e-4, atol=1e-6)
    horizon = float(spec.doc.verification.horizon)
    outputs = FIGURE_POINTS
    say(f"comparison: robust controller and feedback linearisation, {count} initial "
        f"state(s) each, {horizon:g} s")
    both = combine([sc, sc])
    tr = simulate(spec, both, [robust, fl], assign=np.repeat([0, 1], count), model=mdl,
                  options=opts, outputs=outputs, z_controller=robust, progress=say)
    tr_r = tr.take(np.arange(count))
    tr_b = tr.take(np.arange(count, 2 * count))
    qd = np.asarray(spec.setpoint, dtype=float)
    lab_r = f"robust control (23), (36), {robust.structure}"
    lab_b = "feedback linearisation (nominal model)"
    pr = _evaluate(tr_r, qd, lab_r)
    pb = _evaluate(tr_b, qd, lab_b)
    series: dict[str, dict[str, Array]] = {}
    for name, tr in (("robust", tr_r), ("baseline", tr_b)):
        th_d = _theta_d(spec, mdl, tr)
        series[name] = {"q_err": (tr.q[0] - qd).T, "dq": tr.dq[0].T,
                        "theta_err": (tr.theta[0] - th_d[0]).T, "dtheta": tr.dtheta[0].T,
                        "u": tr.u[0].T}
    sigma_text = ("the spec's own variation expressions (other uncertain parameters at "
                  "mid-range)" if has_variation else "uncertain parameters at mid-range")
    init_desc = tuple(ini.describe(x) for x in x0)
    scenario = (f"true parameters: {sigma_text}; {count} initial state(s) at the vertices of "
                f"the spec's initial set, at rest; horizon {horizon:g} s; information model "
                f"'{tr_r.information}'")
    own = [
        "the paper does not state its initial state: the comparison starts from the vertices "
        "of the spec's initial set (controller.region.initial)",
        f"the baseline's poles (the paper gives none): {_poles_text(fl)}; it uses the nominal "
        "parameters only",
        f"steady-state error: max |q_i - q_d,i| over the last {TAIL:.0%} of the horizon; "
        f"settling time: first time after which max_i |q_i - q_d,i| stays within "
        f"{BAND_REL:.0%} of its initial value",
    ]
    claim = ("robust control achieves a smaller settling time and a smaller steady-state error "
             "than feedback linearisation, which leaves a large steady-state error under 20 % "
             "uncertainty (section V)")
    smaller_ess = pr.steady_state_error < pb.steady_state_error
    smaller_ts = pr.settling_time < pb.settling_time
    reproduces = bool(smaller_ess and smaller_ts)
    verdict = _verdict(pr, pb, smaller_ess, smaller_ts, reproduces)
    return Comparison(scenario=scenario, initial_states=init_desc,
                      assumptions=tuple(assumptions) + tuple(own), robust=pr, baseline=pb,
                      claim=claim, reproduces=reproduces, verdict=verdict, t=tr_r.t,
                      series=series)


def _poles_text(fl: FeedbackLinearisation) -> str:
    rows = []
    for i, p in enumerate(fl.poles):
        vals = ", ".join(f"{v.real:.4g}" + (f"{v.imag:+.4g}j" if abs(v.imag) > 1e-12 else "")
                         for v in p)
        rows.append(f"joint {i + 1}: {vals}")
    return "; ".join(rows)


def _fmt(v: float, unit: str) -> str:
    return f"{v:.4g} {unit}" if math.isfinite(v) else "not reached"


def _verdict(pr: ControllerPerformance, pb: ControllerPerformance, smaller_ess: bool,
             smaller_ts: bool, reproduces: bool) -> str:
    head = "The paper's claim reproduces" if reproduces else "The paper's claim does NOT reproduce"
    parts = [
        f"{head}: steady-state error {pr.steady_state_error:.4g} rad (robust) vs "
        f"{pb.steady_state_error:.4g} rad (feedback linearisation); settling time "
        f"{_fmt(pr.settling_time, 's')} (robust) vs {_fmt(pb.settling_time, 's')} "
        "(feedback linearisation)."
    ]
    if not smaller_ess:
        parts.append("The robust controller's steady-state error is not the smaller one.")
    if not smaller_ts:
        parts.append("The robust controller does not settle faster.")
    bad = [c for c in (pr, pb) if any(s != "ok" for s in c.status)]
    for c in bad:
        parts.append(f"{c.label}: integrator status {', '.join(c.status)}.")
    return " ".join(parts)


@dataclass(frozen=True)
class Rho2Choice:
    """A constant ρ2 that dominates ||w2|| / c2 along the comparison's own trajectories."""

    rho2: float
    """The constant chosen."""
    required: float
    """max ||w2|| / c2 along the final trajectories (rho2 >= margin x required)."""
    margin: float
    """Safety factor applied."""
    history: tuple[tuple[float, float], ...]
    """(ρ2 tried, max ||w2||/c2 found) per iteration."""
    consistent: bool
    """Whether the last ρ2 tried dominates along its own trajectories."""
    note: str
    """How it was chosen, for the certificate's assumptions."""

    def as_dict(self) -> dict[str, Any]:
        return {"rho2": self.rho2, "required": self.required, "margin": self.margin,
                "history": [list(h) for h in self.history], "consistent": self.consistent,
                "note": self.note}


def trajectory_rho2(spec: RobotSpec, make: Callable[[float], RobustController], c2: float,
                    *, model: RobotModel | None = None, margin: float = 1.1, largest: float = 1e3,
                    candidates: int = 6, options: IntegratorOptions | None = None,
                    progress: Progress | None = None) -> Rho2Choice:
    """Choose a constant ρ2 for the comparison that is consistent along its trajectories.

    The paper does not state ρ2, and a bound certified over the whole operating set (an
    'auto' ρ2 growing like ||z||⁴) can make the boundary layer of (36) so thin that no
    integrator resolves it. This picks instead the smallest of a geometric ladder of
    constants, from ``largest`` down to margin x ||w2||/c2 at the initial states, that
    dominates the uncertainty its own simulated motion meets: margin x max ||w2||/c2 along the
    trajectories (true σ and dσ/dt) <= ρ2, every run completed. A too small ρ2 lets the arm
    swing far and meet a far larger ||w2||, so the ladder is simulated (all rungs in one
    batch) rather than iterated. It is a statement about these trajectories only, not a
    certified bound: the certificate must say so.

    Parameters
    ----------
    spec
        The spec.
    make
        Builds the robust controller for a constant ρ2.
    c2
        1 + λ_E2 (the factor of (34)); must be > 0.
    model, margin, largest, candidates, options, progress
        Dynamics, safety factor, top rung, number of rungs, integrator settings (default rtol
        1e-3, at most 30 s), progress messages.

    Returns
    -------
    Rho2Choice
        The ρ2 chosen, what its trajectories require, the margin, every rung tried and
        whether the last one dominates.
    """
    if c2 <= 0:
        raise ValueError(f"trajectory_rho2: c2 = 1 + lambda_E2 = {c2:g} is not positive")
    box = sg.param_box(spec)
    ini = initial_box(spec)
    u0, _ = ini.vertices(MAX_INITIAL, np.random.default_rng(0))
    x0 = ini.state(u0[:MAX_INITIAL])
    count = x0.shape[0]
    sc = Scenarios(x0, sg.concat([sg.spec_variation(box)] * count), ("comparison",) * count)
    opts = options or IntegratorOptions(rtol=1e-3, atol=1e-5, time_limit=30.0)
    probe = make(1.0)
    mdl = model if model is not None else probe.model
    n = spec.n
    t0 = np.zeros(count)
    idx = np.arange(count)
    params = sc.signals.params(t0, idx)
    rates = sc.signals.param_rates(t0, idx)
    a0 = link_acceleration(mdl, x0[:, :n], x0[:, n:2 * n], x0[:, 2 * n:3 * n], params)
    z1, z2 = error_coordinates(probe, x0, a0)
    floor = margin * float(np.max(w2_norm(probe, np.concatenate([z1, z2], 1), params,
                                          rates))) / c2
    k = max(2, candidates)
    ladder = np.geomspace(max(largest, floor), min(floor, largest), k)
    ctrls = [make(float(r)) for r in ladder]
    both = combine([sc] * k)
    tr = simulate(spec, both, ctrls, assign=np.repeat(np.arange(k), count), model=mdl,
                  options=opts, outputs=101, progress=progress)
    assert tr.z is not None
    history: list[tuple[float, float]] = []
    for c, r in enumerate(ladder):
        rows = np.arange(c * count, (c + 1) * count)
        sub = tr.take(rows)
        assert sub.z is not None
        zz = sub.z.reshape(-1, 4 * n)
        ok = np.isfinite(zz).all(axis=1)
        tt = np.tile(sub.t, count)[ok]
        ii = np.repeat(np.arange(count), sub.t.size)[ok]
        done = all(s == "ok" for s in sub.status)
        w = w2_norm(ctrls[c], zz[ok], sc.signals.params(tt, ii), sc.signals.param_rates(tt, ii))
        need = float(np.max(w)) / c2 if (w.size and done) else math.inf
        history.append((float(r), need))
    good = [(r, need) for r, need in history if margin * need <= r]
    consistent = bool(good)
    final, req = min(good) if good else history[0]
    note = (f"rho2 = {final:.6g} (constant): the smallest of {k} constants from "
            f"{ladder[0]:.4g} down to {ladder[-1]:.4g} that dominates {margin:g} x "
            f"||w2||/(1 + lambda_E2) along its own comparison trajectories (max {req:.6g}); "
            "the paper does not state rho2, and this is not a bound certified over the "
            "operating set"
            + ("" if consistent else "; NO constant of the ladder is consistent: the largest "
               "is used"))
    return Rho2Choice(float(final), float(req), margin, tuple(history), consistent, note)
