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
* :func:`search_gains`: the outer search over the diagonal gains.

Conventions. The error state of subsystem i is ``z_i = (e, de)`` with the n positions first
and the n velocities second, so ``A_i = [[0, I], [-diag(L_pos), -diag(L_vel)]]`` as in (64).
The derivation of every formula, and where it departs from the printed paper, is in
``docs/lyapunov.md``.

One concept per module, each importing only those before it:

* :mod:`.tolerances`: tolerances, machine epsilon, the float-array type;
* :mod:`.errors`: :class:`LyapunovError`;
* :mod:`.status`: the solver-status vocabulary and :func:`map_status`;
* :mod:`.design`: gains, closed-loop matrices, boundary layers, coupling bound, gain budget;
* :mod:`.equations`: the Lyapunov equations and the round-off of lambda_min(Q_i), rho_k;
* :mod:`.condition54`: condition (54), its round-off, decision and repair;
* :mod:`.ultimate`: the ultimate bound (55)-(59) and the reaching time;
* :mod:`.verification`: the independent numpy re-check and the solver provenance;
* :mod:`.analysis`: :class:`LyapunovResult` and the design as specified;
* :mod:`.synthesis`: the SDP synthesis;
* :mod:`.gain_search`: the search over the gains.
"""

from __future__ import annotations

# Everything the module fjm_verify/lyapunov.py offered stays importable from here. Names in
# __all__ are the public API; the tolerances, FloatArray and lyapunov_residual are re-exported
# as well (``X as X``), as before, without joining __all__.
from .analysis import LyapunovResult, analyse
from .condition54 import ROUNDOFF_ULPS as ROUNDOFF_ULPS
from .condition54 import (
    Condition54,
    Condition54Undecided,
    Decision,
    Repair,
    best_tau1,
    condition_54,
    decide,
)
from .design import (
    BoundaryLayers,
    CouplingBound,
    GainBudget,
    Gains,
    closed_loop_matrix,
    hurwitz_check,
)
from .equations import (
    LyapunovSolution,
    lam_min_error,
    lyapunov_from_p,
    rho_k_error,
    solve_lyapunov,
)
from .equations import lyapunov_residual as lyapunov_residual
from .errors import LyapunovError
from .gain_search import GainLimits, GainSearchResult, search_gains
from .status import STATUS_MAP, SolverStatus, map_status
from .synthesis import synthesise
from .tolerances import CLAIM_RTOL as CLAIM_RTOL
from .tolerances import EIG_RTOL as EIG_RTOL
from .tolerances import EPS as EPS
from .tolerances import RESIDUAL_TOL as RESIDUAL_TOL
from .tolerances import SOLVER_RESIDUAL_TOL as SOLVER_RESIDUAL_TOL
from .tolerances import FloatArray as FloatArray
from .ultimate import ReachingCurve, UltimateBound, reaching_time
from .verification import Recheck, SolverInfo, recheck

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
