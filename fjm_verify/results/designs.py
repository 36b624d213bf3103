"""The Lyapunov designs: as specified, synthesised, the gain search."""

from __future__ import annotations

from typing import Literal

from pydantic import (
    Field,
    field_validator,
)

from .base import Count, Matrix, Model, Real, Series, Values, Vector
from .constants import RhoKForms


class GainSet(Model):
    """The diagonal gains of (11), (31)."""

    L11: Vector
    L21: Vector
    L12: Vector
    L22: Vector


class Coupling(Model):
    """The constants of the coupling bound the analysis uses."""

    form: str
    k_max: Real | None
    alpha: Real | None
    beta: Real | None
    method: str


class Roundoff(Model):
    """Round-off bounds of the condition (54) margins."""

    margin1: Real
    margin2: Real
    gamma3: Real
    gamma3_best: Real


class Repair54(Model):
    """What would make condition (54) hold."""

    rho_k_max: Real
    lam_min_Q1_needed: Real
    lam_min_Q2_needed: Real
    Q1_scale_max: Real
    Q2_scale_min: Real
    tau1_interval: Vector | None
    text: str


class Condition54(Model):
    """Condition (54) at the chosen tau1."""

    holds: bool
    status: Literal["holds", "fails", "undecided"]
    status_best: str
    lam_min_Q1: Real
    lam_min_Q2: Real
    margins: Vector
    gamma3_best: Real
    roundoff: Roundoff
    input_errors: Vector
    failed: list[str]
    undecided: list[str]
    explanation: str
    repair: Repair54 | None


class JointBound(Model):
    """The joint certificate V' <= -kappa V + eps_bar."""

    holds: bool
    kappa: Real
    d_z: Real | None
    T_z: Real | None
    d_uniform: Real | None


class SolverInfo(Model):
    """The SDP solver's answer, mapped and re-checked."""

    name: str
    status: str
    raw_status: str
    verified: bool
    residual: Real
    iterations: Count | None
    solves: Count
    solve_time: Real | None = Field(default=None, exclude=True)
    """Wall time of the solves [s] (a measurement: not in the JSON)."""


class RecheckInfo(Model):
    """The independent numpy re-check of a design."""

    passed: bool
    problems: list[str]
    residual: Vector
    resolve_gap: Vector
    margins: Vector
    margins_roundoff: Vector
    condition_status: str
    claim_gap: Real


class ReachingCurve(Model):
    """Ultimate bound d and reaching time T against r0."""

    r0: Real
    d: Series
    T_58: Series
    T_comparison: Series
    T_joint: Series


class GainBudget(Model):
    """The normalisation of a synthesised design."""

    lam_max_P1: Real
    lam_max_P2: Real
    source: str


class UniformBound(Model):
    """sup_t ||z(t)|| from the initial set."""

    value: Real | None
    rule: str
    r0: Real


class Design(Model):
    """A Lyapunov design (P1, P2, tau1) and what it guarantees, (25)-(59)."""

    method: str
    gains: GainSet
    P1: Matrix
    P2: Matrix
    Q1: Matrix
    Q2: Matrix
    given: dict[str, str]
    tau1: Real
    tau1_rule: str
    rho_k: Real
    coupling: Coupling
    condition_54: Condition54
    gamma1: Real
    gamma2: Real
    gamma3: Real
    eps_bar: Real
    R_z: Real | None
    d_z: Real | None
    r0: Real
    d_target: Real | None
    d_target_rule: str
    T_z: Real | None
    T_z_comparison: Real | None
    d_uniform: Real | None
    joint: JointBound
    solver: SolverInfo
    recheck: RecheckInfo
    curve: ReachingCurve
    notes: list[str]

    @field_validator("R_z", "d_z", "T_z")
    @classmethod
    def _nonneg(cls, v: float | None) -> float | None:
        if v is not None and not v >= 0:
            raise ValueError("expected a number >= 0 (or 'Infinity'), or null")
        return v


class SpecifiedDesign(Design):
    """The controller as specified: its design, rho_k's forms and the initial radius."""

    rho_k_forms: RhoKForms
    initial_state_of_r0: Vector
    parameters_of_r0: Values
    uniform_bound: UniformBound


class SynthesisedDesign(Design):
    """A design found by the SDP under the spec's gain budget."""

    budget: GainBudget
    objective: str


class NotRun(Model):
    """A stage that did not run or failed, and why."""

    status: Literal["not run", "failed"]
    message: str


class GainSearch(Model):
    """The search over diagonal gains (the Lyapunov part only)."""

    gains: GainSet
    improvement: Real
    objective: str
    evaluations: Count
    starts: Count
    seed: Count
    stopped_by: str
    design: SynthesisedDesign
    note: str
