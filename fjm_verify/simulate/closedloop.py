"""The closed loop: the true plant (2)-(3) with σ(t) under a controller that knows only what it
could know on a real robot.

State x = (q, q̇, θ, θ̇), shape (b, 4n). The plant uses the TRUE parameters σ(t) of each
scenario::

    q̈ = D(q, σ)⁻¹ (K(σ)(θ − q) − C(q, q̇, σ) q̇ − G(q, σ))
    θ̈ = J(σ)⁻¹ (u − K(σ)(θ − q))

The controller gets the measured (q, q̇, θ, θ̇) and, for the link acceleration it needs in u̇1
(THEORY.md pitfall 3), either the true q̈ (``measured``: an accelerometer, as the analysis
assumes) or the nominal model's estimate D̄⁻¹(K̄(θ − q) − C̄q̇ − Ḡ) from the measured state
(``nominal-model``). It never sees σ.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Literal, Protocol

import numpy as np
from numpy.typing import NDArray

from .. import control_kernel as ck
from ..control import STEP1, STEP2, RhoFunction, RobustController, link_acceleration
from ..dynamics_kernel import kernel_array
from ..errors import ExpressionError
from ..expr import parse, program
from ..feedback_linearisation import STEP1 as FL_STEP1
from ..feedback_linearisation import STEP2 as FL_STEP2
from ..feedback_linearisation import FeedbackLinearisation
from .signals import SignalBank, rows_of

if TYPE_CHECKING:
    from ..model import RobotModel

Array = NDArray[np.float64]
IntArray = NDArray[np.int64]
Information = Literal["measured", "nominal-model"]


class Controller(Protocol):
    """What the closed loop needs of a controller: the motor torque from measurements."""

    def u(self, q: Array, dq: Array, theta: Array, dtheta: Array, ddq: Array) -> Array:
        """Motor torque (b, n); ``ddq`` is the link acceleration the controller has.

        Parameters
        ----------
        q, dq
            Link positions [rad or m] and velocities [rad/s or m/s], shape (b, n).
        theta, dtheta
            Motor positions [rad or m] and velocities [rad/s or m/s], shape (b, n).
        ddq
            Link accelerations [rad/s² or m/s²], shape (b, n).

        Returns
        -------
        ndarray
            Motor torque, shape (b, n) [N m or N].
        """
        ...


def _diag(mat: Array, b: int) -> Array:
    d = np.diagonal(np.asarray(mat), axis1=-2, axis2=-1)
    return np.broadcast_to(d, (b, d.shape[-1]))


@dataclass(frozen=True, eq=False)
class ClosedLoop:
    """Plant + controller(s) + the scenarios' σ(t): the right-hand side the integrator calls.

    Several controllers may share one batch (``assign`` maps each scenario to one of
    ``controllers``): the comparison runs the robust controller and the baseline in one
    lock-step integration instead of two.
    """

    model: RobotModel
    """The dynamics (fjm_verify.model.RobotModel), evaluated at the true σ."""
    controllers: tuple[Any, ...]
    """:class:`Controller` objects (the robust controller, the feedback-linearisation
    baseline, ...)."""
    signals: SignalBank
    """σ(t) of every scenario."""
    information: Information
    """What a controller uses for q̈: the true value or the nominal model's estimate."""
    assign: IntArray | None = None
    """Controller index per scenario (S,); None: every scenario uses ``controllers[0]``."""
    controller_nominal: Mapping[str, float] | None = None
    """Parameters of the controllers' model (None: the spec's nominal values)."""
    compiled: bool = True
    """Use the compiled closed loop where it applies (False: numpy only, the reference)."""
    _plans: dict[int, _CompiledRobust | _CompiledFL | None] = field(
        default_factory=dict, init=False, repr=False, compare=False)

    @property
    def n(self) -> int:
        return int(self.model.n)

    def split(self, x: Array) -> tuple[Array, Array, Array, Array]:
        n = self.n
        return x[:, :n], x[:, n:2 * n], x[:, 2 * n:3 * n], x[:, 3 * n:]

    def controller_acceleration(self, q: Array, dq: Array, theta: Array,
                                ddq_true: Array) -> Array:
        """The link acceleration a controller has under the information model.

        Parameters
        ----------
        q, dq
            Link positions [rad or m] and velocities [rad/s or m/s], shape (b, n).
        theta
            Motor positions [rad or m], shape (b, n).
        ddq_true
            The true link acceleration [rad/s² or m/s²], shape (b, n).

        Returns
        -------
        ndarray
            ``ddq_true`` ('measured'), else the acceleration of the controllers' model, shape
            (b, n).
        """
        if self.information == "measured":
            return ddq_true
        return link_acceleration(self.model, q, dq, theta, self.controller_nominal)

    def _diagonal(self, params: Mapping[str, Any], kind: str, b: int) -> Array:
        """K or J diagonal (b, n) straight from the parameter values (no model call)."""
        nominal = self.model.nominal
        out = np.empty((b, self.n))
        for i in range(self.n):
            name = f"links[{i}].joint.{kind}"
            out[:, i] = params[name] if name in params else nominal[name]
        return out

    def _torque(self, ctrl: Any, q: Array, dq: Array, th: Array, dth: Array,
                ddq: Array) -> Array:
        if isinstance(ctrl, RobustController):
            a = self.controller_acceleration(q, dq, th, ddq)
        else:
            a = ddq      # the baseline computes what it needs from its own model
        return np.asarray(ctrl.u(q, dq, th, dth, a))

    def evaluate(self, x: Array, params: Mapping[str, Array], idx: IntArray | None = None
                 ) -> tuple[Array, Array, Array]:
        """(q̈ true, θ̈ true, u) at states ``x`` of scenarios ``idx`` and true parameters.

        Rows of a robust controller go through the compiled closed loop
        (:mod:`fjm_verify.control_kernel`) where it applies; every other row through numpy.

        Parameters
        ----------
        x
            States (q, q̇, θ, θ̇), shape (b, 4n).
        params
            True parameter values by name, arrays of shape (b,) or floats.
        idx
            Scenario of each row, shape (b,); None: every row uses ``controllers[0]``.

        Returns
        -------
        tuple of ndarray
            q̈ [rad/s² or m/s²], θ̈ [rad/s² or m/s²] and u [N m or N], each of shape (b, n).
        """
        b = x.shape[0]
        mixed = self.assign is not None and len(self.controllers) > 1 and idx is not None
        plans = [self._plan(c) for c in range(len(self.controllers) if mixed else 1)]
        if not any(p is not None for p in plans):
            return self._evaluate_numpy(x, params, idx)
        which = self.assign[idx] if mixed else np.zeros(b, dtype=np.int64)  # type: ignore[index]
        n = self.n
        ddq, ddth, u = np.empty((b, n)), np.empty((b, n)), np.empty((b, n))
        rest = np.zeros(b, dtype=bool)
        for c, plan in enumerate(plans):
            r = np.flatnonzero(which == c) if mixed else np.arange(b)
            if r.size == 0:
                continue
            if plan is None:
                rest[r] = True
                continue
            sub = params if r.size == b else rows_of(params, r, b)
            xs = x if r.size == b else np.ascontiguousarray(x[r])
            out = plan.run(self.model, xs, sub, self._diagonal(sub, "rotor_inertia", r.size))
            ddq[r], ddth[r], u[r] = out
        if rest.any():
            r = np.flatnonzero(rest)
            sub_idx = None if idx is None else idx[r]
            d1, d2, d3 = self._evaluate_numpy(np.ascontiguousarray(x[r]), rows_of(params, r, b),
                                              sub_idx)
            ddq[r], ddth[r], u[r] = d1, d2, d3
        return ddq, ddth, u

    def _plan(self, c: int) -> _CompiledRobust | _CompiledFL | None:
        """The compiled closed loop of controller ``c``, or None where it does not apply
        (built once per controller)."""
        cache = self._plans
        if c not in cache:
            ctrl = self.controllers[c]
            cache[c] = (_CompiledFL.of(self, ctrl) if isinstance(ctrl, FeedbackLinearisation)
                        else _CompiledRobust.of(self, ctrl))
        return cache[c]

    def _evaluate_numpy(self, x: Array, params: Mapping[str, Array], idx: IntArray | None
                        ) -> tuple[Array, Array, Array]:
        """:meth:`evaluate` by numpy (the reference)."""
        q, dq, th, dth = self.split(x)
        b = x.shape[0]
        ddq = link_acceleration(self.model, q, dq, th, params)
        if self.assign is None or len(self.controllers) == 1 or idx is None:
            u = self._torque(self.controllers[0], q, dq, th, dth, ddq)
        else:
            which = self.assign[idx]
            u = np.empty_like(q)
            for c, ctrl in enumerate(self.controllers):   # a few controllers, not samples
                r = np.flatnonzero(which == c)
                if r.size:
                    u[r] = self._torque(ctrl, q[r], dq[r], th[r], dth[r], ddq[r])
        k = self._diagonal(params, "stiffness", b)
        j = self._diagonal(params, "rotor_inertia", b)
        ddth = (u - k * (th - q)) / j
        return ddq, ddth, u

    def rhs_params(self, t: Array, x: Array, params: Mapping[str, Array],
                   idx: IntArray | None = None) -> Array:
        """dx/dt at states ``x`` (b, 4n) with the true parameters ``params`` (name -> (b,) or
        float) given explicitly; ``t`` is unused (σ is given), ``idx`` picks the controller
        of mixed batches.

        Parameters
        ----------
        t
            Times [s], shape (b,) (unused).
        x
            States (q, q̇, θ, θ̇), shape (b, 4n).
        params
            True parameter values by name.
        idx
            Scenario of each row, shape (b,); None: ``controllers[0]`` for every row.

        Returns
        -------
        ndarray
            dx/dt = (q̇, q̈, θ̇, θ̈), shape (b, 4n).
        """
        ddq, ddth, _ = self.evaluate(x, params, idx)
        n = self.n
        return np.concatenate([x[:, n:2 * n], ddq, x[:, 3 * n:], ddth], axis=1)

    def rhs(self, t: Array, x: Array, idx: IntArray) -> Array:
        """dx/dt for rows of scenarios ``idx`` at times ``t`` (the integrator's signature).

        Parameters
        ----------
        t
            Times [s], shape (b,).
        x
            States (q, q̇, θ, θ̇), shape (b, 4n).
        idx
            Scenario of each row, shape (b,).

        Returns
        -------
        ndarray
            dx/dt, shape (b, 4n).
        """
        return self.rhs_params(t, x, self._params(t, idx), idx)

    def _params(self, t: Array, idx: IntArray) -> dict[str, Array]:
        """σ(t) of every row; rows that repeat the (time, scenario) of the row before (the
        integrator's Jacobian passes 4n + 1 copies of a state at one time) share one
        evaluation."""
        b = t.shape[0]
        if b < 2:
            return self.signals.params(t, idx)
        new = np.empty(b, dtype=bool)
        new[0] = True
        np.not_equal(t[1:], t[:-1], out=new[1:])
        new[1:] |= idx[1:] != idx[:-1]
        first = np.flatnonzero(new)
        if first.size == b:
            return self.signals.params(t, idx)
        runs = np.diff(np.append(first, b)).astype(np.intp)
        return {k: np.repeat(v, runs) for k, v in self.signals.params(t[first], idx[first]).items()}


