"""The simulation section: worst cases, monitors, the section V comparison."""

from __future__ import annotations

from typing import Any

from pydantic import (
    AliasChoices,
    Field,
    field_validator,
)

from .base import Count, Measure, Model, Real, Values, Vector, _absent


class State(Model):
    """A state of the arm."""

    q: Vector
    dq: Vector
    theta: Vector
    dtheta: Vector


class Piecewise(Model):
    levels: Vector
    ramp_start: Vector
    ramp_duration: Vector


class Sinusoids(Model):
    centre: Real
    amplitude: Vector
    omega: Vector
    phase: Vector


class Signal(Model):
    """One parameter's sigma(t) in a scenario (the keys present say its kind)."""

    expression: str | None = Field(default=None, exclude_if=_absent)
    piecewise: Piecewise | None = Field(default=None, exclude_if=_absent)
    sinusoids: Sinusoids | None = Field(default=None, exclude_if=_absent)
    constant: Real | None = Field(default=None, exclude_if=_absent)
    offset: Real | None = Field(default=None, exclude_if=_absent)


class Confirmed(Model):
    """The worst case re-integrated at a tighter tolerance."""

    rtol: Real
    status: str
    max_z_after_T_z: Real | None
    ratio_to_d_z: Real | None
    t_entry: Real | None
    peak_z: Real
    wall_s: Real | None = Field(default=None, exclude=True)
    """Wall time of the re-integration [s] (a measurement: not in the JSON)."""


class WorstCase(Model):
    """A worst scenario found by the search."""

    sigma: dict[str, Signal]
    x0: State
    max_z_after_T_z: Real | None
    ratio_to_d_z: Real | None
    t_entry: Real | None
    criterion: str
    scenario: Count
    method: str
    status: str
    peak_z: Real
    confirmed: Confirmed | None

    @field_validator("ratio_to_d_z")
    @classmethod
    def _nonneg(cls, v: float | None) -> float | None:
        if v is not None and not v >= 0:
            raise ValueError("expected a number >= 0 (or 'Infinity'), or null")
        return v


class Steps(Model):
    accepted: Count
    rejected: Count
    fewest_per_scenario: Count
    most_per_scenario: Count


class IntegratorSettings(Model):
    rtol: Real
    atol: Real
    max_steps: Count
    divergence_limit: Real
    h_min_rel: Real
    jacobian_reuse: Count
    time_limit: Real | None


class IntegratorRun(Model):
    method: str
    options: IntegratorSettings
    outputs: Count
    rhs_rows: Count
    iterations: Count
    wall_s: Real | None = Field(default=None, exclude=True,
                                validation_alias=AliasChoices("wall_s", "wall"))
    """Wall time [s] (a measurement: not in the JSON)."""


class ScenarioMethod(Model):
    """How many scenarios one generator produced, and its settings."""

    count: Count
    note: str
    parameter_vertices: Count | None = Field(default=None, exclude_if=_absent)
    parameter_vertices_total: Count | None = Field(default=None, exclude_if=_absent)
    initial_vertices: Count | None = Field(default=None, exclude_if=_absent)
    initial_vertices_total: Count | None = Field(default=None, exclude_if=_absent)
    complete: bool | None = Field(default=None, exclude_if=_absent)
    knots: Count | None = Field(default=None, exclude_if=_absent)
    algorithm: str | None = Field(default=None, exclude_if=_absent)
    population: Count | None = Field(default=None, exclude_if=_absent)
    seeded_from_vertices: Count | None = Field(default=None, exclude_if=_absent)
    generations_planned: Count | None = Field(default=None, exclude_if=_absent)
    generations_run: Count | None = Field(default=None, exclude_if=_absent)
    dimension: Count | None = Field(default=None, exclude_if=_absent)


