"""The rigid-link dynamics compiled: D(q), C(q, q̇) q̇ + G(q) and q̈ in one kinematic pass.

The compiled twin of the numpy kernels of :mod:`fjm_verify.model` (which stay the reference:
``tests/test_dynamics_kernel.py`` holds the two to 1e-10 relative on random states of every
joint convention). The same base-frame spatial-vector formulation, one configuration at a
time in a loop over rows, with no temporary arrays per row:

* forward kinematics: each joint's unit twist s_k and each body's spatial inertia about the
  base origin (mass, first moment h = m c, rotational inertia I_O);
* D by the composite-rigid-body algorithm, D_kj = s_k · (I^C_j s_j) for k <= j;
* C q̇ + G by the recursive Newton-Euler algorithm with q̈ = 0 (the base accelerates by −g);
* q̈ = D⁻¹ (K (θ − q) − C q̇ − G) by a Cholesky factorisation of D.

Why compiled: the closed loop evaluates the model a dozen times per right-hand side call on
batches of a few hundred rows, where numpy's fixed cost per operation (about 200 operations per
evaluation) dominates; a loop over rows costs only the arithmetic.

Inputs are packed by :class:`fjm_verify.model.RobotModel`: ``kind`` (n,) joint kinds (see
:data:`DH_REVOLUTE` ...), ``const`` (n, :data:`N_CONST`) the geometry that is not a parameter,
``par`` (rows or 1, :data:`N_SLOTS` n + 3) the parameters per row (a single row broadcasts),
``q``, ``dq``, ``theta`` (rows or 1, n). Nothing here allocates per row; ``fastmath`` is off, so
results are reproducible bit for bit on one machine.

When numba cannot be imported (or ``FJM_VERIFY_COMPILED=0``), :data:`AVAILABLE` is False and
the model uses its numpy kernels; nothing else changes.
"""

from __future__ import annotations

import os
from typing import Any

import numpy as np

#: Joint kinds (``kind`` codes).
DH_REVOLUTE, DH_PRISMATIC, AXIS_REVOLUTE, AXIS_PRISMATIC = 0, 1, 2, 3

#: Columns of ``const`` per joint: cos α, sin α, θ (prismatic DH), offset, R (9, row-major),
#: axis (3), [axis]× (9), [axis]×² (9).
N_CONST = 34
#: Parameter slots per joint in ``par``: a, d, xyz (3), mass, com (3), Ixx, Iyy, Izz, Ixy, Ixz,
#: Iyz, stiffness; after the n joints come the 3 components of gravity.
N_SLOTS = 16
SLOT_NAMES = ("a", "d", "x", "y", "z", "mass", "cx", "cy", "cz", "ixx", "iyy", "izz", "ixy",
              "ixz", "iyz", "stiffness")

#: What :func:`evaluate` computes (``what`` bits): D, C q̇ + G, q̈, or D⁻¹ b for a given b
#: (passed as ``theta``, written to ``out_acc``), or Ḋ = dD/dt along q̇ (written to ``out_d``
#: in place of D).
WANT_D, WANT_BIAS, WANT_ACC, WANT_SOLVE, WANT_DDOT = 1, 2, 4, 8, 16

_ENV = "FJM_VERIFY_COMPILED"

try:  # pragma: no cover - exercised by whichever of the two the machine has
    if os.environ.get(_ENV, "1").strip() in ("0", "false", "no", "off"):
        raise ImportError(f"{_ENV}=0")
    import numba
    _njit: Any = numba.njit(cache=True, fastmath=False, nogil=True, boundscheck=False)
    AVAILABLE = True
    UNAVAILABLE_REASON = ""
except ImportError as exc:  # pragma: no cover
    AVAILABLE = False
    UNAVAILABLE_REASON = str(exc) or "numba is not installed"

    def _njit(f: Any) -> Any:
        return f


