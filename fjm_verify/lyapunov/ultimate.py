"""The uniform ultimate bound (55)-(59) and the reaching time.

From V' <= -rate V + eps_bar and gamma1 ||z||^2 <= V <= gamma2 ||z||^2, an
:class:`UltimateBound` gives the ultimate bound d_z of (59) and the uniform bound d(r0) of
(57), for the paper's certificate (Young's inequality (46) and (55), rate gamma3 / gamma2) and
for the joint certificate (the cross term kept, rate kappa). :func:`reaching_time` is the time
to reach a radius d, in the corrected linear form of (58) or by the comparison lemma;
:class:`ReachingCurve` is T as a function of d, for plotting.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .equations import _frozen
from .tolerances import FloatArray


def reaching_time(
    d: ArrayLike,
    r0: float,
    *,
    gamma1: float,
    gamma2: float,
    rate: float,
    eps_bar: float,
    form: Literal["linear", "comparison"] = "comparison",
) -> FloatArray:
    """Time after which ||z(t)|| <= d is guaranteed for every ||z(0)|| <= r0.

    From V' <= -rate V + eps_bar and gamma1 ||z||^2 <= V <= gamma2 ||z||^2 (rate = gamma3 /
    gamma2 for the paper's (55)). With V0 = gamma2 r0^2, c = gamma1 d^2, V_inf = eps_bar/rate:

    * ``linear``, the corrected (58): while V > c, V' <= -(rate c - eps_bar), so
      T = (V0 - c) / (rate c - eps_bar);
    * ``comparison``: the comparison lemma, V(t) <= V_inf + (V0 - V_inf) e^(-rate t), so
      T = ln((V0 - V_inf) / (c - V_inf)) / rate, never larger than the linear form.

    Both are 0 when V0 <= c and +inf when d <= d_z = sqrt(V_inf / gamma1) (the target is not
    guaranteed to be reached at all; (58) diverges there).

    Parameters
    ----------
    d
        Target radius (scalar or array).
    r0
        Initial radius.
    gamma1, gamma2
        Lower and upper bounds of V / ||z||^2.
    rate
        Decay rate kappa of V.
    eps_bar
        Constant of (56).
    form
        ``linear`` or ``comparison``.

    Returns
    -------
    ndarray
        T per target radius, shape of ``d`` [s]; 0 where already inside, inf where not
        guaranteed to be reached.
    """
    dd = np.asarray(d, dtype=float)
    if not rate > 0:
        return np.full(dd.shape, math.inf)
    v0 = gamma2 * float(r0) ** 2
    c = gamma1 * dd**2
    v_inf = eps_bar / rate
    reached = v0 <= c
    reachable = c > v_inf
    with np.errstate(divide="ignore", invalid="ignore"):
        if form == "linear":
            t = (v0 - c) / (rate * c - eps_bar)
        elif form == "comparison":
            t = np.log((v0 - v_inf) / (c - v_inf)) / rate
        else:
            raise ValueError(f"form must be 'linear' or 'comparison', got {form!r}")
    out = np.where(reached, 0.0, np.where(reachable, t, math.inf))
    return np.asarray(out, dtype=float)


@dataclass(frozen=True)
class UltimateBound:
    """The uniform ultimate bound of one certificate, V' <= -rate V + eps_bar."""

    certificate: Literal["young-46", "joint"]
    """``young-46``: the paper's (46) + (55), rate = gamma3 / gamma2. ``joint``: the cross term
    kept in [a b] M [a b]^T with a = ||z1||, b = ||z2||, rate = kappa, the generalised
    eigenvalue of M against diag(lam_max P1, lam_max P2)."""
    holds: bool
    """Whether the certificate proves anything (rate > 0)."""
    rate: float
    """Decay rate of V outside the bound."""
    V_inf: float
    """Ultimate level of V: eps_bar / rate."""
    d_z: float
    """Ultimate bound on ||z||: sqrt(V_inf / gamma1); (59)'s d_z for young-46."""
    gamma1: float
    """min lambda_min(P1, P2)."""
    gamma2: float
    """max lambda_max(P1, P2)."""
    eps_bar: float
    """eps_bar of (56)."""

    def uniform_bound(self, r0: float) -> float:
        """d(r0) of (57): bound on ||z(t)|| for all t when ||z(0)|| <= r0."""
        if not self.holds:
            return math.inf
        return math.sqrt(max(self.gamma2 * r0**2, self.V_inf) / self.gamma1)

    def T(self, d: ArrayLike, r0: float, form: Literal["linear", "comparison"]) -> FloatArray:
        """Reaching time to radius d from radius r0, see :func:`reaching_time`.

        Parameters
        ----------
        d
            Target radius (scalar or array).
        r0
            Initial radius.
        form
            ``linear`` or ``comparison``.

        Returns
        -------
        ndarray
            T per target radius, shape of ``d`` [s].
        """
        return reaching_time(
            d, r0, gamma1=self.gamma1, gamma2=self.gamma2, rate=self.rate,
            eps_bar=self.eps_bar, form=form,
        )


