"""The spec document: the pydantic models of the YAML file, field by field.

``SpecDocument`` and the models below it (``Robot``, ``Link``, ``Joint``, ``DH``, ``Origin``,
``Inertia``, ``Param``, ``Controller``, ``Region``, ``Verification``, ...) say what each field
may hold: unknown keys are errors, numbers must be finite, strings are never coerced to
numbers. Every check of physical sense is attached to the field it concerns (field validators
and the parameter types ``AnyParam``, ``PositiveParam``, ``NonNegParam``, never an
after-validator of a large model), so one bad field cannot hide the problems of another; a
validator that finds several problems raises them together (``_Issues``). Checks that depend
on the rest of the document (n, the convention, the constants, the horizon) read the
validation context the loader passes. Expressions (constants, time variations, setpoints,
bounding functions) are parsed by the whitelist grammar of :mod:`fjm_verify.expr`.
"""

from __future__ import annotations

import difflib
import math
import re
from collections.abc import Callable, Mapping
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import (
    AfterValidator,
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Discriminator,
    Field,
    Tag,
    ValidationInfo,
    field_validator,
    model_validator,
)

from .. import expr, limits, variation
from ..errors import ExpressionError
from .expressions import _RHO_VARIABLE as _RHO_VARIABLE
from .expressions import _evaluate as _evaluate
from .expressions import _expression as _expression
from .expressions import rho1_kinks
from .expressions import rho_variables as rho_variables
from .messages import Loc, _Issues, _raise, _short

FORMAT = "fjm-verify/spec/1"

#: Defaults of parameter fields: a number, turned into a Param by the field's validators.
_ZERO: Any = 0.0
_ZERO3: Any = (0.0, 0.0, 0.0)


class _Model(BaseModel):
    model_config = ConfigDict(
        extra="forbid",
        strict=True,
        allow_inf_nan=False,
        frozen=True,
        validate_default=True,
    )


def _context(info: ValidationInfo) -> Mapping[str, Any]:
    return info.context or {}


# --------------------------------------------------------------------------------------------
# Parameters: a number, or uncertain {nominal, min, max[, variation, rate]}
# --------------------------------------------------------------------------------------------