def kernel_array(a: Any, dtype: Any = np.float64) -> np.ndarray:
    """``a`` as a C-contiguous, writable array of ``dtype``: the one array type the kernels
    are compiled for.

    A read-only array (``np.broadcast_to``, a frozen result) would compile a second
    specialisation of a kernel beside the writable one. numba's on-disk cache, written by
    several processes at once (the run's second process, Dask workers, the test suite), can
    then pair one specialisation's index entry with the other's code, and every call reloads
    it: slow, and the memory grows until the process dies (seen in a suite run). One type per
    argument keeps concurrent writers writing the same entry.

    Parameters
    ----------
    a
        Any array-like.
    dtype
        The element type.

    Returns
    -------
    ndarray
        ``a`` itself when it is already such an array, else a copy.
    """
    out = np.ascontiguousarray(a, dtype=dtype)
    return out if out.flags.writeable else out.copy()


@_njit
def _cross3(a0: float, a1: float, a2: float, b0: float, b1: float, b2: float
            ) -> tuple[float, float, float]:
    return a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0


@_njit
def _kinematics(kind, const, p, q, s, mass, h, io, r, nr, rj):
    """Twists s (n, 6) and body inertias (mass (n,), h (n, 3), io (n, 3, 3)) about the base
    origin for one configuration q (n,) and parameter row p; r, nr, rj are 3x3 work arrays."""
    n = q.shape[0]
    for a in range(3):
        for b in range(3):
            r[a, b] = 1.0 if a == b else 0.0
    px, py, pz = 0.0, 0.0, 0.0
    for i in range(n):
        c = const[i]
        base = N_SLOTS * i
        qi = q[i]
        k = kind[i]
        if k == DH_REVOLUTE or k == DH_PRISMATIC:
            zx, zy, zz = r[0, 2], r[1, 2], r[2, 2]
            ox, oy, oz = px, py, pz
            if k == DH_REVOLUTE:
                th = qi + c[3]
                d = p[base + 1]
            else:
                th = c[2]
                d = qi + c[3]
            ct, st = np.cos(th), np.sin(th)
            ca, sa = c[0], c[1]
            av = p[base]
            for row in range(3):
                x1 = ct * r[row, 0] + st * r[row, 1]
                y1 = -st * r[row, 0] + ct * r[row, 1]
                z0 = r[row, 2]
                nr[row, 0] = x1
                nr[row, 1] = ca * y1 + sa * z0
                nr[row, 2] = -sa * y1 + ca * z0
            npx = px + d * zx + av * nr[0, 0]
            npy = py + d * zy + av * nr[1, 0]
            npz = pz + d * zz + av * nr[2, 0]
        else:
            # rj = R R_joint; the joint origin p + R xyz; the axis z = rj axis
            for a in range(3):
                for b in range(3):
                    rj[a, b] = (r[a, 0] * c[4 + b] + r[a, 1] * c[7 + b]
                                + r[a, 2] * c[10 + b])
            ox = px + r[0, 0] * p[base + 2] + r[0, 1] * p[base + 3] + r[0, 2] * p[base + 4]
            oy = py + r[1, 0] * p[base + 2] + r[1, 1] * p[base + 3] + r[1, 2] * p[base + 4]
            oz = pz + r[2, 0] * p[base + 2] + r[2, 1] * p[base + 3] + r[2, 2] * p[base + 4]
            zx = rj[0, 0] * c[13] + rj[0, 1] * c[14] + rj[0, 2] * c[15]
            zy = rj[1, 0] * c[13] + rj[1, 1] * c[14] + rj[1, 2] * c[15]
            zz = rj[2, 0] * c[13] + rj[2, 1] * c[14] + rj[2, 2] * c[15]
            if k == AXIS_REVOLUTE:
                sq, cq1 = np.sin(qi), 1.0 - np.cos(qi)
                for a in range(3):
                    for b in range(3):
                        kx = (rj[a, 0] * c[16 + b] + rj[a, 1] * c[19 + b]
                              + rj[a, 2] * c[22 + b])
                        kx2 = (rj[a, 0] * c[25 + b] + rj[a, 1] * c[28 + b]
                               + rj[a, 2] * c[31 + b])
                        nr[a, b] = rj[a, b] + sq * kx + cq1 * kx2
                npx, npy, npz = ox, oy, oz
            else:
                for a in range(3):
                    for b in range(3):
                        nr[a, b] = rj[a, b]
                npx, npy, npz = ox + qi * zx, oy + qi * zy, oz + qi * zz
        if k == DH_REVOLUTE or k == AXIS_REVOLUTE:
            s[i, 0], s[i, 1], s[i, 2] = zx, zy, zz
            s[i, 3], s[i, 4], s[i, 5] = _cross3(ox, oy, oz, zx, zy, zz)
        else:
            s[i, 0], s[i, 1], s[i, 2] = 0.0, 0.0, 0.0
            s[i, 3], s[i, 4], s[i, 5] = zx, zy, zz
        m = p[base + 5]
        ccx, ccy, ccz = p[base + 6], p[base + 7], p[base + 8]
        cx = npx + nr[0, 0] * ccx + nr[0, 1] * ccy + nr[0, 2] * ccz
        cy = npy + nr[1, 0] * ccx + nr[1, 1] * ccy + nr[1, 2] * ccz
        cz = npz + nr[2, 0] * ccx + nr[2, 1] * ccy + nr[2, 2] * ccz
        ixx, iyy, izz = p[base + 9], p[base + 10], p[base + 11]
        ixy, ixz, iyz = p[base + 12], p[base + 13], p[base + 14]
        cc = cx * cx + cy * cy + cz * cz
        cv = (cx, cy, cz)
        for a in range(3):
            for b in range(3):
                # (R Ic Rᵀ)_ab with Ic symmetric
                ra0, ra1, ra2 = nr[a, 0], nr[a, 1], nr[a, 2]
                rb0, rb1, rb2 = nr[b, 0], nr[b, 1], nr[b, 2]
                iw = (ixx * ra0 * rb0 + iyy * ra1 * rb1 + izz * ra2 * rb2
                      + ixy * (ra0 * rb1 + ra1 * rb0) + ixz * (ra0 * rb2 + ra2 * rb0)
                      + iyz * (ra1 * rb2 + ra2 * rb1))
                par = cc if a == b else 0.0
                io[i, a, b] = iw + m * (par - cv[a] * cv[b])
        h[i, 0], h[i, 1], h[i, 2] = m * cx, m * cy, m * cz
        mass[i] = m
        for a in range(3):
            for b in range(3):
                r[a, b] = nr[a, b]
        px, py, pz = npx, npy, npz


