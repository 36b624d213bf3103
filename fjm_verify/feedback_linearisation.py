"""The feedback-linearisation baseline of the seed paper's section V (Figs 2-4).

Spong's exact linearisation of the elastic-joint model (2)-(3), built on the NOMINAL model
(D̄, C̄, Ḡ, K̄, J̄): the controller never sees σ. With y = q as output and
a(q, q̇, θ) = D̄⁻¹(K̄(θ − q) − C̄q̇ − Ḡ) the nominal link acceleration,

    q̈  = a(q, q̇, θ)
    q⃛  = d/dt a = ∂a/∂(q, q̇, θ) · (q̇, q̈, θ̇)                          (jerk)
    q⁗ = b(x) + D̄⁻¹K̄ θ̈,   b(x) = d²a/dt² evaluated with θ̈ = 0

because a is affine in θ with ∂a/∂θ = D̄⁻¹K̄. Imposing q⁗ = v with the linear pole-placement
law v = −k3 q⃛ − k2 q̈ − k1 q̇ − k0 (q − q_d) (setpoint: all reference derivatives zero) gives
the motor acceleration θ̈* = K̄⁻¹D̄ (v − b) and, through the nominal motor equation,

    u = J̄ θ̈* + K̄ (θ − q).

On the nominal plant every joint error then obeys e⁗ + k3 e⃛ + k2 ë + k1 ė + k0 e = 0 exactly
(tests/test_feedback_linearisation.py checks it). The derivatives are computed from measured
(q, q̇, θ, θ̇) only: q̈ and q⃛ come from the nominal model, never from an accelerometer (this is how
Spong's scheme is implemented with full state feedback). q⃛ is a central directional difference and
b a second-order directional difference along x(s) = x + s ẋ + s²/2 ẍ with ẍ = (q̈, q⃛, 0),
the same device as :mod:`fjm_verify.control` uses for u̇1 and ü1.

Gains: the paper does not give them. By default each joint's four poles are the roots of
(s² + L21 s + L11)(s² + L22 s + L12), the characteristic polynomials of the robust design's
A1 and A2 (64): the baseline then has the same linear error dynamics the robust controller's
analysis is built on, which makes the comparison about robustness, not about bandwidth.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .control import link_acceleration
from .errors import ModelError
from .spec import RobotSpec

if TYPE_CHECKING:
    from .model import RobotModel

Array = NDArray[np.float64]

#: Relative step of the first-order directional difference for the jerk.
STEP1 = 1e-6
#: Relative step of the second-order directional difference for b(x).
STEP2 = 1e-4


@dataclass(frozen=True)
class FeedbackLinearisation:
    """Spong's feedback linearisation on the nominal model (see the module docstring)."""

    model: RobotModel
    """The dynamics (fjm_verify.model.RobotModel); only nominal values are used."""
    qd: Array
    """Setpoint q_d (n,)."""
    gains: Array
    """(n, 4): per joint (k0, k1, k2, k3) of v = −k3 q⃛ − k2 q̈ − k1 q̇ − k0 e."""
    poles: Array
    """(n, 4) complex: the closed-loop poles the gains place (per joint)."""
    kbar: Array
    """Nominal stiffness diagonal K̄."""
    jbar: Array
    """Nominal rotor-inertia diagonal J̄."""
    nominal: Mapping[str, float] | None = None
    """Parameter values of the controller's model; None: the spec's nominal values."""

    @property
    def n(self) -> int:
        return int(self.qd.size)

    def acceleration(self, q: Array, dq: Array, theta: Array) -> Array:
        """a(q, q̇, θ): the nominal model's link acceleration.

        Parameters
        ----------
        q, dq
            Link positions [rad or m] and velocities [rad/s or m/s], shape (B, n).
        theta
            Motor positions [rad or m], shape (B, n).

        Returns
        -------
        ndarray
            q̈ of the controller's model, shape (B, n) [rad/s² or m/s²].
        """
        return link_acceleration(self.model, q, dq, theta, self.nominal)

    def derivatives(self, q: Array, dq: Array, theta: Array, dtheta: Array
                    ) -> tuple[Array, Array, Array]:
        """(q̈, q⃛, b) from the nominal model: acceleration, jerk and the θ̈-free part of the
        fourth derivative.

        Parameters
        ----------
        q, dq
            Link positions [rad or m] and velocities [rad/s or m/s], shape (B, n).
        theta, dtheta
            Motor positions [rad or m] and velocities [rad/s or m/s], shape (B, n).

        Returns
        -------
        tuple of ndarray
            q̈, q⃛ and b, each of shape (B, n) [per s², s³, s⁴].
        """
        b = q.shape[0]
        ddq = self.acceleration(q, dq, theta)
        x = np.concatenate([q, dq, theta], -1)
        v = np.concatenate([dq, ddq, dtheta], -1)
        xn = np.sqrt(np.einsum("bi,bi->b", x, x))
        vn = np.sqrt(np.einsum("bi,bi->b", v, v))
        # jerk: central difference along (q̇, q̈, θ̇), both points in one batched call
        h1 = (STEP1 * (1.0 + xn) / np.maximum(vn, 1.0))[:, None]
        a2 = self.acceleration(np.concatenate([q + h1 * dq, q - h1 * dq]),
                               np.concatenate([dq + h1 * ddq, dq - h1 * ddq]),
                               np.concatenate([theta + h1 * dtheta, theta - h1 * dtheta]))
        jerk = (a2[:b] - a2[b:]) / (2.0 * h1)
        # b(x): second difference along the second-order path with θ̈ = 0, centre = ddq
        h = (STEP2 * (1.0 + xn) / np.maximum(vn, 1.0))[:, None]
        qs = np.concatenate([q + h * dq + 0.5 * h**2 * ddq, q - h * dq + 0.5 * h**2 * ddq])
        vs = np.concatenate([dq + h * ddq + 0.5 * h**2 * jerk, dq - h * ddq + 0.5 * h**2 * jerk])
        ts = np.concatenate([theta + h * dtheta, theta - h * dtheta])
        a3 = self.acceleration(qs, vs, ts)
        four = (a3[:b] - 2.0 * ddq + a3[b:]) / h**2
        return ddq, jerk, four

    def u(self, q: Array, dq: Array, theta: Array, dtheta: Array,
          ddq: Array | None = None) -> Array:
        """Motor torque. ``ddq`` (a measured acceleration) is ignored: the law uses the nominal
        model's q̈ and q⃛, from (q, q̇, θ, θ̇) only.

        Parameters
        ----------
        q, dq
            Link positions [rad or m] and velocities [rad/s or m/s], shape (B, n).
        theta, dtheta
            Motor positions [rad or m] and velocities [rad/s or m/s], shape (B, n).
        ddq
            Ignored (the signature of :class:`fjm_verify.simulate.closedloop.Controller`).

        Returns
        -------
        ndarray
            Motor input, shape (B, n) [N m or N].
        """
        acc, jerk, four = self.derivatives(q, dq, theta, dtheta)
        k = self.gains
        v = -(k[:, 3] * jerk + k[:, 2] * acc + k[:, 1] * dq + k[:, 0] * (q - self.qd))
        dbar = self.model.inertia(q, self.nominal)
        ddtheta = np.einsum("bij,bj->bi", dbar, v - four) / self.kbar
        return self.jbar * ddtheta + self.kbar * (theta - q)


