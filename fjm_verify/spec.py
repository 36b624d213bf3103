"""Spec stage: YAML file -> validated, typed :class:`RobotSpec`.

The YAML is read with PyYAML's safe composer (no tags, no object construction), turned into
plain data while every node's line is remembered, validated by the pydantic models below
(unknown keys are errors, numbers must be finite, strings are never coerced to numbers) and
then checked for physical sense. Every problem found is collected and raised together as one
:class:`~fjm_verify.errors.SpecError` whose lines name the file, the line and the field path.

Units are SI throughout: m, kg, kg m^2, N m/rad (or N/m for a prismatic joint), rad, s.
"""

from __future__ import annotations

import difflib
import hashlib
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
import yaml
from pydantic import (
    AfterValidator,
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    ValidationError,
    ValidationInfo,
    field_validator,
    model_validator,
)

from . import expr
from .errors import ExpressionError, SpecError

FORMAT = "fjm-verify/spec/1"

#: Instants at which a time variation is checked against its range and rate bound.
_T_CHECK_POINTS = 4001


class _Model(BaseModel):
    model_config = ConfigDict(
        extra="forbid",
        strict=True,
        allow_inf_nan=False,
        frozen=True,
        validate_default=True,
    )


# --------------------------------------------------------------------------------------------
# Parameters: a number, or uncertain {nominal, min, max[, variation, rate]}
# --------------------------------------------------------------------------------------------


class Param(_Model):
    """A physical parameter. A plain number in the YAML means nominal = min = max."""

    nominal: float = Field(description="Value the controller's nominal model uses (the overbar).")
    min: float = Field(description="Smallest value the true parameter may take.")
    max: float = Field(description="Largest value the true parameter may take.")
    variation: str | None = Field(
        default=None,
        description="Time variation of the true value used in simulation, an expression in t "
        "(e.g. '1 + 0.2*sin(t)'); must stay within [min, max].",
    )
    rate: float | None = Field(
        default=None,
        ge=0.0,
        description="Bound on |d(parameter)/dt|; required when the parameter is time-varying.",
    )
    time_varying: bool | None = Field(
        default=None,
        description="Whether the true value may vary in time within [min, max] at a rate of at "
        "most `rate`. Defaults to true when `variation` or `rate` is given.",
    )
    biased: bool = Field(
        default=False,
        description="Allow the nominal value to lie outside [min, max] (a controller model that "
        "is known to be off, as in the seed paper's example).",
    )

    @model_validator(mode="after")
    def _consistent(self, info: ValidationInfo) -> Param:
        problems = []
        if self.min > self.max:
            problems.append(f"min ({self.min:g}) must be <= max ({self.max:g})")
        elif not self.biased and not (self.min <= self.nominal <= self.max):
            problems.append(
                f"nominal ({self.nominal:g}) lies outside [min, max] = [{self.min:g}, "
                f"{self.max:g}]; set 'biased: true' if the nominal model is meant to be off"
            )
        if self.is_time_varying and self.rate is None:
            problems.append(
                "time-varying parameter needs 'rate', a bound on |d/dt| (the bounding "
                "function rho2 depends on it)"
            )
        if self.variation is not None:
            problems.extend(_check_variation(self, info))
        if problems:
            raise ValueError("; ".join(problems))
        return self

    @property
    def is_time_varying(self) -> bool:
        """Whether the true value may change in time."""
        if self.time_varying is not None:
            return self.time_varying
        return self.variation is not None or self.rate is not None

    @property
    def is_uncertain(self) -> bool:
        """Whether the true value can differ from the nominal one."""
        return not (self.min == self.max == self.nominal) or self.is_time_varying

    @property
    def midpoint(self) -> float:
        return 0.5 * (self.min + self.max)