@_njit
def _apply(m, h, io, v, out):
    """Spatial inertia (m, h, I_O) times the motion vector v = (ω; v): (I_O ω + h × v ;
    m v − h × ω) into ``out`` (6,)."""
    w0, w1, w2, v0, v1, v2 = v[0], v[1], v[2], v[3], v[4], v[5]
    c0, c1, c2 = _cross3(h[0], h[1], h[2], v0, v1, v2)
    out[0] = io[0, 0] * w0 + io[0, 1] * w1 + io[0, 2] * w2 + c0
    out[1] = io[1, 0] * w0 + io[1, 1] * w1 + io[1, 2] * w2 + c1
    out[2] = io[2, 0] * w0 + io[2, 1] * w1 + io[2, 2] * w2 + c2
    d0, d1, d2 = _cross3(h[0], h[1], h[2], w0, w1, w2)
    out[3] = m * v0 - d0
    out[4] = m * v1 - d1
    out[5] = m * v2 - d2


@_njit
def _composite_inertia(s, mass, h, io, mc, hc, ioc, f, d):
    """Composite bodies k..n (suffix sums mc, hc, ioc), then D_kj = s_k · (I^C_j s_j) into
    ``d`` (both triangles); f (6,) is work space."""
    n = s.shape[0]
    for k in range(n - 1, -1, -1):
        mc[k] = mass[k] + (mc[k + 1] if k + 1 < n else 0.0)
        for a in range(3):
            hc[k, a] = h[k, a] + (hc[k + 1, a] if k + 1 < n else 0.0)
            for b in range(3):
                ioc[k, a, b] = io[k, a, b] + (ioc[k + 1, a, b] if k + 1 < n else 0.0)
    for j in range(n):
        _apply(mc[j], hc[j], ioc[j], s[j], f)
        for k in range(j + 1):
            v = 0.0
            for a in range(6):
                v += s[k, a] * f[a]
            d[k, j] = v
            d[j, k] = v


