"""Interval enclosure of the link inertia matrix D(q, sigma) over boxes of q and sigma.

:func:`inertia_enclosure` runs the same chain computation as :mod:`fjm_verify.model`
(forward kinematics, body inertias about the base origin, composite inertias, then
D_kj = s_k . (I^C_j s_j)) in interval arithmetic: every quantity is a pair of arrays (lower,
upper), one entry per box, and every operation returns an interval that contains the exact
real result for every point of its operands' intervals, widened outward for rounding by
:func:`fjm_verify.interval._out` (one floating-point operation at a time, so that a sum with
cancellation is widened relative to each partial result, never to the cancelled total).
Constants that the float model rounds (cos and sin of a DH twist angle, a normalised axis, an
RPY rotation) are widened too, so the enclosure holds for the real-number model the spec
describes.

The enclosure is the natural interval extension: it over-estimates by an amount proportional
to the box width (the dependency effect), so it becomes tight as boxes shrink, which is what
the branch and bound of :mod:`fjm_verify.brackets` relies on.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .interval import SLACK, _cos, _out, _sin, product_out, sum_out
from .model import RobotModel, _Joint

Array = NDArray[np.float64]


@dataclass(frozen=True)
class I:  # noqa: E742 - the conventional name of an interval in this module
    """An interval array: ``lo <= x <= hi`` elementwise, batch (boxes) on the last axis."""

    lo: Array
    hi: Array

    @staticmethod
    def const(x: float, b: int) -> I:
        """A real constant the float model rounds: widened by its rounding.

        Parameters
        ----------
        x
            The constant.
        b
            Number of boxes.

        Returns
        -------
        I
            [x, x] for an integer x, else x widened outward by its rounding; arrays of shape (b,).
        """
        v = np.full(b, float(x))
        if float(x).is_integer():
            return I(v, v)
        return I(*_out(v, v))

    def __add__(self, o: I) -> I:
        return I(*sum_out(self.lo, self.hi, o.lo, o.hi))

    def __sub__(self, o: I) -> I:
        return I(*sum_out(self.lo, self.hi, -o.hi, -o.lo))

    def __neg__(self) -> I:
        return I(-self.hi, -self.lo)

    def __mul__(self, o: I) -> I:
        return I(*product_out(self.lo, self.hi, o.lo, o.hi))

    def scale(self, c: float) -> I:
        """Times an exact float c."""
        a, b = self.lo * c, self.hi * c
        return I(*_out(np.minimum(a, b), np.maximum(a, b)))

    def sin(self) -> I:
        # interval._sin finds the crests pi/2 + 2 k pi with the float 2 pi, off by about
        # 2.4e-16 |k| + an ulp of x: beyond |x| ~ 1e8 a real crest just inside [lo, hi] can
        # be missed by more than the result's widening covers. Widen the argument by an
        # absolute amount beyond that error first, as interval._cos does for its shift.
        err_lo = SLACK * (np.abs(self.lo) + math.pi)
        err_hi = SLACK * (np.abs(self.hi) + math.pi)
        return I(*_sin((self.lo - err_lo, self.hi + err_hi)))

    def cos(self) -> I:
        return I(*_cos((self.lo, self.hi)))

    def is_zero(self) -> bool:
        return bool(np.all(self.lo == 0.0) and np.all(self.hi == 0.0))


class J:
    """An interval with interval derivatives: value ``v`` and ``g[k]``, an enclosure of the
    derivative with respect to variable k over the same boxes (None: identically 0)."""

    __slots__ = ("g", "v")

    def __init__(self, v: I, g: list[I | None]) -> None:
        self.v = v
        self.g = g

    def __add__(self, o: J) -> J:
        return J(self.v + o.v, [_gadd(a, b) for a, b in zip(self.g, o.g, strict=True)])

    def __sub__(self, o: J) -> J:
        return J(self.v - o.v, [_gadd(a, None if b is None else -b)
                                for a, b in zip(self.g, o.g, strict=True)])

    def __neg__(self) -> J:
        return J(-self.v, [None if a is None else -a for a in self.g])

    def __mul__(self, o: J) -> J:
        g: list[I | None] = []
        for a, b in zip(self.g, o.g, strict=True):
            t1 = None if b is None else self.v * b
            t2 = None if a is None else a * o.v
            g.append(_gadd(t1, t2))
        return J(self.v * o.v, g)

    def sin(self) -> J:
        c = self.v.cos()
        return J(self.v.sin(), [None if a is None else c * a for a in self.g])

    def cos(self) -> J:
        s = -self.v.sin()
        return J(self.v.cos(), [None if a is None else s * a for a in self.g])

    def is_zero(self) -> bool:
        return self.v.is_zero() and all(a is None for a in self.g)


def _gadd(a: I | None, b: I | None) -> I | None:
    if a is None:
        return b
    if b is None:
        return a
    return a + b


Vec = list[Any]
Mat = list[list[Any]]


def _sum(terms: Sequence[Any]) -> Any:
    """Sum one addition at a time (each widened for its own rounding)."""
    out = terms[0]
    for t in terms[1:]:
        out = out + t
    return out


def _cross(a: Vec, b: Vec) -> Vec:
    return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]


def _dot(a: Vec, b: Vec) -> Any:
    return _sum([x * y for x, y in zip(a, b, strict=True)])


def _col(m: Mat, j: int) -> Vec:
    return [m[i][j] for i in range(3)]


def _from_cols(cols: Sequence[Vec]) -> Mat:
    return [[cols[j][i] for j in range(3)] for i in range(3)]


def _mat_vec(m: Mat, v: Vec) -> Vec:
    return [_sum([m[i][k] * v[k] for k in range(3)]) for i in range(3)]


def _vadd(a: Vec, b: Vec) -> Vec:
    return [x + y for x, y in zip(a, b, strict=True)]


def _vscale(v: Vec, s: Any) -> Vec:
    return [x * s for x in v]


_INERTIA_POS = {"xx": (0, 0), "yy": (1, 1), "zz": (2, 2), "xy": (0, 1), "xz": (0, 2),
                "yz": (1, 2)}

#: Absolute error allowed for each entry of a joint's RPY rotation matrix (model._rpy_matrix)
#: against the real matrix of the same angles: 64 u, about twice the bound (cos and sin within
#: an ulp each, two 3x3 float products).
_RPY_ERR = 64 * 2.0**-53


def inertia_enclosure(model: RobotModel, q: tuple[Array, Array],
                      params: Mapping[str, tuple[Array, Array]],
                      derivatives: Sequence[int | str] = ()
                      ) -> tuple[Array, Array, Array, Array]:
    """Enclosure of D(q, sigma) over ``b`` boxes, and of its derivatives.

    Parameters
    ----------
    model
        The model built from the spec (its chain description and nominal values).
    q
        (lower, upper) of the joint positions, each of shape (b, n).
    params
        Parameter name -> (lower, upper) of shape (b,); names not given take their nominal
        value (a point interval).
    derivatives
        Variables to differentiate with respect to: a joint index or a parameter name.

    Returns
    -------
    (lower, upper, d_lower, d_upper)
        lower, upper of shape (b, n, n): every D(q, sigma) with q and sigma in box k lies
        between lower[k] and upper[k] entrywise (symmetric by construction); d_lower,
        d_upper of shape (b, len(derivatives), n, n) enclose dD/dx over the box in the same
        way (forward-mode differentiation in interval arithmetic).
    """
    q_lo, q_hi = (np.asarray(a, dtype=float) for a in q)
    b, n = q_lo.shape
    nd = len(derivatives)
    one_i = I.const(1.0, b)

    def seed(name: int | str, value: I) -> J:
        g: list[I | None] = [None] * nd
        for k, v in enumerate(derivatives):
            if v == name:
                g[k] = one_i
        return J(value, g)

    def const(x: float, err: float = 0.0) -> J:
        if err:   # a float within err of the real constant
            v = np.full(b, float(x))
            return J(I(*_out(v - err, v + err)), [None] * nd)
        return J(I.const(x, b), [None] * nd)

    def par(name: str) -> J:
        if name in params:
            lo, hi = params[name]
            return seed(name, I(np.broadcast_to(np.asarray(lo, dtype=float), (b,)).copy(),
                                np.broadcast_to(np.asarray(hi, dtype=float), (b,)).copy()))
        return const(float(model.nominal[name]))

    qs = [seed(i, I(q_lo[:, i].copy(), q_hi[:, i].copy())) for i in range(n)]
    d = _chain_inertia(model._joints, qs, par, const)
    lo, hi = np.empty((b, n, n)), np.empty((b, n, n))
    dlo, dhi = np.zeros((b, nd, n, n)), np.zeros((b, nd, n, n))
    for (k, j), e in d.items():
        lo[:, k, j] = lo[:, j, k] = e.v.lo
        hi[:, k, j] = hi[:, j, k] = e.v.hi
        for t, g in enumerate(e.g):
            if g is not None:
                dlo[:, t, k, j] = dlo[:, t, j, k] = g.lo
                dhi[:, t, k, j] = dhi[:, t, j, k] = g.hi
    return lo, hi, dlo, dhi


def _chain_inertia(joints: Sequence[_Joint], qs: Sequence[J], par: Callable[[str], J],
                   const: Callable[..., J]) -> dict[tuple[int, int], J]:
    """D_kj (k <= j) by the chain computation of fjm_verify.model, on any number type with
    +, -, *, sin and cos."""
    n = len(qs)
    one, zero = const(1.0), const(0.0)
    rot: Mat = [[one if i == j else zero for j in range(3)] for i in range(3)]
    pos: Vec = [zero, zero, zero]
    twists: list[tuple[Vec, Vec]] = []
    bodies: list[tuple[J, Vec, Mat]] = []

    def mat_const(m: Mat, c: Array, err: float = 0.0) -> Mat:
        # a float matrix the model rounded (rotation, axis cross matrices): widened
        cc = [[const(float(c[i, j]), err) for j in range(3)] for i in range(3)]
        return [[_sum([m[i][k] * cc[k][j] for k in range(3)]) for j in range(3)]
                for i in range(3)]

    for i, jt in enumerate(joints):
        qi = qs[i]
        if jt.convention == "dh":
            z = _col(rot, 2)
            o = pos
            if jt.revolute:
                th = qi + const(jt.offset)
                dd = par(jt.d_name)
            else:
                th = const(jt.theta)
                dd = qi + const(jt.offset)
            ct, st = th.cos(), th.sin()
            x0, y0 = _col(rot, 0), _col(rot, 1)
            x1 = _vadd(_vscale(x0, ct), _vscale(y0, st))
            y1 = _vadd(_vscale(x0, -st), _vscale(y0, ct))
            # the model rounds cos(alpha), sin(alpha) of the spec's twist angle
            ca, sa = const(jt.cos_alpha), const(jt.sin_alpha)
            new_rot = _from_cols([x1, _vadd(_vscale(y1, ca), _vscale(z, sa)),
                                  _vadd(_vscale(y1, -sa), _vscale(z, ca))])
            new_pos = _vadd(_vadd(pos, _vscale(z, dd)), _vscale(x1, par(jt.a_name)))
        else:
            # The RPY matrix Rz Ry Rx is a float product of rounded cosines and sines: each
            # entry is within 12 u (|Rz| |Ry| |Rx|)_ij <= 34 u of the real one, absolutely (an
            # entry that cancels, e.g. cy sp sr - sy cr, has no relative accuracy at all).
            # The identity (no rpy) is exact.
            exact = bool(np.array_equal(jt.rot, np.eye(3)))
            rj = mat_const(rot, jt.rot, 0.0 if exact else _RPY_ERR)
            pj = _vadd(pos, _mat_vec(rot, [par(k) for k in jt.xyz_names])) \
                if jt.xyz_names else pos
            z = _mat_vec(rj, [const(float(jt.axis[k])) for k in range(3)])
            o = pj
            if jt.revolute:
                kx = mat_const(rj, jt.axis_cross)
                kx2 = mat_const(rj, jt.axis_cross2)
                sq, cq = qi.sin(), qi.cos()
                omc = one - cq
                new_rot = [[rj[r][c] + kx[r][c] * sq + kx2[r][c] * omc for c in range(3)]
                           for r in range(3)]
                new_pos = pj
            else:
                new_rot = rj
                new_pos = _vadd(pj, _vscale(z, qi))
        w: Vec = z if jt.revolute else [zero, zero, zero]
        v: Vec = _cross(o, z) if jt.revolute else z
        twists.append((w, v))
        m = par(jt.mass_name)
        c = _vadd(new_pos, _mat_vec(new_rot, [par(k) for k in jt.com_names]))
        iw: Mat = [[zero] * 3 for _ in range(3)]
        for key, (r_, c_) in _INERTIA_POS.items():
            val = par(jt.inertia_names[key])
            if val.is_zero():
                continue
            for a_ in range(3):
                for b_ in range(a_, 3):
                    outer = new_rot[a_][r_] * new_rot[b_][c_]
                    if r_ != c_:
                        outer = outer + new_rot[a_][c_] * new_rot[b_][r_]
                    iw[a_][b_] = iw[a_][b_] + val * outer
        for a_ in range(3):
            for b_ in range(a_):
                iw[a_][b_] = iw[b_][a_]
        cc = _dot(c, c)
        io = [[iw[a_][b_] + m * ((cc if a_ == b_ else zero) - c[a_] * c[b_])
               for b_ in range(3)] for a_ in range(3)]
        bodies.append((m, [m * ck for ck in c], io))
        rot, pos = new_rot, new_pos
    # composite inertias (suffix sums) and D_kj = s_k . (I^C_j s_j), k <= j
    composite: list[tuple[J, Vec, Mat]] = [bodies[-1]]
    mc, hc, ioc = bodies[-1]
    for k in range(n - 2, -1, -1):
        mk, hk, iok = bodies[k]
        mc = mc + mk
        hc = _vadd(hc, hk)
        ioc = [[ioc[r][c] + iok[r][c] for c in range(3)] for r in range(3)]
        composite.insert(0, (mc, hc, ioc))
    out: dict[tuple[int, int], J] = {}
    for j in range(n):
        mj, hj, ioj = composite[j]
        wj, vj = twists[j]
        ang = _vadd(_mat_vec(ioj, wj), _cross(hj, vj))
        lin = [mj * vj[r] - x for r, x in enumerate(_cross(hj, wj))]
        for k in range(j + 1):
            wk, vk = twists[k]
            out[(k, j)] = _dot(wk, ang) + _dot(vk, lin)
    return out


__all__ = ["inertia_enclosure"]
