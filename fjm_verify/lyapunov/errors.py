"""The error of the Lyapunov stage for a controller that cannot be used.

:class:`LyapunovError` is raised when A_i of (14)/(30) is not Hurwitz, Q_i of (25)/(37) is
not positive definite, a given P_i is not a Lyapunov matrix for A_i, or an input of (54)-(59)
is out of range; it carries the exit code of an invalid input. The undecided outcome of
condition (54) is :class:`~fjm_verify.lyapunov.condition54.Condition54Undecided`.
"""

from __future__ import annotations

from ..errors import EXIT_INVALID, FjmError


class LyapunovError(FjmError):
    """The gains or weighting matrices cannot be used: A_i is not Hurwitz, Q_i is not
    positive definite, or a given P_i is not a Lyapunov matrix for A_i.

    These are defects of the controller as specified (the method requires them), hence the
    exit code of an invalid input.
    """

    exit_code = EXIT_INVALID