def gains_from_poles(poles: ArrayLike) -> Array:
    """(k0, k1, k2, k3) per joint from four poles per joint, (n, 4).

    The monic polynomial Π (s − p) = s⁴ + k3 s³ + k2 s² + k1 s + k0 must be real and
    Hurwitz.
    """
    p = np.atleast_2d(np.asarray(poles, dtype=complex))
    if p.shape[-1] != 4:
        raise ModelError(f"feedback linearisation: expected 4 poles per joint, got {p.shape}")
    out = np.zeros((p.shape[0], 4))
    for i, row in enumerate(p):          # n rows, once per controller build
        c = np.poly(row)
        if np.max(np.abs(c.imag)) > 1e-9 * max(1.0, float(np.max(np.abs(c.real)))):
            raise ModelError(f"feedback linearisation: joint {i + 1}: poles {row} are not "
                             "closed under conjugation")
        if np.any(row.real >= 0):
            raise ModelError(f"feedback linearisation: joint {i + 1}: poles {row} are not all "
                             "in the open left half-plane")
        out[i] = c.real[::-1][:4]
    return out


def default_poles(spec: RobotSpec) -> Array:
    """Per joint the roots of (s² + L21 s + L11)(s² + L22 s + L12), (n, 4) complex."""
    ctl = spec.doc.controller
    out = np.zeros((spec.n, 4), dtype=complex)
    for i in range(spec.n):
        r1 = np.roots([1.0, ctl.L21[i], ctl.L11[i]])
        r2 = np.roots([1.0, ctl.L22[i], ctl.L12[i]])
        out[i] = np.sort_complex(np.concatenate([r1, r2]))
    return out


def build_baseline(spec: RobotSpec, model: RobotModel, *, poles: ArrayLike | None = None,
                   nominal: Mapping[str, float] | None = None) -> FeedbackLinearisation:
    """The feedback-linearisation baseline of ``spec``.

    Parameters
    ----------
    spec, model
        The spec and its dynamics.
    poles
        (n, 4) closed-loop poles per joint; None: :func:`default_poles`.
    nominal
        Parameter values of the controller's model (name -> value); None: the spec's nominal
        values (the paper's setting: the baseline knows only the nominal model).

    Returns
    -------
    FeedbackLinearisation
        The baseline controller of section V, placing the poles of each joint's fourth-order
        error dynamics.
    """
    pl = default_poles(spec) if poles is None else np.asarray(poles, dtype=complex)
    pl = np.broadcast_to(np.atleast_2d(pl), (spec.n, 4)).copy()
    nom = dict(nominal or {})

    def value(name: str) -> float:
        return float(nom.get(name, spec.parameter(name).nominal))

    kbar = np.array([value(f"links[{i}].joint.stiffness") for i in range(spec.n)])
    jbar = np.array([value(f"links[{i}].joint.rotor_inertia") for i in range(spec.n)])
    return FeedbackLinearisation(model=model, qd=np.asarray(spec.setpoint, dtype=float),
                                 gains=gains_from_poles(pl), poles=pl, kbar=kbar, jbar=jbar,
                                 nominal=nominal or None)
