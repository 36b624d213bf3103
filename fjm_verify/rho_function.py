"""Bounding functions as the controller evaluates them: ρ1(z1) and ρ2(z1, z2) of the spec
(an expression of the whitelist, or a polynomial in ‖z‖ or ‖z‖²), their values and exact
rates along a motion (forward mode), and their interval enclosures over boxes.

The compiled closed loop reads the same functions as postfix programs
(:func:`fjm_verify.expr.program`, :mod:`fjm_verify.control_kernel`).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from . import expr
from .spec import NormPolynomial, RhoExpression, RobotSpec

Array = NDArray[np.float64]




@dataclass(frozen=True)
class RhoFunction:
    """A bounding function rho(z): an expression, or a polynomial in ||z|| or ||z||².

    ``subsystem`` 1: a function of z1 (rho1); 2: of z = (z1, z2) (rho2).
    """

    kind: Literal["expression", "norm-polynomial", "norm2-polynomial"]
    """How :attr:`data` is read."""
    subsystem: int
    """1 for rho1(z1), 2 for rho2(z1, z2)."""
    data: tuple[float, ...] | str
    """Coefficients (c0, c1, ...) or the expression text."""
    n: int
    """Number of joints."""
    constants: tuple[tuple[str, float], ...] = ()
    """Spec constants available to an expression."""

    def __call__(self, z1: Array, z2: Array | None = None) -> Array:
        z1 = np.atleast_2d(z1)
        if self.kind == "expression":
            env = self._env(z1, z2)
            e = _parsed(str(self.data))
            return np.broadcast_to(np.asarray(e(env), dtype=float), z1.shape[:1]).copy()
        if self.subsystem == 1 or z2 is None:
            r2 = np.einsum("bi,bi->b", z1, z1)
        else:
            r2 = np.einsum("bi,bi->b", z1, z1) + np.einsum("bi,bi->b", z2, z2)
        coeffs = np.asarray(self.data, dtype=float)
        base = r2 if self.kind == "norm2-polynomial" else np.sqrt(r2)
        return np.polynomial.polynomial.polyval(base, coeffs)

    def rate(self, z1: Array, dz1: Array) -> tuple[Array, Array]:
        """ρ1(z1) and its rate of change when z1 moves at ``dz1``, exactly (forward mode):
        the directional derivative of the expression (:func:`fjm_verify.expr.directional`)
        or of the polynomial. ‖z1‖ moves at z1·ż1/‖z1‖, taken as 0 where z1 = 0 (the
        central difference's value there).

        Parameters
        ----------
        z1, dz1
            The point and its rate, shape (B, 2n) each.

        Returns
        -------
        tuple of ndarray
            (ρ1, ρ̇1), each of shape (B,).
        """
        z1, dz1 = np.atleast_2d(z1), np.atleast_2d(dz1)
        r2 = np.einsum("bi,bi->b", z1, z1)
        r1 = np.sqrt(r2)
        dr2 = 2.0 * np.einsum("bi,bi->b", z1, dz1)
        with np.errstate(divide="ignore", invalid="ignore"):
            dr1 = np.where(r1 > 0, 0.5 * dr2 / np.where(r1 > 0, r1, 1.0), 0.0)
        value = self(z1)
        if self.kind == "expression":
            n = self.n
            rates: dict[str, Any] = {"z1norm": dr1, "znorm": dr1}
            for i in range(n):
                rates[f"e{i + 1}"] = dz1[:, i]
                rates[f"de{i + 1}"] = dz1[:, n + i]
            _, d = expr.directional(str(self.data), self._env(z1, None), rates)
            return value, np.broadcast_to(np.asarray(d, dtype=float), z1.shape[:1]).copy()
        coeffs = np.asarray(self.data, dtype=float)
        square = self.kind == "norm2-polynomial"
        base, dbase = (r2, dr2) if square else (r1, dr1)
        slope = np.polynomial.polynomial.polyval(base, np.polynomial.polynomial.polyder(coeffs)) \
            if coeffs.size > 1 else np.zeros_like(base)
        return value, slope * dbase

    def _env(self, z1: Array, z2: Array | None) -> dict[str, Any]:
        n = self.n
        env: dict[str, Any] = dict(self.constants)
        for i in range(n):
            env[f"e{i + 1}"] = z1[:, i]
            env[f"de{i + 1}"] = z1[:, n + i]
        r1 = np.sqrt(np.einsum("bi,bi->b", z1, z1))
        env["z1norm"] = r1
        if z2 is not None:
            z2 = np.atleast_2d(z2)
            for i in range(n):
                env[f"s{i + 1}"] = z2[:, i]
                env[f"ds{i + 1}"] = z2[:, n + i]
            r2 = np.sqrt(np.einsum("bi,bi->b", z2, z2))
            env["z2norm"] = r2
            env["znorm"] = np.sqrt(r1**2 + r2**2)
        else:
            env["znorm"] = r1
        return env

    def enclose(self, lo: Array, hi: Array) -> tuple[Array, Array]:
        """An interval enclosure of ρ over boxes [lo, hi] (B, d) of z1 (d = 2n) or of
        z = (z1, z2) (d = 4n), sound in floating point (:mod:`fjm_verify.interval`).

        Parameters
        ----------
        lo, hi
            Lower and upper corners of the boxes, shape (B, 2n) (z1) or (B, 4n) (z = (z1, z2)).

        Returns
        -------
        tuple of ndarray
            (lower, upper) bounds of ρ on each box, each of shape (B,).
        """
        from . import interval

        n = self.n
        d = lo.shape[1]

        r1 = interval.norm(lo[:, : 2 * n], hi[:, : 2 * n])
        r = r1 if d == 2 * n else interval.norm(lo, hi)
        if self.kind != "expression":
            coeffs = np.asarray(self.data, dtype=float)
            if np.any(coeffs < 0):
                return interval._undefined(lo[:, 0])
            base = r if self.subsystem == 2 else r1
            if self.kind == "norm2-polynomial":
                base = interval._nonneg(interval._out(base[0] ** 2, base[1] ** 2))
            with np.errstate(over="ignore"):
                return interval._nonneg(interval._out(
                    np.polynomial.polynomial.polyval(base[0], coeffs),
                    np.polynomial.polynomial.polyval(base[1], coeffs)))
        env: dict[str, Any] = dict(self.constants)
        for i in range(n):
            env[f"e{i + 1}"] = (lo[:, i], hi[:, i])
            env[f"de{i + 1}"] = (lo[:, n + i], hi[:, n + i])
        env["z1norm"] = r1
        env["znorm"] = r
        if d > 2 * n:
            for i in range(n):
                env[f"s{i + 1}"] = (lo[:, 2 * n + i], hi[:, 2 * n + i])
                env[f"ds{i + 1}"] = (lo[:, 3 * n + i], hi[:, 3 * n + i])
            env["z2norm"] = interval.norm(lo[:, 2 * n:], hi[:, 2 * n:])
        return interval.enclose(str(self.data), env, lo.shape[0])

    def describe(self) -> str:
        if self.kind == "expression":
            return f"expression: {self.data}"
        var = "||z1||" if self.subsystem == 1 else "||z||"
        powers = 2 if self.kind == "norm2-polynomial" else 1
        terms = [f"{c:.6g}" + (f" {var}^{k * powers}" if k else "")
                 for k, c in enumerate(self.data) if c != 0]
        return " + ".join(terms) or "0"

    def as_dict(self) -> dict[str, Any]:
        return {"kind": self.kind, "subsystem": self.subsystem,
                "data": self.data if isinstance(self.data, str) else list(self.data),
                "text": self.describe()}


def rho_from_spec(spec: RobotSpec, which: int) -> RhoFunction | None:
    """The spec's rho1 (which=1) or rho2 (which=2); None when it is 'auto'.

    Parameters
    ----------
    spec
        The validated spec.
    which
        1 for ``controller.rho1``, 2 for ``controller.rho2``.

    Returns
    -------
    RhoFunction or None
        The bounding function as written in the spec; None when the spec says 'auto' (the
        pipeline fits one).
    """
    ctl = spec.doc.controller
    raw = ctl.rho1 if which == 1 else ctl.rho2
    consts = tuple(sorted(spec.constants.items()))
    if isinstance(raw, RhoExpression):
        return RhoFunction("expression", which, raw.expression, spec.n, consts)
    if isinstance(raw, NormPolynomial):
        return RhoFunction("norm-polynomial", which, tuple(raw.norm_polynomial), spec.n, consts)
    return None


@functools.lru_cache(maxsize=64)
def _parsed(text: str) -> expr.Expression:
    """A bounding function's expression, parsed once (it is evaluated in every right-hand
    side call of a simulation)."""
    return expr.parse(text)
