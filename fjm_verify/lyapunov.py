"""Lyapunov stage: Lyapunov equations, condition (54), the ultimate bound and its synthesis.

This stage is purely numerical. It takes the controller's diagonal gains, the weighting
matrices (Q1, Q2 or P1, P2), the boundary-layer widths and the assumption constants computed
by the bounds stage, and returns frozen results that say what is guaranteed and how each
number was obtained:

* :func:`solve_lyapunov` / :func:`lyapunov_from_p`: eqs (25), (37) in either direction;
* :func:`condition_54`: condition (54) with the best tau1 (closed form), why it fails and
  what would repair it;
* :func:`analyse`: gamma1..gamma3, eps_bar, R_z, d_z and T_z of (55)-(59) for the controller
  as specified, for the paper's Young coupling (46) and for the joint certificate;
* :func:`synthesise`: the SDP (cvxpy + Clarabel) for P1, P2 under an explicit gain budget
  (THEORY.md pitfall 1), every answer re-checked with numpy (:func:`recheck`);
* :func:`search_gains`: the outer search over the diagonal gains (issue 3 item 5).

Conventions. The error state of subsystem i is ``z_i = (e, de)`` with the n positions first
and the n velocities second, so ``A_i = [[0, I], [-diag(L_pos), -diag(L_vel)]]`` as in (64).
The derivation of every formula, and where it departs from the printed paper, is in
``docs/lyapunov.md``.
"""

from __future__ import annotations

import math
import time
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from fractions import Fraction
from typing import Any, Literal

import numpy as np
import scipy
import scipy.linalg
import scipy.optimize
from numpy.typing import ArrayLike, NDArray

from .errors import EXIT_INVALID, FjmError, SolverError, UndecidedError

__all__ = [
    "LyapunovError",
    "SolverStatus",
    "STATUS_MAP",
    "map_status",
    "closed_loop_matrix",
    "hurwitz_check",
    "Gains",
    "BoundaryLayers",
    "CouplingBound",
    "LyapunovSolution",
    "solve_lyapunov",
    "lyapunov_from_p",
    "Repair",
    "Condition54",
    "Condition54Undecided",
    "Decision",
    "decide",
    "lam_min_error",
    "rho_k_error",
    "best_tau1",
    "condition_54",
    "UltimateBound",
    "reaching_time",
    "ReachingCurve",
    "SolverInfo",
    "Recheck",
    "recheck",
    "GainBudget",
    "LyapunovResult",
    "analyse",
    "synthesise",
    "GainLimits",
    "GainSearchResult",
    "search_gains",
]

FloatArray = NDArray[np.float64]

#: Relative residual of a Lyapunov equation above which a solution is not trusted.
RESIDUAL_TOL = 1e-8
#: The same for a pair (P, Q) returned by an interior-point solver (its own tolerance ~1e-8).
SOLVER_RESIDUAL_TOL = 1e-6
#: An eigenvalue counts as positive when it exceeds this fraction of the largest one.
EIG_RTOL = 1e-10
#: A solver's claimed objective pieces must be reproduced by numpy to this relative accuracy.
CLAIM_RTOL = 1e-5


class LyapunovError(FjmError):
    """The gains or weighting matrices cannot be used: A_i is not Hurwitz, Q_i is not
    positive definite, or a given P_i is not a Lyapunov matrix for A_i.

    These are defects of the controller as specified (the method requires them), hence the
    exit code of an invalid input.
    """

    exit_code = EXIT_INVALID


# --------------------------------------------------------------------------------------------
# Solver statuses
# --------------------------------------------------------------------------------------------

SolverStatus = Literal["optimal", "inaccurate", "infeasible", "unbounded", "error"]

#: cvxpy's status strings mapped onto the tool's vocabulary. Anything not listed is "error".
#: "infeasible_or_unbounded" is not a definite claim about either, hence "error";
#: "user_limit" (an iteration or time limit, best point returned) is what cvxpy itself counts
#: as inaccurate.
STATUS_MAP: dict[str, SolverStatus] = {
    "optimal": "optimal",
    "optimal_inaccurate": "inaccurate",
    "infeasible": "infeasible",
    "infeasible_inaccurate": "inaccurate",
    "unbounded": "unbounded",
    "unbounded_inaccurate": "inaccurate",
    "infeasible_or_unbounded": "error",
    "user_limit": "inaccurate",
    "solver_error": "error",
}


def map_status(result: object) -> SolverStatus:
    """Map a solver status onto ``optimal / inaccurate / infeasible / unbounded / error``.

    Parameters
    ----------
    result
        A status string, ``None``, or any object with a ``status`` attribute (a
        ``cvxpy.Problem`` after ``solve``, or a stub in tests).

    Returns
    -------
    str
        The vocabulary word. Only ``"optimal"`` can ever lead to a pass; an unknown or
        missing status is ``"error"``.
    """
    if isinstance(result, str) or result is None:
        status: object = result
    else:
        status = getattr(result, "status", None)
    if not isinstance(status, str):
        return "error"
    return STATUS_MAP.get(status.strip().lower(), "error")


