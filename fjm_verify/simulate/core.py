"""Scenarios, the :func:`simulate` entry point and its per-scenario trajectories."""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..control import RobustController, static_deflection
from ..model import RobotModel, build_model
from ..spec import RobotSpec
from . import signals as sg
from .closedloop import ClosedLoop, Information, error_coordinates, lyapunov_value
from .integrator import STATUS_NAMES, IntegrationResult, IntegratorOptions, integrate

Array = NDArray[np.float64]
IntArray = NDArray[np.int64]
Progress = Callable[[str], None]

#: Rows per chunk when evaluating torques and error coordinates along trajectories.
POST_CHUNK = 16384
#: Output points per trajectory by default.
DEFAULT_OUTPUTS = 201


def plain_number(v: Any) -> Any:
    """A measure for the certificate: a Python float; NaN, the simulation's marker of "not
    applicable" (a ratio to d_z when no finite d_z is certified, an entry time never reached),
    as None. Infinities stay (the certificate's one serialiser,
    fjm_verify.results.encode_real, writes them)."""
    if isinstance(v, float | np.floating):
        return None if math.isnan(v) else float(v)
    return v


# --------------------------------------------------------------------------------------------
# Initial states
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class InitialBox:
    """The spec's initial set: half-widths around the setpoint at rest.

    A point is written as u in [-1, 1]^{4n}: q = q_d + u_e w_e, q̇ = u_v w_v,
    θ = q + K̄⁻¹Ḡ(q) + u_δ w_δ (spring deflection beyond the static one), θ̇ = u_ω w_ω.
    """

    qd: Array
    """Setpoint (n,)."""
    half: Array
    """Half-widths (4n,): q_error, dq, deflection, dtheta."""
    model: RobotModel | None = field(default=None, compare=False, repr=False)
    """The dynamics whose nominal K̄⁻¹Ḡ(q) pre-deflects the springs (None: relaxed springs)."""

    def _static(self, q: Array) -> Array:
        if self.model is None:
            return np.zeros_like(q)
        return static_deflection(self.model, q, None)

    @property
    def n(self) -> int:
        return int(self.qd.size)

    @property
    def free(self) -> NDArray[np.bool_]:
        """Components with a non-zero half-width."""
        return self.half > 0

    def state(self, u: Array) -> Array:
        """States x0 (S, 4n) of unit coordinates ``u`` (S, 4n)."""
        n = self.n
        w = np.clip(np.atleast_2d(np.asarray(u, dtype=float)), -1.0, 1.0) * self.half
        x = np.zeros_like(w)
        x[:, :n] = self.qd + w[:, :n]
        x[:, n:2 * n] = w[:, n:2 * n]
        x[:, 2 * n:3 * n] = x[:, :n] + self._static(x[:, :n]) + w[:, 2 * n:3 * n]
        x[:, 3 * n:] = w[:, 3 * n:]
        return x

    def unit(self, x: Array) -> Array:
        """Inverse of :meth:`state` on the free components (0 elsewhere)."""
        n = self.n
        x = np.atleast_2d(x)
        w = np.concatenate([x[:, :n] - self.qd, x[:, n:2 * n],
                            x[:, 2 * n:3 * n] - x[:, :n] - self._static(x[:, :n]),
                            x[:, 3 * n:]], axis=1)
        return np.where(self.free, w / np.where(self.free, self.half, 1.0), 0.0)

    def vertices(self, cap: int, rng: np.random.Generator) -> tuple[Array, bool]:
        """Unit coordinates of the box's vertices (all when 2^k <= cap, else ``cap`` random
        distinct ones), and whether the list is complete.

        Parameters
        ----------
        cap
            Largest number of vertices returned.
        rng
            Generator of the random vertices.

        Returns
        -------
        tuple
            Unit coordinates (V, 4n) with entries ±1 on the free components (0 elsewhere; one
            row of zeros when none is free), and whether every vertex is listed. Random vertices
            are de-duplicated, so V may be below ``cap``.
        """
        free = np.flatnonzero(self.free)
        k = free.size
        if k == 0:
            return np.zeros((1, self.half.size)), True
        if k <= 30 and 2**k <= cap:
            codes = np.arange(2**k)
            bits = (codes[:, None] >> np.arange(k)[None, :]) & 1
            complete = True
        else:
            bits = rng.integers(0, 2, size=(cap, k))
            bits = np.unique(bits, axis=0)
            complete = False
        u = np.zeros((bits.shape[0], self.half.size))
        u[:, free] = 2.0 * bits - 1.0
        return u, complete

    def random(self, count: int, rng: np.random.Generator) -> Array:
        """Uniform unit coordinates (count, 4n).

        Parameters
        ----------
        count
            Number of points.
        rng
            The generator.

        Returns
        -------
        ndarray
            Unit coordinates, shape (count, 4n), uniform in [-1, 1] on the free components.
        """
        return np.where(self.free, rng.uniform(-1.0, 1.0, size=(count, self.half.size)), 0.0)

    def describe(self, x: Array) -> dict[str, list[float]]:
        """A state as the spec's quantities (q, dq, theta, dtheta)."""
        n = self.n
        return {"q": [float(v) for v in x[:n]], "dq": [float(v) for v in x[n:2 * n]],
                "theta": [float(v) for v in x[2 * n:3 * n]],
                "dtheta": [float(v) for v in x[3 * n:]]}