def _ultimate_bounds(
    eig_p1: NDArray[Any],
    eig_p2: NDArray[Any],
    lam_q1: float,
    lam_q2: float,
    rho_k: float,
    gamma3: float,
    eps_bar: float,
) -> tuple[UltimateBound, UltimateBound]:
    g1 = float(min(eig_p1[0], eig_p2[0]))
    g2 = float(max(eig_p1[-1], eig_p2[-1]))
    inf = math.inf

    def make(cert: Literal["young-46", "joint"], rate: float) -> UltimateBound:
        ok = rate > 0 and g1 > 0
        v_inf = eps_bar / rate if ok else inf
        return UltimateBound(
            certificate=cert, holds=ok, rate=rate, V_inf=v_inf,
            d_z=math.sqrt(v_inf / g1) if ok else inf, gamma1=g1, gamma2=g2, eps_bar=eps_bar,
        )

    young = make("young-46", gamma3 / g2)
    M = np.array([[lam_q1, -rho_k], [-rho_k, lam_q2]])
    s = 1.0 / np.sqrt(np.array([eig_p1[-1], eig_p2[-1]]))
    kappa = float(np.linalg.eigvalsh(M * np.outer(s, s))[0])
    joint = make("joint", kappa)
    return young, joint


@dataclass(frozen=True)
class ReachingCurve:
    """Reaching time T as a function of the target radius d, for plotting."""

    r0: float
    """Initial radius ||z(0)|| <= r0."""
    d: FloatArray
    """Target radii, ascending, all above the smaller d_z."""
    T_58: FloatArray
    """Corrected (58), young-46 certificate (inf where d <= d_z)."""
    T_comparison: FloatArray
    """Comparison lemma, young-46 certificate."""
    T_joint: FloatArray
    """Comparison lemma, joint certificate."""


def _curve(young: UltimateBound, joint: UltimateBound, r0: float, points: int) -> ReachingCurve:
    lows = [b.d_z for b in (young, joint) if b.holds]
    if not lows:
        empty = _frozen(np.zeros(0))
        return ReachingCurve(r0=r0, d=empty, T_58=empty, T_comparison=empty, T_joint=empty)
    lo = min(lows) * (1.0 + 1e-3)
    # Up to where both times are 0: gamma1 d^2 >= gamma2 r0^2.
    hi = max(r0 * math.sqrt(young.gamma2 / young.gamma1), 4.0 * max(lows))
    d = np.geomspace(lo, hi, points)
    return ReachingCurve(
        r0=r0,
        d=_frozen(d),
        T_58=_frozen(young.T(d, r0, "linear")),
        T_comparison=_frozen(young.T(d, r0, "comparison")),
        T_joint=_frozen(joint.T(d, r0, "comparison")),
    )
