"""The verification pipeline: spec -> model -> constants -> checks -> certificate data.

Each stage is called in the order data flows; this module only sequences them and assembles
the :class:`~fjm_verify.report.certificate.Certificate`. It computes nothing of its own
beyond comparing values with their limits.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from . import __version__
from .bounds import Constants, compute_constants, suggest_nominal
from .model import build_model
from .report.certificate import Certificate, Check, provenance
from .spec import RobotSpec

Progress = Callable[[str], None]


@dataclass(frozen=True)
class RunOptions:
    """How one verification run is configured (command line over spec)."""

    seed: int | None = None
    """Seed of every random draw; None: the spec's verification.seed."""
    quick: bool = False
    """Reduced sample counts for CI (recorded in the certificate)."""
    command: str = "fjm-verify"
    """The command line, for the provenance."""


@dataclass(frozen=True)
class Budget:
    """Sample counts actually used."""

    constants: int
    optimizer_starts: int
    seed: int


def budget(spec: RobotSpec, options: RunOptions) -> Budget:
    """Sample counts from the spec, reduced tenfold (at least 500) under --quick."""
    s = spec.doc.verification.samples
    seed = spec.doc.verification.seed if options.seed is None else options.seed
    if options.quick:
        return Budget(constants=max(500, s.constants // 10),
                      optimizer_starts=min(2, s.optimizer_starts), seed=seed)
    return Budget(constants=s.constants, optimizer_starts=s.optimizer_starts, seed=seed)


def assumption_checks(spec: RobotSpec, c: Constants) -> list[Check]:
    """Assumptions 2, 3 and 4 against their limits."""
    n = spec.n
    rho = c.rho_E1_applicable
    limit2 = c.rho_E1_limit(n)
    variant = ("D known (Remark after (18)): E1 = Kbar^-1 dK, limit 1" if c.d_known
               else f"D uncertain: E1 = Kbar^-1 Dbar D^-1 K - I, limit 1/sqrt({n})")
    holds2 = rho.value < limit2
    if holds2:
        msg2 = f"rho_E1 = {rho.value:.6g} < {limit2:.6g} ({variant})"
    else:
        msg2 = (f"rho_E1 = {rho.value:.6g} is not below {limit2:.6g} ({variant}): the nominal "
                "model (Kbar, Dbar) is too far from the true one; see repairs")
    if rho.estimate:
        msg2 += "; sampled maximum, a lower estimate of the true maximum"
    lam = c.lambda_E2
    holds3 = lam.value > -1.0
    msg3 = (f"lambda_E2 = {lam.value:.6g} > -1 (E2 = Jbar J^-1 - I, exact over the box)"
            if holds3 else f"lambda_E2 = {lam.value:.6g} <= -1: the nominal rotor inertia is "
            "too small relative to the true one")
    a = c.alpha
    holds4 = a.value > 0.0
    msg4 = (f"alpha = {a.value:.6g} > 0 over {'; '.join(c.configuration.describe())}; sampled "
            "minimum, an upper estimate of the true minimum" if holds4 else
            f"alpha = {a.value:.6g}: D is not uniformly positive definite on the sampled set")
    return [
        Check("assumption-2", "rho_E1 below its limit (Assumption 2)", "(18)", holds2,
              rho.value, limit2, "<", rho.method, msg2),
        Check("assumption-3", "lambda_E2 above -1 (Assumption 3)", "(33)", holds3,
              lam.value, -1.0, ">", lam.method, msg3),
        Check("assumption-4", "D(q, sigma) >= alpha I with alpha > 0 (Assumption 4)", "(38)",
              holds4, a.value, 0.0, ">", a.method, msg4),
    ]


def coverage(spec: RobotSpec, c: Constants) -> dict[str, Any]:
    """What region the certificate covers, and how each part was established."""
    box = {
        p.name: {"nominal": p.param.nominal, "min": p.param.min, "max": p.param.max,
                 "time_varying": p.param.is_time_varying, "rate": p.param.rate,
                 "variation": p.param.variation}
        for p in spec.uncertain
    }
    region = spec.doc.controller.region
    return {
        "configuration": c.configuration.describe(),
        "prismatic_note": (
            "D is bounded over the declared prismatic joint range only; the constants hold "
            "there, not for all q" if any(s == "declared range" for s in c.configuration.source)
            else None
        ),
        "parameters": box,
        "initial_set": region.initial.model_dump(),
        "operating_set": region.operating.model_dump(),
        "sampled_not_proven": [
            "alpha, rho_E1 and max ||D^-1 K|| are sampled/optimised extremes over the "
            "configuration set and the parameter box: estimates, not rigorous bounds",
        ],
    }


def verify(spec: RobotSpec, options: RunOptions, progress: Progress | None = None
           ) -> Certificate:
    """Run every stage on ``spec`` and assemble the certificate data."""
    say = progress or (lambda msg: None)
    b = budget(spec, options)
    say(f"model: building the dynamics of {spec.n} links")
    model = build_model(spec)
    constants = compute_constants(spec, model, samples=b.constants,
                                  starts=b.optimizer_starts, seed=b.seed, progress=say)
    checks = assumption_checks(spec, constants)
    repairs: list[str] = []
    sections: dict[str, Any] = {}
    if not checks[0].holds:
        say("repair: recomputing rho_E1 with suggested nominal values")
        fix = suggest_nominal(spec, model, constants, samples=b.constants, seed=b.seed)
        sections["repair_nominal"] = fix.as_dict()
        values = ", ".join(f"{k} = {v:.6g}" for k, v in fix.nominal.items())
        repairs.append(
            f"Assumption 2: with nominal values {values} ({fix.rule}), rho_E1 = "
            f"{fix.rho_E1:.6g} {'<' if fix.holds else '>='} {fix.limit:.6g}"
            + ("" if fix.holds else "; the parameter ranges themselves must shrink")
        )
    const = {
        "alpha": constants.alpha.as_dict(),
        "rho_E1": constants.rho_E1.as_dict(),
        "rho_E1_known_D": constants.rho_E1_known_D.as_dict(),
        "lambda_E2": constants.lambda_E2.as_dict(),
        "k_max": constants.k_max.as_dict(),
        "beta_DinvK": constants.beta.as_dict(),
        "d_known": constants.d_known,
    }
    failed = [c for c in checks if not c.holds]
    verdict = "certified" if not failed else "not-certified"
    if failed:
        reason = "; ".join(f"{c.id} fails: {c.message}" for c in failed)
    else:
        reason = "every assumption and condition checked holds"
    if options.quick:
        reason = "[quick run: reduced samples] " + reason
    return Certificate(
        verdict=verdict,
        reason=reason,
        spec={"path": spec.path, "name": spec.name, "sha256": spec.sha256},
        constants=const,
        checks=checks,
        provenance=provenance(version=__version__, seed=b.seed, command=options.command),
        quick=options.quick,
        coverage=coverage(spec, constants),
        sections=sections,
        repairs=repairs,
    )