def _check_variation(p: Param, info: ValidationInfo) -> list[str]:
    ctx = info.context or {}
    consts: Mapping[str, float] = ctx.get("constants", {})
    horizon = float(ctx.get("horizon", 20.0))
    try:
        e = expr.parse(p.variation or "", allowed_names=set(consts) | {"t"})
    except ExpressionError as exc:
        return [f"variation: {exc}"]
    t = np.linspace(0.0, max(horizon, 1e-9), _T_CHECK_POINTS)
    values = np.broadcast_to(np.asarray(e({"t": t, **consts}), dtype=float), t.shape)
    if not np.all(np.isfinite(values)):
        return [f"variation {p.variation!r} is not finite on [0, {horizon:g}] s"]
    out = []
    tol = 1e-9 * max(1.0, abs(p.max), abs(p.min))
    if values.min() < p.min - tol or values.max() > p.max + tol:
        out.append(
            f"variation {p.variation!r} takes values in [{values.min():.6g}, {values.max():.6g}]"
            f" on [0, {horizon:g}] s, outside [min, max] = [{p.min:g}, {p.max:g}]"
        )
    if p.rate is not None:
        slope = np.abs(np.gradient(values, t)).max()
        if slope > p.rate * (1 + 1e-3) + tol:
            out.append(
                f"variation {p.variation!r} changes at up to {slope:.6g}/s, above rate {p.rate:g}"
            )
    return out


def _coerce_param(value: Any) -> Any:
    if isinstance(value, bool):
        raise ValueError("expected a number or {nominal, min, max}, got a boolean")
    if isinstance(value, (int, float)):
        if not math.isfinite(value):
            raise ValueError(f"expected a finite number, got {value!r}")
        return {"nominal": value, "min": value, "max": value}
    if isinstance(value, Mapping) and "nominal" in value:
        return value
    if isinstance(value, Mapping):
        return value  # pydantic reports the missing fields
    raise ValueError(f"expected a number or {{nominal, min, max}}, got {value!r}")


def _positive(p: Param) -> Param:
    if p.min <= 0 or p.nominal <= 0:
        raise ValueError(
            f"must be > 0 (physical), got min = {p.min:g}, nominal = {p.nominal:g}"
        )
    return p


def _nonnegative(p: Param) -> Param:
    if p.min < 0 or p.nominal < 0:
        raise ValueError(f"must be >= 0, got min = {p.min:g}, nominal = {p.nominal:g}")
    return p


AnyParam = Annotated[Param, BeforeValidator(_coerce_param)]
PositiveParam = Annotated[Param, BeforeValidator(_coerce_param), AfterValidator(_positive)]
NonNegParam = Annotated[Param, BeforeValidator(_coerce_param), AfterValidator(_nonnegative)]
Vec3 = Annotated[list[AnyParam], Field(min_length=3, max_length=3)]


# --------------------------------------------------------------------------------------------
# Robot
# --------------------------------------------------------------------------------------------


class DH(_Model):
    """Standard Denavit-Hartenberg parameters of joint i (Spong/Craig 'standard' form).

    Frame i is obtained from frame i-1 by Rz(theta) Tz(d) Tx(a) Rx(alpha); joint i moves
    about (revolute, theta = q + offset) or along (prismatic, d = q + offset) z_{i-1}.
    """

    a: AnyParam = Field(default=0.0, description="Link length a_i [m].")
    alpha: float = Field(default=0.0, description="Link twist alpha_i [rad].")
    d: AnyParam = Field(default=0.0, description="Link offset d_i [m] (revolute joints).")
    theta: float = Field(default=0.0, description="Joint angle theta_i [rad] (prismatic joints).")
    offset: float = Field(default=0.0, description="Offset added to the joint variable q_i.")


class Origin(_Model):
    """Pose of a joint frame in the frame of the previous link (URDF-like origin/axis form)."""

    xyz: Vec3 = Field(default=[0.0, 0.0, 0.0], description="Translation [m].")
    rpy: Annotated[list[float], Field(min_length=3, max_length=3)] = Field(
        default=[0.0, 0.0, 0.0], description="Roll, pitch, yaw [rad], applied as Rz(y) Ry(p) Rx(r)."
    )