def initial_box(spec: RobotSpec, model: RobotModel | None = None) -> InitialBox:
    """The initial set of ``spec`` (controller.region.initial; missing widths are 0).

    As in the analysis (:func:`~fjm_verify.control.initial_states`), the springs start
    pre-deflected by K̄⁻¹Ḡ(q) of the nominal model (``model``; None: built from the spec), and
    the deflection half-width is around that.

    Parameters
    ----------
    spec
        The validated spec.
    model
        Its dynamics; None: built from the spec.

    Returns
    -------
    InitialBox
        Setpoint, half-widths (4n,) [rad or m; rad/s or m/s] and model of the initial set.
    """
    n = spec.n
    ini = spec.doc.controller.region.initial
    parts = [ini.q_error, ini.dq, ini.deflection, ini.dtheta]
    half = np.concatenate([np.zeros(n) if p is None else np.asarray(p, dtype=float)
                           for p in parts])
    mdl = model if model is not None else build_model(spec)
    return InitialBox(qd=np.asarray(spec.setpoint, dtype=float), half=half, model=mdl)


# --------------------------------------------------------------------------------------------
# Scenarios
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class Scenarios:
    """S closed-loop experiments: initial states and parameter signals σ(t)."""

    x0: Array
    """Initial states (S, 4n) = (q, q̇, θ, θ̇)."""
    signals: sg.SignalBank
    """σ(t) per scenario."""
    method: tuple[str, ...]
    """How each scenario was generated (vertex, spec-variation, piecewise, smooth,
    optimiser, ...)."""

    def __post_init__(self) -> None:
        if self.x0.shape[0] != self.signals.count or len(self.method) != self.signals.count:
            raise ValueError(f"scenarios: {self.x0.shape[0]} initial states, "
                             f"{self.signals.count} signals, {len(self.method)} labels")

    @property
    def count(self) -> int:
        return int(self.x0.shape[0])

    def take(self, idx: Sequence[int] | IntArray) -> Scenarios:
        ii = np.asarray(idx, dtype=np.int64)
        return Scenarios(self.x0[ii], self.signals.take(ii), tuple(self.method[i] for i in ii))

    def describe(self, s: int, box: InitialBox | None = None) -> dict[str, Any]:
        """JSON-able description of scenario ``s``.

        Parameters
        ----------
        s
            Index of the scenario.
        box
            The initial box, to state x0 by name; None: x0 split into q, dq, theta, dtheta.

        Returns
        -------
        dict
            {'method', 'sigma' (its σ(t) per parameter), 'x0'}.
        """
        x = self.x0[s]
        if box is None:
            n = x.size // 4
            x0: dict[str, Any] = {"q": x[:n].tolist(), "dq": x[n:2 * n].tolist(),
                                  "theta": x[2 * n:3 * n].tolist(), "dtheta": x[3 * n:].tolist()}
        else:
            x0 = box.describe(x)
        return {"method": self.method[s], "sigma": self.signals.describe(s), "x0": x0}


