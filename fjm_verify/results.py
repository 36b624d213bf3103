"""The certificate as typed data: the one contract between the stages and every reporter.

Each model below is one part of ``certificate.json``; docs/certificate.md describes the
fields, and ``fjm-verify schema --certificate`` prints the JSON Schema generated from these
classes. The pipeline fills a :class:`Certificate`; the reporters (JSON, HTML, PDF, table,
JUnit, markdown, annotations) and the gate read that object, never a dict.

**Numbers.** Every float field is a :data:`Real`: in JSON a number when finite, else one of
the strings ``"Infinity"``, ``"-Infinity"`` or ``"NaN"`` (:func:`encode_real`, the only
float serialiser of the certificate). ``null`` means *not computed / not applicable*, never
infinity. Reading accepts the same strings (and ``"inf"``, as schema 2 wrote it).

**Measurements.** Wall times are fields with ``exclude=True``: they exist on the object for
``--timings`` and benchmarks, and never reach the JSON, so that the same spec and seed give
the same file apart from ``provenance.timestamp``.
"""

from __future__ import annotations

import copy
import math
import re
from typing import Annotated, Any, Final, Literal

import numpy as np
from pydantic import (
    AliasChoices,
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    PlainSerializer,
    WithJsonSchema,
    field_validator,
    model_validator,
)

SCHEMA: Final = "fjm-verify/certificate/3"
"""The schema this version writes."""

PREVIOUS_SCHEMA = "fjm-verify/certificate/2"
"""The schema the gate still reads (:func:`upgrade`); older ones are refused."""

Evidence = Literal["proven", "probabilistic", "estimate"]
"""A verdict's evidence level, strongest first (docs/proof.md)."""

CheckEvidence = Literal["proven", "probabilistic", "estimate", "simulated", "not-run"]
"""A check's evidence: the verdict levels, plus 'simulated' (trajectories: can refute, never
raise the verdict's level) and 'not-run'."""

EVIDENCE_LEVELS: tuple[str, ...] = ("proven", "probabilistic", "estimate")
CHECK_EVIDENCE: tuple[str, ...] = (*EVIDENCE_LEVELS, "simulated", "not-run")


# ---- numbers ----------------------------------------------------------------------------------

def encode_real(x: float) -> float | str:
    """The JSON form of a float: itself when finite, else 'Infinity', '-Infinity' or 'NaN'."""
    if math.isfinite(x):
        return x
    if math.isnan(x):
        return "NaN"
    return "Infinity" if x > 0 else "-Infinity"


def _plain(value: Any) -> Any:
    """numpy scalars and arrays as Python numbers and lists (before validation)."""
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.bool_):
        return bool(value)
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.floating):
        return float(value)
    if isinstance(value, tuple):
        return list(value)
    return value


#: The strings that stand for non-finite floats: the three this version writes, and the
#: spellings schema 2 wrote.
NON_FINITE: dict[str, float] = {"Infinity": math.inf, "-Infinity": -math.inf, "NaN": math.nan,
                                "inf": math.inf, "-inf": -math.inf, "nan": math.nan}


def _real(value: Any) -> Any:
    value = _plain(value)
    if isinstance(value, bool):
        raise ValueError("expected a number")
    if isinstance(value, str) and value in NON_FINITE:
        # as float, so that strict validation (the gate's) accepts them too; lax validation
        # parsed these strings to the same floats already
        return NON_FINITE[value]
    return value


_REAL_SCHEMA = {"anyOf": [{"type": "number"},
                          {"enum": ["Infinity", "-Infinity", "NaN"]}]}

Real = Annotated[float, BeforeValidator(_real),
                 PlainSerializer(encode_real, return_type=Any, when_used="json"),
                 WithJsonSchema(_REAL_SCHEMA)]
"""A float; non-finite values as 'Infinity', '-Infinity', 'NaN' in JSON."""

Count = Annotated[int, BeforeValidator(_plain), Field(ge=0)]
"""A non-negative integer count (numpy integers accepted)."""

Vector = Annotated[list[Real], BeforeValidator(_plain)]
"""A list of floats (numpy arrays accepted)."""

Matrix = Annotated[list[Vector], BeforeValidator(_plain)]
"""A list of rows (numpy arrays accepted)."""

Series = Annotated[list[Real | None], BeforeValidator(_plain)]
"""A list of floats in which null marks a sample that does not exist (a scenario that ended
early)."""

def _nan_none(value: Any) -> Any:
    value = _real(value)
    return None if isinstance(value, float) and math.isnan(value) else value


Measure = Annotated[Real | None, BeforeValidator(_nan_none)]
"""A measure of the simulation: a float, or null where it does not apply; the simulation
marks "not applicable" (a ratio to an infinite d_z, an entry time never defined) with NaN,
and this type turns it into null (the one place of that rule)."""

