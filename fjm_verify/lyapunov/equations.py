"""The Lyapunov equations (25), (37) and the round-off of what (54) takes from them.

``A_i^T P_i + P_i A_i = -Q_i`` solved for P_i given Q_i (:func:`solve_lyapunov`, scipy's
Bartels-Stewart) or, given P_i, Q_i computed and checked positive definite
(:func:`lyapunov_from_p`); either way a frozen :class:`LyapunovSolution` with the eigenvalues
and the relative residual (:func:`lyapunov_residual`, a backward error). The round-off helpers
bound the errors of the two inputs of condition (54) that come from these solutions:
lambda_min(Q_i) as computed by eigvalsh (:func:`lam_min_error`) and rho_k = ||P1 S|| c of
(47) (:func:`rho_k_error`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
import scipy
import scipy.linalg
from numpy.typing import ArrayLike, NDArray

from ..errors import SolverError
from .design import _fmt_eigs, hurwitz_check
from .errors import LyapunovError
from .tolerances import EIG_RTOL, EPS, RESIDUAL_TOL, FloatArray


def _frozen(a: ArrayLike) -> FloatArray:
    out = np.array(a, dtype=float, copy=True)
    out.setflags(write=False)
    return out


def lyapunov_residual(A: ArrayLike, P: ArrayLike, Q: ArrayLike) -> float:
    """Relative residual ||A^T P + P A + Q||_F / (2 ||A||_F ||P||_F + ||Q||_F).

    A backward-error measure: rounding alone gives a few machine epsilons.

    Parameters
    ----------
    A, P, Q
        The Lyapunov triple, square matrices of one shape.

    Returns
    -------
    float
        The relative residual (the absolute one when every norm is 0).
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
            f"{what}: must be positive definite, eigenvalues {_fmt_eigs(eig)}" if eig[0] <= 0
            else f"{what}: positive definite, but its smallest eigenvalue is not above "
            f"{EIG_RTOL:g} times its largest (eigenvalues {_fmt_eigs(eig)}): closer to "
            "singular, nothing computed from it keeps its precision"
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

    Returns
    -------
    LyapunovSolution
        P, the symmetrised Q, their eigenvalues, those of A, and the residual (``given='Q'``).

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

    Parameters
    ----------
    A
        Hurwitz matrix A_i.
    P
        Symmetric positive definite P_i.
    name
        Subsystem, used in messages.

    Returns
    -------
    LyapunovSolution
        The symmetrised P, the Q it implies, their eigenvalues, those of A, and the residual
        (``given='P'``).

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
            + (f"smallest {eig_q[0]:.6g} <= 0, so V{name} = z^T P{name} z can grow along "
               f"z' = A{name} z" if eig_q[0] <= 0 else
               f"smallest {eig_q[0]:.6g}, not above {EIG_RTOL:g} times the largest: "
               "positive, but no margin computed from it keeps its precision")
            + f"; give Q{name} > 0 instead (P{name} is then the solution of "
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

    Returns
    -------
    float
        The bound (>= 0), in the units of Q.
    """
    a, p, q = (np.asarray(x, dtype=float) for x in (A, P, Q))
    m = q.shape[0]
    nq = float(np.linalg.norm(q))
    scale = 2.0 * float(np.linalg.norm(a)) * float(np.linalg.norm(p)) + nq
    return float(m * EPS * nq + (max(float(residual), 0.0) + 2.0 * (m + 1) * EPS) * scale)


def rho_k_error(rho_k: float, dim: int) -> float:
    """Bound on the rounding error of rho_k = ||P1 S||_2 * c: the spectral norm comes from a
    backward-stable SVD (relative error <= dim eps), then one multiplication.

    Parameters
    ----------
    rho_k
        The computed rho_k.
    dim
        Dimension of the matrix whose norm was taken (2n).

    Returns
    -------
    float
        The bound (>= 0).
    """
    return float((dim + 2) * EPS * abs(rho_k))