class Performance(Model):
    """One controller's performance in the section V comparison."""

    controller: str
    label: str
    status: list[str]
    steady_state_error: Real
    steady_state_errors: Vector
    settling_time: Real
    settling_times: Vector
    settling_band: Vector
    peak_torque: Real
    rms_torque: Real
    wall_s: Real | None = Field(default=None, exclude=True)
    """Wall time [s] (a measurement: not in the JSON)."""


class BaselineComparison(Model):
    """Robust control against feedback linearisation (section V)."""

    scenario: str
    initial_states: list[State]
    assumptions: list[str]
    robust: Performance
    baseline: Performance
    claim: str
    reproduces: bool
    verdict: str


class VariantComparison(BaselineComparison):
    """The comparison for a variant structure (not the design under test)."""

    structure: str


class Finding(Model):
    """A point of a trajectory where a monitor was worst or first violated."""

    scenario: Count
    method: str
    t: Real
    value: Measure
    bound: Measure
    state: State
    sigma: Values
    z_norm: Measure = Field(validation_alias=AliasChoices("z_norm", "znorm"))


class MonitorResult(Model):
    name: str
    inequality: str
    applicable: bool
    points: Count
    inside_operating_set: Count = Field(
        validation_alias=AliasChoices("inside_operating_set", "inside"))
    violations: Count
    scenarios_violating: Count = Field(
        validation_alias=AliasChoices("scenarios_violating", "scenarios"))
    worst_ratio: Measure
    holds: bool
    first_violation: Finding | None = Field(
        validation_alias=AliasChoices("first_violation", "first"))
    worst: Finding | None
    note: str


class Monitors(Model):
    holds: bool
    sampling: str
    monitors: dict[str, MonitorResult]

    @field_validator("monitors", mode="before")
    @classmethod
    def _by_name(cls, value: Any) -> Any:
        """The stage's sequence of monitor results, keyed by their names."""
        if isinstance(value, list | tuple):
            return {getattr(m, "name", None) or m["name"]: m for m in value}
        return value


class GuaranteeInfo(Model):
    """The guarantee the simulation is compared with."""

    d_z: Measure
    T_z: Measure
    R_z: Measure
    gamma1: Real
    gamma2: Real
    gamma3: Real
    eps_bar: Real
    c1: Real
    c2: Real
    z_radius: Real
    time_constant: Real
    source: str


class Uub(Model):
    holds: bool
    reason: str


class SearchSettings(Model):
    vertex_cap: Count
    initial_vertex_cap: Count
    piecewise: Count
    smooth: Count
    knots: Count
    population: Count
    generations: Count
    outputs: Count
    rtol: Real
    atol: Real
    confirm_rtol: Real
    max_steps: Count
    confirm_time_limit: Real | None
    time_limit: Real | None


class PeakTorque(Model):
    """The largest motor torque seen in the search, per joint."""

    per_joint: list[Real | None]
    """max |u_i| over the completed scenarios at the output times (null: none completed)."""
    scenario: list[Count | None]
    """The scenario (simulation order) where each joint's peak was seen."""
    rule: str


class Simulation(Model):
    """The worst-case search, the monitors and the section V comparison."""

    scenarios: Count
    horizon: Real
    integrated: Count
    steps: Steps
    integrator: IntegratorRun
    methods: dict[str, ScenarioMethod]
    worst: WorstCase
    worst_peak: WorstCase
    baseline: BaselineComparison | None
    monitors: Monitors
    guarantee: GuaranteeInfo
    t_ref: Real
    t_ref_rule: str
    observed_ultimate_bound: Real | None
    conservatism_ratio: Real | None
    t_entry_max: Real | None
    T_z: Real
    d_z: Real
    statuses: dict[str, Count]
    uub: Uub
    seed: Count
    budget: SearchSettings
    baseline_variants: list[VariantComparison] = []
    peak_torque: PeakTorque | None = Field(default=None, exclude_if=_absent)
    """The largest motor torque the search saw (absent in certificates of earlier versions)."""
    wall_s: Real | None = Field(default=None, exclude=True)
    """Wall time of the search [s] (a measurement: not in the JSON)."""