class Joint(_Model):
    """Joint i: its kinematics, its spring and the rotor that drives it."""

    type: Literal["revolute", "prismatic"] = Field(description="Joint type.")
    dh: DH | None = Field(default=None, description="Standard DH parameters (convention dh).")
    origin: Origin | None = Field(
        default=None, description="Joint frame in the parent link frame (convention origin-axis)."
    )
    axis: Annotated[list[float], Field(min_length=3, max_length=3)] | None = Field(
        default=None, description="Joint axis in the joint frame (convention origin-axis)."
    )
    stiffness: PositiveParam = Field(description="Spring stiffness K_i [N m/rad or N/m].")
    rotor_inertia: PositiveParam = Field(
        description="Rotor inertia J_i about its own axis, reflected to the link side "
        "[kg m^2 or kg]."
    )
    range: Annotated[list[float], Field(min_length=2, max_length=2)] | None = Field(
        default=None,
        description="Joint range [min, max] of q_i [rad or m]; required for prismatic joints.",
    )

    @model_validator(mode="after")
    def _check(self) -> Joint:
        problems = []
        if self.type == "prismatic" and self.range is None:
            problems.append(
                "a prismatic joint needs 'range' [min, max]: its inertia matrix is bounded only "
                "over a bounded stroke"
            )
        if self.range is not None and not self.range[0] < self.range[1]:
            problems.append(f"range must satisfy min < max, got {self.range}")
        if self.axis is not None and math.hypot(*self.axis) < 1e-12:
            problems.append("axis must be a non-zero vector")
        if problems:
            raise ValueError("; ".join(problems))
        return self


class Inertia(_Model):
    """Link inertia tensor about the centre of mass, in the link frame [kg m^2]."""

    xx: NonNegParam
    yy: NonNegParam
    zz: NonNegParam
    xy: AnyParam = 0.0
    xz: AnyParam = 0.0
    yz: AnyParam = 0.0

    @model_validator(mode="after")
    def _physical(self) -> Inertia:
        # PSD and the triangle inequality are both linear-matrix-inequality conditions on the
        # six entries (I >= 0 and tr(I)/2 * 1 - I >= 0, the second moment), so they hold on
        # the whole box once they hold at its corners and at the nominal point.
        problems = []
        for label, tensor in _inertia_corners(self):
            lam = np.linalg.eigvalsh(tensor)
            second = np.trace(tensor) / 2 * np.eye(3) - tensor
            mu = np.linalg.eigvalsh(second)
            tol = 1e-12 * max(1.0, float(np.abs(tensor).max()))
            if lam.min() < -tol:
                problems.append(f"inertia tensor at {label} is not positive semidefinite "
                                f"(eigenvalues {np.round(lam, 9).tolist()})")
                break
            if mu.min() < -tol:
                problems.append(
                    f"inertia tensor at {label} breaks the triangle inequality "
                    f"(principal moments {np.round(lam, 9).tolist()}: each must be <= the sum "
                    "of the other two)"
                )
                break
        if problems:
            raise ValueError("; ".join(problems))
        return self

    def matrix(self, values: Mapping[str, float]) -> np.ndarray:
        v = values
        return np.array(
            [[v["xx"], v["xy"], v["xz"]], [v["xy"], v["yy"], v["yz"]], [v["xz"], v["yz"], v["zz"]]]
        )


def _inertia_corners(inertia: Inertia) -> list[tuple[str, np.ndarray]]:
    keys = ["xx", "yy", "zz", "xy", "xz", "yz"]
    params = {k: getattr(inertia, k) for k in keys}
    out = [("nominal", inertia.matrix({k: p.nominal for k, p in params.items()}))]
    varying = [k for k in keys if params[k].min != params[k].max]
    for mask in range(2 ** len(varying)):
        vals = {k: p.nominal if p.biased else p.min for k, p in params.items()}
        vals.update({k: params[k].min for k in keys if params[k].min == params[k].max})
        for bit, k in enumerate(varying):
            vals[k] = params[k].max if mask >> bit & 1 else params[k].min
        out.append((f"corner {vals}", inertia.matrix(vals)))
    return out


class Link(_Model):
    """Link i with the joint i that moves it."""

    name: str | None = Field(default=None, description="Label used in reports.")
    joint: Joint
    mass: PositiveParam = Field(description="Link mass [kg].")
    com: Vec3 = Field(description="Centre of mass in the link frame [m].")
    inertia: Inertia = Field(description="Inertia tensor about the centre of mass [kg m^2].")


