"""``fjm-verify design``: synthesise a controller the tool certifies, with its trade-offs
(docs/design.md)."""

from __future__ import annotations

from .run import DesignOptions, DesignOutcome, assumption2_proof, design, stiffness_lower_bound

__all__ = ["DesignOptions", "DesignOutcome", "assumption2_proof", "design",
           "stiffness_lower_bound"]
