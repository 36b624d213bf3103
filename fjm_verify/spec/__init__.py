"""Spec stage: YAML file -> validated, typed :class:`RobotSpec`.

The YAML is composed with PyYAML's safe loader (no Python tags, no object construction; YAML
1.2 floats such as ``1e-3`` are read as numbers), turned into plain data while the line of
every node is remembered (:mod:`.yaml_reader`), validated by the pydantic models of the
document (:mod:`.document`: unknown keys are errors, numbers must be finite, strings are never
coerced to numbers) and checked for physical sense; :mod:`.loader` runs these steps and builds
the :class:`RobotSpec`.

Every check is attached to the field it concerns (field validators and validators of the
parameter types, never an after-validator of a large model), so one bad field cannot hide the
problems of another: every problem of the spec is collected and raised together as one
:class:`~fjm_verify.errors.SpecError` whose lines read ``file:line: field.path: message``
(:mod:`.messages`).

Expressions in the spec (constants, time variations, setpoints, bounding functions) are parsed
by the whitelist grammar of :mod:`fjm_verify.expr`; no spec text reaches ``eval``, ``exec`` or
``sympify``. The format is documented field by field in ``docs/spec-format.md``.

Units are SI throughout: m, kg, kg m^2, N m/rad (or N/m for a prismatic joint), rad, s.
"""

from __future__ import annotations

from .document import (
    DH,
    FORMAT,
    AnyParam,
    Brackets,
    Controller,
    Float3,
    Inertia,
    InitialSet,
    Joint,
    Link,
    Matrix,
    NonNegParam,
    NormPolynomial,
    OperatingSet,
    Origin,
    Param,
    PositiveParam,
    Region,
    Rho,
    RhoExpression,
    Robot,
    Samples,
    SetpointEntry,
    SpecDocument,
    Vec3,
    Verification,
    rho_variables,
)
from .loader import (
    ParameterInfo,
    ParameterRole,
    RobotSpec,
    iter_parameters,
    json_schema,
    load_spec,
    load_spec_text,
)
from .messages import LineMap, Loc
from .yaml_reader import _compose as _compose

__all__ = [
    "DH",
    "FORMAT",
    "AnyParam",
    "Brackets",
    "Controller",
    "Float3",
    "InitialSet",
    "Inertia",
    "Joint",
    "LineMap",
    "Link",
    "Loc",
    "Matrix",
    "NonNegParam",
    "NormPolynomial",
    "OperatingSet",
    "Origin",
    "Param",
    "ParameterInfo",
    "ParameterRole",
    "PositiveParam",
    "Region",
    "Rho",
    "RhoExpression",
    "Robot",
    "RobotSpec",
    "Samples",
    "SetpointEntry",
    "SpecDocument",
    "Vec3",
    "Verification",
    "iter_parameters",
    "json_schema",
    "load_spec",
    "load_spec_text",
    "rho_variables",
]
