"""Control stage: the robust controller of the seed paper, vectorised over batches.

The implanted control u1 (23) is the desired motor position; the input u (36) drives the
motors. Both are unit-vector laws with a boundary layer; in the ``computed-torque+robust``
structure they are added to the nominal compensation -h̄1, -h̄2 and their bounding functions
need to cover only the residual (docs/theory.md, pitfall 5).

Derivatives of u1 along the motion: u̇1 (for z2 (11)) is exact, by forward-mode
differentiation (Ḋ̄ from the model, ρ̇1 from the expression's syntax tree, the chain rule
through the unit-vector law; in the computed-torque structure the rate of the smooth term
C̄ q̇ + Ḡ of h̄1 is a central difference); ü1 (for h2 (31)) is a central difference of that exact
u̇1 along the motion (u1 is C¹, C² away from the layer boundary). Steps are scaled to the
state.

Shapes: q, dq, theta, dtheta are (B, n); every returned array has a leading batch axis.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

# the bounding functions (fjm_verify.rho_function), also importable from here as before
from .rho_function import RhoFunction as RhoFunction
from .rho_function import rho_from_spec as rho_from_spec
from .spec import RobotSpec

if TYPE_CHECKING:
    from .model import RobotModel

Array = NDArray[np.float64]
Params = Mapping[str, Any] | None

#: Relative step of the central differences of smooth model terms (the jerk q⃛ of the
#: nominal model, the rate of C̄ q̇ + Ḡ in ḣ1).
STEP1 = 1e-6
#: Relative step of ü1's central difference of the exact u̇1.
STEP2 = 1e-5


# --------------------------------------------------------------------------------------------
# The controller
# --------------------------------------------------------------------------------------------


def unit_vector_sin(mu: Array, rho: Array, eps: float) -> Array:
    """u1 of (23), componentwise: −sign(μ_i) ρ outside the layer, −sin(π μ_i / 2ε) ρ inside.

    Parameters
    ----------
    mu
        μ = α1 ρ1, shape (B, n).
    rho
        ρ1 per row, shape (B,).
    eps
        Boundary-layer width ε1 (> 0).

    Returns
    -------
    ndarray
        The robust part of u1, shape (B, n) [rad or m, a motor position].
    """
    x = mu / eps
    inside = np.abs(x) <= 1.0
    return -np.where(inside, np.sin(0.5 * np.pi * np.clip(x, -1.0, 1.0)), np.sign(x)) * rho[:, None]


def unit_vector_linear(mu: Array, rho: Array, eps: float) -> Array:
    """u of (36): −μ/||μ|| ρ outside the layer, −μ ρ/ε inside.

    Parameters
    ----------
    mu
        μ = α2 ρ2, shape (B, n).
    rho
        ρ2 per row, shape (B,).
    eps
        Boundary-layer width ε2 (> 0).

    Returns
    -------
    ndarray
        The robust part of u, shape (B, n) [N m or N].
    """
    norm = np.sqrt(np.einsum("bi,bi->b", mu, mu))
    scale = np.where(norm > eps, 1.0 / np.maximum(norm, 1e-300), 1.0 / eps)
    return -mu * (scale * rho)[:, None]


@dataclass(frozen=True)
class RobustController:
    """The controller (23), (36) for one spec, with its Lyapunov matrices.

    The controller knows only nominal values: D̄, C̄, Ḡ, K̄, J̄ come from ``model`` at
    ``nominal`` (None: the spec's nominal values).
    """

    model: RobotModel
    """The dynamics (fjm_verify.model.RobotModel)."""
    qd: Array
    """Setpoint q_d."""
    L11: Array
    L21: Array
    L12: Array
    L22: Array
    P1: Array
    """Lyapunov matrix of subsystem 1 (25)."""
    P2: Array
    """Lyapunov matrix of subsystem 2 (37)."""
    eps1: float
    eps2: float
    rho1: RhoFunction
    rho2: RhoFunction
    structure: str
    """'robust-only' or 'computed-torque+robust'."""
    kbar: Array
    """Nominal stiffness diagonal."""
    jbar: Array
    """Nominal rotor-inertia diagonal."""
    nominal: Mapping[str, float] | None = None
    """Parameter values of the controller's model; None: the spec's nominal values."""

    @property
    def n(self) -> int:
        return int(self.qd.size)

    # ---- subsystem 1 ---------------------------------------------------------------------

    def z1(self, q: Array, dq: Array) -> Array:
        """z1 = (q − q_d, q̇).

        Parameters
        ----------
        q, dq
            Link positions [rad or m] and velocities [rad/s or m/s], shape (B, n).

        Returns
        -------
        ndarray
            z1, shape (B, 2n).
        """
        return np.concatenate([q - self.qd, dq], axis=-1)

    def h1(self, q: Array, dq: Array, params: Params) -> Array:
        """h1 of (15) at parameters ``params``: K̄⁻¹D̄ (L11 e + L21 q̇ − D⁻¹(C q̇ + G + K q)).

        Parameters
        ----------
        q, dq
            Link positions [rad or m] and velocities [rad/s or m/s], shape (B, n).
        params
            Parameter values by name (floats or arrays of shape (B,)); None: the spec's nominal
            values.

        Returns
        -------
        ndarray
            h1, shape (B, n) [rad or m].
        """
        m = self.model
        d = m.inertia(q, params)
        k = _diag(m.stiffness(params), q.shape[0])
        rhs = m.bias(q, dq, params) + k * q
        acc = np.linalg.solve(d, rhs[..., None])[..., 0]
        inner = self.L11 * (q - self.qd) + self.L21 * dq - acc
        dbar = m.inertia(q, self.nominal)
        return np.einsum("bij,bj->bi", dbar, inner) / self.kbar

    def alpha1(self, q: Array, dq: Array) -> Array:
        """α1 = B̄1ᵀ P1 z1 = K̄ D̄⁻¹ (P1 z1)_lower.

        Parameters
        ----------
        q, dq
            Link positions [rad or m] and velocities [rad/s or m/s], shape (B, n).

        Returns
        -------
        ndarray
            α1, shape (B, n), with the controller's nominal D̄ and K̄.
        """
        n = self.n
        w = (self.z1(q, dq) @ self.P1.T)[:, n:]
        return self.kbar * self.model.solve_inertia(q, w, self.nominal)

    def u1_robust(self, q: Array, dq: Array) -> Array:
        """The robust part of u1 (23).

        Parameters
        ----------
        q, dq
            Link positions [rad or m] and velocities [rad/s or m/s], shape (B, n).

        Returns
        -------
        ndarray
            Robust part of the desired motor position, shape (B, n) [rad or m].
        """
        rho = self.rho1(self.z1(q, dq))
        mu = self.alpha1(q, dq) * rho[:, None]
        return unit_vector_sin(mu, rho, self.eps1)

    def u1(self, q: Array, dq: Array) -> Array:
        """Implanted control u1: (23), plus −h̄1 in the computed-torque structure.

        Parameters
        ----------
        q, dq
            Link positions [rad or m] and velocities [rad/s or m/s], shape (B, n).

        Returns
        -------
        ndarray
            Desired motor position u1, shape (B, n) [rad or m].
        """
        v = self.u1_robust(q, dq)
        if self.structure == "computed-torque+robust":
            v = v - self.h1_bar(q, dq)
        return v

    def u1_dot(self, q: Array, dq: Array, ddq: Array) -> Array:
        """du1/dt along (q̇, q̈), exactly (forward mode, no difference of u1).

        α1 = K̄ y with D̄ y = w = (P1 z1)_lower moves at K̄ ẏ, D̄ ẏ = ẇ − Ḋ̄ y (Ḋ̄ exact:
        :meth:`RobotModel.inertia_rate`); ρ1 at ρ̇1 (:meth:`RhoFunction.rate`); then the
        chain rule through the unit-vector law (23). In the computed-torque structure minus
        ḣ1 = K̄⁻¹ (Ḋ̄ a + D̄ ȧ − d/dt (C̄ q̇ + Ḡ) − K̄ q̇), a = L11 e + L21 q̇ (h1 = K̄⁻¹ (D̄ a −
        C̄ q̇ − Ḡ − K̄ q)), where the rate of the smooth bias term C̄ q̇ + Ḡ is a central
        difference (no second derivative of the kinematics is implemented; this term is not
        amplified by a boundary layer).

        Parameters
        ----------
        q, dq, ddq
            Link positions [rad or m], velocities [rad/s or m/s] and accelerations [rad/s² or m/s²],
            shape (B, n).

        Returns
        -------
        ndarray
            u̇1, shape (B, n) [rad/s or m/s].
        """
        return self.u1_and_rate(q, dq, ddq)[1]

    def u1_and_rate(self, q: Array, dq: Array, ddq: Array) -> tuple[Array, Array]:
        """u1 (:meth:`u1`) and u̇1 (:meth:`u1_dot`) together.

        Parameters
        ----------
        q, dq, ddq
            Link positions, velocities and accelerations, shape (B, n).

        Returns
        -------
        tuple of ndarray
            (u1, u̇1), shape (B, n) each.
        """
        m, n = self.model, self.n
        z1 = self.z1(q, dq)
        dz1 = np.concatenate([dq, ddq], axis=-1)
        rho, drho = self.rho1.rate(z1, dz1)
        w = (z1 @ self.P1.T)[:, n:]
        dw = (dz1 @ self.P1.T)[:, n:]
        y, dy, ddbar = m.solve_inertia_with_rate(q, dq, w, dw, self.nominal)
        x = self.kbar * y * rho[:, None] / self.eps1
        dx = self.kbar * (dy * rho[:, None] + y * drho[:, None]) / self.eps1
        inside = np.abs(x) <= 1.0
        phase = 0.5 * np.pi * np.clip(x, -1.0, 1.0)
        u1 = -np.where(inside, np.sin(phase), np.sign(x)) * rho[:, None]
        du1 = -np.where(inside, np.cos(phase) * (0.5 * np.pi) * dx * rho[:, None]
                        + np.sin(phase) * drho[:, None], np.sign(x) * drho[:, None])
        if self.structure == "computed-torque+robust":
            h1, dh1 = self.h1_nominal(q, dq, ddq, ddbar)
            u1, du1 = u1 - h1, du1 - dh1
        # where ρ1 is not differentiable (0**0.5 moving, sqrt of a tie of max at 0, 1/e at
        # e = 0 inside exp) the exact rate is not finite while u1 is: the central difference
        # there, as before the exact rate (the theorem asks for a C¹ ρ1; docs/theory.md)
        bad = ~np.all(np.isfinite(du1), axis=1) & np.all(np.isfinite(u1), axis=1)
        if np.any(bad):
            du1 = du1.copy()
            du1[bad] = self._u1_rate_by_difference(q[bad], dq[bad], ddq[bad])
        return u1, du1

    def _u1_rate_by_difference(self, q: Array, dq: Array, ddq: Array) -> Array:
        """u̇1 by a central difference of u1 along (q̇, q̈) at relative step :data:`STEP1`
        (the fallback of :meth:`u1_and_rate`)."""
        h = _step(STEP1, np.concatenate([q, dq], -1), np.concatenate([dq, ddq], -1))[:, None]
        return (self.u1(q + h * dq, dq + h * ddq) - self.u1(q - h * dq, dq - h * ddq)) / (2 * h)

    def h1_nominal(self, q: Array, dq: Array, ddq: Array, ddbar: Array | None = None
                   ) -> tuple[Array, Array]:
        """h̄1, h1 of (15) at the controller's nominal model, and its rate along (q̇, q̈).

        At the nominal model D̄ D̄⁻¹ cancels: h̄1 = K̄⁻¹ (D̄ a − C̄ q̇ − Ḡ − K̄ q), a = L11 e +
        L21 q̇ (:meth:`h1` at ``self.nominal``, up to round-off, without its solve); ḣ̄1 =
        K̄⁻¹ (Ḋ̄ a + D̄ ȧ − d/dt (C̄ q̇ + Ḡ) − K̄ q̇), the rate of the smooth C̄ q̇ + Ḡ by a
        central difference at relative step :data:`STEP1`.

        Parameters
        ----------
        q, dq, ddq
            Link positions, velocities and accelerations, shape (B, n).
        ddbar
            Ḋ̄ at (q, q̇) when already computed (None: computed here).

        Returns
        -------
        tuple of ndarray
            (h̄1, ḣ̄1), shape (B, n) each [rad or m, per s].
        """
        m = self.model
        if ddbar is None:
            ddbar = m.inertia_rate(q, dq, self.nominal)
        a = self.L11 * (q - self.qd) + self.L21 * dq
        da = self.L11 * dq + self.L21 * ddq
        h = _step(STEP1, np.concatenate([q, dq], -1), np.concatenate([dq, ddq], -1))[:, None]
        dbias = (m.bias(q + h * dq, dq + h * ddq, self.nominal)
                 - m.bias(q - h * dq, dq - h * ddq, self.nominal)) / (2 * h)
        k = _diag(m.stiffness(self.nominal), q.shape[0])
        dbar = m.inertia(q, self.nominal)
        rate = (np.einsum("bij,bj->bi", ddbar, a) + np.einsum("bij,bj->bi", dbar, da)
                - dbias - k * dq)
        return self.h1_bar(q, dq, dbar), rate / self.kbar

    def h1_bar(self, q: Array, dq: Array, dbar: Array | None = None) -> Array:
        """h̄1 = K̄⁻¹ (D̄ (L11 e + L21 q̇) − C̄ q̇ − Ḡ − K̄ q): :meth:`h1` at the nominal model,
        where D̄ D̄⁻¹ cancels (no solve).

        Parameters
        ----------
        q, dq
            Link positions and velocities, shape (B, n).
        dbar
            D̄ at q when already computed (None: computed here).

        Returns
        -------
        ndarray
            h̄1, shape (B, n) [rad or m].
        """
        m = self.model
        a = self.L11 * (q - self.qd) + self.L21 * dq
        k = _diag(m.stiffness(self.nominal), q.shape[0])
        if dbar is None:
            dbar = m.inertia(q, self.nominal)
        return (np.einsum("bij,bj->bi", dbar, a) - m.bias(q, dq, self.nominal) - k * q) \
            / self.kbar

    def u1_ddot(self, q: Array, dq: Array, ddq: Array, dddq: Array) -> Array:
        """d²u1/dt² along the motion: a central difference of the exact u̇1 (:meth:`u1_dot`)
        at the states t ± h, to second order in h (q ± h q̇ + h²/2 q̈, q̇ ± h q̈ + h²/2 q⃛,
        q̈ ± h q⃛), relative step :data:`STEP2`; its error is O(h²) plus round-off of
        about ε_mach / h, not a second difference's ε_mach / h².

        Parameters
        ----------
        q, dq, ddq, dddq
            Link positions [rad or m], velocities, accelerations and jerks (per s, s², s³), shape
            (B, n).

        Returns
        -------
        ndarray
            ü1, shape (B, n) [rad/s² or m/s²].
        """
        h = _step(STEP2, np.concatenate([q, dq], -1), np.concatenate([dq, ddq], -1))
        hc = h[:, None]
        half = 0.5 * hc**2
        up = self.u1_dot(q + hc * dq + half * ddq, dq + hc * ddq + half * dddq,
                         ddq + hc * dddq)
        dn = self.u1_dot(q - hc * dq + half * ddq, dq - hc * ddq + half * dddq,
                         ddq - hc * dddq)
        return (up - dn) / (2 * hc)

    # ---- subsystem 2 ---------------------------------------------------------------------

    def z2(self, q: Array, dq: Array, theta: Array, dtheta: Array, ddq: Array) -> Array:
        """z2 = (θ − u1, θ̇ − u̇1) (11), with the link acceleration ``ddq`` the controller uses.

        Parameters
        ----------
        q, dq
            Link positions [rad or m] and velocities [rad/s or m/s], shape (B, n).
        theta, dtheta
            Motor positions [rad or m] and velocities [rad/s or m/s], shape (B, n).
        ddq
            The link acceleration the controller uses [rad/s² or m/s²], shape (B, n).

        Returns
        -------
        ndarray
            z2, shape (B, 2n).
        """
        u1, u1d = self.u1_and_rate(q, dq, ddq)
        return np.concatenate([theta - u1, dtheta - u1d], -1)

    def u_robust(self, z1: Array, z2: Array) -> Array:
        """The robust part of u (36).

        Parameters
        ----------
        z1, z2
            Error coordinates of subsystems 1 and 2, each of shape (B, 2n).

        Returns
        -------
        ndarray
            Robust part of the motor input, shape (B, n) [N m or N].
        """
        n = self.n
        rho = self.rho2(z1, z2)
        alpha2 = (z2 @ self.P2.T)[:, n:] / self.jbar
        return unit_vector_linear(alpha2 * rho[:, None], rho, self.eps2)


    def u(self, q: Array, dq: Array, theta: Array, dtheta: Array, ddq: Array) -> Array:
        """The motor input u: (36), plus −h̄2 in the computed-torque structure.

        ``ddq`` is the link acceleration the controller has (true or the nominal model's
        estimate, per the spec's information model); it enters through u̇1 in z2 (11) and,
        in the computed-torque structure, through ü1 in h̄2.

        Parameters
        ----------
        q, dq
            Link positions [rad or m] and velocities [rad/s or m/s], shape (B, n).
        theta, dtheta
            Motor positions [rad or m] and velocities [rad/s or m/s], shape (B, n).
        ddq
            The link acceleration the controller uses [rad/s² or m/s²], shape (B, n).

        Returns
        -------
        ndarray
            Motor input u, shape (B, n) [N m or N].
        """
        z1 = self.z1(q, dq)
        u1, u1d = self.u1_and_rate(q, dq, ddq)
        z2 = np.concatenate([theta - u1, dtheta - u1d], -1)       # (11), as z2()
        v = self.u_robust(z1, z2)
        if self.structure == "computed-torque+robust":
            s = Subsystem2State(q, dq, theta, dtheta, ddq, np.zeros_like(q), u1, u1d,
                                np.zeros_like(q))
            v = v - h2_nominal(self, s, z2)
        return v


def _diag(mat: Array, batch: int) -> Array:
    d = np.diagonal(np.asarray(mat), axis1=-2, axis2=-1)
    return np.broadcast_to(d, (batch, d.shape[-1]))


def _step(rel: float, x: Array, v: Array) -> Array:
    """Per-row step so that the perturbation h·v is about rel·(1 + ||x||)."""
    xn = np.sqrt(np.einsum("bi,bi->b", x, x))
    vn = np.sqrt(np.einsum("bi,bi->b", v, v))
    return rel * (1.0 + xn) / np.maximum(vn, 1.0)


def build_controller(spec: RobotSpec, model: RobotModel, P1: Array, P2: Array, rho1: RhoFunction,
                     rho2: RhoFunction, *, gains: Mapping[str, Array] | None = None,
                     nominal: Mapping[str, float] | None = None) -> RobustController:
    """The controller of ``spec`` with the given Lyapunov matrices and bounding functions.

    Parameters
    ----------
    spec
        The validated spec (setpoint, gains L11 ... L22, ε1, ε2, structure).
    model
        Its dynamics, from :func:`fjm_verify.model.build_model`.
    P1, P2
        Lyapunov matrices of (25) and (37), shape (2n, 2n).
    rho1, rho2
        Bounding functions of (23) and (36).
    gains
        Gains that replace the spec's by name ('L11', 'L21', 'L12', 'L22'), each of shape (n,);
        None: the spec's gains.
    nominal
        Parameter values of the controller's model by name (missing names: the spec's nominal
        values; also used for K̄, J̄); None: the spec's nominal values.

    Returns
    -------
    RobustController
        The controller (23), (36).
    """
    ctl = spec.doc.controller
    g = dict(gains or {})
    nom = dict(nominal or {})

    def gain(name: str) -> Array:
        return np.asarray(g.get(name, getattr(ctl, name)), dtype=float)

    kbar = np.array([nom.get(f"links[{i}].joint.stiffness",
                             spec.parameter(f"links[{i}].joint.stiffness").nominal)
                     for i in range(spec.n)])
    jbar = np.array([nom.get(f"links[{i}].joint.rotor_inertia",
                             spec.parameter(f"links[{i}].joint.rotor_inertia").nominal)
                     for i in range(spec.n)])
    return RobustController(
        model=model, qd=np.asarray(spec.setpoint, dtype=float), L11=gain("L11"),
        L21=gain("L21"), L12=gain("L12"), L22=gain("L22"), P1=np.asarray(P1, dtype=float),
        P2=np.asarray(P2, dtype=float), eps1=float(ctl.eps1), eps2=float(ctl.eps2), rho1=rho1,
        rho2=rho2, structure=ctl.structure, kbar=kbar, jbar=jbar, nominal=nominal or None,
    )


# --------------------------------------------------------------------------------------------
# The plant as the analysis sees it
# --------------------------------------------------------------------------------------------


def link_acceleration(model: RobotModel, q: Array, dq: Array, theta: Array, params: Params
                      ) -> Array:
    """q̈ = D⁻¹ (K(θ − q) − C q̇ − G), from the first line of (3).

    Parameters
    ----------
    model
        The dynamics.
    q, dq
        Link positions [rad or m] and velocities [rad/s or m/s], shape (B, n).
    theta
        Motor positions [rad or m], shape (B, n).
    params
        Parameter values by name (floats or arrays of shape (B,)); None: the nominal values.

    Returns
    -------
    ndarray
        q̈, shape (B, n) [rad/s² or m/s²].
    """
    return model.acceleration(q, dq, theta, params)


def _shift(params: Params, rates: Mapping[str, Array] | None, h: Array) -> Params:
    if not rates:
        return params
    base = dict(params or {})
    out = dict(base)
    for name, r in rates.items():
        out[name] = np.asarray(base[name]) + h * np.asarray(r)
    return out


def link_jerk(model: RobotModel, q: Array, dq: Array, theta: Array, dtheta: Array, ddq: Array,
              params: Params, rates: Mapping[str, Array] | None = None) -> Array:
    """q⃛ = d/dt q̈ along (q̇, q̈, θ̇, σ̇): a central directional difference.

    ``rates`` maps parameter names to dσ/dt (time-varying parameters); those names must be in
    ``params``.

    Parameters
    ----------
    model
        The dynamics.
    q, dq
        Link positions [rad or m] and velocities [rad/s or m/s], shape (B, n).
    theta, dtheta
        Motor positions [rad or m] and velocities [rad/s or m/s], shape (B, n).
    ddq
        Link accelerations at this state [rad/s² or m/s²], shape (B, n).
    params
        Parameter values by name (floats or arrays of shape (B,)); None: the nominal values.
    rates
        dσ/dt by parameter name (per s), arrays of shape (B,) or floats; None: constant
        parameters.

    Returns
    -------
    ndarray
        q⃛, shape (B, n) [rad/s³ or m/s³].
    """
    x = np.concatenate([q, dq, theta], -1)
    v = np.concatenate([dq, ddq, dtheta], -1)
    h = _step(STEP1, x, v)
    hc = h[:, None]
    up = link_acceleration(model, q + hc * dq, dq + hc * ddq, theta + hc * dtheta,
                           _shift(params, rates, h))
    dn = link_acceleration(model, q - hc * dq, dq - hc * ddq, theta - hc * dtheta,
                           _shift(params, rates, -h))
    return (up - dn) / (2 * hc)


@dataclass(frozen=True)
class Subsystem2State:
    """The physical state reconstructed from (z1, z2), with the derivatives h2 needs."""

    q: Array
    dq: Array
    theta: Array
    dtheta: Array
    ddq: Array
    dddq: Array
    u1: Array
    u1_dot: Array
    u1_ddot: Array


def state_from_z(ctrl: RobustController, z1: Array, z2: Array, params: Params,
                 rates: Mapping[str, Array] | None = None) -> Subsystem2State:
    """Invert the state transformation (11) at true parameters ``params``.

    θ = Z3 + u1(z1); q̈ from the plant; θ̇ = Z4 + u̇1 with the true q̈ (the analysis'
    information model); q⃛ along the motion, including dσ/dt.

    Parameters
    ----------
    ctrl
        The controller (its u1, u̇1, ü1 and setpoint).
    z1, z2
        Error coordinates, each of shape (B, 2n).
    params
        True parameter values by name (floats or arrays of shape (B,)); None: the nominal
        values.
    rates
        dσ/dt by parameter name (per s); None: constant parameters.

    Returns
    -------
    Subsystem2State
        q, q̇, θ, θ̇, q̈, q⃛ and u1, u̇1, ü1, each of shape (B, n).
    """
    n = ctrl.n
    q = z1[:, :n] + ctrl.qd
    dq = z1[:, n:]
    u1 = ctrl.u1(q, dq)
    theta = z2[:, :n] + u1
    ddq = link_acceleration(ctrl.model, q, dq, theta, params)
    u1d = ctrl.u1_dot(q, dq, ddq)
    dtheta = z2[:, n:] + u1d
    dddq = link_jerk(ctrl.model, q, dq, theta, dtheta, ddq, params, rates)
    u1dd = ctrl.u1_ddot(q, dq, ddq, dddq)
    return Subsystem2State(q, dq, theta, dtheta, ddq, dddq, u1, u1d, u1dd)


def h2(ctrl: RobustController, s: Subsystem2State, z2: Array, params: Params) -> Array:
    """h2 of (31), derived: J̄ (L12 Z3 + L22 Z4 − J⁻¹K(θ − q) − ü1) (docs/theory.md).

    Parameters
    ----------
    ctrl
        The controller (gains L12, L22, J̄).
    s
        The state reconstructed from (z1, z2) (:func:`state_from_z`, at the same ``params``).
    z2
        Error coordinates of subsystem 2, shape (B, 2n).
    params
        True parameter values by name (floats or arrays of shape (B,)); None: the nominal
        values.

    Returns
    -------
    ndarray
        h2, shape (B, n) [N m or N].
    """
    n = ctrl.n
    batch = z2.shape[0]
    k = _diag(ctrl.model.stiffness(params), batch)
    j = _diag(ctrl.model.rotor_inertia(params), batch)
    inner = ctrl.L12 * z2[:, :n] + ctrl.L22 * z2[:, n:] - k * (s.theta - s.q) / j - s.u1_ddot
    return ctrl.jbar * inner


def h2_nominal(ctrl: RobustController, s: Subsystem2State, z2: Array) -> Array:
    """h̄2: h2 as the controller computes it from its nominal model (σ̇ = 0).

    Parameters
    ----------
    ctrl
        The controller (its nominal model, gains L12, L22, K̄, J̄).
    s
        The state (q, q̇, θ, θ̇ are used; q̈, q⃛ and ü1 are recomputed from the nominal model).
    z2
        Error coordinates of subsystem 2, shape (B, 2n).

    Returns
    -------
    ndarray
        h̄2, shape (B, n) [N m or N].
    """
    nominal = ctrl.nominal
    ddq = link_acceleration(ctrl.model, s.q, s.dq, s.theta, nominal)
    dddq = link_jerk(ctrl.model, s.q, s.dq, s.theta, s.dtheta, ddq, nominal)
    u1dd = ctrl.u1_ddot(s.q, s.dq, ddq, dddq)
    n = ctrl.n
    inner = (ctrl.L12 * z2[:, :n] + ctrl.L22 * z2[:, n:]
             - ctrl.kbar * (s.theta - s.q) / ctrl.jbar - u1dd)
    return ctrl.jbar * inner


def static_deflection(model: RobotModel, q: Array, params: Params = None) -> Array:
    """θ − q at static equilibrium: K⁻¹ G(q) (the spring holds gravity, q̇ = q̈ = 0).

    Parameters
    ----------
    model
        The dynamics.
    q
        Link positions, shape (B, n) [rad or m].
    params
        Parameter values by name; None: the nominal values.

    Returns
    -------
    ndarray
        θ − q, shape (B, n) [rad or m].
    """
    k = _diag(model.stiffness(params), q.shape[0])
    return model.gravity(q, params) / k


def initial_states(spec: RobotSpec, model: RobotModel, offsets: Array) -> tuple[Array, Array, Array,
                                                                          Array]:
    """Initial (q, q̇, θ, θ̇) from offsets (B, 4n) within the spec's initial box.

    Offsets are (q − q_d, q̇, θ − q − K̄⁻¹Ḡ(q), θ̇): the arm starts near rest with its springs
    pre-deflected to hold gravity in the nominal model, perturbed by at most the box's
    half-widths (docs/spec-format.md, region.initial).

    Parameters
    ----------
    spec
        The validated spec (setpoint q_d).
    model
        Its dynamics (the deflection uses the spec's nominal values).
    offsets
        Offsets from the rest state, shape (B, 4n), in the order above.

    Returns
    -------
    tuple of ndarray
        q, q̇, θ, θ̇, each of shape (B, n) [rad or m; rad/s or m/s].
    """
    n = spec.n
    q = np.asarray(spec.setpoint, dtype=float) + offsets[:, :n]
    dq = offsets[:, n:2 * n]
    theta = q + static_deflection(model, q, None) + offsets[:, 2 * n:3 * n]
    return q, dq, theta, offsets[:, 3 * n:]