@_njit
def _cholesky(d):
    """D = L Lᵀ in place (the lower triangle of ``d`` becomes L); a pivot that is not
    positive gives NaN."""
    n = d.shape[0]
    for j in range(n):
        v = d[j, j]
        for k in range(j):
            v -= d[j, k] * d[j, k]
        if not v > 0.0:
            v = np.nan
        ljj = np.sqrt(v)
        d[j, j] = ljj
        for i in range(j + 1, n):
            w = d[i, j]
            for k in range(j):
                w -= d[i, k] * d[j, k]
            d[i, j] = w / ljj


@_njit
def _cholesky_solve(d, b, out, r):
    """out[r] = D⁻¹ b with L (the lower triangle of ``d``, :func:`_cholesky`): two
    triangular solves."""
    n = d.shape[0]
    for i in range(n):
        w = b[i]
        for k in range(i):
            w -= d[i, k] * out[r, k]
        out[r, i] = w / d[i, i]
    for i in range(n - 1, -1, -1):
        w = out[r, i]
        for k in range(i + 1, n):
            w -= d[k, i] * out[r, k]
        out[r, i] = w / d[i, i]


@_njit
def solve_with_rate(kind, const, par, q, dq, b, db, out_y, out_dy, out_d, out_ddot):
    """y = D⁻¹ b and its rate ẏ = D⁻¹ (ḃ − Ḋ y) along q̇ for every row, from one kinematic
    pass per row (what ``evaluate`` would give with two :data:`WANT_SOLVE` calls and one
    :data:`WANT_DDOT`, the same operations: the compiled u̇1's α̇1), and D and Ḋ when asked.

    Parameters
    ----------
    kind, const, par
        The chain and its parameter rows (as :func:`evaluate`).
    q, dq
        Joint positions and velocities, (rows or 1, n).
    b, db
        The right-hand side and its rate, (rows, n).
    out_y, out_dy
        y and ẏ, (rows, n).
    out_d, out_ddot
        D and Ḋ, (rows, n, n), or with 0 rows when not wanted.

    Returns
    -------
    None
        The results are written into the output arrays.
    """
    n = kind.shape[0]
    rows = out_y.shape[0]
    s = np.empty((n, 6))
    mass = np.empty(n)
    h = np.empty((n, 3))
    io = np.empty((n, 3, 3))
    mc = np.empty(n)
    hc = np.empty((n, 3))
    ioc = np.empty((n, 3, 3))
    f = np.empty(6)
    g6 = np.empty(6)
    tmp = np.empty(6)
    vel = np.empty((n, 6))
    sdot, hdc, iodc = np.empty((n, 6)), np.empty((n, 3)), np.empty((n, 3, 3))
    r3, nr3, rj3 = np.empty((3, 3)), np.empty((3, 3)), np.empty((3, 3))
    d = np.empty((n, n))
    rate = np.empty((1, n, n))
    rhs = np.empty(n)
    for r in range(rows):
        p = par[r if par.shape[0] > 1 else 0]
        _kinematics(kind, const, p, q[r if q.shape[0] > 1 else 0], s, mass, h, io, r3, nr3,
                    rj3)
        _composite_inertia(s, mass, h, io, mc, hc, ioc, f, d)
        _inertia_rate(s, mass, h, io, mc, hc, ioc, dq[r if dq.shape[0] > 1 else 0], vel,
                      sdot, hdc, iodc, f, g6, tmp, r3, rate, 0)
        if out_d.shape[0]:
            for i in range(n):
                for j in range(n):
                    out_d[r, i, j] = d[i, j]
                    out_ddot[r, i, j] = rate[0, i, j]
        _cholesky(d)
        for i in range(n):
            rhs[i] = b[r, i]
        _cholesky_solve(d, rhs, out_y, r)
        for i in range(n):
            v = 0.0
            for j in range(n):
                v += rate[0, i, j] * out_y[r, j]
            rhs[i] = db[r, i] - v
        _cholesky_solve(d, rhs, out_dy, r)


