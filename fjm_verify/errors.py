"""Exception hierarchy of fjm-verify.

The CLI catches :class:`FjmError`, prints its message and exits with the exit code the
subclass carries; anything else that escapes is a bug and prints a traceback.
"""

from __future__ import annotations

#: Exit codes, documented in the README and in ``fjm-verify --help``.
EXIT_CERTIFIED = 0
EXIT_NOT_CERTIFIED = 1
EXIT_INVALID = 2
EXIT_INCOMPLETE = 3


class FjmError(Exception):
    """Base class of every error the tool reports to a person."""

    exit_code: int = EXIT_INCOMPLETE


class SpecError(FjmError):
    """The spec (or a command-line argument) is invalid; carries every problem found.

    Parameters
    ----------
    path
        The spec file the problems belong to.
    problems
        One line per problem, each already naming the field path (and line, when known).
    """

    exit_code = EXIT_INVALID

    def __init__(self, path: str, problems: list[str]) -> None:
        self.path = path
        self.problems = list(problems)
        head = f"{path}: {len(self.problems)} problem(s) in the spec"
        super().__init__(head + "\n" + "\n".join(f"  {p}" for p in self.problems))


class UsageError(FjmError):
    """A command-line argument or input file other than the spec is unusable."""

    exit_code = EXIT_INVALID


class ExpressionError(ValueError):
    """An expression string does not parse under the whitelist grammar."""


class ModelError(FjmError):
    """The dynamics cannot be built or evaluated for the given spec."""


class NonFiniteError(ModelError):
    """The dynamics were asked to evaluate a state or a parameter that is not finite (an
    overflow upstream, at a state where the uncertainty is not finite)."""


class BoundsError(FjmError):
    """An assumption constant or bounding function could not be computed."""


class SolverError(FjmError):
    """A numerical solver failed or returned an answer that did not survive the re-check."""


class UndecidedError(FjmError):
    """A decision rests on a number inside its round-off bound: in floating point it can be
    claimed neither to hold nor to fail, so the run cannot complete (exit 3)."""

    exit_code = EXIT_INCOMPLETE


class Terminated(KeyboardInterrupt):
    """SIGTERM, handled as an interrupt: exit 3, no half-written certificate."""