Values = dict[str, Real]
"""Parameter name -> value (the names of docs/spec-format.md, e.g. 'links[0].mass')."""


class Model(BaseModel):
    """Base of every certificate part: frozen, no unknown keys, docstrings as descriptions."""

    model_config = ConfigDict(extra="forbid", frozen=True, use_attribute_docstrings=True,
                              validate_default=False, arbitrary_types_allowed=False)


def _absent(value: Any) -> bool:
    return value is None


# The optional fields of a part whose keys say which of several alternatives it is (a
# witness, a signal, a scenario method, lambda_min(D)) are left out of the JSON when absent,
# rather than written as null: Field(default=None, exclude_if=_absent).


# ---- the spec, the region, provenance --------------------------------------------------------

class SpecRef(Model):
    """The spec the certificate is of."""

    path: str
    """The spec file as given on the command line."""
    name: str
    """The spec's name (its file name without suffix unless it names itself)."""
    sha256: str
    """SHA-256 of the spec file's bytes."""

    @field_validator("sha256")
    @classmethod
    def _hex(cls, v: str) -> str:
        if not re.fullmatch(r"[0-9a-f]{64}", v):
            raise ValueError("expected 64 hexadecimal digits")
        return v


class ParameterRange(Model):
    """One uncertain parameter's box (and variation)."""

    nominal: Real
    """The controller's nominal value."""
    min: Real
    """Lower end of the true value's range."""
    max: Real
    """Upper end."""
    time_varying: bool
    """Whether the true value varies in time."""
    rate: Real | None
    """The declared bound on |d sigma/dt| (time-varying parameters), proven against the
    variation when one is given."""
    variation: str | None
    """The spec's variation expression sigma(t), if any."""


class InitialSet(Model):
    """Half-widths of the initial box around the set point (None: zero)."""

    q_error: Vector | None = None
    """Link position error half-widths."""
    dq: Vector | None = None
    """Link velocity half-widths."""
    deflection: Vector | None = None
    """Spring deflection half-widths (theta - q)."""
    dtheta: Vector | None = None
    """Rotor velocity half-widths."""


class OperatingSet(Model):
    """The ball in z on which rho1 and rho2 are verified."""

    z_radius: Real
    """Radius of the operating ball ||z|| <= z_radius."""


class ScenarioSample(Model):
    """A clean sample and its scenario bound (shared/PROOF.md)."""

    samples: Count
    """Number of independent samples."""
    eps: Real | None
    """eps = ln(1/beta)/N, the probability bound of the violating set; None without samples."""
    distribution: str
    """The sampling distribution the bound is about."""


class ScenarioBound(Model):
    """What a clean sample shows, per sampled stage."""

    beta: Real
    """Confidence parameter: each bound holds with confidence 1 - beta."""
    constants: ScenarioSample
    """The sample of the assumption constants."""
    bounding: ScenarioSample | None = None
    """The fresh sample verifying rho1, rho2 (absent when that stage did not run)."""


class Coverage(Model):
    """The region the certificate covers, and what of it is sampled rather than proven."""

    configuration: list[str]
    """The configuration set, one line per joint group."""
    prismatic_note: str | None
    """Set when a prismatic joint's range bounds D (the constants hold there only)."""
    parameters: dict[str, ParameterRange]
    """The uncertain parameters' boxes, by name."""
    initial_set: InitialSet
    """The initial box."""
    operating_set: OperatingSet
    """The operating ball."""
    sampled_not_proven: list[str]
    """What rests on samples only."""
    scenario_bound: ScenarioBound
    """The scenario bounds of the samples."""


#: Packages whose versions go into the provenance.
PROVENANCE_PACKAGES = ("numpy", "scipy", "cvxpy", "clarabel", "pydantic", "pyyaml", "click",
                       "jinja2")


class Provenance(Model):
    """Who wrote the certificate, with what, when."""

    version: str
    """fjm-verify's version."""
    seed: Count
    """The seed of every random draw."""
    command: str
    """The command line."""
    python: str
    """Python version."""
    platform: str
    """Operating system and machine."""
    packages: dict[str, str | None]
    """Versions of the numerical and reporting dependencies (None: not installed)."""
    timestamp: str
    """When (UTC, ISO 8601) -- the only field that differs between two identical runs."""

    @classmethod
    def collect(cls, *, version: str, seed: int, command: str) -> Provenance:
        """This run's: the tool, interpreter and dependency versions, the command, the time.

        Parameters
        ----------
        version
            The tool's version.
        seed
            Seed of every random draw.
        command
            The command line, as the certificate states it.

        Returns
        -------
        Provenance
            The provenance, timestamped now (UTC, to the second).
        """
        import platform
        import sys
        from datetime import UTC, datetime
        from importlib import metadata

        packages: dict[str, str | None] = {}
        for name in PROVENANCE_PACKAGES:
            try:
                packages[name] = metadata.version(name)
            except metadata.PackageNotFoundError:
                packages[name] = None
        return cls(version=version, seed=seed, command=command,
                   python=sys.version.split()[0], platform=platform.platform(terse=True),
                   packages=packages,
                   timestamp=datetime.now(UTC).replace(microsecond=0).isoformat())


