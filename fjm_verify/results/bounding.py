"""The bounding functions rho1, rho2 and their verification."""

from __future__ import annotations

from .base import Count, Model, Real, Vector
from .constants import Witness


class RhoDescription(Model):
    """A bounding function as the certificate states it."""

    kind: str
    """'norm-polynomial', 'norm2-polynomial' or 'expression'."""
    subsystem: Count
    """1 or 2."""
    data: Vector | str
    """Coefficients, or the expression's text."""
    text: str
    """The function in words."""


class Soundness(Model):
    """The proof that a bounding function is finite and >= 0 on the operating set."""

    holds: bool
    status: str
    lower: Real
    upper: Real
    boxes: Count
    method: str
    message: str


class BoundingCheck(Model):
    """The dominance check of one bounding function over the operating set."""

    name: str
    """'rho1' or 'rho2'."""
    rho: RhoDescription
    """The function."""
    source: str
    """'auto' (fitted by the tool) or 'spec'."""
    factor: Real
    """The safety factor of an 'auto' fit."""
    ratio: Real | None
    """Worst uncertainty / rho on the fresh samples (must be <= 1)."""
    holds: bool
    """Whether rho dominated at every fresh sample."""
    witness: Witness
    """The worst sample."""
    samples: Count
    """Fresh samples checked."""
    seed: Count
    """Seed of the samples."""
    method: str
    """How the check ran."""
    estimate: bool
    """True: the ratio is a sampled maximum (a lower estimate)."""
    region: str
    """The region sampled, in words."""
    message: str
    """What was found."""
    soundness: Soundness | None
    """The finiteness/non-negativity proof of rho (None: not run)."""


class Bounding(Model):
    """rho1 and rho2 (17)-(19), (32)-(34)."""

    structure: str
    """The controller structure."""
    rho1: BoundingCheck
    rho2: BoundingCheck
