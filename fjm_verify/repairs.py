"""What would repair a failing check, in words (the certificate's ``repairs``)."""

from __future__ import annotations

import math

from . import lyapunov as lyap
from .assumption_constants import NominalRepair
from .bounding_functions import BoundCheck

SINGULAR_D = ("Assumption 4: D must be positive definite on the whole set: give every link a "
              "positive mass and inertia about its joint axes, or restrict the joint ranges and "
              "parameter ranges away from the singular point (see the witness of alpha)")


def nominal(fix: NominalRepair) -> str:
    """Assumption 2: the suggested nominal model and what it achieves."""
    values = ", ".join(f"{k} = {v:.6g}" for k, v in fix.nominal.items())
    proven = "" if fix.proven_upper is None else f" (proven bound {fix.proven_upper:.6g})"
    if fix.holds:
        tail = ""
    elif fix.rho_E1 < fix.limit:
        tail = ("; below the limit on the samples, not proven: raise "
                "verification.brackets.boxes, or narrow the ranges")
    else:
        tail = "; no nominal model does: the parameter ranges themselves must shrink"
    return (f"Assumption 2: with nominal values {values} ({fix.rule}), rho_E1 = "
            f"{fix.rho_E1:.6g}{proven} {'<' if fix.rho_E1 < fix.limit else '>='} "
            f"{fix.limit:.6g}" + tail)


def condition54(cond: lyap.Condition54, synth: lyap.LyapunovResult | None) -> list[str]:
    """Condition (54): the scaling of Q1, Q2 that would satisfy it, and the synthesised
    design when it does.

    Parameters
    ----------
    cond
        Condition (54) of the spec's design, with its repair (None: no scaling found).
    synth
        The synthesised design; None when synthesis did not run.

    Returns
    -------
    list of str
        Zero, one or two repair lines.
    """
    out = []
    if cond.repair is not None:
        out.append("Condition (54): " + cond.repair.describe())
    if synth is not None and synth.passed:
        out.append(
            f"Condition (54): the synthesised P1, P2 (same gain budget lambda_max(P_i) <= "
            f"the spec's) satisfy it with gamma3 = {synth.gamma3:.6g}, d_z = "
            f"{synth.d_z:.6g}; use Q1, Q2 of the 'synthesis' section")
    return out


def bounding(chk: BoundCheck, after: BoundCheck | None = None) -> list[str]:
    """A bounding function that fails: how to repair it.

    Parameters
    ----------
    chk
        Its check.
    after
        The bounding function it is built on (rho1 for rho2: u1 is built from rho1); when
        that one fails too, the repair is to fix it first (a ratio measured with a u1 that
        is not a bounding function says nothing about rho2).

    Returns
    -------
    list of str
        Nothing when it holds, else one line.
    """
    if after is not None and not after.holds and not chk.holds and chk.method != "not run":
        return [f"{chk.name}: repair {after.name} first (u1 is built from it), then re-verify"]
    sound = chk.soundness
    if not chk.holds and sound is not None and not sound.get("holds"):
        return [f"{chk.name}: {sound.get('message')}; " + (
            "the uncertainty it has to dominate is that large on the operating set: "
            "shrink controller.region.operating.z_radius or the parameter ranges"
            if chk.source == "auto" else
            "rewrite it so that it is evidently finite and >= 0 (docs/limits.md)")]
    if chk.method == "not run" and chk.samples == 0 and chk.factor > 0:
        return [f"{chk.name}: repair rho1 first (u1 is built from it), then re-verify"]
    if not chk.holds and chk.factor > 0 and not math.isfinite(chk.ratio):
        return [f"{chk.name}: no bounding function can dominate an uncertainty that is not "
                "finite at the witness; shrink controller.region.operating.z_radius"
                + (", or the rate bounds of the time-varying parameters (h2 holds dsigma/dt)"
                   if chk.name == "rho2" else "")
                + ", then re-verify"]
    if not chk.holds and chk.factor > 0 and chk.source == "auto":
        return [f"{chk.name}: the 'auto' fit still falls short by {chk.ratio:.4g}x on fresh "
                "samples; give it explicitly (scaled up) or raise "
                "verification.samples.bounding"]
    if not chk.holds and chk.factor > 0:
        return [f"{chk.name}: scale it up by at least {chk.ratio:.4g} (or use 'auto'), then "
                "re-verify"]
    if not chk.holds:
        return [f"{chk.name}: repair the failing assumption first ({chk.message})"]
    return []
