"""The assumption constants: estimates, witnesses and proven brackets."""

from __future__ import annotations

from pydantic import Field

from .base import Count, Model, Real, Values, Vector, _absent


class Witness(Model):
    """Where a value was attained (only the keys that apply are present)."""

    q: Vector | None = Field(default=None, exclude_if=_absent)
    """Configuration."""
    z: Vector | None = Field(default=None, exclude_if=_absent)
    """Error state (bounding functions)."""
    sigma: Values | None = Field(default=None, exclude_if=_absent)
    """True parameter values."""
    sigma_rate: Values | None = Field(default=None, exclude_if=_absent)
    """Parameter rates (time-varying parameters)."""
    nominal: Values | None = Field(default=None, exclude_if=_absent)
    """Nominal values used (D-known variant)."""


class Bracket(Model):
    """A proven enclosure [lower, upper] of a constant's extreme over the whole set."""

    lower: Real
    """Proven lower end."""
    upper: Real | None
    """Proven upper end; None when no finite bound was found."""
    method: str
    """How it was proven."""
    boxes: Count
    """Boxes of the branch and bound."""
    gap: Real | None
    """Relative gap reached (None: unbounded)."""
    target_gap: Real
    """The gap asked for (verification.brackets.gap)."""
    closed: bool
    """Whether the gap reached the target."""
    vertices: Count
    """Stiffness/parameter vertices enumerated exactly."""
    max_condition: Real
    """Largest condition number of D met on the boxes."""
    note: str
    """Why it did not close, when it did not."""
    witness: Witness | None
    """A point attaining a more extreme value than the samples, if the search found one."""


class Constant(Model):
    """One assumption constant: an estimate, its witness and its proven bracket."""

    value: Real
    """The estimate (attained at the witness)."""
    method: str
    """How it was obtained."""
    estimate: bool
    """True when the value is a sampled/optimised extreme (a lower estimate of a sup)."""
    bound: Bracket | None
    """The proven bracket (None: no proof run)."""
    max_condition: Real
    """Largest condition number of D at the samples."""
    witness: Witness
    """Where the value is attained."""
    samples: Count
    """Samples drawn."""
    seed: Count
    """Seed of the samples."""
    optimizer_starts: Count
    """Local optimiser starts from the best samples."""
    best_sample: Real | None
    """The best sampled value before the optimiser (None for closed forms)."""
    note: str
    """Anything the reader should know about it."""


class RhoKForms(Model):
    """The two forms of the coupling constant rho_k (paper (47) and the tight one)."""

    value: Real
    """The form used."""
    paper_47: Real | None
    """The paper's (47) (None where it does not apply)."""
    tight: Real
    """The tight form."""
    form: str
    """Which form is used."""
    estimate: bool
    """True when it rests on a sampled constant."""
    method: str
    """How it was computed."""


class RhoK(RhoKForms):
    """rho_k as a constant: its forms, the samples it rests on and the witnesses."""

    samples: Count
    """Samples of max ||D^-1 K|| it rests on."""
    witness: dict[str, Witness]
    """Witnesses of alpha and beta."""


class Constants(Model):
    """The constants of Assumptions 2-4 and of the coupling bound."""

    alpha: Constant
    """alpha: D(q, sigma) >= alpha I (Assumption 4)."""
    rho_E1: Constant
    """rho_E1 for D uncertain (Assumption 2)."""
    rho_E1_known_D: Constant
    """rho_E1 for D known (remark after (18))."""
    lambda_E2: Constant
    """lambda_E2 (Assumption 3)."""
    rho_k: RhoK | None = None
    """rho_k of (47) (absent when the run stopped at the assumptions)."""
    k_max: Constant
    """max ||K||."""
    beta_DinvK: Constant
    """max ||D^-1 K||."""
    d_known: bool
    """Whether D is known (no uncertain inertial parameter)."""


class RepairNominal(Model):
    """A nominal model that would satisfy Assumption 2."""

    nominal: Values
    """The suggested nominal values."""
    rho_E1: Real
    """rho_E1 with them."""
    limit: Real
    """Its limit."""
    holds: bool
    """Whether it is below the limit, proven."""
    rule: str
    """How the values were chosen."""
    proven_upper: Real | None
    """The proven upper bound with them (None: not proven)."""