def _rho_program(rho: RhoFunction, n: int, subsystem: int) -> tuple[Array, Array] | None:
    """ρ as a program of the compiled closed loop, or None where only numpy evaluates it as
    the controller does (an expression that names what its subsystem does not have: the
    numpy path then says so)."""
    if rho.subsystem != subsystem:
        return None
    if rho.kind != "expression":
        coeffs = tuple(float(c) for c in rho.data)
        code, arg = ck.polynomial_program(coeffs, rho.kind == "norm2-polynomial", n)
        return kernel_array(code, np.int64), kernel_array(arg)
    names = ck.env_names(n)[:-1]
    if subsystem == 1:
        names = tuple(v for v in names if v[0] in "ed" or v in ("z1norm", "znorm"))
    consts = dict(rho.constants)
    try:
        if not parse(str(rho.data)).names <= set(names) | set(consts):
            return None
        code, arg = program(str(rho.data), ck.env_names(n), consts)
        return kernel_array(code, np.int64), kernel_array(arg)
    except ExpressionError:
        return None


class _Plan:
    """A controller's data as its compiled kernel reads it; :meth:`run` evaluates rows."""

    def _kernel(self, pk: Any, par: Array, x: Array, jdiag: Array, out: tuple[Array, ...]
                ) -> None:
        raise NotImplementedError

    def run(self, model: RobotModel, x: Array, params: Mapping[str, Any], jdiag: Array
            ) -> tuple[Array, Array, Array]:
        """(q̈, θ̈, u) of the rows ``x`` at true parameters ``params``.

        Parameters
        ----------
        model
            The plant's dynamics (its chain and the packing of ``params``).
        x
            States, shape (b, 4n).
        params
            True parameter values by name (floats or arrays of shape (b,)).
        jdiag
            True rotor inertias, shape (b, n).

        Returns
        -------
        tuple of ndarray
            q̈, θ̈ and u, each of shape (b, n).
        """
        b, n = x.shape[0], model.n
        out = np.empty((b, n)), np.empty((b, n)), np.empty((b, n))
        self._kernel(model._packed, model._parameter_rows(params), kernel_array(x),
                     kernel_array(jdiag), out)
        return out


