"""The certificate itself, its schema, reading older schemas, and its JSON Schema."""

from __future__ import annotations

import copy
import math
from typing import Any, Final, Literal

from pydantic import (
    ConfigDict,
    Field,
    model_validator,
)

from .base import EVIDENCE_LEVELS, Evidence, Model, _absent
from .bounding import Bounding
from .checks import Check
from .constants import Constants, RepairNominal
from .design_search import DesignSearch
from .designs import GainSearch, NotRun, SpecifiedDesign, SynthesisedDesign
from .figures import Figures
from .region import Coverage, Provenance, SpecRef
from .simulation import Simulation

SCHEMA: Final = "fjm-verify/certificate/3"
"""The schema this version writes."""

PREVIOUS_SCHEMA = "fjm-verify/certificate/2"
"""The schema the gate still reads (:func:`upgrade`); older ones are refused."""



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
    design_search: DesignSearch | None = Field(default=None, exclude_if=_absent)
    """How ``fjm-verify design`` found this controller (only in its certificates)."""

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
        lyap = self.lyapunov
        if self.verdict == "certified" and lyap is not None:
            bad = [k for k in ("d_z", "R_z") if not (getattr(lyap, k) is not None
                                                    and math.isfinite(getattr(lyap, k)))]
            if bad:   # condition (54) holds in a certified one: its bound is finite
                raise ValueError(f"verdict 'certified' without a finite {' and '.join(bad)}: "
                                 "a certificate the tool did not write")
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