def combine(parts: Sequence[Scenarios]) -> Scenarios:
    """All scenarios of ``parts`` in one set."""
    return Scenarios(np.concatenate([p.x0 for p in parts]),
                     sg.concat([p.signals for p in parts]),
                     tuple(m for p in parts for m in p.method))


# --------------------------------------------------------------------------------------------
# Trajectories
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class IntegratorInfo:
    """How a batch was integrated (for the certificate's ``simulation.integrator``)."""

    method: str
    """Name and properties of the scheme."""
    options: IntegratorOptions
    """Tolerances and limits."""
    outputs: int
    """Output points per trajectory (steps land on them exactly)."""
    wall: float
    """Wall time [s] of the integration (post-processing excluded)."""
    rhs_rows: int
    """Right-hand-side rows evaluated (a machine-independent work measure)."""
    iterations: int
    """Lock-step iterations of the batch."""


METHOD_NAME = ("ROS34PW2 (Rang & Angermann 2005): 4-stage L-stable, stiffly accurate "
               "Rosenbrock-W method, order 3(2), batched finite-difference Jacobian, "
               "per-scenario adaptive steps, W^-1-filtered error estimate")


@dataclass(frozen=True, eq=False)
class Trajectories:
    """Simulated trajectories of S scenarios at T output times (NaN after a stop)."""

    t: Array
    """Output times (T,)."""
    q: Array
    """Link positions (S, T, n)."""
    dq: Array
    """Link velocities (S, T, n)."""
    theta: Array
    """Motor positions (S, T, n)."""
    dtheta: Array
    """Motor velocities (S, T, n)."""
    u: Array
    """Motor torques the controller applied (S, T, n)."""
    ddq: Array
    """True link accelerations (S, T, n)."""
    z: Array | None
    """Error coordinates (z1, z2) of (11), (S, T, 4n), u̇1 along the true motion; None
    without a robust controller to define them."""
    V: Array | None
    """Lyapunov function (39) along z, (S, T)."""
    status: tuple[str, ...]
    """Per scenario: ok, diverged, non-finite, step-underflow, max-steps, time-limit,
    stopped (held back behind an unresolved pilot, never started)."""
    t_end: Array
    """Time each scenario reached (S,)."""
    steps: IntArray
    """Accepted steps per scenario."""
    rejected: IntArray
    """Rejected steps per scenario."""
    integrator: IntegratorInfo
    """How the batch was integrated."""
    controllers: tuple[str, ...]
    """Per scenario the controller: 'robust' or 'feedback-linearisation'."""
    information: str
    """The controller's link-acceleration information: 'measured' or 'nominal-model'."""
    scenarios: Scenarios = field(repr=False)
    """The scenarios simulated."""

    @property
    def count(self) -> int:
        return int(self.q.shape[0])

    @property
    def controller(self) -> str:
        """The controller(s) of the batch, e.g. 'robust'."""
        return "+".join(dict.fromkeys(self.controllers))

    def take(self, idx: Sequence[int] | IntArray) -> Trajectories:
        """The trajectories of scenarios ``idx`` (same integrator record)."""
        ii = np.asarray(idx, dtype=np.int64)
        return Trajectories(
            t=self.t, q=self.q[ii], dq=self.dq[ii], theta=self.theta[ii],
            dtheta=self.dtheta[ii], u=self.u[ii], ddq=self.ddq[ii],
            z=None if self.z is None else self.z[ii], V=None if self.V is None else self.V[ii],
            status=tuple(self.status[i] for i in ii), t_end=self.t_end[ii],
            steps=self.steps[ii], rejected=self.rejected[ii], integrator=self.integrator,
            controllers=tuple(self.controllers[i] for i in ii), information=self.information,
            scenarios=self.scenarios.take(ii))

    @property
    def znorm(self) -> Array | None:
        """||z(t)||, (S, T)."""
        if self.z is None:
            return None
        return np.sqrt(np.einsum("sti,sti->st", self.z, self.z))

    def state(self) -> Array:
        """x = (q, q̇, θ, θ̇) as (S, T, 4n)."""
        return np.concatenate([self.q, self.dq, self.theta, self.dtheta], axis=-1)