# ---- the assumption constants ----------------------------------------------------------------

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


# ---- checks -----------------------------------------------------------------------------------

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


# ---- bounding functions rho1, rho2 ------------------------------------------------------------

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


# ---- Lyapunov analysis and synthesis ----------------------------------------------------------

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


# ---- simulation -------------------------------------------------------------------------------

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
    wall_s: Real | None = Field(default=None, exclude=True)
    """Wall time of the search [s] (a measurement: not in the JSON)."""


# ---- figure data ------------------------------------------------------------------------------

class LambdaMinD(Model):
    """lambda_min(D): a band over the last joint (n <= 2) or a sample of values (n > 2)."""

    axis: str | None = Field(default=None, exclude_if=_absent)
    unit: str | None = Field(default=None, exclude_if=_absent)
    q: Vector | None = Field(default=None, exclude_if=_absent)
    min: Vector | None = Field(default=None, exclude_if=_absent)
    max: Vector | None = Field(default=None, exclude_if=_absent)
    samples: Vector | None = Field(default=None, exclude_if=_absent)
    alpha: Real


class ZCase(Model):
    label: str
    z_norm: Series


class WorstZ(Model):
    t: Vector
    cases: list[ZCase]
    d_z: Real | None
    R_z: Real | None
    T_z: Real | None


class VCase(Model):
    label: str
    V: Series


class VFigure(Model):
    t: Vector
    cases: list[VCase]
    V_inf: Real | None


class ViolationFigure(Model):
    values: Series
    methods: list[str]
    limit: Real | None
    label: str


class Trace(Model):
    """One controller's trajectories (rows: time; columns: joints)."""

    label: str
    q_err: Matrix
    dq: Matrix
    theta_err: Matrix
    dtheta: Matrix
    u: Matrix


class ComparisonFigure(Model):
    t: Vector
    scenario: str
    units: dict[str, str]
    robust: Trace
    baseline: Trace


class Figures(Model):
    """The data of every figure (docs/certificate.md)."""

    lambda_min_D: LambdaMinD
    worst_z: WorstZ | None = None
    V: VFigure | None = None
    violation: ViolationFigure | None = None
    comparison: ComparisonFigure | None = None


# ---- the certificate --------------------------------------------------------------------------

