"""Spec stage: YAML file -> validated, typed :class:`RobotSpec` (this package re-exports its
names). :mod:`.yaml_reader` composes the YAML with PyYAML's safe loader, remembering the line
of every node; :mod:`.document` holds the pydantic models that validate it field by field and
check it for physical sense; :mod:`.messages` words every problem as ``file:line: field.path:
message``; :mod:`.loader` runs these steps, collects every problem into one
:class:`~fjm_verify.errors.SpecError` and builds the :class:`RobotSpec`. Expressions in the
spec are parsed by the whitelist grammar of :mod:`fjm_verify.expr` (no spec text reaches
``eval``, ``exec`` or ``sympify``); units are SI throughout (m, kg, kg m^2, N m/rad or N/m, rad,
s); the format is documented field by field in ``docs/spec-format.md``.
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
