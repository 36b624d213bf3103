"""The base of every certificate part, the number types and their one JSON encoding, and the
evidence vocabulary (see the package docstring)."""

from __future__ import annotations

import math
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import (
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    PlainSerializer,
    WithJsonSchema,
)

Evidence = Literal["proven", "probabilistic", "estimate"]
"""A verdict's evidence level, strongest first (docs/proof.md)."""

CheckEvidence = Literal["proven", "probabilistic", "estimate", "simulated", "not-run"]
"""A check's evidence: the verdict levels, plus 'simulated' (trajectories: can refute, never
raise the verdict's level) and 'not-run'."""

EVIDENCE_LEVELS: tuple[str, ...] = ("proven", "probabilistic", "estimate")
CHECK_EVIDENCE: tuple[str, ...] = (*EVIDENCE_LEVELS, "simulated", "not-run")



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

SeriesMatrix = Annotated[list[Series], BeforeValidator(_plain)]
"""Rows of a :data:`Series` each (null: a sample that does not exist)."""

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
