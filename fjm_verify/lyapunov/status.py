"""The solver-status vocabulary of the synthesis SDP.

:data:`SolverStatus` (``optimal / inaccurate / infeasible / unbounded / error``), the map
:data:`STATUS_MAP` from cvxpy's status strings onto it, and :func:`map_status`; only
``"optimal"`` can ever lead to a pass. It sits apart from the SDP itself so that the
provenance record :class:`~fjm_verify.lyapunov.verification.SolverInfo` of every design,
synthesised or as specified, can name a status without importing the synthesis.
"""

from __future__ import annotations

from typing import Literal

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