class Certificate(Model):
    """Everything a certificate says, before it is rendered."""

    schema_: Literal["fjm-verify/certificate/3"] = Field(alias="schema")
    """The schema version of this document."""
    verdict: Literal["certified", "not-certified"]
    """The verdict."""
    reason: str
    """One line explaining the verdict (without the quick/simulation modifiers: those are
    the fields ``quick`` and ``simulation_skipped``)."""
    evidence: Evidence | None
    """The weakest evidence among the checks that hold (the simulation excluded); None when no
    check holds."""
    evidence_detail: str
    """The evidence in words, as the verdict line shows it."""
    required: Evidence
    """The evidence the run required (--require)."""
    quick: bool
    """True when run with reduced sample counts (--quick)."""
    simulation_skipped: bool
    """True when the simulation stage was turned off (--no-simulate): the guarantee was not
    tested against trajectories."""
    spec: SpecRef
    coverage: Coverage
    constants: Constants
    checks: list[Check]
    repair_nominal: RepairNominal | None
    """A nominal model repairing Assumption 2 (only when it fails)."""
    bounding: Bounding | None
    lyapunov: SpecifiedDesign | None
    synthesis: SynthesisedDesign | NotRun | None
    gain_search: GainSearch | NotRun | None
    figures: Figures | None
    simulation: Simulation | None
    repairs: list[str]
    """What would repair each failing check."""
    provenance: Provenance

    model_config = ConfigDict(populate_by_name=True)

    @model_validator(mode="after")
    def _consistent(self) -> Certificate:
        ids = [c.id for c in self.checks]
        twice = sorted({i for i in ids if ids.count(i) > 1})
        if twice:
            raise ValueError(f"check id(s) {', '.join(twice)} appear twice")
        failing = [c.id for c in self.checks if not c.holds]
        if self.verdict == "certified" and failing:
            raise ValueError(f"verdict 'certified' while check(s) {', '.join(failing)} fail: "
                             "a certificate the tool did not write")
        if self.verdict == "certified" and not self.checks:
            raise ValueError("verdict 'certified' without a check: a certificate the tool did "
                             "not write")
        if self.verdict == "certified" and self.evidence is not None and \
                EVIDENCE_LEVELS.index(self.evidence) > EVIDENCE_LEVELS.index(self.required):
            raise ValueError(f"verdict 'certified' on evidence '{self.evidence}', weaker than the "
                             f"required '{self.required}': a certificate the tool did not write")
        weakest = weakest_evidence(self.checks)
        if self.evidence != weakest:
            raise ValueError(f"evidence {self.evidence!r} is not the weakest evidence of the "
                             f"checks that hold ({weakest!r}): a certificate the tool did not "
                             "write")
        if failing and not self.reason.startswith("fails: " + ", ".join(failing)):
            raise ValueError(f"the reason does not name the failing checks "
                             f"({', '.join(failing)}): a certificate the tool did not write")
        return self

    # ---- reading ------------------------------------------------------------------------------

    def find(self, check_id: str) -> Check | None:
        """The check of that id, if any."""
        return next((c for c in self.checks if c.id == check_id), None)

    @property
    def certified(self) -> bool:
        return self.verdict == "certified"

    @property
    def failing(self) -> list[Check]:
        """The checks that fail, in order."""
        return [c for c in self.checks if not c.holds]

    @property
    def modifiers(self) -> list[str]:
        """The verdict's qualifiers in words: quick run, simulation not run."""
        out = []
        if self.quick:
            out.append("quick run: reduced samples")
        if self.simulation_skipped:
            out.append("simulation not run (--no-simulate): the guarantee was not tested")
        return out

    def reason_line(self) -> str:
        """The reason with its modifiers, as the terminal and the summaries print it."""
        text = self.reason
        if self.simulation_skipped:
            text += " [simulation not run (--no-simulate): the guarantee was not tested]"
        if self.quick:
            text = "[quick run: reduced samples] " + text
        return text

    def to_json(self) -> str:
        """The certificate as JSON text (deterministic; see the module docstring)."""
        import json

        return json.dumps(self.model_dump(mode="json", by_alias=True), indent=2,
                          allow_nan=False) + "\n"


def weakest_evidence(checks: list[Check]) -> str | None:
    """The weakest evidence among the checks that hold, the simulation and checks not run
    excluded (they can refute, never raise the level); None when no such check holds."""
    ranks = [EVIDENCE_LEVELS.index(c.evidence) for c in checks
             if c.holds and c.evidence in EVIDENCE_LEVELS]
    return EVIDENCE_LEVELS[max(ranks)] if ranks else None


#: The parts of the certificate that every document carries (null when not computed).
PARTS = ("repair_nominal", "bounding", "lyapunov", "synthesis", "gain_search", "figures",
         "simulation")


def upgrade(data: Any) -> Any:
    """A schema-2 document in the form of schema 3 (the gate reads both).

    Schema 2 carried the modifiers inside ``reason``, left out the parts it did not compute,
    and wrote every non-finite number as null (some as "inf"): the bounds of a design that null
    stood for are infinite, and become so; the rest is the same.
    """
    if not isinstance(data, dict) or data.get("schema") != PREVIOUS_SCHEMA:
        return data
    out = {**dict.fromkeys(PARTS), **copy.deepcopy(data)}
    designs = [out.get("lyapunov"), out.get("synthesis")]
    if isinstance(out.get("gain_search"), dict):
        designs.append(out["gain_search"].get("design"))
    for d in designs:
        if isinstance(d, dict) and "condition_54" in d:
            for key in ("R_z", "d_z", "T_z", "T_z_comparison", "d_uniform"):
                if key in d and d[key] is None:
                    d[key] = math.inf
            joint = d.get("joint")
            if isinstance(joint, dict):
                for key in ("d_z", "T_z", "d_uniform"):
                    if key in joint and joint[key] is None:
                        joint[key] = math.inf
    reason = str(out.get("reason", ""))
    skipped = "[simulation not run" in reason
    reason = reason.replace("[quick run: reduced samples] ", "", 1)
    reason = reason.replace(" [simulation not run (--no-simulate): the guarantee was not "
                            "tested]", "")
    out.update(schema=SCHEMA, reason=reason, simulation_skipped=skipped)
    return out


def certificate_schema() -> dict[str, Any]:
    """The JSON Schema of certificate.json (``fjm-verify schema --certificate``)."""
    schema = Certificate.model_json_schema(by_alias=True, mode="serialization")
    schema["$schema"] = "https://json-schema.org/draft/2020-12/schema"
    schema["$id"] = SCHEMA
    schema["title"] = "fjm-verify certificate"
    return schema
