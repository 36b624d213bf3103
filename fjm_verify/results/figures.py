"""The data of the certificate's figures."""

from __future__ import annotations

from pydantic import Field

from .base import Model, Real, Series, SeriesMatrix, Vector, _absent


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
    """One controller's trajectories (rows: joints; columns: time; null after a run that
    ended early, e.g. diverged)."""

    label: str
    q_err: SeriesMatrix
    dq: SeriesMatrix
    theta_err: SeriesMatrix
    dtheta: SeriesMatrix
    u: SeriesMatrix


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