@_njit
def _inertia_rate(s, mass, h, io, mc, hc, ioc, dqr, vel, sdot, hdc, iodc, f, g, tmp, xm, out,
                  r):
    """Ḋ(q, q̇) of one row into ``out[r]``: D_kj = s_k · F_j (k <= j, F_j = I^C_j s_j), so
    Ḋ_kj = ṡ_k · F_j + s_k · Ḟ_j with ṡ_k = V_k × s_k and Ḟ_j = İ^C_j s_j + I^C_j ṡ_j, the
    body inertia rates İ_i = V_i ×* I_i − I_i V_i × summed over the subtree (as
    ``dynamics_numpy._coriolis_kernel`` computes Ḋ). vel, sdot (n, 6), hdc (n, 3),
    iodc (n, 3, 3), f, g, tmp (6,), xm (3, 3) are work space."""
    n = s.shape[0]
    for i in range(n):
        for a in range(6):
            vel[i, a] = (vel[i - 1, a] if i > 0 else 0.0) + s[i, a] * dqr[i]
        w0, w1, w2 = vel[i, 0], vel[i, 1], vel[i, 2]
        v0, v1, v2 = vel[i, 3], vel[i, 4], vel[i, 5]
        a0, a1, a2 = _cross3(w0, w1, w2, s[i, 0], s[i, 1], s[i, 2])
        b0, b1, b2 = _cross3(w0, w1, w2, s[i, 3], s[i, 4], s[i, 5])
        e0, e1, e2 = _cross3(v0, v1, v2, s[i, 0], s[i, 1], s[i, 2])
        sdot[i, 0], sdot[i, 1], sdot[i, 2] = a0, a1, a2
        sdot[i, 3], sdot[i, 4], sdot[i, 5] = b0 + e0, b1 + e1, b2 + e2
    # body rates (ḣ_i = m v + ω × h, İ_O = [ω]I + ([ω]I)ᵀ + 2 (v·h) E − h vᵀ − v hᵀ), summed
    # over bodies k..n
    for k in range(n - 1, -1, -1):
        w0, w1, w2 = vel[k, 0], vel[k, 1], vel[k, 2]
        v0, v1, v2 = vel[k, 3], vel[k, 4], vel[k, 5]
        c0, c1, c2 = _cross3(w0, w1, w2, h[k, 0], h[k, 1], h[k, 2])
        hv = (v0, v1, v2)
        hdc[k, 0] = mass[k] * v0 + c0 + (hdc[k + 1, 0] if k + 1 < n else 0.0)
        hdc[k, 1] = mass[k] * v1 + c1 + (hdc[k + 1, 1] if k + 1 < n else 0.0)
        hdc[k, 2] = mass[k] * v2 + c2 + (hdc[k + 1, 2] if k + 1 < n else 0.0)
        vh = v0 * h[k, 0] + v1 * h[k, 1] + v2 * h[k, 2]
        for b in range(3):      # column b of X = [ω] I_O
            xm[0, b], xm[1, b], xm[2, b] = _cross3(w0, w1, w2, io[k, 0, b], io[k, 1, b],
                                                   io[k, 2, b])
        for a in range(3):
            for b in range(3):
                val = xm[a, b] + xm[b, a] + (2.0 * vh if a == b else 0.0) \
                    - h[k, a] * hv[b] - hv[a] * h[k, b]
                iodc[k, a, b] = val + (iodc[k + 1, a, b] if k + 1 < n else 0.0)
    for j in range(n):
        _apply(mc[j], hc[j], ioc[j], s[j], f)                  # F_j
        _apply(mc[j], hc[j], ioc[j], sdot[j], g)               # I^C_j ṡ_j
        _apply(0.0, hdc[j], iodc[j], s[j], tmp)                # İ^C_j s_j
        for a in range(6):
            g[a] += tmp[a]                                     # Ḟ_j
        for k in range(j + 1):
            v = 0.0
            for a in range(6):
                v += sdot[k, a] * f[a]
            w = 0.0
            for a in range(6):
                w += s[k, a] * g[a]
            out[r, k, j] = v + w
            out[r, j, k] = v + w