def _shares_chain(loop: ClosedLoop, ctrl_model: RobotModel) -> bool:
    """Whether the compiled kernels apply: compiled plant and controller model on one chain."""
    return bool(loop.compiled and ck.AVAILABLE and loop.model.compiled and ctrl_model.compiled
                and ctrl_model._joints is loop.model._joints)


@dataclass(frozen=True, eq=False)
class _CompiledRobust(_Plan):
    """A robust controller's data as :func:`fjm_verify.control_kernel.robust` reads it."""

    measured: bool
    par_ctrl: Array
    par_info: Array
    qd: Array
    p1: Array
    p2: Array
    kbar: Array
    jbar: Array
    eps1: float
    eps2: float
    rho1: tuple[Array, Array]
    rho2: tuple[Array, Array]
    ct: bool
    """The computed-torque + robust structure (else robust-only)."""
    gains: Array
    """L11, L21, L12, L22, shape (4, n)."""

    @classmethod
    def of(cls, loop: ClosedLoop, ctrl: Any) -> _CompiledRobust | None:
        model = loop.model
        if not (isinstance(ctrl, RobustController) and _shares_chain(loop, ctrl.model)
                and ctrl.structure in ("robust-only", "computed-torque+robust")):
            return None
        n = model.n
        r1, r2 = _rho_program(ctrl.rho1, n, 1), _rho_program(ctrl.rho2, n, 2)
        if r1 is None or r2 is None:
            return None
        f = kernel_array
        return cls(measured=loop.information == "measured",
                   par_ctrl=ctrl.model._parameter_rows(ctrl.nominal),
                   par_info=model._parameter_rows(loop.controller_nominal),
                   qd=f(ctrl.qd, dtype=float), p1=f(ctrl.P1, dtype=float),
                   p2=f(ctrl.P2, dtype=float), kbar=f(ctrl.kbar, dtype=float),
                   jbar=f(ctrl.jbar, dtype=float), eps1=float(ctrl.eps1),
                   eps2=float(ctrl.eps2), rho1=r1, rho2=r2,
                   ct=ctrl.structure == "computed-torque+robust",
                   gains=f(np.stack([np.broadcast_to(np.asarray(g, dtype=float), (n,))
                                     for g in (ctrl.L11, ctrl.L21, ctrl.L12, ctrl.L22)])))

    def _kernel(self, pk: Any, par: Array, x: Array, jdiag: Array, out: tuple[Array, ...]
                ) -> None:
        ck.robust(pk.kind, pk.const, par, self.par_ctrl, self.par_info, self.measured, x,
                  jdiag, self.qd, self.p1, self.p2, self.kbar, self.jbar, self.eps1,
                  self.eps2, self.rho1[0], self.rho1[1], self.rho2[0], self.rho2[1], STEP1,
                  self.ct, self.gains, STEP2, *out)