# --------------------------------------------------------------------------------------------
# Closed-loop matrices and gains
# --------------------------------------------------------------------------------------------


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
    if not worst < -1e-12 * max(1.0, float(np.abs(a).max(initial=0.0))):
        raise LyapunovError(
            f"{name} is not Hurwitz: eigenvalues {_fmt_eigs(eigs)}, the largest real part is "
            f"{worst:.6g} >= 0; (25)/(37) then have no positive definite solution P"
        )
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
        hint = "; ".join(bad) if bad else "no joint has a non-positive gain (rounding?)"
        raise LyapunovError(
            f"{exc} [{name} = [[0, I], [-diag({gain_names[0]}), -diag({gain_names[1]})]]; "
            f"each joint needs {gain_names[0]} > 0 and {gain_names[1]} > 0: {hint}]"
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

    def to_dict(self) -> dict[str, list[float]]:
        """Plain lists, for the certificate."""
        return {f: list(getattr(self, f)) for f in ("L11", "L21", "L12", "L22")}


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

    def to_dict(self) -> dict[str, Any]:
        """Plain data, for the certificate."""
        return {
            "form": self.form,
            "k_max": self.k_max,
            "alpha": self.alpha,
            "beta": self.beta,
            "method": self.method,
        }


# --------------------------------------------------------------------------------------------
# Lyapunov equations (25), (37)
# --------------------------------------------------------------------------------------------


def _frozen(a: ArrayLike) -> FloatArray:
    out = np.array(a, dtype=float, copy=True)
    out.setflags(write=False)
    return out


def lyapunov_residual(A: ArrayLike, P: ArrayLike, Q: ArrayLike) -> float:
    """Relative residual ||A^T P + P A + Q||_F / (2 ||A||_F ||P||_F + ||Q||_F).

    A backward-error measure: rounding alone gives a few machine epsilons.
    """
    a, p, q = (np.asarray(x, dtype=float) for x in (A, P, Q))
    num = np.linalg.norm(a.T @ p + p @ a + q)
    den = 2.0 * np.linalg.norm(a) * np.linalg.norm(p) + np.linalg.norm(q)
    return float(num / den) if den > 0 else float(num)


@dataclass(frozen=True)
class LyapunovSolution:
    """A solved Lyapunov equation A^T P + P A = -Q, (25) or (37)."""

    name: str
    """Which subsystem: '1' or '2'."""
    A: FloatArray
    """The closed-loop matrix A_i."""
    P: FloatArray
    """P_i (symmetric positive definite)."""
    Q: FloatArray
    """Q_i (symmetric positive definite)."""
    given: Literal["Q", "P"]
    """Which of the two the input fixed; the other was computed."""
    eig_A: NDArray[np.complex128]
    """Eigenvalues of A_i (all with negative real part)."""
    eig_P: FloatArray
    """Eigenvalues of P_i, ascending."""
    eig_Q: FloatArray
    """Eigenvalues of Q_i, ascending."""
    residual: float
    """Relative residual of the equation, see :func:`lyapunov_residual`."""
    method: str
    """How the unknown side was computed."""


def _sym_pd(M: ArrayLike, what: str) -> tuple[FloatArray, FloatArray]:
    m = np.asarray(M, dtype=float)
    if m.ndim != 2 or m.shape[0] != m.shape[1]:
        raise LyapunovError(f"{what}: expected a square matrix, got shape {m.shape}")
    if not np.all(np.isfinite(m)):
        raise LyapunovError(f"{what}: entries must be finite")
    scale = max(1.0, float(np.abs(m).max()))
    if np.abs(m - m.T).max() > 1e-10 * scale:
        raise LyapunovError(
            f"{what}: must be symmetric, max |{what} - {what}^T| = {np.abs(m - m.T).max():.3g}"
        )
    m = (m + m.T) / 2.0
    eig = np.linalg.eigvalsh(m)
    if not eig[0] > EIG_RTOL * abs(eig[-1]):
        raise LyapunovError(
            f"{what}: must be positive definite, eigenvalues {_fmt_eigs(eig)}"
        )
    return m, eig


def solve_lyapunov(A: ArrayLike, Q: ArrayLike, name: str = "1") -> LyapunovSolution:
    """Solve A^T P + P A = -Q for P, eq. (25) (name '1') or (37) (name '2').

    ``scipy.linalg.solve_continuous_lyapunov(a, q)`` solves ``a X + X a^H = q``; it is called
    with ``a = A^T`` and ``q = -Q``.

    Parameters
    ----------
    A
        Hurwitz matrix A_i.
    Q
        Symmetric positive definite Q_i.
    name
        Subsystem, used in messages.

    Raises
    ------
    LyapunovError
        If A is not Hurwitz or Q is not symmetric positive definite.
    """
    a = np.asarray(A, dtype=float)
    eig_a = hurwitz_check(a, f"A{name}")
    q, eig_q = _sym_pd(Q, f"Q{name}")
    if q.shape != a.shape:
        raise LyapunovError(f"Q{name}: expected shape {a.shape}, got {q.shape}")
    p = scipy.linalg.solve_continuous_lyapunov(a.T, -q)
    p = (p + p.T) / 2.0
    eig_p = np.linalg.eigvalsh(p)
    res = lyapunov_residual(a, p, q)
    if not res < RESIDUAL_TOL:
        raise SolverError(
            f"Lyapunov equation ({25 if name == '1' else 37}) for A{name}: residual {res:.3g} "
            f"exceeds {RESIDUAL_TOL:g}; A{name} is too ill-conditioned to trust P{name}"
        )
    return LyapunovSolution(
        name=name,
        A=_frozen(a),
        P=_frozen(p),
        Q=_frozen(q),
        given="Q",
        eig_A=eig_a,
        eig_P=_frozen(eig_p),
        eig_Q=_frozen(eig_q),
        residual=res,
        method=(
            f"scipy.linalg.solve_continuous_lyapunov (Bartels-Stewart), scipy {scipy.__version__}"
        ),
    )


def lyapunov_from_p(A: ArrayLike, P: ArrayLike, name: str = "1") -> LyapunovSolution:
    """Given P_i, compute Q_i = -(A_i^T P_i + P_i A_i) and check Q_i > 0, (25)/(37).

    Raises
    ------
    LyapunovError
        If A is not Hurwitz, P is not symmetric positive definite, or the Q it implies is not
        positive definite (then P is not a Lyapunov matrix for A: V = z^T P z does not
        decrease along every trajectory of z' = A z).
    """
    a = np.asarray(A, dtype=float)
    eig_a = hurwitz_check(a, f"A{name}")
    p, eig_p = _sym_pd(P, f"P{name}")
    if p.shape != a.shape:
        raise LyapunovError(f"P{name}: expected shape {a.shape}, got {p.shape}")
    q = -(a.T @ p + p @ a)
    q = (q + q.T) / 2.0
    eig_q = np.linalg.eigvalsh(q)
    if not eig_q[0] > EIG_RTOL * abs(eig_q[-1]):
        raise LyapunovError(
            f"the given P{name} is not a Lyapunov matrix for A{name}: Q{name} = "
            f"-(A{name}^T P{name} + P{name} A{name}) has eigenvalues {_fmt_eigs(eig_q)}, "
            f"smallest {eig_q[0]:.6g} <= 0, so V{name} = z^T P{name} z can grow along "
            f"z' = A{name} z; give Q{name} > 0 instead (P{name} is then the solution of "
            f"({25 if name == '1' else 37}))"
        )
    res = lyapunov_residual(a, p, q)
    return LyapunovSolution(
        name=name,
        A=_frozen(a),
        P=_frozen(p),
        Q=_frozen(q),
        given="P",
        eig_A=eig_a,
        eig_P=_frozen(eig_p),
        eig_Q=_frozen(eig_q),
        residual=res,
        method="given P; Q = -(A^T P + P A) by numpy",
    )


# --------------------------------------------------------------------------------------------
# Condition (54)
# --------------------------------------------------------------------------------------------

#: Machine epsilon of float64.
EPS = float(np.finfo(float).eps)
#: lam_min(Q1), lam_min(Q2) and rho_k are results of floating-point computations, each known
#: at best to a few units in its last place; the round-off bounds of (54) charge this many
#: epsilons of every term that enters a difference, beyond the errors the caller states.
ROUNDOFF_ULPS = 4.0
#: Rounding of the closed form of lambda_min of a 2 x 2 matrix (:func:`_lam_min_2x2`), in
#: epsilons of the result (about five unit round-offs, with room to spare).
_LAM2_ULPS = 8.0
#: Absolute floor of every round-off bound: a few subnormal steps (gradual underflow).
_TINY = 8.0 * math.ulp(0.0)

Decision = Literal["holds", "fails", "undecided"]
"""A decision in floating point: holds, fails, or neither can be claimed."""


def decide(value: float, roundoff: float) -> Decision:
    """Whether ``value > 0`` can be claimed, given ``|value - exact| <= roundoff``.

    Returns
    -------
    str
        ``"holds"`` if ``value > roundoff``, ``"fails"`` if ``value < -roundoff`` (or
        ``value <= 0`` with a zero bound), otherwise ``"undecided"`` (also for NaN).
    """
    if value > roundoff:
        return "holds"
    if value < -roundoff or (roundoff == 0.0 and value <= 0.0):
        return "fails"
    return "undecided"


def lam_min_error(A: ArrayLike, P: ArrayLike, Q: ArrayLike, residual: float = 0.0) -> float:
    """Bound on the error of lambda_min(Q) as computed by eigvalsh, as lambda_min of the Q
    that P really certifies, -(A^T P + P A).

    ``eigvalsh`` is backward stable: its eigenvalues are exact for Q + E with
    ||E|| <= c m eps ||Q|| (m the dimension), so by Weyl |error| <= m eps ||Q||_F. Q itself
    is either computed from P (two m-term matrix products, error <= 2 (m + 1) eps
    ||A||_F ||P||_F entrywise in norm) or given, and then P solves the equation only up to
    its residual (relative to 2 ||A||_F ||P||_F + ||Q||_F, :func:`lyapunov_residual`).

    Parameters
    ----------
    A, P, Q
        The Lyapunov triple.
    residual
        The relative residual of (A, P, Q); 0 when Q was computed from P here.
    """
    a, p, q = (np.asarray(x, dtype=float) for x in (A, P, Q))
    m = q.shape[0]
    nq = float(np.linalg.norm(q))
    scale = 2.0 * float(np.linalg.norm(a)) * float(np.linalg.norm(p)) + nq
    return float(m * EPS * nq + (max(float(residual), 0.0) + 2.0 * (m + 1) * EPS) * scale)


def rho_k_error(rho_k: float, dim: int) -> float:
    """Bound on the rounding error of rho_k = ||P1 S||_2 * c: the spectral norm comes from a
    backward-stable SVD (relative error <= dim eps), then one multiplication."""
    return float((dim + 2) * EPS * abs(rho_k))


def _lam_min_2x2(a: float, b: float, c: float) -> float:
    """lambda_min([[a, -c], [-c, b]]) for c >= 0, without cancellation.

    ``mean - root`` (mean = (a + b)/2, root = hypot((a - b)/2, c)) cancels when a b is close
    to c^2 and a, b > 0. The same number as (a b - c^2) / (mean + root) does not: the
    numerator is evaluated exactly in rationals and rounded once, the denominator is a sum of
    positive terms. For mean <= 0, mean - root is a sum of two non-positive terms. Either way
    the result is within ``_LAM2_ULPS`` epsilons of its magnitude.
    """
    mean = (a + b) / 2.0
    root = math.hypot((a - b) / 2.0, c)
    if not (mean > 0 and math.isfinite(mean + root)):
        return mean - root
    num = Fraction(a) * Fraction(b) - Fraction(c) * Fraction(c)
    return float(num / Fraction(mean + root))


def _lam2_arith(value: float) -> float:
    return _LAM2_ULPS * EPS * abs(value) + _TINY


def _check_inputs(l1: float, l2: float, r: float) -> None:
    if not all(math.isfinite(x) for x in (l1, l2, r)):
        raise LyapunovError(
            f"condition (54): lam_min(Q1), lam_min(Q2), rho_k must be finite, got {l1}, {l2}, "
            f"{r}"
        )
    if r < 0:
        raise LyapunovError(f"rho_k must be >= 0, got {r}")


def best_tau1(lam_q1: float, lam_q2: float, rho_k: float) -> tuple[float, float]:
    """The tau1 > 0 that maximises gamma3 = min(lam_q1 - tau1 rho_k, lam_q2 - rho_k / tau1).

    The first term falls and the second rises with tau1, so the maximum of the minimum is
    where they are equal: rho_k tau^2 + (lam_q2 - lam_q1) tau - rho_k = 0. The optimal value
    equals lambda_min([[lam_q1, -rho_k], [-rho_k, lam_q2]]) (see docs/lyapunov.md), computed
    as (l1 l2 - rho_k^2) / (mean + root) with the numerator exact, so that it keeps its
    relative accuracy however close l1 l2 is to rho_k^2.

    Returns
    -------
    (tau1, gamma3)
        gamma3 may be <= 0: then no tau1 satisfies (54). With rho_k = 0 any tau1 is optimal
        and 1.0 is returned. tau1 is the optimum rounded to a float; gamma3 is the value at
        the exact optimum (both margins of (54) equal it there).
    """
    l1, l2, r = float(lam_q1), float(lam_q2), float(rho_k)
    _check_inputs(l1, l2, r)
    if r == 0.0:
        return 1.0, min(l1, l2)
    h = (l1 - l2) / 2.0
    root = math.hypot(h, r)
    # tau = (h + root) / r, written without cancellation for h < 0.
    tau = (h + root) / r if h >= 0 else r / (root - h)
    return tau, _lam_min_2x2(l1, l2, r)


def _gamma3_best_bound(l1: float, l2: float, r: float, e1: float, e2: float,
                       er: float) -> tuple[float, float]:
    """gamma3 at the best tau1 and a bound on its error.

    lambda_min([[l1, -r], [-r, l2]]) rises with l1 and l2 and falls with r >= 0 (Loewner
    order), so with the inputs known to within e1, e2, er the exact value lies between the
    closed form at (l1 - e1, l2 - e2, r + er) and at (l1 + e1, l2 + e2, r - er); each of the
    three evaluations adds its own rounding.
    """
    g = _lam_min_2x2(l1, l2, r)
    lo = _lam_min_2x2(l1 - e1, l2 - e2, r + er)
    hi = _lam_min_2x2(l1 + e1, l2 + e2, max(r - er, 0.0))
    bound = max(g - lo + _lam2_arith(lo), hi - g + _lam2_arith(hi), 0.0) + _lam2_arith(g)
    return g, bound * (1.0 + 16.0 * EPS)


def _apart(x: float, *others: float) -> str:
    """``x`` with the fewest significant digits (at least 6) that tell it apart from each of
    ``others`` it differs from, so that printed numbers never seem to contradict a claim."""
    for digits in range(6, 18):
        s = f"{x:.{digits}g}"
        if all(s != f"{o:.{digits}g}" for o in others if o != x):
            return s
    return repr(x)


@dataclass(frozen=True)
class Repair:
    """What would make (54) hold, each change taken alone (docs/lyapunov.md, section 3)."""

    rho_k_max: float
    """Largest rho_k for which some tau1 satisfies (54): sqrt(lam_min(Q1) lam_min(Q2))."""
    lam_min_Q2_needed: float
    """Smallest lam_min(Q2) that would do at the given Q1 (rho_k does not depend on Q2):
    rho_k^2 / lam_min(Q1)."""
    lam_min_Q1_needed: float
    """Smallest lam_min(Q1) that would do if rho_k stayed fixed: rho_k^2 / lam_min(Q2). Note
    rho_k grows with P1, i.e. with Q1: scaling Q1 up does not help, see Q1_scale_max."""
    Q2_scale_min: float
    """Scaling Q2 (hence P2) by any factor > this makes (54) feasible: rho_k^2/(l1 l2)."""
    Q1_scale_max: float
    """Scaling Q1 (hence P1 and rho_k) by any factor < this makes (54) feasible: l1 l2/rho_k^2.
    Either scaling changes the controller (mu1, mu2 contain P1, P2; pitfall 1)."""
    tau1_interval: tuple[float, float] | None
    """Open interval (rho_k / lam_min(Q2), lam_min(Q1) / rho_k) of admissible tau1, when it is
    not empty (i.e. when only the chosen tau1 is at fault)."""

    def describe(self) -> str:
        """One line for the certificate."""
        if self.tau1_interval is not None:
            lo, hi = self.tau1_interval
            return f"choose tau1 in ({lo:.6g}, {hi:.6g}), e.g. the optimal one"
        return (
            f"need rho_k < {self.rho_k_max:.6g}, or lam_min(Q2) > {self.lam_min_Q2_needed:.6g} "
            f"at this Q1 (scale Q2 by > {self.Q2_scale_min:.6g}), or scale Q1 by "
            f"< {self.Q1_scale_max:.6g} (rho_k scales with P1); each rescaling changes mu1/mu2"
            f" and so the boundary layers (pitfall 1): the synthesis does this under a budget"
        )


@dataclass(frozen=True)
class Condition54:
    """Condition (54): lam_min(Q1) - tau1 rho_k > 0 and lam_min(Q2) - rho_k / tau1 > 0.

    Every margin carries a round-off bound and is decided in three ways (:func:`decide`): a
    margin within its bound is ``undecided``, never ``holds``.
    """

    lam_min_Q1: float
    """lambda_min(Q1)."""
    lam_min_Q2: float
    """lambda_min(Q2)."""
    rho_k: float
    """The coupling bound rho_k >= ||P1 B1|| used."""
    tau1: float
    """The tau1 used (the optimal one unless given; then the optimum rounded to a float)."""
    tau1_rule: Literal["optimal", "given"]
    """Whether tau1 is the closed-form optimum or was given."""
    margin1: float
    """lam_min(Q1) - tau1 rho_k (at the exact optimum both margins equal gamma3_best)."""
    margin2: float
    """lam_min(Q2) - rho_k / tau1."""
    gamma3: float
    """min(margin1, margin2), eq. (55); > 0 iff (54) holds."""
    gamma3_best: float
    """The best gamma3 over all tau1 = lambda_min([[l1, -rho_k], [-rho_k, l2]])."""
    holds: bool
    """Whether (54) holds at tau1: ``status == "holds"``."""
    failed: tuple[str, ...]
    """Which inequalities fail beyond round-off, with the amount; empty when (54) holds."""
    explanation: str
    """A sentence a person can act on."""
    repair: Repair | None
    """What would repair it; None when (54) holds."""
    status: Decision
    """(54) at tau1: ``holds`` (both margins above their round-off bounds), ``fails`` (one
    below minus its bound, or no tau1 at all satisfies (54)) or ``undecided``."""
    status_best: Decision
    """Whether some tau1 satisfies (54): gamma3_best decided against its round-off bound."""
    margin1_roundoff: float
    """Bound on |margin1 - exact margin1|."""
    margin2_roundoff: float
    """Bound on |margin2 - exact margin2|."""
    gamma3_roundoff: float
    """Bound on |gamma3 - exact gamma3|."""
    gamma3_best_roundoff: float
    """Bound on |gamma3_best - exact gamma3_best|."""
    input_errors: tuple[float, float, float]
    """The errors of lam_min(Q1), lam_min(Q2), rho_k stated by the caller (eigvalsh, the
    Lyapunov residual, the norm), before the ``ROUNDOFF_ULPS`` of each."""
    undecided: tuple[str, ...]
    """Which inequalities are within their round-off bound, in words."""

    @property
    def roundoff(self) -> dict[str, float]:
        """The round-off bounds by name, for the certificate."""
        return {
            "margin1": self.margin1_roundoff,
            "margin2": self.margin2_roundoff,
            "gamma3": self.gamma3_roundoff,
            "gamma3_best": self.gamma3_best_roundoff,
        }


def _given_margins(l1: float, l2: float, r: float, tau: float, e1: float, e2: float,
                   er: float) -> tuple[float, float, float, float]:
    """Both margins of (54) at a given tau1, exactly rounded, and their bounds.

    Each margin is affine in the inputs, so its exact range is its value plus or minus
    e_i + (tau or 1/tau) er; the rational evaluation rounds once.
    """
    m1 = float(Fraction(l1) - Fraction(tau) * Fraction(r))
    m2 = float(Fraction(l2) - Fraction(r) / Fraction(tau))
    b1 = (e1 + tau * er + EPS * abs(m1)) * (1.0 + 8.0 * EPS) + _TINY
    b2 = (e2 + er / tau + EPS * abs(m2)) * (1.0 + 8.0 * EPS) + _TINY
    return m1, m2, b1, b2


def condition_54(
    lam_q1: float,
    lam_q2: float,
    rho_k: float,
    tau1: float | None = None,
    *,
    lam_err: tuple[float, float] = (0.0, 0.0),
    rho_err: float = 0.0,
) -> Condition54:
    """Check condition (54) at the given tau1, or at the optimal one (closed form).

    Each margin is computed in a form without cancellation (at the optimum both equal
    gamma3_best, evaluated by :func:`_lam_min_2x2`; at a given tau1 they are evaluated in
    rationals and rounded once) and carries a round-off bound: the stated input errors plus
    ``ROUNDOFF_ULPS`` epsilons of every term that enters the difference. A margin within its
    bound is undecided (docs/lyapunov.md, section 3).

    Parameters
    ----------
    lam_q1, lam_q2
        lambda_min(Q1), lambda_min(Q2).
    rho_k
        Coupling bound (47) or its tight form.
    tau1
        The Young-inequality weight of (46); None chooses the optimal one.
    lam_err
        Bounds on the errors of lam_q1, lam_q2 (e.g. :func:`lam_min_error`); 0 treats the
        floats as exact up to their last places.
    rho_err
        Bound on the error of rho_k (e.g. :func:`rho_k_error`).
    """
    l1, l2, r = float(lam_q1), float(lam_q2), float(rho_k)
    errs = (float(lam_err[0]), float(lam_err[1]), float(rho_err))
    if not all(e >= 0 and math.isfinite(e) for e in errs):
        raise LyapunovError(f"condition (54): input errors must be finite and >= 0, got {errs}")
    tau_opt, _ = best_tau1(l1, l2, r)
    u = ROUNDOFF_ULPS * EPS
    e1, e2, er = errs[0] + u * abs(l1), errs[1] + u * abs(l2), errs[2] + u * r
    g_best, b_best = _gamma3_best_bound(l1, l2, r, e1, e2, er)
    status_best = decide(g_best, b_best)
    if tau1 is None:
        tau, rule = tau_opt, "optimal"
        if r > 0:
            # At the exact optimum both margins equal gamma3_best; tau is its rounding.
            m1 = m2 = g_best
            b1 = b2 = b_best
        else:
            m1, m2, b1, b2 = _given_margins(l1, l2, r, tau, e1, e2, er)
    else:
        if not (tau1 > 0 and math.isfinite(tau1)):
            raise LyapunovError(f"tau1 must be > 0, got {tau1}")
        tau, rule = float(tau1), "given"
        m1, m2, b1, b2 = _given_margins(l1, l2, r, tau, e1, e2, er)
    g3 = min(m1, m2)
    lo, hi = min(m1 - b1, m2 - b2), min(m1 + b1, m2 + b2)
    b3 = max(g3 - lo, hi - g3)
    d1, d2 = decide(m1, b1), decide(m2, b2)
    if d1 == d2 == "holds":
        status: Decision = "holds"
    elif "fails" in (d1, d2) or status_best == "fails":
        # gamma3_best is the maximum over tau1: if it fails, every tau1 fails.
        status = "fails"
    else:
        status = "undecided"
    if rule == "optimal" and r == 0.0:
        # Any tau1 is optimal: the best gamma3 is min(l1, l2), decided as the margins are.
        g_best, b_best, status_best = g3, b3, status

    terms = (
        ("lam_min(Q1) - tau1 rho_k", f"{l1:.6g} - {tau:.6g}*{r:.6g}", m1, b1, d1),
        ("lam_min(Q2) - rho_k/tau1", f"{l2:.6g} - {r:.6g}/{tau:.6g}", m2, b2, d2),
    )
    failed = tuple(
        f"{name} = {expr} = {m:.6g} <= 0 (short by {-m:.6g}, round-off bound {b:.2g})"
        for name, expr, m, b, d in terms if d == "fails"
    )
    undecided = tuple(
        f"{name} = {expr} = {m:.6g} is within its round-off bound {b:.2g}"
        for name, expr, m, b, d in terms if d == "undecided"
    )
    repair: Repair | None = None
    if status != "holds":
        inf = math.inf
        interval = (r / l2, l1 / r) if status_best == "holds" and r > 0 else None
        repair = Repair(
            rho_k_max=math.sqrt(max(l1, 0.0) * max(l2, 0.0)),
            lam_min_Q2_needed=r * r / l1 if l1 > 0 else inf,
            lam_min_Q1_needed=r * r / l2 if l2 > 0 else inf,
            Q2_scale_min=r * r / (l1 * l2) if l1 > 0 and l2 > 0 else inf,
            Q1_scale_max=l1 * l2 / (r * r) if r * r > 0 else inf,   # r*r may underflow
            tau1_interval=interval,
        )
    explanation = _explain54(
        l1, l2, r, tau, rule, tau_opt, g3, b3, g_best, b_best, status, status_best,
        failed, undecided, repair,
    )
    if rule == "optimal" and status == "holds" and r > 0:
        f1, f2, c1, c2 = _given_margins(l1, l2, r, tau, e1, e2, er)
        if not decide(f1, c1) == decide(f2, c2) == "holds":
            explanation += (
                f"; at its float rounding tau1 = {tau!r} a margin is within its round-off "
                f"bound (the optimum lies within round-off of an end of the interval "
                f"({r / l2:.6g}, {l1 / r:.6g}) of tau1 for which (54) holds), so (54) is "
                "claimed at the exact optimum"
            )
    return Condition54(
        lam_min_Q1=l1,
        lam_min_Q2=l2,
        rho_k=r,
        tau1=tau,
        tau1_rule=rule,  # type: ignore[arg-type]
        margin1=m1,
        margin2=m2,
        gamma3=g3,
        gamma3_best=g_best,
        holds=status == "holds",
        failed=failed,
        explanation=explanation,
        repair=repair,
        status=status,
        status_best=status_best,
        margin1_roundoff=b1,
        margin2_roundoff=b2,
        gamma3_roundoff=b3,
        gamma3_best_roundoff=b_best,
        input_errors=errs,
        undecided=undecided,
    )


def _explain54(
    l1: float, l2: float, r: float, tau: float, rule: str, tau_opt: float, g3: float,
    b3: float, g_best: float, b_best: float, status: Decision, status_best: Decision,
    failed: tuple[str, ...], undecided: tuple[str, ...], repair: Repair | None,
) -> str:
    """The one sentence of :class:`Condition54`; every claim in it agrees with its status."""
    if status == "holds":
        return (f"(54) holds with tau1 = {tau:.6g} ({rule}): gamma3 = {g3:.6g} "
                f"(round-off bound {b3:.2g})")
    assert repair is not None
    best = (f"the best tau1 = {tau_opt:.6g} gives gamma3 = {g_best:.6g} "
            + (f"(round-off bound {b_best:.2g})" if status_best != "undecided"
               else f"within its round-off bound {b_best:.2g}"))
    if status_best == "fails":
        if not (l1 > 0 and l2 > 0):
            need = (f"it needs lam_min(Q1) > 0 and lam_min(Q2) > 0, got {l1:.6g} and "
                    f"{l2:.6g}")
        else:
            p, s = l1 * l2, r * r
            need = (f"it needs lam_min(Q1) lam_min(Q2) > rho_k^2, but {l1:.6g} * {l2:.6g} = "
                    f"{_apart(p, s)} <= {r:.6g}^2 = {_apart(s, p)}")
        return (f"no tau1 > 0 satisfies (54): {need} ({best}); at tau1 = {tau:.6g}: "
                + "; ".join(failed + undecided) + "; " + repair.describe())
    if rule == "optimal":
        # status_best is "undecided" here (status == status_best for the optimal rule).
        return (
            f"(54) is undecided in floating point: at the optimal tau1 = {tau:.6g} both "
            f"margins equal gamma3 = lambda_min([[l1, -rho_k], [-rho_k, l2]]) = {g_best:.6g}, "
            f"which is within its round-off bound {b_best:.2g} (lam_min(Q1) = {l1:.6g}, "
            f"lam_min(Q2) = {l2:.6g}, rho_k = {r:.6g}), so (54) can be claimed neither to "
            f"hold nor to fail: the design sits on the boundary lam_min(Q1) lam_min(Q2) = "
            f"rho_k^2 to within round-off; move it clear of it: " + repair.describe()
        )
    items = "; ".join(failed + undecided)
    verb = "fails" if status == "fails" else "is undecided"
    head = f"(54) {verb} at the given tau1 = "
    if status_best == "holds":
        lo, hi = r / l2, l1 / r
        where = ("outside" if status == "fails" else
                 "to within round-off at an end of")
        return (
            f"{head}{_apart(tau, lo, hi)}: {items}; the given tau1 is {where} the interval "
            f"({_apart(lo, tau)}, {_apart(hi, tau)}) of tau1 for which (54) holds (away from "
            f"its ends by more than round-off): {best}"
        )
    return (f"{head}{tau:.6g}: {items}; whether any tau1 satisfies (54) is undecided in "
            f"floating point: {best}")


class Condition54Undecided(UndecidedError):
    """Condition (54) is within its round-off bound: it neither holds nor fails (exit 3).

    Parameters
    ----------
    condition
        The undecided condition; its explanation is the message.
    what
        Whose condition it is, for the message.
    """

    def __init__(self, condition: Condition54,
                 what: str = "the controller as specified") -> None:
        self.condition = condition
        super().__init__(f"condition (54) for {what}: {condition.explanation}")


# --------------------------------------------------------------------------------------------
# Ultimate bound (55)-(59) and reaching time
# --------------------------------------------------------------------------------------------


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
        """Reaching time to radius d from radius r0, see :func:`reaching_time`."""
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

    def to_dict(self) -> dict[str, Any]:
        """Plain lists, inf as None."""
        return {
            "r0": self.r0,
            "d": _jsonable(self.d),
            "T_58": _jsonable(self.T_58),
            "T_comparison": _jsonable(self.T_comparison),
            "T_joint": _jsonable(self.T_joint),
        }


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


# --------------------------------------------------------------------------------------------
# Independent re-check
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class SolverInfo:
    """Provenance of P1, P2: which solver, what it said, whether numpy confirmed it."""

    name: str
    """Solver and version (e.g. 'CLARABEL 0.11.1 via cvxpy 1.9.3')."""
    status: SolverStatus
    """Status in the tool's vocabulary."""
    raw_status: str
    """The solver's own status string."""
    verified: bool
    """Whether the independent numpy re-check passed."""
    residual: float
    """Largest relative residual of the Lyapunov equations in the re-check."""
    solve_time: float | None = None
    """Solver time [s], when the solver reports it."""
    iterations: int | None = None
    """Solver iterations of the chosen solve, when reported."""
    solves: int = 1
    """Number of solves (the synthesis runs a 1-D search)."""

    def to_dict(self) -> dict[str, Any]:
        """Plain data, for the certificate."""
        return {
            "name": self.name,
            "status": self.status,
            "raw_status": self.raw_status,
            "verified": self.verified,
            "residual": self.residual,
            "solve_time": self.solve_time,
            "iterations": self.iterations,
            "solves": self.solves,
        }


@dataclass(frozen=True)
class Recheck:
    """Independent numpy re-check of a candidate (P1, P2) and of what was claimed for it."""

    passed: bool
    """True iff ``problems`` is empty."""
    problems: tuple[str, ...]
    """Each failed check, in words."""
    min_eig_P: tuple[float, float]
    """lambda_min(P1), lambda_min(P2) recomputed."""
    min_eig_Q: tuple[float, float]
    """lambda_min(Q1), lambda_min(Q2) of Q_i = -(A_i^T P_i + P_i A_i), recomputed."""
    residual: tuple[float, float]
    """Relative residual of A_i^T P_i + P_i A_i + Q_i for the solver's own Q_i (or of the
    given pair); 0 when only P was given."""
    resolve_gap: tuple[float, float]
    """||P_i - lyap(A_i, Q_i)||_F / ||P_i||_F: P re-solved by scipy from the recomputed Q."""
    rho_k: float
    """rho_k recomputed from P1."""
    margins: tuple[float, float]
    """The two left-hand sides of (54) at the tau1 checked."""
    tau1: float
    """The tau1 at which (54) was checked."""
    margins_roundoff: tuple[float, float]
    """Round-off bounds of ``margins`` (:class:`Condition54`)."""
    condition_status: Decision
    """(54) recomputed: ``holds``, ``fails`` or ``undecided`` (a margin within its bound)."""
    claim_gap: float
    """Largest relative shortfall of a recomputed quantity below the solver's claim (0 if none)."""

    @property
    def max_residual(self) -> float:
        """Largest residual of all Lyapunov checks."""
        return float(max(*self.residual, *self.resolve_gap))


def recheck(
    A1: ArrayLike,
    A2: ArrayLike,
    P1: ArrayLike,
    P2: ArrayLike,
    coupling: CouplingBound,
    *,
    tau1: float | None = None,
    Q1: ArrayLike | None = None,
    Q2: ArrayLike | None = None,
    claimed: dict[str, float] | None = None,
    require_condition: bool = True,
    residual_tol: float = SOLVER_RESIDUAL_TOL,
) -> Recheck:
    """Re-check a candidate design with numpy alone, trusting nothing the solver said.

    Checks: P_i symmetric positive definite; Q_i = -(A_i^T P_i + P_i A_i) positive definite;
    the solver's own Q_i (if given) satisfies the Lyapunov equation with P_i; P_i re-solved
    by scipy from that Q_i agrees; rho_k recomputed; both margins of (54) above their
    round-off bounds at tau1 (the optimal one if None; :func:`condition_54` with the errors
    of :func:`lam_min_error` and :func:`rho_k_error`) when ``require_condition``: a margin
    within its bound is not verified; each claimed value (keys ``gamma1``,
    ``gamma3``, ``kappa``, ``rho_k``; ``rho_k`` must not be exceeded, the others must be
    reached) reproduced to :data:`CLAIM_RTOL`.

    Returns
    -------
    Recheck
        ``passed`` only if every check holds.
    """
    problems: list[str] = []
    As = [np.asarray(A1, dtype=float), np.asarray(A2, dtype=float)]
    Ps = [np.asarray(P1, dtype=float), np.asarray(P2, dtype=float)]
    Qc = [None if Q1 is None else np.asarray(Q1, dtype=float),
          None if Q2 is None else np.asarray(Q2, dtype=float)]
    min_p, min_q, res, gap, lam_q, eig_ps, lam_e = [], [], [], [], [], [], []
    for i in range(2):
        a, p = As[i], Ps[i]
        tag = str(i + 1)
        if not np.all(np.isfinite(p)):
            problems.append(f"P{tag} has non-finite entries")
            p = np.nan_to_num(p)
        asym = float(np.abs(p - p.T).max()) / max(1e-300, float(np.abs(p).max()))
        if asym > residual_tol:
            problems.append(f"P{tag} is not symmetric (relative asymmetry {asym:.3g})")
        p = (p + p.T) / 2.0
        ep = np.linalg.eigvalsh(p)
        eig_ps.append(ep)
        min_p.append(float(ep[0]))
        if not ep[0] > EIG_RTOL * abs(ep[-1]):
            problems.append(f"P{tag} is not positive definite: lambda_min = {ep[0]:.6g}")
        q = -(a.T @ p + p @ a)
        q = (q + q.T) / 2.0
        eq = np.linalg.eigvalsh(q)
        min_q.append(float(eq[0]))
        lam_q.append(float(eq[0]))
        lam_e.append(lam_min_error(a, p, q))
        if not eq[0] > EIG_RTOL * abs(eq[-1]):
            problems.append(
                f"Q{tag} = -(A{tag}^T P{tag} + P{tag} A{tag}) is not positive definite: "
                f"lambda_min = {eq[0]:.6g}"
            )
        q_claimed = Qc[i]
        if q_claimed is not None:
            r_i = lyapunov_residual(a, p, q_claimed)
            if not r_i < residual_tol:
                problems.append(
                    f"the solver's (P{tag}, Q{tag}) violate A^T P + P A = -Q: relative "
                    f"residual {r_i:.3g} > {residual_tol:g}"
                )
        else:
            r_i = 0.0
        res.append(r_i)
        try:
            p_re = scipy.linalg.solve_continuous_lyapunov(a.T, -q)
            g_i = float(np.linalg.norm(p_re - p)) / max(1e-300, float(np.linalg.norm(p)))
        except (ValueError, np.linalg.LinAlgError, scipy.linalg.LinAlgError):
            g_i = math.inf
        if not g_i < residual_tol:
            problems.append(f"P{tag} re-solved from Q{tag} by scipy differs by {g_i:.3g}")
        gap.append(g_i)

    rho = coupling.rho_k(Ps[0])
    cond = condition_54(lam_q[0], lam_q[1], rho, tau1, lam_err=(lam_e[0], lam_e[1]),
                        rho_err=rho_k_error(rho, Ps[0].shape[0]))
    m1, m2, tau = cond.margin1, cond.margin2, cond.tau1
    b1, b2 = cond.margin1_roundoff, cond.margin2_roundoff
    if require_condition and cond.status == "fails":
        problems.append(
            f"(54) does not hold when recomputed: margins {m1:.6g}, {m2:.6g} at tau1 = {tau:.6g}"
        )
    elif require_condition and cond.status == "undecided":
        problems.append(
            f"(54) is undecided when recomputed: margins {m1:.6g} (round-off bound {b1:.2g}), "
            f"{m2:.6g} (round-off bound {b2:.2g}) at tau1 = {tau:.6g}; a margin within its "
            "round-off bound is not verified"
        )
    claim_gap = 0.0
    if claimed:
        g1 = min(min_p)
        M = np.array([[lam_q[0], -rho], [-rho, lam_q[1]]])
        recomputed = {
            "gamma1": g1,
            "gamma3": cond.gamma3_best,  # lambda_min(M) without cancellation
            "rho_k": rho,
        }
        s = 1.0 / np.sqrt(np.array([eig_ps[0][-1], eig_ps[1][-1]]))
        recomputed["kappa"] = float(np.linalg.eigvalsh(M * np.outer(s, s))[0])
        for key, value in claimed.items():
            if key not in recomputed:
                raise ValueError(f"unknown claimed quantity {key!r}")
            got = recomputed[key]
            scale = max(abs(value), 1e-12)
            short = (got - value) / scale if key == "rho_k" else (value - got) / scale
            claim_gap = max(claim_gap, short)
            if short > CLAIM_RTOL:
                problems.append(
                    f"the solver claimed {key} = {value:.8g}, numpy recomputes {got:.8g}"
                )
    return Recheck(
        passed=not problems,
        problems=tuple(problems),
        min_eig_P=(min_p[0], min_p[1]),
        min_eig_Q=(min_q[0], min_q[1]),
        residual=(res[0], res[1]),
        resolve_gap=(gap[0], gap[1]),
        rho_k=rho,
        margins=(m1, m2),
        tau1=tau,
        margins_roundoff=(b1, b2),
        condition_status=cond.status,
        claim_gap=claim_gap,
    )


# --------------------------------------------------------------------------------------------
# The result
# --------------------------------------------------------------------------------------------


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
        """The budget equal to a given design's lambda_max(P1), lambda_max(P2)."""
        return cls(
            lam_max_P1=float(np.linalg.eigvalsh(np.asarray(P1, dtype=float))[-1]),
            lam_max_P2=float(np.linalg.eigvalsh(np.asarray(P2, dtype=float))[-1]),
            source=source,
        )


def _jsonable(x: Any) -> Any:
    if isinstance(x, np.ndarray):
        return [_jsonable(v) for v in x.tolist()]
    if isinstance(x, list | tuple):
        return [_jsonable(v) for v in x]
    if isinstance(x, float | np.floating):
        v = float(x)
        return v if math.isfinite(v) else None
    return x


@dataclass(frozen=True)
class LyapunovResult:
    """The Lyapunov part of the guarantee for one design (as specified, or synthesised)."""

    method: Literal["as-specified", "sdp-synthesis"]
    """How P1, P2 were obtained."""
    gains: Gains
    """The controller gains of A1, A2."""
    lyap1: LyapunovSolution
    """Eq. (25): A1, P1, Q1 with eigenvalues and residual."""
    lyap2: LyapunovSolution
    """Eq. (37): A2, P2, Q2."""
    coupling: CouplingBound
    """How rho_k was obtained."""
    rho_k: float
    """rho_k >= ||P1 B1|| for this P1."""
    condition: Condition54
    """Condition (54) with its tau1, margins, and the repair when it fails."""
    eps_bar: float
    """eps_bar of (56)."""
    young: UltimateBound
    """The paper's certificate, (46) and (55)."""
    joint: UltimateBound
    """The joint certificate (cross term kept, block-wise bounds on V)."""
    r0: float
    """Initial radius ||z(0)|| <= r0 the reaching times are for."""
    d_target: float
    """Target radius d at which T_z is reported."""
    d_target_rule: str
    """How d_target was chosen ('given' or 'ratio x d_z')."""
    T_z: float
    """Reaching time of the corrected (58) at d_target (young-46); inf if d_target <= d_z."""
    T_z_comparison: float
    """Comparison-lemma reaching time at d_target (young-46); <= T_z."""
    T_z_joint: float
    """Comparison-lemma reaching time at d_target for the joint certificate."""
    curve: ReachingCurve
    """T as a function of d."""
    solver: SolverInfo
    """Provenance of P1, P2 and the outcome of the re-check."""
    recheck: Recheck
    """The independent re-check itself."""
    budget: GainBudget | None = None
    """The normalisation of a synthesis; None for the design as specified."""
    objective: Literal["young-46", "joint"] | None = None
    """Which certificate the synthesis optimised; None for the design as specified."""
    notes: tuple[str, ...] = field(default_factory=tuple)
    """Remarks for the certificate (departures from the paper, limits)."""

    # Convenience views with the paper's names --------------------------------------------
    @property
    def P1(self) -> FloatArray:
        """P1 of (25)."""
        return self.lyap1.P

    @property
    def P2(self) -> FloatArray:
        """P2 of (37)."""
        return self.lyap2.P

    @property
    def Q1(self) -> FloatArray:
        """Q1 of (25)."""
        return self.lyap1.Q

    @property
    def Q2(self) -> FloatArray:
        """Q2 of (37)."""
        return self.lyap2.Q

    @property
    def tau1(self) -> float:
        """tau1 of (46)."""
        return self.condition.tau1

    @property
    def gamma1(self) -> float:
        """min lambda_min(P1, P2)."""
        return self.young.gamma1

    @property
    def gamma2(self) -> float:
        """max lambda_max(P1, P2)."""
        return self.young.gamma2

    @property
    def gamma3(self) -> float:
        """gamma3 of (55) at tau1 (<= 0 when (54) fails)."""
        return self.condition.gamma3

    @property
    def R_z(self) -> float:
        """R_z = sqrt(eps_bar / gamma3) of (59); inf when (54) fails."""
        g3 = self.condition.gamma3
        return math.sqrt(self.eps_bar / g3) if self.condition.holds and g3 > 0 else math.inf

    @property
    def d_z(self) -> float:
        """d_z = R_z sqrt(gamma2 / gamma1) of (59) (young-46 at tau1)."""
        if not self.condition.holds or not self.gamma1 > 0:
            return math.inf  # no bound: (54) fails, or P1/P2 are not numerically definite
        return self.R_z * math.sqrt(self.gamma2 / self.gamma1)

    @property
    def d_uniform(self) -> float:
        """d(r0) of (57): bound on ||z(t)|| for all t >= 0 when ||z(0)|| <= r0 (young-46).

        The bounding functions rho1, rho2 and the constants must hold on this ball (pitfall
        4): the trajectory is only known to stay inside it.
        """
        return self.young.uniform_bound(self.r0)

    @property
    def d_z_best(self) -> float:
        """The smaller of the two certificates' ultimate bounds."""
        return min(self.d_z, self.joint.d_z)

    @property
    def passed(self) -> bool:
        """Solver optimal, re-check passed, and (54) holds."""
        return self.solver.status == "optimal" and self.solver.verified and self.condition.holds

    def to_dict(self) -> dict[str, Any]:
        """The certificate's ``lyapunov`` / ``synthesis`` block (inf as None)."""
        c = self.condition
        out: dict[str, Any] = {
            "method": self.method,
            "gains": self.gains.to_dict(),
            "P1": _jsonable(self.P1),
            "P2": _jsonable(self.P2),
            "Q1": _jsonable(self.Q1),
            "Q2": _jsonable(self.Q2),
            "given": {"1": self.lyap1.given, "2": self.lyap2.given},
            "tau1": c.tau1,
            "tau1_rule": c.tau1_rule,
            "rho_k": self.rho_k,
            "coupling": self.coupling.to_dict(),
            "condition_54": {
                "holds": c.holds,
                "status": c.status,
                "status_best": c.status_best,
                "lam_min_Q1": c.lam_min_Q1,
                "lam_min_Q2": c.lam_min_Q2,
                "margins": [c.margin1, c.margin2],
                "gamma3_best": c.gamma3_best,
                "roundoff": c.roundoff,
                "input_errors": list(c.input_errors),
                "failed": list(c.failed),
                "undecided": list(c.undecided),
                "explanation": c.explanation,
                "repair": None if c.repair is None else {
                    "rho_k_max": _jsonable(c.repair.rho_k_max),
                    "lam_min_Q1_needed": _jsonable(c.repair.lam_min_Q1_needed),
                    "lam_min_Q2_needed": _jsonable(c.repair.lam_min_Q2_needed),
                    "Q1_scale_max": _jsonable(c.repair.Q1_scale_max),
                    "Q2_scale_min": _jsonable(c.repair.Q2_scale_min),
                    "tau1_interval": _jsonable(c.repair.tau1_interval),
                    "text": c.repair.describe(),
                },
            },
            "gamma1": self.gamma1,
            "gamma2": self.gamma2,
            "gamma3": _jsonable(self.gamma3),
            "eps_bar": self.eps_bar,
            "R_z": _jsonable(self.R_z),
            "d_z": _jsonable(self.d_z),
            "r0": self.r0,
            "d_target": _jsonable(self.d_target),
            "d_target_rule": self.d_target_rule,
            "T_z": _jsonable(self.T_z),
            "T_z_comparison": _jsonable(self.T_z_comparison),
            "d_uniform": _jsonable(self.d_uniform),
            "joint": {
                "holds": self.joint.holds,
                "kappa": self.joint.rate,
                "d_z": _jsonable(self.joint.d_z),
                "T_z": _jsonable(self.T_z_joint),
                "d_uniform": _jsonable(self.joint.uniform_bound(self.r0)),
            },
            "solver": self.solver.to_dict(),
            "recheck": {
                "passed": self.recheck.passed,
                "problems": list(self.recheck.problems),
                "residual": list(self.recheck.residual),
                "resolve_gap": list(self.recheck.resolve_gap),
                "margins": list(self.recheck.margins),
                "margins_roundoff": list(self.recheck.margins_roundoff),
                "condition_status": self.recheck.condition_status,
                "claim_gap": self.recheck.claim_gap,
            },
            "curve": self.curve.to_dict(),
            "notes": list(self.notes),
        }
        if self.budget is not None:
            out["budget"] = {
                "lam_max_P1": self.budget.lam_max_P1,
                "lam_max_P2": self.budget.lam_max_P2,
                "source": self.budget.source,
            }
            out["objective"] = self.objective
        return _jsonable_tree(out)


def _jsonable_tree(x: Any) -> Any:
    if isinstance(x, dict):
        return {k: _jsonable_tree(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_jsonable_tree(v) for v in x]
    return _jsonable(x)


def _assemble(
    method: Literal["as-specified", "sdp-synthesis"],
    gains: Gains,
    lyap1: LyapunovSolution,
    lyap2: LyapunovSolution,
    coupling: CouplingBound,
    layers: BoundaryLayers,
    solver: SolverInfo,
    rc: Recheck,
    *,
    tau1: float | None,
    r0: float,
    d_target: float | None,
    target_ratio: float,
    curve_points: int,
    budget: GainBudget | None = None,
    objective: Literal["young-46", "joint"] | None = None,
    notes: Sequence[str] = (),
) -> LyapunovResult:
    if not (r0 >= 0 and math.isfinite(r0)):
        raise LyapunovError(f"r0 must be a finite radius >= 0, got {r0}")
    if not target_ratio > 1:
        raise LyapunovError(f"target_ratio must be > 1 (T_z diverges at d_z), got {target_ratio}")
    rho = coupling.rho_k(lyap1.P)
    lam_err = tuple(lam_min_error(s.A, s.P, s.Q, s.residual) for s in (lyap1, lyap2))
    cond = condition_54(float(lyap1.eig_Q[0]), float(lyap2.eig_Q[0]), rho, tau1,
                        lam_err=(lam_err[0], lam_err[1]),
                        rho_err=rho_k_error(rho, lyap1.P.shape[0]))
    ebar = layers.eps_bar(gains.n)
    young, joint = _ultimate_bounds(
        lyap1.eig_P, lyap2.eig_P, cond.lam_min_Q1, cond.lam_min_Q2, rho, cond.gamma3, ebar
    )
    if not cond.holds:
        # At a given tau1 that fails (or is undecided), the young-46 certificate proves nothing.
        young = replace(young, holds=False, V_inf=math.inf, d_z=math.inf)
    if joint.holds and cond.status_best != "holds":
        # The joint rate is positive iff M > 0, iff some tau1 satisfies (54): the same
        # question, so it cannot be claimed when that one is not decided.
        joint = replace(joint, holds=False, V_inf=math.inf, d_z=math.inf)
    if d_target is None:
        base = young.d_z if young.holds else joint.d_z
        d_t = target_ratio * base
        rule = f"{target_ratio:g} x d_z"
    else:
        if not d_target > 0:
            raise LyapunovError(f"d_target must be > 0, got {d_target}")
        d_t, rule = float(d_target), "given"
    T58 = float(young.T(d_t, r0, "linear")) if young.holds else math.inf
    Tcmp = float(young.T(d_t, r0, "comparison")) if young.holds else math.inf
    Tj = float(joint.T(d_t, r0, "comparison")) if joint.holds else math.inf
    all_notes = list(notes)
    if young.holds and math.isfinite(d_t) and d_t <= young.d_z:
        all_notes.append(
            f"d_target = {d_t:.6g} <= d_z = {young.d_z:.6g}: no finite T_z is guaranteed"
        )
    return LyapunovResult(
        method=method,
        gains=gains,
        lyap1=lyap1,
        lyap2=lyap2,
        coupling=coupling,
        rho_k=rho,
        condition=cond,
        eps_bar=ebar,
        young=young,
        joint=joint,
        r0=float(r0),
        d_target=d_t,
        d_target_rule=rule,
        T_z=T58,
        T_z_comparison=Tcmp,
        T_z_joint=Tj,
        curve=_curve(young, joint, float(r0), curve_points),
        solver=solver,
        recheck=rc,
        budget=budget,
        objective=objective,
        notes=tuple(all_notes),
    )


# --------------------------------------------------------------------------------------------
# The design as specified
# --------------------------------------------------------------------------------------------


def analyse(
    gains: Gains,
    coupling: CouplingBound,
    layers: BoundaryLayers,
    *,
    Q1: ArrayLike | None = None,
    Q2: ArrayLike | None = None,
    P1: ArrayLike | None = None,
    P2: ArrayLike | None = None,
    tau1: float | None = None,
    r0: float = 0.0,
    d_target: float | None = None,
    target_ratio: float = 1.5,
    curve_points: int = 64,
) -> LyapunovResult:
    """The guarantee of (54)-(59) for the controller as specified.

    Parameters
    ----------
    gains
        L11, L21, L12, L22.
    coupling
        How rho_k follows from P1.
    layers
        eps1, eps2, lambda_E2.
    Q1, Q2, P1, P2
        Exactly one of Q_i, P_i per subsystem; the other is computed from (25)/(37).
    tau1
        The spec's tau1 of (46); None chooses the optimal one.
    r0
        Initial radius ||z(0)|| <= r0 for T_z.
    d_target
        Target radius for T_z; None takes ``target_ratio * d_z``.
    target_ratio
        See ``d_target``.
    curve_points
        Points of the T(d) curve.

    Raises
    ------
    LyapunovError
        A_i not Hurwitz, Q_i not positive definite, P_i not a Lyapunov matrix, or inputs
        missing/duplicated.
    """
    A1, A2 = gains.A1(), gains.A2()
    sols = []
    for tag, A, Q, P in (("1", A1, Q1, P1), ("2", A2, Q2, P2)):
        if (Q is None) == (P is None):
            raise LyapunovError(f"subsystem {tag}: give exactly one of Q{tag} and P{tag}")
        if Q is not None:
            sols.append(solve_lyapunov(A, Q, tag))
        else:
            assert P is not None
            sols.append(lyapunov_from_p(A, P, tag))
    l1, l2 = sols
    rc = recheck(
        A1, A2, l1.P, l2.P, coupling, tau1=tau1, Q1=l1.Q, Q2=l2.Q,
        require_condition=False, residual_tol=RESIDUAL_TOL,
    )
    methods = {s.method for s in sols}
    solver = SolverInfo(
        name=" + ".join(sorted(methods)),
        status="optimal" if rc.passed else "inaccurate",
        raw_status="solved" if rc.passed else "re-check failed",
        verified=rc.passed,
        residual=rc.max_residual,
    )
    return _assemble(
        "as-specified", gains, l1, l2, coupling, layers, solver, rc,
        tau1=tau1, r0=r0, d_target=d_target, target_ratio=target_ratio,
        curve_points=curve_points,
    )


# --------------------------------------------------------------------------------------------
# SDP synthesis
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Candidate:
    """One solve of the synthesis SDP at a fixed value of the 1-D search variable."""

    param: float
    raw: str
    status: SolverStatus
    vals: tuple[FloatArray, FloatArray, FloatArray, FloatArray] | None
    claimed: dict[str, float]
    solve_time: float | None
    iterations: int | None


class _SynthesisSDP:
    """The synthesis problem, compiled once (gains and the 1-D search variable are cvxpy
    Parameters, DPP) and re-solved.

    ``per-joint`` structure: P_i restricted to joint j's (e_j, de_j) block, 2 x 2 each; exact
    by symmetry (docs/lyapunov.md, section 5), every 2 x 2 LMI written as a second-order
    cone. ``dense``: full 2n x 2n P_i, Q_i with PSD constraints (reference, slower).

    young-46, at a level t in [min c_i, max c_i]: maximise geo_mean(gamma1, gamma3) subject to
    lambda_max(P_i) <= min(t, c_i) and [[l1 - gamma3, -r], [-r, l2 - gamma3]] >= 0.
    joint, at a rate kappa: maximise gamma1 subject to lambda_max(P_i) <= t_i <= c_i and
    [[l1 - kappa t1, -r], [-r, l2 - kappa t2]] >= 0.
    """

    def __init__(
        self,
        n: int,
        coupling: CouplingBound,
        budget: GainBudget,
        objective: Literal["young-46", "joint"],
        structure: Literal["per-joint", "dense"],
    ) -> None:
        import cvxpy as cp

        if objective not in ("young-46", "joint"):
            raise ValueError(f"objective must be 'young-46' or 'joint', got {objective!r}")
        if structure not in ("per-joint", "dense"):
            raise ValueError(f"structure must be 'per-joint' or 'dense', got {structure!r}")
        self.n, self.structure, self.objective = n, structure, objective
        self.coupling, self.budget = coupling, budget
        self.c = np.array([budget.lam_max_P1, budget.lam_max_P2])
        g1 = cp.Variable(name="gamma1")
        lq = cp.Variable(2, name="lam_min_Q")
        r = cp.Variable(nonneg=True, name="rho_k")
        cons: list[Any] = []
        if objective == "young-46":
            self.level = cp.Parameter(2, pos=True, name="lam_max_P_bound")
            ub: list[Any] = [self.level[0], self.level[1]]
        else:
            self.level = cp.Parameter(nonneg=True, name="kappa")
            t = cp.Variable(2, name="lam_max_P")
            cons.append(t <= self.c)
            ub = [t[0], t[1]]
        if structure == "per-joint":
            self.L = {k: cp.Parameter(n, pos=True, name=k) for k in ("L11", "L21", "L12", "L22")}
            self.p = [cp.Variable((n, 3), name=f"P{i}") for i in (1, 2)]  # p11, p12, p22
            self.q = [cp.Variable((n, 3), name=f"Q{i}") for i in (1, 2)]
            pairs = (("L11", "L21"), ("L12", "L22"))
            for i in range(2):
                p, q = self.p[i], self.q[i]
                lp, lv = self.L[pairs[i][0]], self.L[pairs[i][1]]
                # A^T P + P A = -Q for one joint's [[0, 1], [-lp, -lv]] (docs, section 1).
                cons += [
                    q[:, 0] == 2 * cp.multiply(lp, p[:, 1]),
                    q[:, 1] == cp.multiply(lp, p[:, 2]) + cp.multiply(lv, p[:, 1]) - p[:, 0],
                    q[:, 2] == 2 * cp.multiply(lv, p[:, 2]) - 2 * p[:, 1],
                ]
                cons += [
                    _soc2(cp, p[:, 0] - g1, p[:, 1], p[:, 2] - g1),  # P >= gamma1 I
                    _soc2(cp, ub[i] - p[:, 0], -p[:, 1], ub[i] - p[:, 2]),  # P <= ub I
                    _soc2(cp, q[:, 0] - lq[i], q[:, 1], q[:, 2] - lq[i]),  # Q >= lam I
                ]
            p1 = self.p[0]
            if coupling.form == "tight":
                # ||P1 [0; I]|| = max_j ||(p12_j, p22_j)|| <= rho_k / beta
                cons.append(
                    cp.SOC(
                        cp.hstack([r / coupling.scale] * n),
                        cp.vstack([p1[:, 1], p1[:, 2]]),
                        axis=0,
                    )
                )
            else:
                # ||P1|| = lam_max(P1) <= rho_k alpha / k_max
                s = r / coupling.scale
                cons.append(_soc2(cp, s - p1[:, 0], -p1[:, 1], s - p1[:, 2]))
        else:
            self.A = [cp.Parameter((2 * n, 2 * n), name=f"A{i}") for i in (1, 2)]
            self.P = [cp.Variable((2 * n, 2 * n), symmetric=True, name=f"P{i}") for i in (1, 2)]
            self.Q = [cp.Variable((2 * n, 2 * n), symmetric=True, name=f"Q{i}") for i in (1, 2)]
            eye = np.eye(2 * n)
            for i in range(2):
                A, P, Q = self.A[i], self.P[i], self.Q[i]
                cons += [
                    Q == -(A.T @ P + P @ A),
                    P - g1 * eye >> 0,
                    ub[i] * eye - P >> 0,
                    Q - lq[i] * eye >> 0,
                ]
            if coupling.form == "tight":
                cons.append(cp.sigma_max(self.P[0][:, n:]) <= r / coupling.scale)
            else:
                cons.append((r / coupling.scale) * eye - self.P[0] >> 0)
        if objective == "young-46":
            g3 = cp.Variable(name="gamma3")
            # [[l1 - g3, -r], [-r, l2 - g3]] >= 0  <=>  some tau1 gives (54) with margin g3.
            cons.append(_soc2(cp, lq[0] - g3, -r, lq[1] - g3))
            goal = cp.geo_mean(cp.hstack([g1, g3]))
            self.g3 = g3
        else:
            cons.append(_soc2(cp, lq[0] - self.level * ub[0], -r, lq[1] - self.level * ub[1]))
            goal = g1
        self.g1 = g1
        self.problem = cp.Problem(cp.Maximize(goal), cons)

    def set_gains(self, gains: Gains) -> None:
        if gains.n != self.n:
            raise ValueError(f"expected gains for {self.n} joints, got {gains.n}")
        if self.structure == "dense":
            self.A[0].value = gains.A1()
            self.A[1].value = gains.A2()
        else:
            gains.A1(), gains.A2()  # Hurwitz check with a clear message
            for k, par in self.L.items():
                par.value = np.asarray(getattr(gains, k), dtype=float)

    def param_range(self, gains: Gains) -> tuple[float, float]:
        """Interval of the 1-D search variable (docs/lyapunov.md, section 4)."""
        if self.objective == "young-46":
            return float(self.c.min()), float(self.c.max())
        # kappa <= lam_min(Q_i)/lam_max(P_i) <= 2 min |Re lambda(A_i)|.
        a1 = -np.linalg.eigvals(gains.A1()).real.max()
        a2 = -np.linalg.eigvals(gains.A2()).real.max()
        return 0.0, float(2.0 * min(a1, a2))

    def solve_at(self, value: float, **solver_opts: Any) -> _Candidate:
        import cvxpy as cp

        if self.objective == "young-46":
            self.level.value = np.minimum(value, self.c)
        else:
            self.level.value = float(value)
        try:
            with warnings.catch_warnings():
                # The status is mapped and acted on below; the warning would only be noise.
                warnings.filterwarnings("ignore", message="Solution may be inaccurate")
                self.problem.solve(solver="CLARABEL", **solver_opts)
            raw = str(self.problem.status)
            status = map_status(self.problem)
        except cp.error.SolverError as exc:
            raw, status = f"solver_error: {exc}", "error"
        vals = self._extract() if status in ("optimal", "inaccurate") else None
        claimed: dict[str, float] = {}
        g1_val = self.g1.value
        if vals is not None and g1_val is not None:
            claimed["gamma1"] = float(np.asarray(g1_val))
            if self.objective == "young-46":
                claimed["gamma3"] = float(np.asarray(self.g3.value))
            else:
                claimed["kappa"] = float(value)
        stats = getattr(self.problem, "solver_stats", None)
        return _Candidate(
            param=float(value),
            raw=raw,
            status=status,
            vals=vals,
            claimed=claimed,
            solve_time=getattr(stats, "solve_time", None),
            iterations=getattr(stats, "num_iters", None),
        )

    def _extract(self) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray] | None:
        """P1, P2 and the solver's Q1, Q2 as full matrices, or None if there is no value."""
        n = self.n
        if self.structure == "dense":
            vals = [v.value for v in (*self.P, *self.Q)]
            if any(v is None for v in vals):
                return None
            a, b, c, d = (np.asarray(v, dtype=float) for v in vals)
            return a, b, c, d
        out = []
        idx = np.arange(n)
        for var in (*self.p, *self.q):
            if var.value is None:
                return None
            v = np.asarray(var.value, dtype=float)
            M = np.zeros((2 * n, 2 * n))
            M[idx, idx] = v[:, 0]
            M[idx, n + idx] = v[:, 1]
            M[n + idx, idx] = v[:, 1]
            M[n + idx, n + idx] = v[:, 2]
            out.append(M)
        return out[0], out[1], out[2], out[3]


def _soc2(cp: Any, a: Any, b: Any, c: Any) -> Any:
    """[[a, b], [b, c]] >= 0 as a second-order cone: a + c >= ||(a - c, 2 b)||."""
    if getattr(a, "ndim", 0) == 0:
        return cp.SOC(a + c, cp.hstack([a - c, 2 * b]))
    return cp.SOC(a + c, cp.vstack([a - c, 2 * b]), axis=0)


def _solver_name() -> str:
    import clarabel
    import cvxpy as cp

    return f"CLARABEL {clarabel.__version__} via cvxpy {cp.__version__}"


def _d_numpy(
    A1: FloatArray,
    A2: FloatArray,
    P1: FloatArray,
    P2: FloatArray,
    coupling: CouplingBound,
    eps_bar: float,
    objective: Literal["young-46", "joint"],
) -> float:
    """The objective's d_z recomputed from P1, P2 alone (inf if anything is not positive)."""
    P1, P2 = (P1 + P1.T) / 2.0, (P2 + P2.T) / 2.0
    ep1, ep2 = np.linalg.eigvalsh(P1), np.linalg.eigvalsh(P2)
    lq1 = float(np.linalg.eigvalsh(-(A1.T @ P1 + P1 @ A1))[0])
    lq2 = float(np.linalg.eigvalsh(-(A2.T @ P2 + P2 @ A2))[0])
    if not min(ep1[0], ep2[0], lq1, lq2) > 0:
        return math.inf
    rho = coupling.rho_k(P1)
    _, g3 = best_tau1(lq1, lq2, rho)
    young, joint = _ultimate_bounds(ep1, ep2, lq1, lq2, rho, g3, eps_bar)
    return (young if objective == "young-46" else joint).d_z


def _optimise(
    sdp: _SynthesisSDP,
    gains: Gains,
    eps_bar: float,
    *,
    grid: int = 9,
    solver_opts: dict[str, Any] | None = None,
) -> tuple[_Candidate | None, float, int]:
    """Best candidate over the 1-D search variable: log-spaced grid, then bounded Brent.

    Returns (best candidate or None, its numpy-recomputed d_z, number of solves).
    """
    sdp.set_gains(gains)
    A1, A2 = gains.A1(), gains.A2()
    lo, hi = sdp.param_range(gains)
    opts = solver_opts or {}
    seen: dict[float, tuple[float, _Candidate]] = {}

    def value(x: float) -> float:
        if x in seen:
            return seen[x][0]
        cand = sdp.solve_at(x, **opts)
        if cand.status == "optimal" and cand.vals is not None:
            d = _d_numpy(A1, A2, cand.vals[0], cand.vals[1], sdp.coupling, eps_bar,
                         sdp.objective)
        else:
            d = math.inf
        seen[x] = (d, cand)
        return d

    if sdp.objective == "young-46" and hi <= lo * (1.0 + 1e-12):
        value(hi)
    else:
        if sdp.objective == "young-46":
            xs = np.geomspace(lo, hi, grid)
        else:
            xs = hi * np.geomspace(1e-3, 1.0 - 1e-6, grid)
        ds = [value(float(x)) for x in xs]
        k = int(np.argmin(ds))
        if math.isfinite(ds[k]):
            a = math.log(xs[max(k - 1, 0)])
            b = math.log(xs[min(k + 1, len(xs) - 1)])
            if b > a:

                def score(s: float) -> float:
                    d = value(math.exp(s))
                    return math.log(d) if math.isfinite(d) else 1e6

                scipy.optimize.minimize_scalar(
                    score, bounds=(a, b), method="bounded",
                    options={"xatol": 1e-4, "maxiter": 30},
                )
    best_d, best = min(seen.values(), key=lambda dc: dc[0])
    if not math.isfinite(best_d):
        # Report the most informative failure: a candidate with values if there is one.
        with_vals = [c for _, c in seen.values() if c.vals is not None]
        return (with_vals[0] if with_vals else best), math.inf, len(seen)
    return best, best_d, len(seen)


def synthesise(
    gains: Gains,
    coupling: CouplingBound,
    layers: BoundaryLayers,
    budget: GainBudget,
    *,
    objective: Literal["young-46", "joint"] = "young-46",
    structure: Literal["per-joint", "dense"] = "per-joint",
    r0: float = 0.0,
    d_target: float | None = None,
    target_ratio: float = 1.5,
    curve_points: int = 64,
    solver_opts: dict[str, Any] | None = None,
) -> LyapunovResult:
    """Search P1, P2 (equivalently Q1, Q2) and tau1 minimising d_z under ``budget``.

    The SDP (docs/lyapunov.md, section 4), with Q_i = -(A_i^T P_i + P_i A_i),
    gamma1 I <= P_i, Q_i >= l_i I and rho_k(P1) <= r:

    * ``young-46`` minimises the paper's d_z^2 = eps_bar gamma2 / (gamma1 gamma3): for a level
      t, lambda_max(P_i) <= min(t, c_i) and maximise geo_mean(gamma1, gamma3) with
      [[l1 - gamma3, -r], [-r, l2 - gamma3]] >= 0 (i.e. (54) at the best tau1); a 1-D search
      over t in [min c_i, max c_i] (a single solve when c1 = c2);
    * ``joint`` minimises d_z^2 = eps_bar / (kappa gamma1): for a rate kappa, maximise gamma1
      with lambda_max(P_i) <= t_i <= c_i and [[l1 - kappa t1, -r], [-r, l2 - kappa t2]] >= 0;
      a 1-D search over kappa in (0, 2 min |Re lambda(A_i)|).

    Every candidate's d_z is recomputed with numpy; the best one is re-checked
    (:func:`recheck`) and the certificate's numbers are the recomputed ones, never the
    solver's.

    Raises
    ------
    SolverError
        If the solver returns no usable point at all.
    """
    n = gains.n
    A1, A2 = gains.A1(), gains.A2()
    sdp = _SynthesisSDP(n, coupling, budget, objective, structure)
    ebar = layers.eps_bar(n)
    t0 = time.perf_counter()
    best, _, solves = _optimise(sdp, gains, ebar, solver_opts=solver_opts)
    wall = time.perf_counter() - t0
    if best is None or best.vals is None:
        raw = best.raw if best is not None else "no solve"
        raise SolverError(
            f"synthesis SDP: {_solver_name()} returned status "
            f"{best.status if best else 'error'!r} (raw {raw!r}) and no solution for gains "
            f"{gains.to_dict()} and budget lam_max(P) <= ({budget.lam_max_P1:.6g}, "
            f"{budget.lam_max_P2:.6g})"
        )
    P1, P2, Q1s, Q2s = best.vals
    rc = recheck(A1, A2, P1, P2, coupling, Q1=Q1s, Q2=Q2s, claimed=best.claimed)
    solver = SolverInfo(
        name=_solver_name(),
        status=best.status,
        raw_status=best.raw,
        verified=rc.passed,
        residual=rc.max_residual,
        solve_time=wall,
        iterations=best.iterations,
        solves=solves,
    )
    # The design is P (it enters mu1, mu2); Q is recomputed from it exactly.
    P1s, P2s = (P1 + P1.T) / 2.0, (P2 + P2.T) / 2.0
    try:
        l1 = lyapunov_from_p(A1, P1s, "1")
        l2 = lyapunov_from_p(A2, P2s, "2")
    except LyapunovError as exc:
        raise SolverError(f"synthesis SDP answer is not a Lyapunov pair: {exc}") from None
    method = f"SDP ({solver.name}); Q = -(A^T P + P A) by numpy"
    l1, l2 = replace(l1, method=method), replace(l2, method=method)
    var = "level t of lam_max(P)" if objective == "young-46" else "rate kappa"
    notes = [
        f"normalisation: lam_max(P1) <= {budget.lam_max_P1:.6g}, lam_max(P2) <= "
        f"{budget.lam_max_P2:.6g} ({budget.source})",
        f"structure {structure}, objective {objective}, 1-D search over the {var}: "
        f"{best.param:.6g} after {solves} solve(s)",
    ]
    if best.status != "optimal":
        notes.append(f"solver status {best.status!r}: the result is reported but never passes")
    return _assemble(
        "sdp-synthesis", gains, l1, l2, coupling, layers, solver, rc,
        tau1=None, r0=r0, d_target=d_target, target_ratio=target_ratio,
        curve_points=curve_points, budget=budget, objective=objective, notes=notes,
    )


# --------------------------------------------------------------------------------------------
# Gain search (issue 3 item 5)
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class GainLimits:
    """The gain budget of the search: for joint j of subsystem i, L_pos = w^2 and
    L_vel = 2 zeta w with both closed-loop poles inside |s| <= omega_max_i[j] and damping
    zeta in [zeta_min, zeta_max].

    Without a bound on the closed-loop bandwidth the search would raise the gains without end:
    at a fixed P budget, gamma3 grows with the decay rate of A_i while the price (larger
    rho1, rho2 through L in h1, h2, less separation from the joint resonance) is not in d_z.
    """

    omega_max_1: tuple[float, ...]
    """Largest closed-loop pole magnitude of each joint's block of A1 [rad/s]."""
    omega_max_2: tuple[float, ...]
    """The same for A2."""
    zeta_min: float = 0.2
    """Smallest damping ratio searched."""
    zeta_max: float = 2.0
    """Largest damping ratio searched (above 1 the fast pole is what omega_max bounds)."""
    u_min: float = 0.05
    """Smallest pole magnitude searched, as a fraction of omega_max."""
    source: str = "given"
    """Where omega_max comes from."""

    def __post_init__(self) -> None:
        for f in ("omega_max_1", "omega_max_2"):
            v = tuple(float(x) for x in np.atleast_1d(getattr(self, f)))
            if not v or min(v) <= 0:
                raise LyapunovError(f"gain limits: {f} must be > 0, got {v}")
            object.__setattr__(self, f, v)
        if not 0 < self.zeta_min <= self.zeta_max:
            raise LyapunovError(
                f"gain limits: need 0 < zeta_min <= zeta_max, got {self.zeta_min}, "
                f"{self.zeta_max}"
            )
        if not 0 < self.u_min <= 1:
            raise LyapunovError(f"gain limits: need 0 < u_min <= 1, got {self.u_min}")

    @classmethod
    def from_gains(cls, gains: Gains, **kw: Any) -> GainLimits:
        """omega_max_i[j] = the largest closed-loop pole magnitude of joint j's gains."""
        f1 = _pole_factor(np.array(gains.L21) / (2.0 * np.sqrt(gains.L11)))
        f2 = _pole_factor(np.array(gains.L22) / (2.0 * np.sqrt(gains.L12)))
        gains.A1(), gains.A2()  # Hurwitz check with a clear message
        kw.setdefault(
            "source", "the spec's gains (no closed-loop pole faster than the spec's, per joint)"
        )
        return cls(
            omega_max_1=tuple(np.sqrt(gains.L11) * f1),
            omega_max_2=tuple(np.sqrt(gains.L12) * f2),
            **kw,
        )


def _pole_factor(zeta: FloatArray) -> FloatArray:
    """Largest pole magnitude of s^2 + 2 zeta w s + w^2, divided by w."""
    return np.where(zeta > 1.0, zeta + np.sqrt(np.maximum(zeta**2 - 1.0, 0.0)), 1.0)


def _gains_to_x(
    lp: FloatArray, lv: FloatArray, wmax: FloatArray
) -> tuple[FloatArray, FloatArray]:
    w = np.sqrt(lp)
    zeta = lv / (2.0 * w)
    return w * _pole_factor(zeta) / wmax, zeta


def _x_to_gains(
    u: FloatArray, zeta: FloatArray, wmax: FloatArray
) -> tuple[FloatArray, FloatArray]:
    w = u * wmax / _pole_factor(zeta)
    return w**2, 2.0 * zeta * w


@dataclass(frozen=True)
class GainSearchResult:
    """The searched gains and what they buy, under the same normalisation as the spec's."""

    gains: Gains
    """The best gains found (the spec's own if nothing better was found)."""
    design: LyapunovResult
    """Synthesis at the best gains (re-checked)."""
    spec_synthesis: LyapunovResult
    """Synthesis at the spec's gains, same budget and objective: the fair baseline."""
    improvement: float
    """d_z(spec gains) / d_z(searched gains), both synthesised, for the objective's
    certificate; >= 1 by construction."""
    objective: Literal["young-46", "joint"]
    """Which certificate's d_z was minimised."""
    limits: GainLimits
    """The gain budget."""
    uniform: bool
    """Whether all joints share one normalised pole placement (u, zeta)."""
    evaluations: int
    """Gain candidates evaluated (each an inner synthesis)."""
    starts: int
    """Nelder-Mead starts used (the spec's gains first, then seeded random ones)."""
    seed: int
    """Seed of the random starts."""
    stopped_by: Literal["converged", "max_evals", "time_limit"]
    """Why the search ended ('max_evals' if any start ran out of evaluations); a time limit
    makes the result machine-dependent."""
    elapsed: float
    """Wall time [s]."""


def search_gains(
    spec_gains: Gains,
    coupling: CouplingBound,
    layers: BoundaryLayers,
    budget: GainBudget,
    *,
    limits: GainLimits | None = None,
    objective: Literal["young-46", "joint"] = "young-46",
    uniform: bool = True,
    seed: int = 0,
    starts: int = 3,
    max_evals: int = 300,
    time_limit: float = 60.0,
    r0: float = 0.0,
    d_target: float | None = None,
) -> GainSearchResult:
    """Choose diagonal L11, L21, L12, L22 minimising the synthesised d_z (issue 3 item 5).

    Outer Nelder-Mead (scipy, bounded) over each joint's (pole magnitude u as a fraction of
    its omega_max, damping zeta) per subsystem, from the spec's gains and ``starts - 1``
    seeded random points; the inner problem is the synthesis of :func:`synthesise` (compiled
    once, gains as DPP parameters), its d_z recomputed with numpy. Every A_i in the search
    space is Hurwitz by construction. The best gains are synthesised again and re-checked.

    Parameters
    ----------
    spec_gains
        The spec's gains: the first start and the baseline.
    limits
        The gain budget; default :meth:`GainLimits.from_gains` of the spec's gains.
    uniform
        One (u, zeta) per subsystem shared by all joints (4 variables; joints with equal
        omega_max get equal gains); else 4n variables.
    seed, starts, max_evals, time_limit
        Determinism and effort: ``max_evals`` gain candidates in all, shared equally by the
        starts; the search stops early at ``time_limit`` seconds.
    """
    t_start = time.perf_counter()
    lim = limits or GainLimits.from_gains(spec_gains)
    n = spec_gains.n
    sdp = _SynthesisSDP(n, coupling, budget, objective, "per-joint")
    ebar = layers.eps_bar(n)
    evals = 0
    stopped: Literal["converged", "max_evals", "time_limit"] = "converged"
    k = 1 if uniform else n
    w1, w2 = (np.resize(np.array(w, dtype=float), n) for w in (lim.omega_max_1, lim.omega_max_2))

    class _Stop(Exception):
        pass

    def unpack(x: FloatArray) -> Gains:
        u1, z1, u2, z2 = (np.resize(x[i * k:(i + 1) * k], n) for i in range(4))
        L11, L21 = _x_to_gains(u1, z1, w1)
        L12, L22 = _x_to_gains(u2, z2, w2)
        return Gains(tuple(L11), tuple(L21), tuple(L12), tuple(L22))

    def f(x: FloatArray) -> float:
        nonlocal evals
        if evals >= max_evals:
            raise _Stop("max_evals")
        if time.perf_counter() - t_start > time_limit:
            raise _Stop("time_limit")
        evals += 1
        _, d, _ = _optimise(sdp, unpack(np.asarray(x, dtype=float)), ebar)
        return math.log(d) if math.isfinite(d) and d > 0 else 1e6

    u1, z1 = _gains_to_x(np.array(spec_gains.L11), np.array(spec_gains.L21), w1)
    u2, z2 = _gains_to_x(np.array(spec_gains.L12), np.array(spec_gains.L22), w2)
    parts = [u1, z1, u2, z2]
    if uniform:
        parts = [np.array([np.median(p)]) for p in parts]
    lo = np.concatenate([np.full(k, lim.u_min), np.full(k, lim.zeta_min)] * 2)
    hi = np.concatenate([np.ones(k), np.full(k, lim.zeta_max)] * 2)
    x0 = np.clip(np.concatenate(parts), lo, hi)
    rng = np.random.default_rng(seed)
    x_starts = [x0] + [lo + (hi - lo) * rng.random(lo.size) for _ in range(max(0, starts - 1))]

    best_x, best_f = x0, math.inf
    per_start = max(1, max_evals // len(x_starts))
    hit_limit = False
    used = 0
    for xs in x_starts:
        used += 1
        tracker: dict[str, Any] = {"x": xs, "f": math.inf}

        def tracked(x: FloatArray, _t: dict[str, Any] = tracker) -> float:
            val = f(x)
            if val < _t["f"]:
                _t["x"], _t["f"] = np.array(x, dtype=float), val
            return val

        try:
            res = scipy.optimize.minimize(
                tracked, xs, method="Nelder-Mead", bounds=list(zip(lo, hi, strict=True)),
                options={"xatol": 1e-3, "fatol": 1e-5, "maxfev": per_start},
            )
            if not res.success:
                hit_limit = True
        except _Stop as stop:
            stopped = str(stop)  # type: ignore[assignment]
        if tracker["f"] < best_f:
            best_x, best_f = tracker["x"], tracker["f"]
        if stopped != "converged":
            break

    if stopped == "converged" and hit_limit:
        stopped = "max_evals"
    best_gains = unpack(best_x)
    base = synthesise(spec_gains, coupling, layers, budget, objective=objective,
                      r0=r0, d_target=d_target)
    design = synthesise(best_gains, coupling, layers, budget, objective=objective,
                        r0=r0, d_target=d_target)

    def pick(res: LyapunovResult) -> float:
        return res.young.d_z if objective == "young-46" else res.joint.d_z

    if not (design.passed and pick(design) <= pick(base)):
        # The spec's own gains are always a candidate: never report a worse design.
        best_gains, design = spec_gains, base
    return GainSearchResult(
        gains=best_gains,
        design=design,
        spec_synthesis=base,
        improvement=pick(base) / pick(design),
        objective=objective,
        limits=lim,
        uniform=uniform,
        evaluations=evals,
        starts=used,
        seed=seed,
        stopped_by=stopped,
        elapsed=time.perf_counter() - t_start,
    )
