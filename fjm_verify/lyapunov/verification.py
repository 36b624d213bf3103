"""The independent numpy re-check of a candidate design, and the provenance of P1, P2.

:func:`recheck` trusts nothing a solver said: P_i and Q_i = -(A_i^T P_i + P_i A_i)
positive definite, the Lyapunov equations (25), (37) with the solver's own Q_i, P_i re-solved
by scipy, rho_k of (47) recomputed, condition (54) decided against its round-off bounds, and
each claimed objective value (gamma1, gamma3 of (55), kappa, rho_k) reproduced; the outcome is
a :class:`Recheck`. :class:`SolverInfo` records which solver produced P1, P2, what it said
and whether the re-check confirmed it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg
from numpy.typing import ArrayLike

from .condition54 import Decision, condition_54
from .design import CouplingBound
from .equations import lam_min_error, lyapunov_residual, rho_k_error
from .status import SolverStatus
from .tolerances import CLAIM_RTOL, EIG_RTOL, SOLVER_RESIDUAL_TOL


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

    Parameters
    ----------
    A1, A2
        Closed-loop matrices of (25) and (37), shape (2n, 2n).
    P1, P2
        The candidate Lyapunov matrices.
    coupling
        How rho_k follows from P1.
    tau1
        The Young-inequality weight of (46); None: the optimal one.
    Q1, Q2
        The solver's own Q_i; None: not checked against the equation.
    claimed
        The solver's claimed values by name; None: nothing claimed.
    require_condition
        Whether (54) must hold beyond its round-off bounds for ``passed``.
    residual_tol
        Largest relative residual accepted.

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