class Robot(_Model):
    """An n-link serial manipulator with elastic joints (Spong's model)."""

    name: str = Field(description="Robot name, for reports.")
    convention: Literal["dh", "origin-axis"] = Field(
        description="Geometry convention: standard Denavit-Hartenberg, or origin/axis per joint."
    )
    gravity: Vec3 = Field(description="Gravity acceleration vector in the base frame [m/s^2].")
    links: Annotated[list[Link], Field(min_length=1)]

    @model_validator(mode="after")
    def _geometry(self) -> Robot:
        problems = []
        for i, link in enumerate(self.links):
            j = link.joint
            if self.convention == "dh":
                if j.dh is None:
                    problems.append(f"links[{i}].joint: convention dh needs 'dh'")
                if j.origin is not None or j.axis is not None:
                    problems.append(f"links[{i}].joint: 'origin'/'axis' belong to convention "
                                    "origin-axis, not dh")
            else:
                if j.axis is None:
                    problems.append(f"links[{i}].joint: convention origin-axis needs 'axis'")
                if j.dh is not None:
                    problems.append(f"links[{i}].joint: 'dh' belongs to convention dh")
        if problems:
            raise ValueError("; ".join(problems))
        return self


# --------------------------------------------------------------------------------------------
# Controller, region, verification
# --------------------------------------------------------------------------------------------

Matrix = Literal["identity"] | list[float] | list[list[float]]


class NormPolynomial(_Model):
    """rho(z) = c0 + c1 ||z|| + c2 ||z||^2 + ...  (z the subsystem's error state)."""

    norm_polynomial: Annotated[list[float], Field(min_length=1)] = Field(
        description="Coefficients c0, c1, ... (all >= 0)."
    )

    @field_validator("norm_polynomial")
    @classmethod
    def _nonneg(cls, v: list[float]) -> list[float]:
        if any(c < 0 for c in v):
            raise ValueError("coefficients must be >= 0")
        return v


class RhoExpression(_Model):
    """rho as an expression in the error state: e1..en, de1..den (link position error and
    velocity), for rho2 also s1..sn, ds1..dsn (Z3, Z4), and z1norm, z2norm, znorm."""

    expression: str = Field(description="Whitelisted expression; constants may be used.")


Rho = Literal["auto"] | NormPolynomial | RhoExpression


class InitialSet(_Model):
    """Box of initial states, as half-widths around the setpoint at rest (SI units)."""

    q_error: list[float] | None = Field(default=None, description="|q_i(0) - q_d,i| <= value.")
    dq: list[float] | None = Field(default=None, description="|dq_i(0)| <= value.")
    deflection: list[float] | None = Field(
        default=None, description="|theta_i(0) - q_i(0)| <= value (spring deflection)."
    )
    dtheta: list[float] | None = Field(default=None, description="|dtheta_i(0)| <= value.")


class OperatingSet(_Model):
    """The region of the error state z over which bounding functions are claimed."""

    z_radius: float = Field(gt=0, description="Ball ||z|| <= z_radius in error coordinates.")


class Region(_Model):
    """The region the certificate covers."""

    initial: InitialSet = Field(default_factory=InitialSet)
    operating: OperatingSet


