"""The spec the certificate is of, the region it covers, and its provenance."""

from __future__ import annotations

import re
from typing import Annotated

from pydantic import AfterValidator

from .base import Count, Model, Real, Vector


def _hex(v: str) -> str:
    if not re.fullmatch(r"[0-9a-f]{64}", v):
        raise ValueError("expected 64 hexadecimal digits")
    return v


Sha256 = Annotated[str, AfterValidator(_hex)]
"""A SHA-256 digest: 64 lowercase hexadecimal digits."""


class UrdfRef(Model):
    """The URDF a spec's robot was read from (``robot.urdf``)."""

    path: str
    """The URDF file (the spec's folder joined with ``robot.urdf``)."""
    sha256: Sha256
    """SHA-256 of its bytes: a changed URDF is a different input."""
    chain: list[str]
    """The moving joints of the model, root first (q_1 .. q_n)."""


class SpecRef(Model):
    """The spec the certificate is of."""

    path: str
    """The spec file as given on the command line."""
    name: str
    """The spec's name (its file name without suffix unless it names itself)."""
    sha256: Sha256
    """SHA-256 of the spec file's bytes."""
    urdf: UrdfRef | None = None
    """The URDF the robot was read from, or None (the spec lists its links)."""
    robot: str | None = None
    """The spec's ``robot.name`` (None in older certificates)."""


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
    variation_checked_until: Real | None = None
    """With a variation: the end of the interval [0, horizon] [s] on which it was proven to
    stay in [min, max] within its rate. The guarantee covers every sigma(t) in the box within
    the rate, so this signal only while it stays there, which was not checked beyond."""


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
PROVENANCE_PACKAGES = ("numpy", "scipy", "numba", "cvxpy", "clarabel", "pydantic", "pyyaml",
                       "click", "jinja2")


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
    compiled: bool | None = None
    """Whether the compiled (numba) kernels ran; False: the numpy reference kernels
    (``FJM_VERIFY_COMPILED=0``, or numba missing), whose different order of operations moves
    the simulated numbers and the 'auto' fits in their last digits (docs/performance.md);
    None: not recorded (an older certificate)."""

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

        from ..dynamics_kernel import AVAILABLE

        packages: dict[str, str | None] = {}
        for name in PROVENANCE_PACKAGES:
            try:
                packages[name] = metadata.version(name)
            except metadata.PackageNotFoundError:
                packages[name] = None
        return cls(version=version, seed=seed, command=command,
                   python=sys.version.split()[0], platform=platform.platform(terse=True),
                   packages=packages,
                   timestamp=datetime.now(UTC).replace(microsecond=0).isoformat(),
                   compiled=bool(AVAILABLE))