@dataclass(frozen=True, eq=False)
class _CompiledFL(_Plan):
    """The feedback-linearisation baseline as
    :func:`fjm_verify.control_kernel.feedback_linearisation` reads it."""

    par_nom: Array
    qd: Array
    gains: Array
    kbar: Array
    jbar: Array

    @classmethod
    def of(cls, loop: ClosedLoop, ctrl: FeedbackLinearisation) -> _CompiledFL | None:
        if not _shares_chain(loop, ctrl.model):
            return None
        f = kernel_array
        return cls(par_nom=ctrl.model._parameter_rows(ctrl.nominal),
                   qd=f(ctrl.qd, dtype=float), gains=f(ctrl.gains, dtype=float),
                   kbar=f(ctrl.kbar, dtype=float), jbar=f(ctrl.jbar, dtype=float))

    def _kernel(self, pk: Any, par: Array, x: Array, jdiag: Array, out: tuple[Array, ...]
                ) -> None:
        ck.feedback_linearisation(pk.kind, pk.const, par, self.par_nom, x, jdiag, self.qd,
                                  self.gains, self.kbar, self.jbar, FL_STEP1, FL_STEP2, *out)


# --------------------------------------------------------------------------------------------
# Error coordinates of the analysis
# --------------------------------------------------------------------------------------------


