"""What region a certificate covers, and how each part of it was established."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from . import limits
from .assumption_constants import Constants
from .spec import RobotSpec


def coverage(spec: RobotSpec, c: Constants, bounding_samples: int | None = None,
             sampled: Sequence[tuple[str, str]] = ()) -> dict[str, Any]:
    """What region the certificate covers, and how each part was established.

    ``scenario_bound`` states what a clean sample shows (shared/PROOF.md, the scenario
    approach): with N independent samples none of which violates a check, the violating set
    has probability at most eps = ln(1/beta)/N under the sampling distribution, with
    confidence 1 - beta. It is a statement about that distribution, not about the worst case.

    Parameters
    ----------
    spec
        The validated spec (parameter box, initial and operating sets).
    c
        The assumption constants (configuration set, samples, proven brackets).
    bounding_samples
        Samples of the dominance checks of rho1, rho2; None: no ``bounding`` entry in
        ``scenario_bound`` (the checks did not run).
    sampled
        (check id, method) of the other checks whose evidence is a sample
        (``probabilistic``), such as operating-region's initial radius.

    Returns
    -------
    dict
        The certificate's ``coverage`` section (JSON-ready).
    """
    scenario: dict[str, Any] = {
        "beta": limits.SCENARIO_BETA,
        "constants": {"samples": c.alpha.samples,
                      "eps": limits.scenario_eps(c.alpha.samples),
                      "distribution": "q uniform in the configuration set, sigma half uniform "
                                      "in its box, half at its vertices"},
    }
    if bounding_samples is not None:
        scenario["bounding"] = {
            "samples": bounding_samples,
            "eps": limits.scenario_eps(bounding_samples) if bounding_samples > 0 else None,
            "distribution": "z in the operating ball (a quarter each uniform in volume, "
                            "uniform in radius, on the sphere and within 5 % of the centre), "
                            "sigma and its rate half uniform, half at vertices; fresh samples, "
                            "not those of an 'auto' fit"}
    box = {
        p.name: {"nominal": p.param.nominal, "min": p.param.min, "max": p.param.max,
                 "time_varying": p.param.is_time_varying, "rate": p.param.rate,
                 "variation": p.param.variation,
                 "variation_checked_until": (float(spec.doc.verification.horizon)
                                             if p.param.variation is not None else None)}
        for p in spec.uncertain
    }
    region = spec.doc.controller.region
    return {
        "configuration": c.configuration.describe(),
        "prismatic_note": _range_note(spec, c),
        "parameters": box,
        "initial_set": region.initial.model_dump(),
        "operating_set": region.operating.model_dump(),
        "sampled_not_proven": _not_proven(c) + [f"{name}: {method}; a sample, not a proof"
                                                for name, method in sampled],
        "scenario_bound": scenario,
    }


def _range_note(spec: RobotSpec, c: Constants) -> str | None:
    """What the declared joint ranges mean for the constants (None: no joint declares one)."""
    declared = c.configuration.declared()
    if not declared:
        return None
    links = spec.doc.robot.links
    prismatic = [i + 1 for i in declared if links[i].joint.type == "prismatic"]
    joints = ", ".join(str(i + 1) for i in declared)
    head = ""
    if prismatic:
        head = (f"D may grow without bound in a prismatic joint's position (joint "
                f"{', '.join(map(str, prismatic))}): ")
    return (head + f"the constants are taken over the declared range of joint {joints} only, "
            "not for all q; the check configuration-range keeps the guaranteed ball inside it")


def _not_proven(c: Constants) -> list[str]:
    """What of the constants rests on samples only (docs/proof.md)."""
    out = []
    for name, const, side in (("alpha", c.alpha, "lower"), ("max ||D^-1 K||", c.beta, "upper"),
                              ("rho_E1", c.rho_E1, "upper")):
        if name == "rho_E1" and c.d_known:
            continue
        if not const.proven:
            out.append(f"{name}: no finite proven {side} bound"
                       + (f" ({const.bound.note})" if const.bound and const.bound.note else
                          " (verification.brackets.boxes: 0)" if const.bound is None else "")
                       + "; the checks use the sampled estimate")
    out.append("the dominance of rho1 and rho2 over the operating set: a clean sample of "
               "fresh points (scenario_bound), not a proof")
    return out