class Controller(_Model):
    """The robust controller of the seed paper, eqs (23) and (36)."""

    structure: Literal["robust-only", "computed-torque+robust"] = Field(
        default="robust-only",
        description="robust-only: the paper's u1, u as printed; computed-torque+robust: nominal "
        "compensation plus robust terms bounding the residual only.",
    )
    link_acceleration: Literal["measured", "nominal-model"] = Field(
        default="nominal-model",
        description="What the controller uses for the link acceleration in du1/dt: the true "
        "value (measured, as the analysis assumes) or the nominal model's estimate.",
    )
    L11: list[float] = Field(description="Diagonal of L11 (position gain of subsystem 1).")
    L21: list[float] = Field(description="Diagonal of L21 (velocity gain of subsystem 1).")
    L12: list[float] = Field(description="Diagonal of L12 (position gain of subsystem 2).")
    L22: list[float] = Field(description="Diagonal of L22 (velocity gain of subsystem 2).")
    eps1: float = Field(gt=0, description="Boundary-layer width epsilon1 of u1, eq. (23).")
    eps2: float = Field(gt=0, description="Boundary-layer width epsilon2 of u, eq. (36).")
    Q1: Matrix | None = Field(default=None, description="Q1 of (25): identity, diagonal, or full.")
    Q2: Matrix | None = Field(default=None, description="Q2 of (37).")
    P1: Matrix | None = Field(default=None, description="P1 instead of Q1.")
    P2: Matrix | None = Field(default=None, description="P2 instead of Q2.")
    setpoint: list[float | str] = Field(
        description="Desired link position q_d: numbers or constant expressions such as 'pi'."
    )
    rho1: Rho = Field(default="auto", description="Bounding function rho1 of (19).")
    rho2: Rho = Field(default="auto", description="Bounding function rho2 of (34).")
    region: Region

    @field_validator("L11", "L21", "L12", "L22")
    @classmethod
    def _gain(cls, v: list[float], info: ValidationInfo) -> list[float]:
        n = (info.context or {}).get("n")
        if n is not None and len(v) != n:
            raise ValueError(f"expected {n} diagonal entries (one per joint), got {len(v)}")
        if any(g <= 0 for g in v):
            raise ValueError("diagonal gains must be > 0 (A1, A2 Hurwitz needs L > 0)")
        return v

    @field_validator("Q1", "Q2", "P1", "P2")
    @classmethod
    def _matrix(cls, v: Any, info: ValidationInfo) -> Any:
        n = (info.context or {}).get("n")
        if v is None or v == "identity" or n is None:
            return v
        m = 2 * n
        if v and isinstance(v[0], list):
            if len(v) != m or any(len(r) != m for r in v):
                raise ValueError(f"expected a {m}x{m} matrix, got {len(v)} rows")
            a = np.array(v, dtype=float)
            if not np.allclose(a, a.T, rtol=1e-10, atol=1e-12):
                raise ValueError("must be symmetric")
            if np.linalg.eigvalsh(a).min() <= 0:
                raise ValueError("must be positive definite")
        else:
            if len(v) != m:
                raise ValueError(f"expected {m} diagonal entries, got {len(v)}")
            if min(v) <= 0:
                raise ValueError("diagonal entries must be > 0")
        return v

    @field_validator("setpoint")
    @classmethod
    def _setpoint(cls, v: list[float | str], info: ValidationInfo) -> list[float | str]:
        ctx = info.context or {}
        n = ctx.get("n")
        if n is not None and len(v) != n:
            raise ValueError(f"expected {n} entries (one per joint), got {len(v)}")
        for item in v:
            if isinstance(item, str):
                try:
                    expr.parse(item, allowed_names=set(ctx.get("constants", {})))
                except ExpressionError as exc:
                    raise ValueError(str(exc)) from None
        return v

    @model_validator(mode="after")
    def _pairs(self) -> Controller:
        problems = []
        for q, p in (("Q1", "P1"), ("Q2", "P2")):
            if getattr(self, q) is not None and getattr(self, p) is not None:
                problems.append(f"give {q} or {p}, not both")
        if problems:
            raise ValueError("; ".join(problems))
        return self


class Samples(_Model):
    """Sample counts of the sampled estimates."""

    constants: int = Field(default=20000, ge=10, description="Samples of (q, sigma) per constant.")
    optimizer_starts: int = Field(
        default=8, ge=0, description="Local optimisations started from the worst samples."
    )
    bounding: int = Field(default=20000, ge=10, description="Samples for rho1, rho2 checks.")
    scenarios: int = Field(default=256, ge=1, description="Simulated worst-case scenarios.")


class Verification(_Model):
    """How hard the tool looks."""

    seed: int = Field(default=0, ge=0, description="Seed of every random draw.")
    samples: Samples = Field(default_factory=Samples)
    horizon: float = Field(default=20.0, gt=0, description="Simulated time [s].")


class SpecDocument(_Model):
    """A fjm-verify spec (the YAML file)."""

    format: Literal["fjm-verify/spec/1"] = Field(description="Spec format version.")
    name: str = Field(description="Spec name; the default report folder is reports/<name>/.")
    description: str | None = None
    constants: dict[str, float | str] = Field(
        default_factory=dict,
        description="Named numbers usable in expressions; a value may be an expression of "
        "constants defined above it.",
    )
    robot: Robot
    controller: Controller
    verification: Verification = Field(default_factory=Verification)