class Param(_Model):
    """A physical parameter. A plain number in the YAML means nominal = min = max.

    The consistency checks (min <= max, nominal within [min, max] unless biased, rate given
    when time-varying, the variation within its bounds) belong to the field types
    ``AnyParam``, ``PositiveParam`` and ``NonNegParam`` that every spec field uses, so that
    they can report a sign problem and a range problem of the same parameter together.
    """

    nominal: float = Field(description="Value the controller's nominal model uses (the overbar).")
    min: float = Field(description="Smallest value the true parameter may take.")
    max: float = Field(description="Largest value the true parameter may take.")
    variation: str | None = Field(
        default=None,
        description="Time variation of the true value used in simulation, an expression in t "
        "[s] and the spec's constants (e.g. '1 + 0.2*sin(t)'); must stay within [min, max] "
        "and change no faster than `rate`.",
    )
    rate: float | None = Field(
        default=None,
        ge=0.0,
        description="Bound on |d(parameter)/dt| [unit of the parameter per s]; required when "
        "the parameter is time-varying.",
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
        """Centre of [min, max]."""
        return 0.5 * (self.min + self.max)


_SIGN_RULES: dict[str, tuple[Callable[[float], bool], str]] = {
    "positive": (lambda v: v > 0, "> 0"),
    "nonneg": (lambda v: v >= 0, ">= 0"),
}


def _param_issues(p: Param, info: ValidationInfo, sign: str | None) -> list[tuple[Loc, str]]:
    items: list[tuple[Loc, str]] = []
    ordered = p.min <= p.max
    if not ordered:
        items.append((("max",), f"expected a number >= min ({p.min:g}), got {p.max:g}"))
    elif not p.biased and not (p.min <= p.nominal <= p.max):
        items.append((("nominal",), f"{p.nominal:g} lies outside [min, max] = [{p.min:g}, "
                      f"{p.max:g}]; set 'biased: true' if the controller's nominal model is "
                      "meant to be off"))
    if sign is not None:
        ok, relation = _SIGN_RULES[sign]
        if p.nominal == p.min == p.max:
            if not ok(p.nominal):
                items.append(((), f"expected a value {relation} (non-physical otherwise), got "
                              f"{p.nominal:g}"))
        else:
            for key in ("nominal", "min", "max"):
                value = getattr(p, key)
                if not ok(value):
                    items.append(((key,), f"expected a value {relation} (non-physical "
                                  f"otherwise), got {value:g}"))
    if p.time_varying is False and p.variation is not None:
        items.append((("time_varying",), "is false, but a 'variation' is given"))
    if p.is_time_varying:
        if p.rate is None:
            items.append((("rate",), "a time-varying parameter needs 'rate', a bound on the "
                          "magnitude of its time derivative (unit of the parameter per second); "
                          "the bounding function rho2 depends on it"))
        if p.min == p.max:
            items.append(((), f"is time-varying, but min = max = {p.min:g} leaves it no room to "
                          "vary; widen [min, max] or drop 'variation'/'rate'/'time_varying'"))
    if p.variation is not None and ordered:
        items.extend((("variation",), m) for m in _check_variation(p, info))
    return items


def _check_variation(p: Param, info: ValidationInfo) -> list[str]:
    """The variation against [min, max] and the rate bound on [0, horizon]
    (:func:`fjm_verify.variation.check`), once its names are known to be valid."""
    ctx = _context(info)
    e, msg = _expression(p.variation or "", frozenset({"t"}), ctx, "a variation")
    if e is None:
        return [msg] if msg else []
    return variation.check(p.variation or "", ctx.get("constants", {}),
                           float(ctx.get("horizon", 20.0)), p.min, p.max, p.rate,
                           label=_short(p.variation, 40))


def _finite_number(value: int | float) -> float:
    try:
        number = float(value)
    except OverflowError:
        raise ValueError(f"number too large: {_short(value, 30)}") from None
    if not math.isfinite(number):
        raise ValueError(f"expected a finite number, got {value!r}")
    return number


def _coerce_param(value: Any) -> Any:
    if isinstance(value, bool):
        raise ValueError(f"expected a number or {{nominal, min, max}}, got {value!r}")
    if isinstance(value, (int, float)):
        number = _finite_number(value)
        return {"nominal": number, "min": number, "max": number}
    if isinstance(value, (Mapping, Param)):
        return value  # pydantic reports missing or unknown fields
    raise ValueError(f"expected a number or {{nominal, min, max}}, got {_short(value)}")


def _param_check(sign: str | None) -> Callable[[Param, ValidationInfo], Param]:
    def check(p: Param, info: ValidationInfo) -> Param:
        _raise(_param_issues(p, info, sign))
        return p

    return check


AnyParam = Annotated[Param, BeforeValidator(_coerce_param), AfterValidator(_param_check(None))]
PositiveParam = Annotated[
    Param, BeforeValidator(_coerce_param), AfterValidator(_param_check("positive"))
]
NonNegParam = Annotated[
    Param, BeforeValidator(_coerce_param), AfterValidator(_param_check("nonneg"))
]
Vec3 = Annotated[list[AnyParam], Field(min_length=3, max_length=3)]
Float3 = Annotated[list[float], Field(min_length=3, max_length=3)]


# --------------------------------------------------------------------------------------------
# Robot
# --------------------------------------------------------------------------------------------


class DH(_Model):
    """Standard Denavit-Hartenberg parameters of joint i (Spong/Craig 'standard' form).

    Frame i is obtained from frame i-1 by Rz(theta) Tz(d) Tx(a) Rx(alpha); joint i moves
    about (revolute, theta = q + offset) or along (prismatic, d = q + offset) z_{i-1}.
    """

    a: AnyParam = Field(default=_ZERO, description="Link length a_i [m].")
    alpha: float = Field(default=0.0, description="Link twist alpha_i [rad].")
    d: AnyParam = Field(default=_ZERO, description="Link offset d_i [m] (revolute joints).")
    theta: float = Field(default=0.0, description="Joint angle theta_i [rad] (prismatic joints).")
    offset: float = Field(
        default=0.0,
        description="Constant added to the joint variable: theta = q + offset (revolute, "
        "[rad]) or d = q + offset (prismatic, [m]).",
    )


class Origin(_Model):
    """Pose of a joint frame in the frame of the previous link (URDF-like origin/axis form)."""

    xyz: Vec3 = Field(default=list(_ZERO3), description="Translation [m].")
    rpy: Float3 = Field(
        default=[0.0, 0.0, 0.0], description="Roll, pitch, yaw [rad], applied as Rz(y) Ry(p) Rx(r)."
    )


class Joint(_Model):
    """Joint i: its kinematics, its spring and the rotor that drives it."""

    type: Literal["revolute", "prismatic"] = Field(description="Joint type.")
    dh: DH | None = Field(default=None, description="Standard DH parameters (convention dh).")
    origin: Origin | None = Field(
        default=None,
        description="Joint frame in the parent link frame (convention origin-axis); default: "
        "the parent link frame itself.",
    )
    axis: Float3 | None = Field(
        default=None,
        description="Joint axis in the joint frame (convention origin-axis); any non-zero "
        "length, normalised on loading.",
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
    u_max: float | None = Field(
        default=None, gt=0,
        description="Motor torque (force) limit |u_i| <= u_max, reflected to the link side "
        "[N m or N]: the check 'torque-limit' compares the simulated peak with it, and "
        "'fjm-verify design' keeps every design within it; default: no limit stated.",
    )

    @field_validator("dh")
    @classmethod
    def _dh(cls, v: DH | None, info: ValidationInfo) -> DH | None:
        convention = _context(info).get("convention")
        if v is None:
            if convention == "dh":
                raise ValueError("robot.convention is 'dh', so every joint needs 'dh' parameters")
            return v
        if convention == "origin-axis":
            raise ValueError("'dh' belongs to convention 'dh', but robot.convention is "
                             "'origin-axis' (give 'origin' and 'axis')")
        kind = info.data.get("type")
        items: list[tuple[Loc, str]] = []
        if kind == "revolute" and v.theta != 0.0:
            items.append((("theta",), "theta is the joint variable of a revolute joint "
                          "(theta = q + offset): give a constant angle as 'offset'"))
        if kind == "prismatic" and (v.d.nominal, v.d.min, v.d.max) != (0.0, 0.0, 0.0):
            items.append((("d",), "d is the joint variable of a prismatic joint "
                          "(d = q + offset): give a constant length as 'offset'"))
        _raise(items)
        return v

    @field_validator("origin")
    @classmethod
    def _origin(cls, v: Origin | None, info: ValidationInfo) -> Origin | None:
        if v is not None and _context(info).get("convention") == "dh":
            raise ValueError("'origin' belongs to convention 'origin-axis', but robot.convention "
                             "is 'dh'")
        return v

    @field_validator("axis")
    @classmethod
    def _axis(cls, v: list[float] | None, info: ValidationInfo) -> list[float] | None:
        convention = _context(info).get("convention")
        if v is None:
            if convention == "origin-axis":
                raise ValueError("robot.convention is 'origin-axis', so every joint needs "
                                 "'axis', a 3-vector")
            return v
        if convention == "dh":
            raise ValueError("'axis' belongs to convention 'origin-axis', but robot.convention "
                             "is 'dh' (the axis of joint i is z_{i-1})")
        # scale first: [0, 0, 1e308] squared overflows, [0, 0, 1e-200] underflows to zero
        scale = max(abs(c) for c in v)
        unit = [c / scale for c in v] if scale > 0 else v
        length = scale * math.sqrt(sum(c * c for c in unit)) if scale > 0 else 0.0
        if not (math.isfinite(length) and length > 1e-12):
            raise ValueError(f"expected a non-zero vector (length > 1e-12), got {v}")
        norm = math.sqrt(sum(c * c for c in unit))
        axis = [c / norm for c in unit]
        if not all(math.isfinite(c) for c in axis):
            raise ValueError(f"expected a vector that normalises to a finite unit axis, got {v}")
        return axis

    @field_validator("range")
    @classmethod
    def _range(cls, v: list[float] | None, info: ValidationInfo) -> list[float] | None:
        if v is None:
            if info.data.get("type") == "prismatic":
                raise ValueError("a prismatic joint needs 'range' [min, max] [m]: its inertia "
                                 "matrix is bounded only over a bounded stroke")
            return v
        if not v[0] < v[1]:
            raise ValueError(f"expected [min, max] with min < max, got {v}")
        return v


_INERTIA_KEYS = ("xx", "yy", "zz", "xy", "xz", "yz")


class Inertia(_Model):
    """Link inertia tensor about the centre of mass, in the link frame [kg m^2]."""

    xx: NonNegParam = Field(description="I_xx [kg m^2].")
    yy: NonNegParam = Field(description="I_yy [kg m^2].")
    zz: NonNegParam = Field(description="I_zz [kg m^2].")
    xy: AnyParam = Field(default=_ZERO, description="Product of inertia I_xy [kg m^2].")
    xz: AnyParam = Field(default=_ZERO, description="Product of inertia I_xz [kg m^2].")
    yz: AnyParam = Field(default=_ZERO, description="Product of inertia I_yz [kg m^2].")

    @model_validator(mode="after")
    def _physical(self) -> Inertia:
        # PSD and the triangle inequality are both linear matrix inequalities in the six
        # entries (I >= 0 and tr(I)/2 * 1 - I >= 0), so each defines a convex set: they hold
        # on the whole parameter box once they hold at its corners (and at the nominal point,
        # which the controller's model uses and which may lie outside the box when biased).
        for label, tensor in _inertia_corners(self):
            lam = np.linalg.eigvalsh(tensor)
            mu = np.linalg.eigvalsh(np.trace(tensor) / 2 * np.eye(3) - tensor)
            tol = 1e-12 * max(1.0, float(np.abs(tensor).max()))
            moments = ", ".join(f"{x:.6g}" for x in lam)
            if lam.min() < -tol:
                raise ValueError(f"inertia tensor {label} is not positive semidefinite "
                                 f"(eigenvalues {moments})")
            if mu.min() < -tol:
                raise ValueError(f"inertia tensor {label} breaks the triangle inequality "
                                 f"(principal moments {moments}: each must be <= the sum of "
                                 "the other two)")
        return self

    def matrix(self, values: Mapping[str, float]) -> np.ndarray:
        """The 3x3 tensor from entry values keyed ``xx``, ``yy``, ``zz``, ``xy``, ``xz``, ``yz``."""
        v = values
        return np.array(
            [[v["xx"], v["xy"], v["xz"]], [v["xy"], v["yy"], v["yz"]], [v["xz"], v["yz"], v["zz"]]]
        )


def _inertia_corners(inertia: Inertia) -> list[tuple[str, np.ndarray]]:
    params = {k: getattr(inertia, k) for k in _INERTIA_KEYS}
    out = [("at the nominal values", inertia.matrix({k: p.nominal for k, p in params.items()}))]
    varying = [k for k in _INERTIA_KEYS if params[k].min != params[k].max]
    for mask in range(2 ** len(varying)):
        vals = {k: params[k].min for k in _INERTIA_KEYS}
        for bit, k in enumerate(varying):
            vals[k] = params[k].max if mask >> bit & 1 else params[k].min
        if varying:
            label = "at the corner " + ", ".join(f"{k} = {vals[k]:g}" for k in varying)
        else:
            label = "at the true values"
        out.append((label, inertia.matrix(vals)))
    return out


class Link(_Model):
    """Link i with the joint i that moves it."""

    name: str | None = Field(default=None, description="Label used in reports.")
    joint: Joint = Field(description="Joint i, which moves this link.")
    mass: PositiveParam = Field(description="Link mass [kg].")
    com: Vec3 = Field(description="Centre of mass in the link frame [m].")
    inertia: Inertia = Field(description="Inertia tensor about the centre of mass, in the link "
                             "frame's axes [kg m^2].")


class Robot(_Model):
    """An n-link serial manipulator with elastic joints (Spong's model)."""

    name: str = Field(description="Robot name, for reports.")
    convention: Literal["dh", "origin-axis"] = Field(
        description="Geometry convention: standard Denavit-Hartenberg, or origin/axis per joint."
    )
    gravity: Vec3 = Field(description="Gravity acceleration vector in the base frame [m/s^2].")
    links: Annotated[list[Link], Field(min_length=1)] = Field(
        description="Links 1..n from the base outwards."
    )


# --------------------------------------------------------------------------------------------
# Controller, region, verification
# --------------------------------------------------------------------------------------------


def _matrix_form(v: Any) -> str | None:
    if isinstance(v, str):
        return "<identity>"
    if isinstance(v, list):
        return "<full>" if v and isinstance(v[0], list) else "<diagonal>"
    return None


Matrix = Annotated[
    Annotated[Literal["identity"], Tag("<identity>")]
    | Annotated[list[float], Tag("<diagonal>")]
    | Annotated[list[list[float]], Tag("<full>")],
    Discriminator(
        _matrix_form,
        custom_error_type="matrix_form",
        custom_error_message="expected 'identity', a list of diagonal entries or a list of rows",
    ),
]


class NormPolynomial(_Model):
    """rho = c0 + c1 ||z|| + c2 ||z||^2 + ...  (z1 for rho1, the whole z = (z1, z2) for rho2)."""

    norm_polynomial: Annotated[list[float], Field(min_length=1)] = Field(
        description="Coefficients c0, c1, ... (all >= 0)."
    )

    @field_validator("norm_polynomial")
    @classmethod
    def _nonneg(cls, v: list[float]) -> list[float]:
        _raise([((i,), f"expected a coefficient >= 0, got {c:g}") for i, c in enumerate(v)
                if c < 0])
        return v


class RhoExpression(_Model):
    """rho as an expression in the error state: e1..en, de1..den (link position error and
    velocity) and z1norm; for rho2 also s1..sn, ds1..dsn (Z3, Z4), z2norm and znorm."""

    expression: str = Field(description="Whitelisted expression; constants may be used.")


def _rho_form(v: Any) -> str | None:
    if isinstance(v, str):
        return "<auto>"
    if isinstance(v, NormPolynomial):
        return "<norm_polynomial>"
    if isinstance(v, RhoExpression):
        return "<expression>"
    if isinstance(v, Mapping):
        if "norm_polynomial" in v:
            return "<norm_polynomial>"
        if "expression" in v:
            return "<expression>"
        # a misspelt key: validate against the form it resembles, to name the key
        guess = {str(k): difflib.get_close_matches(str(k), ["norm_polynomial", "expression"],
                                                   n=1, cutoff=0.6) for k in v}
        if any(g == ["norm_polynomial"] for g in guess.values()):
            return "<norm_polynomial>"
        return "<expression>"
    return None


Rho = Annotated[
    Annotated[Literal["auto"], Tag("<auto>")]
    | Annotated[NormPolynomial, Tag("<norm_polynomial>")]
    | Annotated[RhoExpression, Tag("<expression>")],
    Discriminator(
        _rho_form,
        custom_error_type="rho_form",
        custom_error_message="expected 'auto', {norm_polynomial: [c0, c1, ...]} or "
        "{expression: '...'}",
    ),
]


def _setpoint_entry(v: float | str, info: ValidationInfo) -> float | str:
    if isinstance(v, str):
        ctx = _context(info)
        e, msg = _expression(v, frozenset(), ctx, "a setpoint")
        if msg:
            raise ValueError(msg)
        if e is not None:
            value = _evaluate(e, ctx.get("constants", {}))
            if value.shape != () or not np.isfinite(value):
                raise ValueError(f"{_short(v, 40)} evaluates to {value}, not a finite number")
    return v


SetpointEntry = Annotated[float | str, AfterValidator(_setpoint_entry)]


def _box_half_widths(v: list[float] | None, info: ValidationInfo) -> list[float] | None:
    if v is None:
        return v
    n = _context(info).get("n")
    if n is not None and len(v) != n:
        raise ValueError(f"expected {n} entries (one per joint), got {len(v)}")
    _raise([((i,), f"expected a half-width >= 0, got {w:g}") for i, w in enumerate(v) if w < 0])
    return v


class InitialSet(_Model):
    """Box of initial states, as half-widths around the setpoint at rest (SI units)."""

    q_error: list[float] | None = Field(
        default=None, description="|q_i(0) - q_d,i| <= value [rad or m]; default 0."
    )
    dq: list[float] | None = Field(
        default=None, description="|dq_i(0)| <= value [rad/s or m/s]; default 0."
    )
    deflection: list[float] | None = Field(
        default=None,
        description="|theta_i(0) - q_i(0) - (Kbar^-1 Gbar(q(0)))_i| <= value: spring deflection "
        "beyond the static one that holds gravity in the nominal model [rad or m]; default 0.",
    )
    dtheta: list[float] | None = Field(
        default=None, description="|dtheta_i(0)| <= value [rad/s or m/s]; default 0."
    )

    @field_validator("q_error", "dq", "deflection", "dtheta")
    @classmethod
    def _check(cls, v: list[float] | None, info: ValidationInfo) -> list[float] | None:
        return _box_half_widths(v, info)


class OperatingSet(_Model):
    """The region of the error state z over which bounding functions are claimed."""

    z_radius: float = Field(gt=0, description="Ball ||z|| <= z_radius in error coordinates.")


class Region(_Model):
    """The region the certificate covers."""

    initial: InitialSet = Field(
        default_factory=InitialSet,
        description="Initial-condition set (default: the setpoint at rest).",
    )
    operating: OperatingSet = Field(description="Operating set of the error state.")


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
    Q1: Matrix | None = Field(
        default=None,
        description="Q1 of (25), A1^T P1 + P1 A1 = -Q1: 'identity', the 2n diagonal entries, "
        "or the full symmetric positive definite 2n x 2n matrix. Exactly one of Q1, P1.",
    )
    Q2: Matrix | None = Field(default=None, description="Q2 of (37); exactly one of Q2, P2.")
    P1: Matrix | None = Field(default=None, description="P1 itself, instead of Q1.")
    P2: Matrix | None = Field(default=None, description="P2 itself, instead of Q2.")
    setpoint: list[SetpointEntry] = Field(
        description="Desired link position q_d: numbers or constant expressions such as 'pi'."
    )
    rho1: Rho = Field(default="auto", description="Bounding function rho1 of (19).")
    rho2: Rho = Field(default="auto", description="Bounding function rho2 of (34).")
    region: Region = Field(description="The region the certificate covers.")

    @field_validator("L11", "L21", "L12", "L22")
    @classmethod
    def _gain(cls, v: list[float], info: ValidationInfo) -> list[float]:
        n = _context(info).get("n")
        if n is not None and len(v) != n:
            raise ValueError(f"expected {n} diagonal entries (one per joint), got {len(v)}")
        _raise([((i,), f"expected a gain > 0 (A1, A2 Hurwitz needs L > 0), got {g:g}")
                for i, g in enumerate(v) if g <= 0])
        return v

    @field_validator("Q1", "Q2", "P1", "P2")
    @classmethod
    def _matrix(cls, v: Any, info: ValidationInfo) -> Any:
        if info.field_name in ("P1", "P2"):
            q, p = "Q" + info.field_name[1], info.field_name
            if v is not None and info.data.get(q) is not None:
                raise ValueError(f"give {q} or {p}, not both")
            if v is None and q not in _context(info).get("controller_keys", {q}):
                # no silent default: P1, P2 enter mu1, mu2, so they are part of the controller
                raise ValueError(f"give {q} (the Lyapunov equation's right-hand side) or {p} "
                                 f"(its solution); it shapes the control law through mu, not "
                                 f"only the proof")
        n = _context(info).get("n")
        if v is None or v == "identity" or n is None:
            return v
        m = 2 * n
        if v and isinstance(v[0], list):
            if len(v) != m or any(len(r) != m for r in v):
                shape = f"{len(v)}x{'/'.join(sorted({str(len(r)) for r in v}))}"
                raise ValueError(f"expected a {m}x{m} matrix (2n = {m}), got {shape}")
            a = np.array(v, dtype=float)
            if not np.allclose(a, a.T, rtol=1e-10, atol=1e-12):
                raise ValueError("expected a symmetric matrix")
            lam = np.linalg.eigvalsh(a)
            if lam.min() <= 0:
                raise ValueError("expected a positive definite matrix, got eigenvalues "
                                 f"{lam.min():.6g} .. {lam.max():.6g} (not positive definite)")
            if lam.min() <= limits.MAX_CONDITION_EPS * lam.max():
                raise ValueError("expected a positive definite matrix whose smallest eigenvalue "
                                 f"is above {limits.MAX_CONDITION_EPS:g} times its largest (got "
                                 f"{lam.min():.6g} and {lam.max():.6g}): closer to singular, no "
                                 "answer computed from it keeps its precision")
        else:
            if len(v) != m:
                raise ValueError(f"expected {m} diagonal entries (2n = {m}), got {len(v)}")
            _raise([((i,), f"expected a diagonal entry > 0, got {d:g}")
                    for i, d in enumerate(v) if d <= 0])
            if min(v) <= limits.MAX_CONDITION_EPS * max(v):
                raise ValueError(f"expected diagonal entries whose smallest is above "
                                 f"{limits.MAX_CONDITION_EPS:g} times the largest (got "
                                 f"{min(v):.6g} and {max(v):.6g}): closer to singular, no "
                                 "answer computed from it keeps its precision")
        return v

    @field_validator("setpoint")
    @classmethod
    def _setpoint(cls, v: list[float | str], info: ValidationInfo) -> list[float | str]:
        n = _context(info).get("n")
        if n is not None and len(v) != n:
            raise ValueError(f"expected {n} entries (one per joint), got {len(v)}")
        return v

    @field_validator("rho1", "rho2")
    @classmethod
    def _rho(cls, v: Any, info: ValidationInfo) -> Any:
        if not isinstance(v, RhoExpression):
            return v
        ctx = _context(info)
        n = ctx.get("n")
        which: Literal["rho1", "rho2"] = "rho1" if info.field_name == "rho1" else "rho2"
        if n is None:  # the robot is broken; check the grammar only
            try:
                expr.parse(v.expression)
            except ExpressionError as exc:
                raise _Issues([(("expression",), str(exc))]) from None
            return v
        variables = rho_variables(n, which)
        e, msg = _expression(v.expression, variables, ctx, which)
        if msg:
            raise _Issues([(("expression",), msg)])
        if re.search(r"\bsign\s*\(", v.expression):
            raise _Issues([(("expression",), f"{which} must be continuous (the theorem's "
                            "bounding functions are; sign() jumps): use abs(), a norm or a "
                            "smooth saturation such as tanh()")])
        radius = ctx.get("z_radius")
        places = [] if e is None or which == "rho2" or radius is None else rho1_kinks(
            v.expression, n, radius, ctx.get("constants", {}))
        if places:
            raise _Issues([(("expression",), (
                "rho1 must be continuously differentiable with a bounded second derivative on "
                f"the operating set ||z|| <= {radius:g} (u1 (23) is built from it, du1/dt is "
                "part of z2 and rho2 must bound d2u1/dt2; the paper takes it C^2), but "
                + "; ".join(places) + ". Use a smooth form: sqrt(x**2 + c**2) instead of "
                "abs(x), a polynomial in z1norm, or a kink at 0 raised to a power >= 2 "
                "(max(0, x)**2)"))])
        if e is not None:
            # A bounding function bounds a norm: finite and >= 0. Probe it at the origin and
            # at two symmetric points.
            consts = ctx.get("constants", {})
            levels = np.array([0.0, 0.5, -0.5])
            env: dict[str, Any] = dict.fromkeys(variables, levels)
            z1 = np.sqrt(2 * n) * np.abs(levels)
            env.update(z1norm=z1, z2norm=z1, znorm=np.sqrt(2) * z1, **consts)
            values = np.broadcast_to(_evaluate(e, env), levels.shape)
            for level, value in zip(levels, values, strict=True):
                if not (np.isfinite(value) and value >= 0):
                    raise _Issues([(("expression",), f"{which} must be finite and >= 0 (it "
                                    f"bounds a norm), but with every error variable = {level:g} "
                                    f"it is {value:.6g}")])
        return v


class Samples(_Model):
    """Sample counts of the sampled estimates (upper limits: docs/limits.md)."""

    constants: int = Field(default=20000, ge=10, le=limits.MAX_SAMPLES,
                           description="Samples of (q, sigma) per constant.")
    optimizer_starts: int = Field(
        default=8, ge=0, le=limits.MAX_OPTIMIZER_STARTS,
        description="Local optimisations started from the worst samples."
    )
    bounding: int = Field(default=20000, ge=10, le=limits.MAX_SAMPLES,
                          description="Samples for rho1, rho2 checks.")
    scenarios: int = Field(default=256, ge=1, le=limits.MAX_SCENARIOS,
                           description="Simulated worst-case scenarios.")


class Brackets(_Model):
    """Budget of the branch and bound that proves the assumption constants (docs/proof.md)."""

    boxes: int | None = Field(
        default=None, ge=0, le=limits.MAX_BRACKET_BOXES,
        description="Boxes per constant (alpha, max ||D^-1 K||, rho_E1); 0 skips the proof "
        "(the constants are then sampled estimates only); default 20000 for up to 3 links, "
        "200 beyond (the gap reached is reported either way); --quick takes a quarter.")
    gap: float = Field(default=0.01, gt=0, le=1.0,
                       description="Relative gap between the proven bound and the attained "
                       "estimate at which the branch and bound stops.")

    def budget(self, n: int, quick: bool = False) -> int:
        """Boxes per constant for an n-link arm.

        Parameters
        ----------
        n
            Number of links.
        quick
            ``--quick``: a quarter of the boxes (at least 1, unless the budget is 0).

        Returns
        -------
        int
            The box budget; 0 skips the proof.
        """
        boxes = self.boxes if self.boxes is not None else (20000 if n <= 3 else 200)
        return max(1, boxes // 4) if quick and boxes > 0 else boxes


class Verification(_Model):
    """How hard the tool looks."""

    seed: int = Field(default=0, ge=0, description="Seed of every random draw.")
    samples: Samples = Field(default_factory=Samples, description="Sample counts.")
    brackets: Brackets = Field(default_factory=Brackets,
                               description="Budget of the proof of the assumption constants.")
    horizon: float = Field(default=20.0, gt=0, le=limits.MAX_HORIZON,
                           description="Simulated time [s] (at most 1e4, docs/limits.md).")


_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]{0,99}")


class SpecDocument(_Model):
    """A fjm-verify spec (the YAML file)."""

    format: Literal["fjm-verify/spec/1"] = Field(description="Spec format version.")
    name: str = Field(description="Spec name (letters, digits, '.', '_', '-'); the default "
                      "report folder is reports/<name>/.")
    description: str | None = Field(default=None, description="Free text.")
    constants: dict[str, float | str] = Field(
        default_factory=dict,
        description="Named numbers usable in expressions; a value may be an expression of "
        "constants defined above it.",
    )
    robot: Robot = Field(description="The manipulator.")
    controller: Controller = Field(description="The controller and the region to certify.")
    verification: Verification = Field(default_factory=Verification,
                                       description="Sample counts, seed and horizon.")

    @field_validator("name")
    @classmethod
    def _name(cls, v: str) -> str:
        if not _NAME.fullmatch(v):
            raise ValueError(f"expected a plain name (letters, digits, '.', '_', '-'; it names "
                             f"the report folder), got {_short(v)}")
        return v


#: Every field name of every model, for the 'did you mean' of an unknown key.
_ALL_FIELDS = sorted(
    {
        name
        for model in (Param, DH, Origin, Joint, Inertia, Link, Robot, NormPolynomial,
                      RhoExpression, InitialSet, OperatingSet, Region, Controller, Samples,
                      Verification, SpecDocument)
        for name in model.model_fields
    }
)