def error_coordinates(ctrl: RobustController, x: Array, ddq_true: Array) -> tuple[Array, Array]:
    """z1 = (q − q_d, q̇) and z2 = (θ − u1, θ̇ − u̇1) of (11), u̇1 along the TRUE motion.

    These are the coordinates of Theorem 1 (V, d̄_z, T_z); with ``nominal-model`` information
    the controller's own z2 uses an estimated q̈ and differs from this one.

    Parameters
    ----------
    ctrl
        The robust controller (setpoint, u1, u̇1).
    x
        States (q, q̇, θ, θ̇), shape (b, 4n).
    ddq_true
        The true link acceleration, shape (b, n) [rad/s² or m/s²].

    Returns
    -------
    tuple of ndarray
        z1 and z2, each of shape (b, 2n).
    """
    n = ctrl.n
    q, dq, th, dth = x[:, :n], x[:, n:2 * n], x[:, 2 * n:3 * n], x[:, 3 * n:]
    z1 = ctrl.z1(q, dq)
    z2 = np.concatenate([th - ctrl.u1(q, dq), dth - ctrl.u1_dot(q, dq, ddq_true)], axis=1)
    return z1, z2


def lyapunov_value(P1: Array, P2: Array, z1: Array, z2: Array) -> Array:
    """V = z1ᵀ P1 z1 + z2ᵀ P2 z2 of (39)-(41).

    Parameters
    ----------
    P1, P2
        Lyapunov matrices of (25) and (37), shape (2n, 2n).
    z1, z2
        Error coordinates, each of shape (b, 2n).

    Returns
    -------
    ndarray
        V per row, shape (b,).
    """
    return (np.einsum("bi,ij,bj->b", z1, P1, z1) + np.einsum("bi,ij,bj->b", z2, P2, z2))