# --------------------------------------------------------------------------------------------
# The typed result
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class ParameterInfo:
    """One scalar physical parameter of the robot, addressed by its path in the spec."""

    name: str
    """Path of the field in the spec, e.g. ``links[0].mass``; the key of ``params`` maps."""
    param: Param
    """The validated value: nominal, range, time variation."""


@dataclass(frozen=True)
class RobotSpec:
    """A validated spec, ready for the model and the analysis stages."""

    path: str
    """File the spec was read from."""
    sha256: str
    """SHA-256 of the file's bytes."""
    doc: SpecDocument
    """The validated document."""
    constants: Mapping[str, float]
    """Evaluated named constants."""
    parameters: tuple[ParameterInfo, ...]
    """Every scalar physical parameter, in spec order."""
    setpoint: np.ndarray = field(repr=False)
    """q_d, evaluated."""

    @property
    def name(self) -> str:
        return self.doc.name

    @property
    def n(self) -> int:
        """Number of links (joints)."""
        return len(self.doc.robot.links)

    @property
    def uncertain(self) -> tuple[ParameterInfo, ...]:
        """The parameters whose true value may differ from the nominal one (sigma)."""
        return tuple(p for p in self.parameters if p.param.is_uncertain)

    def parameter(self, name: str) -> Param:
        for p in self.parameters:
            if p.name == name:
                return p.param
        raise KeyError(name)

    def nominal_params(self) -> dict[str, float]:
        return {p.name: p.param.nominal for p in self.parameters}


def iter_parameters(robot: Robot) -> list[ParameterInfo]:
    """Every scalar :class:`Param` of ``robot`` with its spec path, in a fixed order."""
    out: list[ParameterInfo] = []
    for k, g in enumerate(robot.gravity):
        out.append(ParameterInfo(f"gravity[{k}]", g))
    for i, link in enumerate(robot.links):
        base = f"links[{i}]"
        out.append(ParameterInfo(f"{base}.mass", link.mass))
        for k, c in enumerate(link.com):
            out.append(ParameterInfo(f"{base}.com[{k}]", c))
        for key in ("xx", "yy", "zz", "xy", "xz", "yz"):
            out.append(ParameterInfo(f"{base}.inertia.{key}", getattr(link.inertia, key)))
        j = link.joint
        if j.dh is not None:
            out.append(ParameterInfo(f"{base}.joint.dh.a", j.dh.a))
            out.append(ParameterInfo(f"{base}.joint.dh.d", j.dh.d))
        if j.origin is not None:
            for k, c in enumerate(j.origin.xyz):
                out.append(ParameterInfo(f"{base}.joint.origin.xyz[{k}]", c))
        out.append(ParameterInfo(f"{base}.joint.stiffness", j.stiffness))
        out.append(ParameterInfo(f"{base}.joint.rotor_inertia", j.rotor_inertia))
    return out


# --------------------------------------------------------------------------------------------
# Loading
# --------------------------------------------------------------------------------------------

LineMap = dict[tuple[Any, ...], int]


def _compose(text: str, path: str) -> tuple[Any, LineMap]:
    try:
        node = yaml.compose(text, Loader=yaml.SafeLoader)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None) or getattr(exc, "context_mark", None)
        where = f"{path}:{mark.line + 1}:{mark.column + 1}" if mark else path
        problem = getattr(exc, "problem", None) or str(exc)
        raise SpecError(path, [f"{where}: YAML syntax error: {problem}"]) from None
    if node is None:
        raise SpecError(path, [f"{path}: the file is empty"])
    lines: LineMap = {}
    problems: list[str] = []
    data = _to_data(node, (), lines, problems, path)
    if problems:
        raise SpecError(path, problems)
    return data, lines


def _to_data(
    node: yaml.Node, loc: tuple[Any, ...], lines: LineMap, problems: list[str], path: str
) -> Any:
    lines[loc] = node.start_mark.line + 1
    if isinstance(node, yaml.MappingNode):
        out: dict[Any, Any] = {}
        for key_node, value_node in node.value:
            key = _scalar(key_node)
            if not isinstance(key, str):
                problems.append(f"{path}:{key_node.start_mark.line + 1}: {_fmt_loc(loc)}: keys "
                                f"must be strings, got {key!r}")
                continue
            if key in out:
                problems.append(f"{path}:{key_node.start_mark.line + 1}: "
                                f"{_fmt_loc(loc + (key,))}: duplicate key")
                continue
            out[key] = _to_data(value_node, loc + (key,), lines, problems, path)
        return out
    if isinstance(node, yaml.SequenceNode):
        return [_to_data(v, loc + (i,), lines, problems, path) for i, v in enumerate(node.value)]
    return _scalar(node)


