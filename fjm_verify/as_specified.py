"""The controller as specified: the Lyapunov equations (25), (37) of the spec's gains, its
boundary layers, and the coupling bound (47) built from the proven ends of the constants."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from . import lyapunov as lyap
from .assumption_constants import Constants, RhoK, rho_k
from .errors import FjmError
from .spec import RobotSpec


@dataclass(frozen=True)
class SpecifiedDesign:
    """The Lyapunov side of the spec's controller, before any bounding function."""

    gains: lyap.Gains
    """L11, L21, L12, L22 of the spec."""
    lyap1: lyap.LyapunovSolution
    """(25): A1, P1, Q1."""
    lyap2: lyap.LyapunovSolution
    """(37): A2, P2, Q2."""
    q_given: tuple[bool, bool]
    """Whether the spec gives Q1 (else P1), Q2 (else P2)."""
    layers: lyap.BoundaryLayers
    """eps1, eps2 and lambda_E2."""
    rho_k: RhoK
    """rho_k of (47) for P1, both forms."""
    coupling: lyap.CouplingBound
    """The constants of the coupling bound the analysis uses."""

    @property
    def definite(self) -> bool:
        """Whether P1 and P2 are numerically positive definite (else no bound rests on
        them, and they give no gain budget)."""
        return bool(min(np.linalg.eigvalsh(self.lyap1.P).min(),
                        np.linalg.eigvalsh(self.lyap2.P).min()) > 0)

    def analyse(self, r0: float) -> lyap.LyapunovResult:
        """Condition (54), the ultimate bound and the reaching time from radius ``r0``."""
        q1, q2 = self.q_given
        return lyap.analyse(self.gains, self.coupling, self.layers, r0=r0,
                            Q1=self.lyap1.Q if q1 else None, P1=None if q1 else self.lyap1.P,
                            Q2=self.lyap2.Q if q2 else None, P2=None if q2 else self.lyap2.P)


def specified_design(spec: RobotSpec, constants: Constants, samples: int, seed: int
                     ) -> SpecifiedDesign:
    """The design of the spec's controller section.

    Parameters
    ----------
    spec
        The validated spec.
    constants
        The assumption constants (their proven ends are used where proven).
    samples, seed
        The constants' sample count and seed, named in the coupling bound's method when
        max ||D^-1 K|| is not proven.

    Returns
    -------
    SpecifiedDesign
        The spec's gains, the solutions of (25) and (37) (from the spec's Q, or its P), the
        boundary layers, rho_k and the coupling bound.
    """
    n = spec.n
    ctl = spec.doc.controller
    gains = lyap.Gains(tuple(ctl.L11), tuple(ctl.L21), tuple(ctl.L12), tuple(ctl.L22))
    q1, q2 = _matrix(ctl.Q1, n), _matrix(ctl.Q2, n)
    sol1 = _lyapunov(gains.A1(), q1, _matrix(ctl.P1, n), "1")
    sol2 = _lyapunov(gains.A2(), q2, _matrix(ctl.P2, n), "2")
    if constants.beta.proven and constants.beta.bound is not None:
        est = (f"proven bound of max ||D^-1 K|| (branch and bound, "
               f"{constants.beta.bound.boxes} boxes)")
    else:
        est = f"sampled/optimised, {samples} points, seed {seed}"
    # the proven ends where proven; beta widened by the rounding of ||P1 [0; I]||
    alpha_used = constants.alpha.sound_min if constants.alpha.sound_min > 0 else \
        constants.alpha.value
    coupling = lyap.CouplingBound(
        "tight", k_max=constants.k_max.sound_max, alpha=alpha_used,
        beta=constants.beta.sound_max * (1.0 + 128 * n * 2.0**-53), method=est)
    return SpecifiedDesign(
        gains=gains, lyap1=sol1, lyap2=sol2, q_given=(q1 is not None, q2 is not None),
        layers=lyap.BoundaryLayers(ctl.eps1, ctl.eps2, constants.lambda_E2.sound_min),
        rho_k=rho_k(constants, sol1.P), coupling=coupling)


def equation_problems(ctl: Any, n: int) -> list[tuple[str, str]]:
    """What the Lyapunov equations (25), (37) refuse in a controller section, as
    (field, reason): the same closed-loop matrices and solutions :func:`specified_design`
    computes (milliseconds), so that the loader reports them before any work.

    Parameters
    ----------
    ctl
        The validated controller section (``fjm_verify.spec.document.Controller``).
    n
        Number of joints.

    Returns
    -------
    list of (str, str)
        Per subsystem at most one problem: the field to blame (``L11`` for the gains of
        A1, ``Q1`` or ``P1`` for the matrix) and the Lyapunov stage's message.
    """
    gains = lyap.Gains(tuple(ctl.L11), tuple(ctl.L21), tuple(ctl.L12), tuple(ctl.L22))
    out = []
    for tag, (lp, lv), q, p in (("1", ("L11", "L21"), ctl.Q1, ctl.P1),
                                ("2", ("L12", "L22"), ctl.Q2, ctl.P2)):
        try:
            a = gains.A1() if tag == "1" else gains.A2()
        except lyap.LyapunovError as exc:
            out.append((lp, f"{exc} (the gains {lp}, {lv})"))
            continue
        try:
            sol = _lyapunov(a, _matrix(q, n), _matrix(p, n), tag)
        except FjmError as exc:   # LyapunovError, or the solver failing on these inputs
            out.append(("Q" + tag if q is not None else "P" + tag,
                        f"{exc} (with the gains {lp}, {lv})"))
            continue
        eig = np.asarray(sol.eig_P, dtype=float)
        if q is not None and not eig[0] > lyap.EIG_RTOL * abs(eig[-1]):
            # the residual check is relative to ||A|| ||P||: with extreme gains a P of the
            # wrong sign passes it, so the solution itself is checked here
            eq = 25 if tag == "1" else 37
            out.append((lp, f"the solution P{tag} of ({eq}) for these gains and Q{tag} has "
                        f"eigenvalues [{eig[0]:.6g} .. {eig[-1]:.6g}]: "
                        + ("not positive definite in floating point"
                           if eig[0] <= 0 else f"its smallest is not above {lyap.EIG_RTOL:g} "
                           "times its largest")
                        + f", so nothing computed from it keeps its precision; make the ratio "
                        f"of {lp} to {lv} less extreme (the gains {lp}, {lv})"))
    return out


def _matrix(raw: Any, n: int) -> np.ndarray | None:
    """A spec matrix field (identity, diagonal list or full) as an array."""
    if raw is None:
        return None
    if raw == "identity":
        return np.eye(2 * n)
    a = np.asarray(raw, dtype=float)
    return np.diag(a) if a.ndim == 1 else a


def _lyapunov(a: np.ndarray, q: np.ndarray | None, p: np.ndarray | None, tag: str
              ) -> lyap.LyapunovSolution:
    """(25)/(37) from the spec's Q (or its P: the validated spec gives exactly one)."""
    if q is not None:
        return lyap.solve_lyapunov(a, q, tag)
    assert p is not None
    return lyap.lyapunov_from_p(a, p, tag)
