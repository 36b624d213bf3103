"""Expressions in the spec: the names a bounding function may use, the parse of an expression
against the spec's constants, and the smoothness rho1 needs (the document's validators call
these; the grammar itself is :mod:`fjm_verify.expr`).
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from typing import Any, Literal

import numpy as np

from .. import expr, interval
from ..errors import ExpressionError

_RHO_VARIABLE = re.compile(r"(d?e|d?s)[0-9]+|z[12]?norm")


def rho_variables(n: int, which: Literal["rho1", "rho2"]) -> frozenset[str]:
    """Names a bounding-function expression may use besides the spec's constants.

    rho1 bounds h1 (15), a function of z1 = (e, de) only, so it may use ``e1..en`` (link
    position errors q_i - q_d,i), ``de1..den`` (link velocities) and ``z1norm`` = ||z1||. rho2
    bounds h2 (28), which depends on the whole error state, so it may also use ``s1..sn``
    (Z3 = theta - u1), ``ds1..dsn`` (Z4 = dtheta - du1), ``z2norm`` = ||z2|| and
    ``znorm`` = ||(z1, z2)||.

    Parameters
    ----------
    n
        Number of joints.
    which
        The bounding function, 'rho1' or 'rho2'.

    Returns
    -------
    frozenset of str
        The variable names allowed in its expression.
    """
    names = {f"{p}{i}" for p in ("e", "de") for i in range(1, n + 1)} | {"z1norm"}
    if which == "rho2":
        names |= {f"{p}{i}" for p in ("s", "ds") for i in range(1, n + 1)}
        names |= {"z2norm", "znorm"}
    return frozenset(names)


def _vocabulary(variables: Sequence[str] | frozenset[str]) -> str:
    """Readable list of names, e.g. ``e1..e2, de1..de2, z1norm and the names under 'constants'``."""
    groups: dict[str, list[int]] = {}
    single: list[str] = []
    for name in variables:
        m = re.fullmatch(r"([a-z]+)([0-9]+)", name)
        if m and name not in ("z1norm", "z2norm"):
            groups.setdefault(m.group(1), []).append(int(m.group(2)))
        else:
            single.append(name)
    order = {"e": 0, "de": 1, "s": 2, "ds": 3}
    parts = [
        f"{p}{min(ix)}..{p}{max(ix)}" if len(ix) > 1 else f"{p}{ix[0]}"
        for p, ix in sorted(groups.items(), key=lambda kv: (order.get(kv[0], 9), kv[0]))
    ]
    parts += sorted(single)
    parts.append("the names under 'constants'")
    return ", ".join(parts[:-1]) + " and " + parts[-1] if len(parts) > 1 else parts[0]


def _expression(
    text: str, variables: frozenset[str], ctx: Mapping[str, Any], what: str
) -> tuple[expr.Expression | None, str | None]:
    """Parse a spec expression that may use ``variables`` and the spec's constants.

    ``what`` names the expression in the message about an unknown name ("rho1 may use ...").
    Returns ``(expression, None)``, ``(None, message)``, or ``(None, None)`` when the text uses
    a constant that is itself invalid (that problem is reported at the constant).
    """
    consts: Mapping[str, float] = ctx.get("constants", {})
    bad: frozenset[str] = ctx.get("bad_constants", frozenset())
    try:
        e = expr.parse(text, allowed_names=None)
    except ExpressionError as exc:
        return None, str(exc)
    unknown = e.names - variables - set(consts) - bad
    if unknown:
        names = ", ".join(repr(u) for u in sorted(unknown))
        allowed = (f"{what} may use {_vocabulary(variables)}" if what != "a constant" else
                   "a constant may use only the constants defined above it")
        return None, f"unknown name{'s' if len(unknown) > 1 else ''} {names}: {allowed}"
    if e.names & bad:
        return None, None
    return e, None


def _evaluate(e: expr.Expression, env: Mapping[str, Any]) -> np.ndarray:
    return np.asarray(e(env), dtype=float)


def rho1_kinks(text: str, n: int, radius: float, constants: Mapping[str, float]) -> list[str]:
    """Where a rho1 expression may fail to be C¹ with a bounded second derivative on the
    operating set ||z|| <= ``radius`` (:func:`fjm_verify.interval.non_smooth` over the box
    |e_i|, |de_i| <= radius, z1norm in [0, radius]).

    u1 (23) is built from rho1 and du1/dt is part of z2; the paper takes rho1 C² (before
    (19)), the analysis uses C¹ with a bounded second derivative. A kink where alpha1 != 0
    makes du1/dt jump, an unbounded second derivative makes d2u1/dt2 (which rho2 must bound)
    unbounded. A kink of ||z1|| at z1 = 0 is harmless (alpha1 = 0 there, and alpha1 rho1^2
    stays C¹ with a bounded second derivative), so abs(z1norm), z1norm**1.5, max(z1norm, 0)
    pass.

    Parameters
    ----------
    text
        The rho1 expression.
    n
        Number of joints.
    radius
        The operating radius ``controller.region.operating.z_radius``.
    constants
        The spec's constants by name.

    Returns
    -------
    list of str
        One line per place; empty when none, or when a name is not known (reported at the
        expression or the constant).
    """
    box: dict[str, Any] = {name: (np.array([-radius]), np.array([radius]))
                           for name in rho_variables(n, "rho1")}
    box["z1norm"] = (np.array([0.0]), np.array([radius]))
    try:
        return interval.non_smooth(text, {**constants, **box}, harmless_zero="z1norm")
    except (ExpressionError, KeyError):
        return []