def _post(loop: ClosedLoop, zctrl: RobustController | None, t: Array, y: Array
          ) -> tuple[Array, Array, Array | None, Array | None]:
    """u, q̈, z, V at every finite output row (chunks of :data:`POST_CHUNK` rows)."""
    s_count, n_out, d = y.shape
    n = d // 4
    flat = y.reshape(-1, d)
    tt = np.tile(t, s_count)
    idx = np.repeat(np.arange(s_count), n_out)
    ok = np.isfinite(flat).all(axis=1) & (np.abs(flat).max(axis=1, initial=0.0) < 1e12)
    u = np.full((flat.shape[0], n), np.nan)
    ddq = np.full((flat.shape[0], n), np.nan)
    z = np.full((flat.shape[0], 4 * n), np.nan) if zctrl is not None else None
    v = np.full(flat.shape[0], np.nan) if zctrl is not None else None
    rows = np.flatnonzero(ok)
    with np.errstate(all="ignore"):
        for start in range(0, rows.size, POST_CHUNK):
            r = rows[start:start + POST_CHUNK]
            params = loop.signals.params(tt[r], idx[r])
            a, _, uu = loop.evaluate(flat[r], params, idx[r])
            u[r], ddq[r] = uu, a
            if zctrl is not None and z is not None and v is not None:
                z1, z2 = error_coordinates(zctrl, flat[r], a)
                z[r] = np.concatenate([z1, z2], axis=1)
                v[r] = lyapunov_value(zctrl.P1, zctrl.P2, z1, z2)
    shape = (s_count, n_out)
    return (u.reshape(shape + (n,)), ddq.reshape(shape + (n,)),
            None if z is None else z.reshape(shape + (4 * n,)),
            None if v is None else v.reshape(shape))


def output_times(horizon: float, outputs: int = DEFAULT_OUTPUTS) -> Array:
    """Equally spaced output times on [0, horizon].

    Parameters
    ----------
    horizon
        End time [s].
    outputs
        Number of output times (at least 2).

    Returns
    -------
    ndarray
        The times [s], shape (outputs,).
    """
    return np.linspace(0.0, float(horizon), max(2, int(outputs)))


def _kind(ctrl: Any) -> str:
    return "robust" if isinstance(ctrl, RobustController) else "feedback-linearisation"