def _scalar(node: yaml.Node) -> Any:
    if not isinstance(node, yaml.ScalarNode):
        return None
    # SafeConstructor resolves only the YAML core types (null, bool, int, float, str).
    return yaml.SafeLoader("").construct_object(node, deep=True)


def _fmt_loc(loc: Sequence[Any]) -> str:
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += ("." if out else "") + str(part)
    return out or "(top level)"


def _line_of(loc: tuple[Any, ...], lines: LineMap) -> int | None:
    loc = tuple(loc)
    while loc:
        if loc in lines:
            return lines[loc]
        loc = loc[:-1]
    return lines.get(())


_ALL_FIELDS = sorted(
    {
        name
        for model in (Param, DH, Origin, Joint, Inertia, Link, Robot, NormPolynomial,
                      RhoExpression, InitialSet, OperatingSet, Region, Controller, Samples,
                      Verification, SpecDocument)
        for name in model.model_fields
    }
)

# pydantic inserts the union member's tag into the location; it is noise to a spec author.
_UNION_TAGS = {"float", "str", "int", "list[float]", "list[list[float]]", "literal['identity']",
               "literal['auto']", "NormPolynomial", "RhoExpression", "function-after[_consistent(), Param]"}


def _describe(err: Mapping[str, Any]) -> str:
    kind = err["type"]
    got = err.get("input")
    if kind == "missing":
        return "required field is missing"
    if kind == "extra_forbidden":
        key = err["loc"][-1] if err["loc"] else "?"
        close = difflib.get_close_matches(str(key), _ALL_FIELDS, n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        return f"unknown key {key!r}{hint}"
    if kind in ("float_type", "int_type", "float_parsing"):
        return f"expected a number, got {got!r}"
    if kind == "finite_number":
        return f"expected a finite number, got {got!r}"
    if kind in ("list_type",):
        return f"expected a list, got {got!r}"
    if kind in ("string_type",):
        return f"expected a string, got {got!r}"
    if kind in ("bool_type",):
        return f"expected true or false, got {got!r}"
    if kind in ("model_type", "dict_type", "model_attributes_type"):
        return f"expected a mapping of fields, got {got!r}"
    if kind == "literal_error":
        expected = err.get("ctx", {}).get("expected", "")
        return f"expected {expected}, got {got!r}"
    if kind in ("too_short", "too_long"):
        ctx = err.get("ctx", {})
        return (f"expected {ctx.get('min_length', '?')}..{ctx.get('max_length', '?')} items, "
                f"got {ctx.get('actual_length', '?')}").replace("..?", "").replace("?..", "")
    msg = str(err.get("msg", kind))
    if msg.startswith("Value error, "):
        msg = msg[len("Value error, "):]
    if msg.startswith("Input should be"):
        msg = "expected" + msg[len("Input should be"):] + f", got {got!r}"
    return msg


def _format_errors(exc: ValidationError, prefix: tuple[Any, ...], lines: LineMap,
                   path: str) -> list[str]:
    seen: dict[str, list[str]] = {}
    for err in exc.errors(include_url=False):
        loc = prefix + tuple(p for p in err["loc"] if p not in _UNION_TAGS
                             and not str(p).startswith("function-"))
        line = _line_of(loc, lines)
        where = f"{path}:{line}" if line else path
        key = f"{where}: {_fmt_loc(loc)}"
        seen.setdefault(key, [])
        text = _describe(err)
        if text not in seen[key]:
            seen[key].append(text)
    out = []
    for key, texts in seen.items():
        if len(texts) > 1:
            # a union (number or mapping, matrix forms, rho forms) failed in every branch
            out.append(f"{key}: " + " | ".join(texts))
        else:
            out.append(f"{key}: {texts[0]}")
    return out


def _eval_constants(raw: Any, lines: LineMap, path: str,
                    problems: list[str]) -> dict[str, float]:
    consts: dict[str, float] = {}
    if not isinstance(raw, Mapping):
        return consts
    for name, value in raw.items():
        loc = ("constants", name)
        where = f"{path}:{_line_of(loc, lines)}: constants.{name}"
        if not name.isidentifier() or name in expr.CONSTANTS or name in expr.FUNCTIONS \
                or name == "t":
            problems.append(f"{where}: {name!r} cannot be used as a constant name")
            continue
        if isinstance(value, bool) or not isinstance(value, (int, float, str)):
            continue  # pydantic reports the type
        if isinstance(value, str):
            try:
                v = float(np.asarray(expr.parse(value, allowed_names=set(consts))(consts)))
            except ExpressionError as exc:
                problems.append(f"{where}: {exc}")
                continue
        else:
            v = float(value)
        if not math.isfinite(v):
            problems.append(f"{where}: expected a finite number, got {v!r}")
            continue
        consts[name] = v
    return consts


def load_spec(path: str | Path) -> RobotSpec:
    """Read, validate and type a spec file.

    Parameters
    ----------
    path
        The YAML file.

    Returns
    -------
    RobotSpec
        The validated spec.

    Raises
    ------
    SpecError
        With every problem found, each naming the file, line and field.
    """
    path = str(path)
    try:
        raw_bytes = Path(path).read_bytes()
    except OSError as exc:
        raise SpecError(path, [f"{path}: cannot read the spec: {exc.strerror}"]) from None
    try:
        text = raw_bytes.decode("utf-8")
    except UnicodeDecodeError:
        raise SpecError(path, [f"{path}: the spec is not UTF-8 text"]) from None
    data, lines = _compose(text, path)
    return _validate(data, lines, path, hashlib.sha256(raw_bytes).hexdigest())


def load_spec_text(text: str, path: str = "<string>") -> RobotSpec:
    """Validate a spec given as YAML text (for tests and tools)."""
    data, lines = _compose(text, path)
    return _validate(data, lines, path, hashlib.sha256(text.encode()).hexdigest())


def _validate(data: Any, lines: LineMap, path: str, sha: str) -> RobotSpec:
    if not isinstance(data, Mapping):
        raise SpecError(path, [f"{path}:1: the spec must be a mapping of fields, got "
                               f"{type(data).__name__}"])
    problems: list[str] = []
    consts = _eval_constants(data.get("constants"), lines, path, problems)
    links = data.get("robot", {}).get("links") if isinstance(data.get("robot"), Mapping) else None
    n = len(links) if isinstance(links, list) and links else None
    horizon = 20.0
    ver = data.get("verification")
    if isinstance(ver, Mapping) and isinstance(ver.get("horizon"), (int, float)):
        horizon = float(ver["horizon"])
    context = {"n": n, "constants": consts, "horizon": horizon}
    doc: SpecDocument | None = None
    try:
        doc = SpecDocument.model_validate(data, context=context)
    except ValidationError as exc:
        problems.extend(_format_errors(exc, (), lines, path))
    if problems or doc is None:
        raise SpecError(path, problems)
    setpoint = np.array(
        [float(np.asarray(expr.parse(s, set(consts))(consts))) if isinstance(s, str) else float(s)
         for s in doc.controller.setpoint]
    )
    return RobotSpec(
        path=path,
        sha256=sha,
        doc=doc,
        constants=consts,
        parameters=tuple(iter_parameters(doc.robot)),
        setpoint=setpoint,
    )


def json_schema() -> dict[str, Any]:
    """JSON Schema of the spec format, for editors (``fjm-verify schema``).

    A field typed as a parameter accepts a plain number too; the schema says so.
    """
    schema = SpecDocument.model_json_schema()
    schema["$schema"] = "https://json-schema.org/draft/2020-12/schema"
    schema["title"] = "fjm-verify spec, format " + FORMAT
    defs = schema.get("$defs", {})
    if "Param" in defs:
        param = defs.pop("Param")
        defs["Param"] = {"anyOf": [{"type": "number"}, param],
                         "description": param.get("description", "A physical parameter.")}
    return schema