@_njit
def evaluate(what, kind, const, par, q, dq, theta, out_d, out_bias, out_acc):
    """D, C q̇ + G and/or q̈ as ``what`` asks, row by row, into the output arrays.

    Parameters
    ----------
    what
        Bits :data:`WANT_D`, :data:`WANT_BIAS`, :data:`WANT_ACC` or :data:`WANT_SOLVE`, or
        :data:`WANT_DDOT` (Ḋ along ``dq`` into ``out_d``; not with :data:`WANT_D`).
    kind
        Joint kinds, shape (n,) int64.
    const
        Constant geometry per joint, shape (n, :data:`N_CONST`).
    par
        Parameter rows, shape (rows or 1, :data:`N_SLOTS` n + 3); one row broadcasts.
    q, dq, theta
        Joint positions, velocities and motor positions, shape (rows or 1, n) each (dq and
        theta are read only for the quantities that need them); with :data:`WANT_SOLVE`,
        ``theta`` is the right-hand side b of D x = b.
    out_d, out_bias, out_acc
        D (rows, n, n) [kg m²], C q̇ + G (rows, n) [N m] and q̈ (or D⁻¹ b) (rows, n); the
        ones not asked for may have 0 rows. A D that is not positive definite gives NaN.

    Returns
    -------
    None
        The results are written into the output arrays.
    """
    n = kind.shape[0]
    rows = out_d.shape[0] if what & (WANT_D | WANT_DDOT) else (
        out_bias.shape[0] if what & WANT_BIAS else out_acc.shape[0])
    solve_given = (what & WANT_SOLVE) != 0
    s = np.empty((n, 6))
    mass = np.empty(n)
    h = np.empty((n, 3))
    io = np.empty((n, 3, 3))
    mc = np.empty(n)
    hc = np.empty((n, 3))
    ioc = np.empty((n, 3, 3))
    f = np.empty(6)
    vel = np.empty((n, 6))
    acc = np.empty((n, 6))
    force = np.zeros((n, 6))
    tmp = np.empty(6)
    tot = np.empty(6)
    r3, nr3, rj3 = np.empty((3, 3)), np.empty((3, 3)), np.empty((3, 3))
    d = np.empty((n, n))
    bias = np.empty(n)
    rhs = np.empty(n)
    need_d = (what & (WANT_D | WANT_ACC | WANT_SOLVE | WANT_DDOT)) != 0
    if what & WANT_DDOT:
        sdot, hdc, iodc = np.empty((n, 6)), np.empty((n, 3)), np.empty((n, 3, 3))
        g6 = np.empty(6)
    else:
        sdot, hdc, iodc = np.empty((0, 6)), np.empty((0, 3)), np.empty((0, 3, 3))
        g6 = np.empty(0)
    need_bias = (what & (WANT_BIAS | WANT_ACC)) != 0
    for r in range(rows):
        p = par[r if par.shape[0] > 1 else 0]
        qr = q[r if q.shape[0] > 1 else 0]
        _kinematics(kind, const, p, qr, s, mass, h, io, r3, nr3, rj3)
        if need_d:
            _composite_inertia(s, mass, h, io, mc, hc, ioc, f, d)
        if what & WANT_DDOT:
            _inertia_rate(s, mass, h, io, mc, hc, ioc, dq[r if dq.shape[0] > 1 else 0], vel,
                          sdot, hdc, iodc, f, g6, tmp, r3, out_d, r)
        if need_bias:
            dqr = dq[r if dq.shape[0] > 1 else 0]
            g0, g1, g2 = p[N_SLOTS * n], p[N_SLOTS * n + 1], p[N_SLOTS * n + 2]
            for i in range(n):
                # V_i = V_{i-1} + s_i q̇_i; A_i = A_{i-1} + (V_i × s_i) q̇_i; A_0 = (0; −g)
                for a in range(6):
                    vel[i, a] = (vel[i - 1, a] if i > 0 else 0.0) + s[i, a] * dqr[i]
                w0, w1, w2 = vel[i, 0], vel[i, 1], vel[i, 2]
                v0, v1, v2 = vel[i, 3], vel[i, 4], vel[i, 5]
                s0, s1, s2, s3, s4, s5 = s[i, 0], s[i, 1], s[i, 2], s[i, 3], s[i, 4], s[i, 5]
                a0, a1, a2 = _cross3(w0, w1, w2, s0, s1, s2)
                b0, b1, b2 = _cross3(w0, w1, w2, s3, s4, s5)
                e0, e1, e2 = _cross3(v0, v1, v2, s0, s1, s2)
                sd = (a0, a1, a2, b0 + e0, b1 + e1, b2 + e2)
                for a in range(6):
                    prev = acc[i - 1, a] if i > 0 else (0.0, 0.0, 0.0, -g0, -g1, -g2)[a]
                    acc[i, a] = prev + sd[a] * dqr[i]
                # f_i = I_i A_i + V_i ×* (I_i V_i)
                _apply(mass[i], h[i], io[i], vel[i], tmp)
                _apply(mass[i], h[i], io[i], acc[i], f)
                n0, n1, n2 = _cross3(w0, w1, w2, tmp[0], tmp[1], tmp[2])
                m0, m1, m2 = _cross3(v0, v1, v2, tmp[3], tmp[4], tmp[5])
                l0, l1, l2 = _cross3(w0, w1, w2, tmp[3], tmp[4], tmp[5])
                force[i, 0] = f[0] + n0 + m0
                force[i, 1] = f[1] + n1 + m1
                force[i, 2] = f[2] + n2 + m2
                force[i, 3] = f[3] + l0
                force[i, 4] = f[4] + l1
                force[i, 5] = f[5] + l2
            tot[:] = 0.0
            for k in range(n - 1, -1, -1):
                v = 0.0
                for a in range(6):
                    tot[a] += force[k, a]
                    v += s[k, a] * tot[a]
                bias[k] = v
        if what & WANT_D:
            for a in range(n):
                for b in range(n):
                    out_d[r, a, b] = d[a, b]
        if what & WANT_BIAS:
            for a in range(n):
                out_bias[r, a] = bias[a]
        if what & (WANT_ACC | WANT_SOLVE):
            th = theta[r if theta.shape[0] > 1 else 0]
            qr2 = q[r if q.shape[0] > 1 else 0]
            _cholesky(d)
            for i in range(n):
                if solve_given:
                    rhs[i] = th[i]
                else:
                    rhs[i] = p[N_SLOTS * i + 15] * (th[i] - qr2[i]) - bias[i]
            _cholesky_solve(d, rhs, out_acc, r)