def simulate(spec: RobotSpec, scenarios: Scenarios, controller: Any, *,
             assign: Sequence[int] | IntArray | None = None, model: RobotModel | None = None,
             z_controller: RobustController | None = None,
             information: Information | None = None,
             options: IntegratorOptions | None = None, t_out: Array | None = None,
             horizon: float | None = None, outputs: int = DEFAULT_OUTPUTS,
             controller_nominal: Mapping[str, float] | None = None,
             progress: Progress | None = None, pilot: int = 0) -> Trajectories:
    """Simulate the true closed loop for every scenario, batched.

    Parameters
    ----------
    spec
        The spec (plant, setpoint, information model, horizon).
    scenarios
        Initial states and σ(t).
    controller
        The robust controller (:func:`fjm_verify.control.build_controller`) or the baseline
        (:func:`fjm_verify.feedback_linearisation.build_baseline`): anything with
        ``u(q, dq, theta, dtheta, ddq)``; or a sequence of them with ``assign``.
    assign
        With a sequence of controllers: the controller index of every scenario (S,).
    model
        The dynamics; None builds it from ``spec``.
    z_controller
        The robust controller whose u1 and P1, P2 define z and V; None: the first robust
        controller given, else z and V are None.
    information
        'measured' or 'nominal-model'; None: the spec's ``controller.link_acceleration``.
    options
        Integrator tolerances and limits.
    t_out, horizon, outputs
        Output times; default ``outputs`` equally spaced points on [0, horizon] (horizon
        default: the spec's ``verification.horizon``).
    controller_nominal
        Parameter values of the controller's model for the nominal-model acceleration
        estimate; None: the robust controller's own ``nominal`` (the spec's nominal values).
    progress
        Progress messages (about every 2 s).
    pilot
        The first ``pilot`` scenarios go first, the others end as ``stopped`` if one of
        them cannot be resolved (:func:`fjm_verify.simulate.integrator.integrate`).

    Returns
    -------
    Trajectories
        Per scenario the trajectory at the output times and a status; a scenario that
        diverges or produces NaN ends with a status, never an exception.
    """
    mdl = model if model is not None else build_model(spec)
    info: Information = information or spec.doc.controller.link_acceleration
    ctrls = tuple(controller) if isinstance(controller, list | tuple) else (controller,)
    if len(ctrls) > 1:
        if assign is None:
            raise ValueError("simulate: several controllers need 'assign'")
        which = np.asarray(assign, dtype=np.int64)
        if which.shape != (scenarios.count,) or which.min() < 0 or which.max() >= len(ctrls):
            raise ValueError(f"simulate: assign must give a controller index in "
                             f"[0, {len(ctrls)}) for each of the {scenarios.count} scenarios")
    else:
        which = np.zeros(scenarios.count, dtype=np.int64)
    robust = [c for c in ctrls if isinstance(c, RobustController)]
    nominal = controller_nominal if controller_nominal is not None else (
        robust[0].nominal if robust else getattr(ctrls[0], "nominal", None))
    loop = ClosedLoop(mdl, ctrls, scenarios.signals, info, which if len(ctrls) > 1 else None,
                      nominal)
    if t_out is None:
        t_out = output_times(horizon if horizon is not None else spec.doc.verification.horizon,
                             outputs)
    opt = options or IntegratorOptions()
    res: IntegrationResult = integrate(loop.rhs, scenarios.x0, t_out, opt, progress=progress,
                                       pilot=pilot)
    zctrl = z_controller if z_controller is not None else (robust[0] if robust else None)
    u, ddq, z, v = _post(loop, zctrl, res.t, res.y)
    n = spec.n
    y = res.y
    return Trajectories(
        t=res.t, q=y[..., :n], dq=y[..., n:2 * n], theta=y[..., 2 * n:3 * n],
        dtheta=y[..., 3 * n:], u=u, ddq=ddq, z=z, V=v,
        status=tuple(STATUS_NAMES[int(s)] for s in res.status), t_end=res.t_end,
        steps=res.steps, rejected=res.rejected,
        integrator=IntegratorInfo(METHOD_NAME, opt, int(res.t.size), res.wall,
                                  res.rhs_rows, res.iterations),
        controllers=tuple(_kind(ctrls[int(w)]) for w in which), information=info,
        scenarios=scenarios,
    )


def settle_metrics(t: Array, err: Array, *, band_rel: float = 0.02, tail: float = 0.2
                   ) -> tuple[Array, Array, Array]:
    """Steady-state error and settling time of error histories.

    Parameters
    ----------
    t
        Times (T,).
    err
        Errors (S, T, n) (e.g. q − q_d).
    band_rel
        Settling band as a fraction of the initial error max_i |e_i(0)|.
    tail
        Fraction of the horizon at the end over which the steady-state error is taken.

    Returns
    -------
    (e_ss, t_settle, band)
        Per scenario: max over the tail and the joints of |e_i| (S,); the first time after
        which max_i |e_i| stays within the band (inf if it never does) (S,); the band (S,).
    """
    mag = np.abs(err).max(axis=-1)                        # (S, T)
    band = band_rel * np.maximum(mag[:, 0], 1e-12)
    t_tail = t[-1] - tail * (t[-1] - t[0])
    in_tail = t >= t_tail - 1e-12
    with np.errstate(invalid="ignore"):
        e_ss = np.where(np.isfinite(mag).all(axis=1), mag[:, in_tail].max(axis=1), math.inf)
        outside = ~(mag <= band[:, None])                 # NaN counts as outside
    last_out = np.where(outside.any(axis=1),
                        outside.shape[1] - 1 - np.argmax(outside[:, ::-1], axis=1), -1)
    settle = np.where(last_out < 0, t[0],
                      np.where(last_out >= t.size - 1, math.inf,
                               t[np.minimum(last_out + 1, t.size - 1)]))
    return e_ss, settle, band
