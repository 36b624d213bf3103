"""The part ``design_search`` of a certificate that ``fjm-verify design`` wrote: the
candidates it explored, the Pareto front of d̄_z against the simulated peak torque, the chosen
design and why, or why no design was found."""

from __future__ import annotations

from pydantic import Field

from .base import Count, Model, Real


class DesignCandidate(Model):
    """One controller the design search evaluated."""

    index: Count
    """0-based; the reports and messages number candidates from 1 (index + 1)."""
    z_radius: Real
    """Operating radius the bounding functions were fitted and verified on."""
    eps1: Real
    eps2: Real
    q2_scale: Real
    """Q2 = q2_scale I (Q1 = I fixes the scale, docs/design.md)."""
    eps_bar: Real | None = None
    """eps_bar of (56)."""
    d_z: Real | None
    """The ultimate bound d̄_z of (59) (None without (54))."""
    uniform_bound: Real | None
    """sup ||z(t)|| over the initial set (None without (54))."""
    r0: Real | None
    """max ||z(0)|| over the initial set (sampled)."""
    layer_gain: Real | None = None
    """rho2(r)^2 / eps2 where the motion goes: how stiff the loop is."""
    analytic: bool
    """Every analytic check holds (condition (54), rho1, rho2, the operating region) and
    d̄_z lies inside the operating ball."""
    fails: str | None
    """The first analytic requirement that fails."""
    reason: str
    simulated: bool
    peak_torque: list[Real | None] | None
    """Per joint the largest |u_i| the quick search saw (a sampled lower estimate)."""
    torque_ratio: Real | None
    """max_i peak_i / u_max_i (None without a limit)."""
    uub: bool | None
    """Whether the quick search's trajectories stayed in the ball (simulation-uub)."""
    pareto: bool = False
    """On the Pareto front of (d̄_z, peak torque) among the simulated candidates that held."""
    refused: bool = False
    """Chosen first, but the full verification did not certify it (see ``full_runs``)."""
    chosen: bool = False


class DesignSearch(Model):
    """How the design was found (or why none was)."""

    source: str
    """The spec the design started from."""
    structure: str
    gains: dict[str, list[Real]]
    """L11, L21, L12, L22 (the spec's, or the defaults)."""
    gains_source: str
    nominal: dict[str, Real]
    """Nominal values the search set (spec path -> value)."""
    nominal_rule: str
    rho_E1_before: Real | None
    rho_E1_after: Real | None
    assumption2_lower_bound: Real
    """A lower bound of rho_E1 over every nominal model, from the stiffness ranges alone."""
    operating_limit: Real
    """The spec's operating radius: the largest the search may use."""
    target_radius: Real | None
    u_max: list[Real | None] | None
    q2_rule: str
    seed: Count | None = None
    """The seed of the search (and of design.yaml's verification.seed)."""
    candidates: list[DesignCandidate]
    chosen: Count | None
    choice: str
    """Why the chosen candidate was chosen (or that none was)."""
    full_runs: list[str] = []
    """Earlier choices the full verification did not certify, with its reason."""
    impossible: str | None = None
    """Why no design exists (a proof) or none was found within the budgets (a statement of
    what binds), with the deciding number."""
    proven_impossible: bool = False
    """True when ``impossible`` is a proof that the theorem's conditions, as fjm-verify checks
    them (Assumption 2 in the paper's form (18)), cannot hold for any nominal model; False for
    a search's outcome."""
    wall_s: Real | None = Field(default=None, exclude=True)
