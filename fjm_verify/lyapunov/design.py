"""The design inputs of the Lyapunov stage: gains, closed-loop matrices, constants, budget.

:class:`Gains` holds the diagonal gains L11, L21, L12, L22 of (64) and builds the closed-loop
matrices A1 of (14) and A2 of (30), ``A_i = [[0, I], [-diag(L_pos), -diag(L_vel)]]``
(:func:`closed_loop_matrix`, checked Hurwitz by :func:`hurwitz_check`);
:class:`BoundaryLayers` holds eps1 (23), eps2 (36) and lambda_E2 (33) and gives eps_bar of
(56); :class:`CouplingBound` says how rho_k >= ||P1 B1|| of (46)-(47) follows from P1, in the
paper's form or its tight form; :class:`GainBudget` is the normalisation lambda_max(P_i) <=
c_i under which the synthesis works (via (20), (35) it keeps the boundary-layer ball no
smaller than the spec's).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .errors import LyapunovError
from .tolerances import FloatArray


def _fmt_eigs(eigs: NDArray[Any]) -> str:
    parts = []
    for v in np.atleast_1d(eigs):
        c = complex(v)
        if abs(c.imag) <= 1e-12 * max(1.0, abs(c)):
            parts.append(f"{c.real:.6g}")
        else:
            parts.append(f"{c.real:.6g}{c.imag:+.6g}j")
    return "[" + ", ".join(parts) + "]"


def hurwitz_check(A: ArrayLike, name: str = "A") -> NDArray[np.complex128]:
    """Eigenvalues of ``A``; raise :class:`LyapunovError` unless every real part is < 0.

    Parameters
    ----------
    A
        Square matrix.
    name
        Name used in the message (``"A1"``, ``"A2"``).

    Returns
    -------
    ndarray
        The eigenvalues, sorted by real part (largest last).
    """
    a = np.asarray(A, dtype=float)
    eigs = np.linalg.eigvals(a)
    eigs = eigs[np.argsort(eigs.real)]
    worst = float(eigs.real.max()) if eigs.size else -math.inf
    # A strict test: a pole on the imaginary axis is not Hurwitz, whatever the rounding.
    margin = 1e-12 * max(1.0, float(np.abs(a).max(initial=0.0)))
    if not worst < 0:
        raise LyapunovError(
            f"{name} is not Hurwitz: eigenvalues {_fmt_eigs(eigs)}, the largest real part is "
            f"{worst:.6g} >= 0; (25)/(37) then have no positive definite solution P")
    if not worst < -margin:
        raise LyapunovError(
            f"{name} is not Hurwitz to working precision: eigenvalues {_fmt_eigs(eigs)}, the "
            f"largest real part {worst:.6g} is not below -{margin:.3g} (1e-12 max|A|): "
            "relative to A's largest entry the slowest pole is not resolved in floating point "
            "(its poles spread over too many orders of magnitude), so the solution P of "
            "(25)/(37) would keep no precision; make the gains less extreme")
    return eigs


def closed_loop_matrix(
    L_pos: ArrayLike,
    L_vel: ArrayLike,
    name: str = "A",
    gain_names: tuple[str, str] = ("L_pos", "L_vel"),
) -> FloatArray:
    """Closed-loop matrix ``A = [[0, I], [-diag(L_pos), -diag(L_vel)]]`` of (14)/(30), (64).

    Parameters
    ----------
    L_pos, L_vel
        Diagonal position and velocity gains, one per joint (L11, L21 for A1; L12, L22 for A2).
    name
        Name of the matrix in error messages.
    gain_names
        Names of the two gains in error messages.

    Returns
    -------
    ndarray, shape (2n, 2n)

    Raises
    ------
    LyapunovError
        If the shapes disagree or ``A`` is not Hurwitz; the message names the joints whose
        gains are at fault (a diagonal-gain block is Hurwitz iff both gains are > 0).
    """
    lp = np.atleast_1d(np.asarray(L_pos, dtype=float))
    lv = np.atleast_1d(np.asarray(L_vel, dtype=float))
    if lp.ndim != 1 or lp.shape != lv.shape or lp.size == 0:
        raise LyapunovError(
            f"{name}: expected {gain_names[0]} and {gain_names[1]} as two vectors of the same "
            f"length n >= 1, got shapes {lp.shape} and {lv.shape}"
        )
    if not (np.all(np.isfinite(lp)) and np.all(np.isfinite(lv))):
        raise LyapunovError(f"{name}: gains must be finite, got {lp.tolist()}, {lv.tolist()}")
    n = lp.size
    A = np.zeros((2 * n, 2 * n))
    A[:n, n:] = np.eye(n)
    A[n:, :n] = -np.diag(lp)
    A[n:, n:] = -np.diag(lv)
    try:
        hurwitz_check(A, name)
    except LyapunovError as exc:
        bad = [
            f"joint {j + 1}: {gain_names[0]} = {lp[j]:.6g}, {gain_names[1]} = {lv[j]:.6g}"
            for j in range(n)
            if not (lp[j] > 0 and lv[j] > 0)
        ]
        if not bad:   # every gain positive: Hurwitz in exact arithmetic, not numerically
            slow = min(range(n), key=lambda j: min(lv[j] / 2.0, lp[j] / lv[j]))
            raise LyapunovError(
                f"{exc} [every gain is positive; joint {slow + 1} ({gain_names[0]} = "
                f"{lp[slow]:.6g}, {gain_names[1]} = {lv[slow]:.6g}) has the slowest decay]"
            ) from None
        raise LyapunovError(
            f"{exc} [{name} = [[0, I], [-diag({gain_names[0]}), -diag({gain_names[1]})]]; "
            f"each joint needs {gain_names[0]} > 0 and {gain_names[1]} > 0: {'; '.join(bad)}]"
        ) from None
    return A


@dataclass(frozen=True)
class Gains:
    """The diagonal controller gains of A1 and A2, eq. (64)."""

    L11: tuple[float, ...]
    """Position gains of subsystem 1 (link error), one per joint."""
    L21: tuple[float, ...]
    """Velocity gains of subsystem 1."""
    L12: tuple[float, ...]
    """Position gains of subsystem 2 (motor error Z3)."""
    L22: tuple[float, ...]
    """Velocity gains of subsystem 2 (Z4)."""

    def __post_init__(self) -> None:
        for f in ("L11", "L21", "L12", "L22"):
            object.__setattr__(self, f, tuple(float(v) for v in np.atleast_1d(getattr(self, f))))
        lengths = {len(self.L11), len(self.L21), len(self.L12), len(self.L22)}
        if len(lengths) != 1 or 0 in lengths:
            raise LyapunovError(
                "gains: L11, L21, L12, L22 must have the same length n >= 1, got "
                f"{len(self.L11)}, {len(self.L21)}, {len(self.L12)}, {len(self.L22)}"
            )

    @property
    def n(self) -> int:
        """Number of joints."""
        return len(self.L11)

    @property
    def uniform(self) -> bool:
        """Whether every joint has the same four gains."""
        return all(len(set(getattr(self, f))) == 1 for f in ("L11", "L21", "L12", "L22"))

    def A1(self) -> FloatArray:
        """A1 of (14), checked Hurwitz."""
        return closed_loop_matrix(self.L11, self.L21, "A1", ("L11", "L21"))

    def A2(self) -> FloatArray:
        """A2 of (30), checked Hurwitz."""
        return closed_loop_matrix(self.L12, self.L22, "A2", ("L12", "L22"))

    def slowest_time_constant(self) -> float:
        """1 / min |Re λ| over the eigenvalues of A1 and A2 [s]: the slowest mode of the
        nominal closed loop, which a simulation has to outlast to have exercised it."""
        lam = np.concatenate([np.linalg.eigvals(self.A1()), np.linalg.eigvals(self.A2())])
        slowest = float(np.min(np.abs(lam.real)))
        return 1.0 / slowest if slowest > 0 else math.inf


@dataclass(frozen=True)
class BoundaryLayers:
    """Boundary-layer widths and the constant of Assumption 3 that enter eps_bar (56)."""

    eps1: float
    """epsilon1 of u1, eq. (23)."""
    eps2: float
    """epsilon2 of u, eq. (36)."""
    lambda_E2: float
    """lambda_E2 = min lambda_min(E2) of (33); must be > -1."""

    def __post_init__(self) -> None:
        if not (self.eps1 > 0 and self.eps2 > 0 and math.isfinite(self.eps1 + self.eps2)):
            raise LyapunovError(
                f"boundary layers: expected eps1 > 0 and eps2 > 0, got {self.eps1}, {self.eps2}"
            )
        if not (self.lambda_E2 > -1 and math.isfinite(self.lambda_E2)):
            raise LyapunovError(
                f"lambda_E2: Assumption 3 (33) needs lambda_E2 > -1, got {self.lambda_E2}"
            )

    def eps_bar(self, n: int) -> float:
        """eps_bar = n eps1 / 2 + eps2 (1 + lambda_E2) / 2, eq. (56)."""
        return n * self.eps1 / 2.0 + self.eps2 * (1.0 + self.lambda_E2) / 2.0


@dataclass(frozen=True)
class CouplingBound:
    """How rho_k >= ||P1 B1|| of (46)-(47) is obtained from P1 (the constants come from the
    bounds stage).

    ``paper-47``: rho_k = ||P1|| k_max / alpha, as printed in (47).
    ``tight``: rho_k = ||P1 [0; I]|| beta; valid because B1 = [0; D^-1 K], so
    ||P1 B1|| <= ||P1 [0; I]|| ||D^-1 K||, and never larger than the paper's value.
    """

    form: Literal["paper-47", "tight"]
    """Which bound."""
    k_max: float | None = None
    """max ||K(sigma)|| over Sigma (paper-47)."""
    alpha: float | None = None
    """min lambda_min(D(q, sigma)) of Assumption 4 (38) (paper-47)."""
    beta: float | None = None
    """max ||D^-1(q, sigma) K(sigma)|| over q and Sigma (tight)."""
    method: str = "given"
    """Provenance of the constants (e.g. 'sampled, 20000 points, seed 1' or 'rigorous')."""

    def __post_init__(self) -> None:
        if self.form == "paper-47":
            ok = (
                self.k_max is not None
                and self.alpha is not None
                and self.k_max > 0
                and self.alpha > 0
            )
            if not ok:
                raise LyapunovError(
                    "coupling bound paper-47: needs k_max > 0 and alpha > 0 (Assumption 4), "
                    f"got k_max={self.k_max}, alpha={self.alpha}"
                )
        elif self.form == "tight":
            if self.beta is None or not self.beta > 0:
                raise LyapunovError(f"coupling bound tight: needs beta > 0, got {self.beta}")
        else:
            raise LyapunovError(
                f"coupling bound: form must be 'paper-47' or 'tight', got {self.form!r}"
            )

    @property
    def scale(self) -> float:
        """The constant c with rho_k = c * ||P1 S|| (S = I or [0; I])."""
        if self.form == "paper-47":
            assert self.k_max is not None and self.alpha is not None
            return self.k_max / self.alpha
        assert self.beta is not None
        return self.beta

    def rho_k(self, P1: ArrayLike) -> float:
        """rho_k for the given P1 (a 2n x 2n matrix), eq. (47) or its tight form."""
        p = np.asarray(P1, dtype=float)
        n = p.shape[0] // 2
        block = p if self.form == "paper-47" else p[:, n:]
        return float(np.linalg.norm(block, 2)) * self.scale


@dataclass(frozen=True)
class GainBudget:
    """Normalisation of the synthesis (pitfall 1): lambda_max(P_i) <= the budget.

    Since |mu_1i| <= ||B1bar|| lambda_max(P1) ||z1|| rho1 (20), and likewise for mu2 (35), a
    budget no larger than the spec's keeps the ball of z in which u1 and u are in their
    boundary layers no smaller than the spec's: the synthesis cannot improve d_z by turning
    the controller into a sharper switch.
    """

    lam_max_P1: float
    """Upper bound on lambda_max(P1)."""
    lam_max_P2: float
    """Upper bound on lambda_max(P2)."""
    source: str = "given"
    """Where the numbers come from (e.g. "the spec's P1, P2")."""

    def __post_init__(self) -> None:
        if not (self.lam_max_P1 > 0 and self.lam_max_P2 > 0):
            raise LyapunovError(
                f"gain budget: expected lam_max_P1 > 0 and lam_max_P2 > 0, got "
                f"{self.lam_max_P1}, {self.lam_max_P2}"
            )

    @classmethod
    def from_design(
        cls, P1: ArrayLike, P2: ArrayLike, source: str = "the spec's P1, P2"
    ) -> GainBudget:
        """The budget equal to a given design's lambda_max(P1), lambda_max(P2).

        Parameters
        ----------
        P1, P2
            The design's Lyapunov matrices, shape (2n, 2n).
        source
            Where they come from, for the notes.

        Returns
        -------
        GainBudget
            lam_max_P1, lam_max_P2 equal to the design's largest eigenvalues.
        """
        return cls(
            lam_max_P1=float(np.linalg.eigvalsh(np.asarray(P1, dtype=float))[-1]),
            lam_max_P2=float(np.linalg.eigvalsh(np.asarray(P2, dtype=float))[-1]),
            source=source,
        )
