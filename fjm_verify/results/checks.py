"""A check of the certificate: an assumption or condition against its limit."""

from __future__ import annotations

import math
from typing import Literal

from pydantic import model_validator

from .base import CheckEvidence, Model, Real

Relation = Literal["<", ">", "<=", ">=", "="]


class Check(Model):
    """One assumption or condition."""

    id: str
    """Stable identifier, e.g. 'assumption-2'."""
    title: str
    """Human-readable name."""
    equation: str
    """The paper's equation number, e.g. '(18)'."""
    holds: bool
    """Whether the check passed."""
    value: Real | None
    """The quantity checked (None: not computed)."""
    limit: Real | None
    """Its limit."""
    relation: Relation
    """How value must relate to limit."""
    margin: Real | None
    """Signed slack in the value's units, > 0 when the check holds: limit - value for '<' and
    '<=', value - limit for '>' and '>=' (None without both numbers)."""
    method: str
    """How the value was obtained."""
    evidence: CheckEvidence
    """How the outcome was shown (docs/proof.md)."""
    eps: Real | None
    """For a 'probabilistic' check: the scenario bound of its clean sample (None otherwise)."""
    message: str
    """What was found, and for a failure why and what would repair it."""

    @model_validator(mode="after")
    def _consistent(self) -> Check:
        """The numbers agree with each other and with ``holds``: a hand-edited check that
        contradicts itself is refused."""
        for name in ("value", "limit", "margin", "eps"):
            v = getattr(self, name)
            if v is not None and math.isnan(v):
                raise ValueError(f"{name} is NaN: a check states a number or null")
        if self.eps is not None and not self.eps >= 0:
            raise ValueError(f"eps {self.eps!r} is negative")
        want = _margin(self.value, self.limit, self.relation)
        if (self.margin is None) != (want is None):
            raise ValueError("margin must be given exactly when value and limit are")
        if self.margin is not None and want is not None and math.isfinite(want) and \
                not math.isclose(self.margin, want, rel_tol=1e-9,
                                 abs_tol=1e-12 * max(1.0, abs(self.limit or 0.0))):
            raise ValueError(f"margin {self.margin!r} is not the difference of value and limit "
                             f"({want!r}): a certificate the tool did not write")
        if self.holds and self.margin is not None and (
                self.margin < 0 or (self.margin == 0 and self.relation in ("<", ">"))):
            raise ValueError(f"holds while its margin {self.margin!r} says it fails: a "
                             "certificate the tool did not write")
        return self


def _margin(value: float | None, limit: float | None, relation: str) -> float | None:
    """The signed slack of ``value`` against ``limit``, > 0 when the relation holds."""
    if value is None or limit is None or relation == "=":
        return None
    return float(limit - value) if relation in ("<", "<=") else float(value - limit)


def check(id: str, title: str, equation: str, holds: bool, value: float | None,
          limit: float | None, relation: str, method: str, message: str,
          evidence: str = "estimate", eps: float | None = None) -> Check:
    """A :class:`Check` from positional arguments (the order the stages write them in).

    Parameters
    ----------
    id
        The check's id, e.g. 'assumption-2'.
    title
        One line saying what is checked.
    equation
        The paper's equation(s), e.g. '(18)'.
    holds
        Whether the check holds.
    value, limit
        The checked value and its limit; None where there is no number.
    relation
        How value must relate to limit ('<', '<=', '>', '>=', '=').
    method
        How the value was obtained.
    message
        The explanation shown in the certificate.
    evidence
        'proven', 'probabilistic', 'estimate', 'simulated' or 'not-run'.
    eps
        The scenario bound of a probabilistic check; None otherwise.

    Returns
    -------
    Check
        The validated check.
    """
    value = None if value is None or math.isnan(value) else float(value)   # NaN: not computed
    return Check.model_validate({
        "id": id, "title": title, "equation": equation, "holds": holds, "value": value,
        "limit": limit, "relation": relation, "margin": _margin(value, limit, relation),
        "method": method, "message": message, "evidence": evidence, "eps": eps})
