"""The closed loop compiled: q̈, u and θ̈ of every row in one pass, for the robust controller
and for the feedback-linearisation baseline (:func:`feedback_linearisation`).

The compiled twin of :meth:`fjm_verify.simulate.closedloop.ClosedLoop.evaluate` for a
:class:`~fjm_verify.control.RobustController`, robust-only or computed torque + robust (the
numpy path stays the reference and the fallback; ``tests/test_control_kernel.py`` holds the
two together on random states). Per row, with the dynamics of
:mod:`fjm_verify.dynamics_kernel`, the same arithmetic as the numpy controller:

* q̈ = D⁻¹ (K (θ − q) − C q̇ − G) at the row's true parameters;
* the link acceleration the controller has: that q̈ (``measured``) or its nominal model's;
* u1 (23) = −ρ1 sin(π μ/2ε1) inside the layer, −ρ1 sign(μ) outside, μ = α1 ρ1,
  α1 = K̄ D̄⁻¹ (P1 z1)_lower (computed torque: minus h̄1), and its exact rate u̇1 by forward
  mode (ρ̇1 by :func:`run_program_rate`, Ḋ̄ by the dynamics kernel; as
  :meth:`RobustController.u1_and_rate`);
* u (36) from z2 = (θ − u1, θ̇ − u̇1) and ρ2 (computed torque: minus h̄2, with the nominal
  model's q̈, its jerk and ü1 as :func:`fjm_verify.control.h2_nominal` computes them: ü1 a
  central difference of the exact u̇1);
* θ̈ = J⁻¹ (u − K (θ − q)).

The bounding functions ρ1, ρ2 are postfix programs of :func:`fjm_verify.expr.program` (the
spec's expression as data, never as code), evaluated by :func:`run_program`; a polynomial in
‖z‖ or ‖z‖² is such a program too. Division by zero and the like follow IEEE arithmetic
(numba's ``error_model="numpy"``), as numpy does.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from . import dynamics_kernel as dk
from .expr import OP_FUNCTIONS

AVAILABLE = dk.AVAILABLE

if AVAILABLE:  # pragma: no cover - the machine has numba or not
    import numba

    _njit: Any = numba.njit(cache=True, fastmath=False, nogil=True, error_model="numpy")
else:  # pragma: no cover
    def _njit(f: Any) -> Any:
        return f

_SIN, _COS, _TAN, _EXP, _LOG, _SQRT = (OP_FUNCTIONS[k] for k in
                                       ("sin", "cos", "tan", "exp", "log", "sqrt"))
_ABS, _TANH, _ATAN, _SIGN, _MIN, _MAX = (OP_FUNCTIONS[k] for k in
                                         ("abs", "tanh", "atan", "sign", "min", "max"))


@_njit
def run_program(codes, args, values, stack):
    """Evaluate a postfix program of :func:`fjm_verify.expr.program` on ``values``.

    Parameters
    ----------
    codes, args
        The program (opcodes and their arguments).
    values
        The variables, by the program's indices.
    stack
        Work space at least as long as the program.

    Returns
    -------
    float
        The value (NaN where numpy gives NaN).
    """
    top = 0
    for i in range(codes.shape[0]):
        op = codes[i]
        if op == 0:
            stack[top] = args[i]
            top += 1
        elif op == 1:
            stack[top] = values[int(args[i])]
            top += 1
        elif op <= 6:
            b = stack[top - 1]
            a = stack[top - 2]
            top -= 1
            if op == 2:
                stack[top - 1] = a + b
            elif op == 3:
                stack[top - 1] = a - b
            elif op == 4:
                stack[top - 1] = a * b
            elif op == 5:
                stack[top - 1] = a / b
            elif b == 2.0:
                stack[top - 1] = a * a         # what numpy's power does for a square
            else:
                stack[top - 1] = np.power(a, b)
        elif op == 7:
            stack[top - 1] = -stack[top - 1]
        elif op == _MIN or op == _MAX:
            b = stack[top - 1]
            a = stack[top - 2]
            top -= 1
            if a != a or b != b:
                stack[top - 1] = np.nan
            elif op == _MIN:
                stack[top - 1] = a if a <= b else b
            else:
                stack[top - 1] = a if a >= b else b
        else:
            a = stack[top - 1]
            if op == _SIN:
                r = np.sin(a)
            elif op == _COS:
                r = np.cos(a)
            elif op == _TAN:
                r = np.tan(a)
            elif op == _EXP:
                r = np.exp(a)
            elif op == _LOG:
                r = np.log(a)
            elif op == _SQRT:
                r = np.sqrt(a)
            elif op == _ABS:
                r = np.abs(a)
            elif op == _TANH:
                r = np.tanh(a)
            elif op == _ATAN:
                r = np.arctan(a)
            else:
                r = np.sign(a)
            stack[top - 1] = r
    return stack[0]


@_njit
def run_program_rate(codes, args, values, rates, stack, dstack):
    """:func:`run_program` and the derivative along ``rates`` (the rate of each variable),
    by forward mode: the rules of :func:`fjm_verify.expr.directional`, in its order, where
    a function of an argument that does not move does not move.

    Parameters
    ----------
    codes, args
        The program.
    values, rates
        The variables and their rates, by the program's indices.
    stack, dstack
        Work space at least as long as the program.

    Returns
    -------
    tuple of float
        (value, rate).
    """
    top = 0
    for i in range(codes.shape[0]):
        op = codes[i]
        if op == 0:
            stack[top] = args[i]
            dstack[top] = 0.0
            top += 1
        elif op == 1:
            stack[top] = values[int(args[i])]
            dstack[top] = rates[int(args[i])]
            top += 1
        elif op <= 6:
            b, db = stack[top - 1], dstack[top - 1]
            a, da = stack[top - 2], dstack[top - 2]
            top -= 1
            if op == 2:
                v, d = a + b, da + db
            elif op == 3:
                v, d = a - b, da - db
            elif op == 4:
                v, d = a * b, da * b + a * db
            elif op == 5:
                v, d = a / b, (da * b - a * db) / b ** 2
            else:
                v = a * a if b == 2.0 else np.power(a, b)
                d = 0.0 if (da == 0 or b == 0.0) else b * np.power(a, b - 1.0) * da
                d = d + (0.0 if db == 0 else np.power(a, b) * np.log(a) * db)
            stack[top - 1] = v
            dstack[top - 1] = d
        elif op == 7:
            stack[top - 1] = -stack[top - 1]
            dstack[top - 1] = -dstack[top - 1]
        elif op == _MIN or op == _MAX:
            b, db = stack[top - 1], dstack[top - 1]
            a, da = stack[top - 2], dstack[top - 2]
            top -= 1
            if a != a or b != b:
                v = np.nan
            elif op == _MIN:
                v = a if a <= b else b
            else:
                v = a if a >= b else b
            if op == _MIN:
                d = da if a <= b else db
            else:
                d = da if a >= b else db
            stack[top - 1] = v
            dstack[top - 1] = 0.0 if (da == 0 and db == 0) else d
        else:
            a, da = stack[top - 1], dstack[top - 1]
            if op == _SIN:
                r, d = np.sin(a), np.cos(a) * da
            elif op == _COS:
                r, d = np.cos(a), -np.sin(a) * da
            elif op == _TAN:
                r, d = np.tan(a), da / np.cos(a) ** 2
            elif op == _EXP:
                r = np.exp(a)
                d = r * da
            elif op == _LOG:
                r, d = np.log(a), da / a
            elif op == _SQRT:
                r = np.sqrt(a)
                d = da / (2 * r)
            elif op == _ABS:
                r, d = np.abs(a), np.sign(a) * da
            elif op == _TANH:
                r = np.tanh(a)
                d = (1 - r ** 2) * da
            elif op == _ATAN:
                r, d = np.arctan(a), da / (1 + a ** 2)
            else:
                r, d = np.sign(a), 0.0 * da
            stack[top - 1] = r
            dstack[top - 1] = 0.0 if da == 0 else d
    return stack[0], dstack[0]


@_njit
def _fill_rates(z1, dz1, n, env, rates):
    """The rates of the values of :func:`_fill_env` (``env`` filled for z1 alone) when z1
    moves at dz1: ė_i, ḋe_i, d‖z1‖/dt = z1·ż1/‖z1‖ (0 at z1 = 0), 0 for z2's entries."""
    s = 0.0
    for i in range(2 * n):
        s += z1[i] * dz1[i]
    for i in range(n):
        rates[i] = dz1[i]
        rates[n + i] = dz1[n + i]
    r1 = env[2 * n]
    dr2 = 2.0 * s
    dr1 = 0.5 * dr2 / r1 if r1 > 0 else 0.0
    rates[2 * n] = dr1
    for i in range(2 * n):
        rates[2 * n + 1 + i] = 0.0
    rates[4 * n + 1] = 0.0
    rates[4 * n + 2] = dr1
    # Σ z_i² that underflowed to 0 does not move (as ‖z1‖ there): the norm polynomials'
    # sqrt of it would otherwise move at dr2 / 0
    rates[4 * n + 3] = dr2 if r1 > 0 else 0.0


@_njit
def _fill_env(z1, z2, n, env, with_z2):
    """The values a bounding function's program reads: e_i, de_i, ‖z1‖, s_i, ds_i, ‖z2‖,
    ‖z‖, and Σ z_i² (the polynomials' base), in :data:`ENV_NAMES` order."""
    s1 = 0.0
    for i in range(2 * n):
        s1 += z1[i] * z1[i]
    for i in range(n):
        env[i] = z1[i]
        env[n + i] = z1[n + i]
    r1 = np.sqrt(s1)
    env[2 * n] = r1
    if with_z2:
        s2 = 0.0
        for i in range(2 * n):
            s2 += z2[i] * z2[i]
        for i in range(n):
            env[2 * n + 1 + i] = z2[i]
            env[3 * n + 1 + i] = z2[n + i]
        r2 = np.sqrt(s2)
        env[4 * n + 1] = r2
        env[4 * n + 2] = np.sqrt(r1 ** 2 + r2 ** 2)
        env[4 * n + 3] = s1 + s2
    else:
        for i in range(2 * n):
            env[2 * n + 1 + i] = 0.0
        env[4 * n + 1] = 0.0
        env[4 * n + 2] = r1
        env[4 * n + 3] = s1


def env_names(n: int) -> tuple[str, ...]:
    """Names of the values a bounding function's program may read, by index (n joints).

    Parameters
    ----------
    n
        Number of joints.

    Returns
    -------
    tuple of str
        e1..en, de1..den, z1norm, s1..sn, ds1..dsn, z2norm, znorm, and the internal name
        ``__r2`` (Σ z_i², the base of the norm polynomials).
    """
    return (tuple(f"e{i + 1}" for i in range(n)) + tuple(f"de{i + 1}" for i in range(n))
            + ("z1norm",) + tuple(f"s{i + 1}" for i in range(n))
            + tuple(f"ds{i + 1}" for i in range(n)) + ("z2norm", "znorm", "__r2"))


@_njit
def _u1_finish(q, qd, dq, ddq, p1, kbar, eps1, code1, arg1, kind, const, pc, out, out_rate,
               ct, l11, l21, step1):
    """u1 (23) and its exact rate u̇1 along (q̇, q̈) for every row, into ``out`` and
    ``out_rate``, as RobustController.u1_and_rate computes them: ρ1, ρ̇1 (forward mode),
    y = D̄⁻¹ (P1 z1)_lower and ẏ = D̄⁻¹ ((P1 ż1)_lower − Ḋ̄ y) by batched solves, the chain
    rule through the unit-vector law; with ``ct`` (computed torque + robust) minus h̄1 =
    K̄⁻¹ (D̄ (L11 e + L21 q̇) − C̄ q̇ − Ḡ − K̄ q) and its rate (the rate of C̄ q̇ + Ḡ a
    central difference at relative step ``step1``), as RobustController.h1_nominal."""
    rows, n = q.shape
    z1 = np.empty(2 * n)
    dz1 = np.empty(2 * n)
    env = np.empty(4 * n + 4)
    rates = np.empty(4 * n + 4)
    stack = np.empty(code1.shape[0] + 1)
    dstack = np.empty(code1.shape[0] + 1)
    rho = np.empty(rows)
    drho = np.empty(rows)
    w = np.empty((rows, n))
    dw = np.empty((rows, n))
    for r in range(rows):
        for i in range(n):
            z1[i] = q[r, i] - qd[i]
            z1[n + i] = dq[r, i]
            dz1[i] = dq[r, i]
            dz1[n + i] = ddq[r, i]
        _fill_env(z1, z1, n, env, False)
        _fill_rates(z1, dz1, n, env, rates)
        rho[r], drho[r] = run_program_rate(code1, arg1, env, rates, stack, dstack)
        for i in range(n):
            s = 0.0
            ds = 0.0
            for j in range(2 * n):
                s += p1[n + i, j] * z1[j]
                ds += p1[n + i, j] * dz1[j]
            w[r, i] = s
            dw[r, i] = ds
    none3 = np.empty((0, n, n))
    none2 = np.empty((0, n))
    y = np.empty((rows, n))
    dy = np.empty((rows, n))
    m = rows if ct else 0
    d = np.empty((m, n, n))
    ddbar = np.empty((m, n, n))
    # D̄ y = w, D̄ ẏ = ẇ − Ḋ̄ y (and D̄, Ḋ̄ for h̄1), one kinematic pass per row
    dk.solve_with_rate(kind, const, pc, q, dq, w, dw, y, dy, d, ddbar)
    half_pi = 0.5 * np.pi
    for r in range(rows):
        for i in range(n):
            x = kbar[i] * y[r, i] * rho[r] / eps1
            dx = kbar[i] * (dy[r, i] * rho[r] + y[r, i] * drho[r]) / eps1
            if abs(x) <= 1.0:
                phase = half_pi * x
                out[r, i] = -np.sin(phase) * rho[r]
                out_rate[r, i] = -(np.cos(phase) * half_pi * dx * rho[r]
                                   + np.sin(phase) * drho[r])
            else:
                out[r, i] = -np.sign(x) * rho[r]
                out_rate[r, i] = -(np.sign(x) * drho[r])
    if not ct:
        return
    bias = np.empty((rows, n))
    dk.evaluate(dk.WANT_BIAS, kind, const, pc, q, dq, q, none3, bias, none2)
    # the rate of C̄ q̇ + Ḡ: a central difference along (q̇, q̈) (control._step's steps)
    pq = np.empty((2 * rows, n))
    pv = np.empty((2 * rows, n))
    hs = np.empty(rows)
    for r in range(rows):
        h = _rel_step(step1, r, q, dq, q, dq, ddq, dq, 2)
        hs[r] = h
        for i in range(n):
            pq[r, i] = q[r, i] + h * dq[r, i]
            pv[r, i] = dq[r, i] + h * ddq[r, i]
            pq[rows + r, i] = q[r, i] - h * dq[r, i]
            pv[rows + r, i] = dq[r, i] - h * ddq[r, i]
    pb = np.empty((2 * rows, n))
    dk.evaluate(dk.WANT_BIAS, kind, const, pc, pq, pv, pq, none3, pb, none2)
    p = pc[0]
    a = np.empty(n)
    da = np.empty(n)
    for r in range(rows):
        for j in range(n):
            a[j] = l11[j] * (q[r, j] - qd[j]) + l21[j] * dq[r, j]
            da[j] = l11[j] * dq[r, j] + l21[j] * ddq[r, j]
        for i in range(n):
            k = p[dk.N_SLOTS * i + 15]
            s0 = 0.0
            s1 = 0.0
            s2 = 0.0
            for j in range(n):
                s0 += d[r, i, j] * a[j]
                s1 += ddbar[r, i, j] * a[j]
                s2 += d[r, i, j] * da[j]
            out[r, i] = out[r, i] - (s0 - bias[r, i] - k * q[r, i]) / kbar[i]
            dbias = (pb[r, i] - pb[rows + r, i]) / (2.0 * hs[r])
            out_rate[r, i] = out_rate[r, i] - (s1 + s2 - dbias - k * dq[r, i]) / kbar[i]


@_njit
def _u1_with_rate(q, qd, dq, ddq, p1, kbar, eps1, code1, arg1, kind, const, pc, out,
                  out_rate, ct, l11, l21, step1):
    """:func:`_u1_finish`, then, in the rows where the exact rate is not finite while u1 is
    (a point where ρ1 is not differentiable), the central difference of u1 along (q̇, q̈) at
    the steps of ``control._step`` (RobustController.u1_and_rate's fallback)."""
    rows, n = q.shape
    _u1_finish(q, qd, dq, ddq, p1, kbar, eps1, code1, arg1, kind, const, pc, out, out_rate,
               ct, l11, l21, step1)
    bad = np.zeros(rows, dtype=np.bool_)
    count = 0
    for r in range(rows):
        rate_ok = True
        value_ok = True
        for i in range(n):
            if not np.isfinite(out_rate[r, i]):
                rate_ok = False
            if not np.isfinite(out[r, i]):
                value_ok = False
        if value_ok and not rate_ok:
            bad[r] = True
            count += 1
    if count == 0:
        return
    pq = np.empty((2 * count, n))
    pv = np.empty((2 * count, n))
    pa = np.empty((2 * count, n))
    hs = np.empty(count)
    which = np.empty(count, dtype=np.int64)
    k = 0
    for r in range(rows):
        if not bad[r]:
            continue
        h = _rel_step(step1, r, q, dq, q, dq, ddq, dq, 2)
        hs[k] = h
        which[k] = r
        for i in range(n):
            pq[k, i] = q[r, i] + h * dq[r, i]
            pv[k, i] = dq[r, i] + h * ddq[r, i]
            pq[count + k, i] = q[r, i] - h * dq[r, i]
            pv[count + k, i] = dq[r, i] - h * ddq[r, i]
            pa[k, i] = ddq[r, i]
            pa[count + k, i] = ddq[r, i]
        k += 1
    values = np.empty((2 * count, n))
    _u1_finish(pq, qd, pv, pa, p1, kbar, eps1, code1, arg1, kind, const, pc, values,
               np.empty((2 * count, n)), ct, l11, l21, step1)
    for k in range(count):
        for i in range(n):
            out_rate[which[k], i] = (values[k, i] - values[count + k, i]) / (2.0 * hs[k])


@_njit
def _rel_step(rel, r, xa, xb, xc, va, vb, vc, parts):
    """The step of ``control._step`` for row r: rel (1 + ‖x‖) / max(‖v‖, 1) with
    x = (xa, xb[, xc]) and v = (va, vb[, vc]) (``parts`` 2 or 3), summed in numpy's order."""
    n = xa.shape[1]
    xn = 0.0
    vn = 0.0
    for i in range(n):
        xn += xa[r, i] * xa[r, i]
        vn += va[r, i] * va[r, i]
    for i in range(n):
        xn += xb[r, i] * xb[r, i]
        vn += vb[r, i] * vb[r, i]
    if parts == 3:
        for i in range(n):
            xn += xc[r, i] * xc[r, i]
            vn += vc[r, i] * vc[r, i]
    return rel * (1.0 + np.sqrt(xn)) / max(np.sqrt(vn), 1.0)


@_njit
def robust(kind, const, par_true, par_ctrl, par_info, measured, x, jdiag, qd, p1, p2, kbar,
           jbar, eps1, eps2, code1, arg1, code2, arg2, step1, ct, gains, step2, out_ddq,
           out_ddth, out_u):
    """q̈, θ̈ and u of the closed loop for every row of ``x``: the robust-only structure, or
    with ``ct`` computed torque + robust (u1 − h̄1 and u − h̄2 as RobustController.u).

    Parameters
    ----------
    kind, const
        The chain (:mod:`fjm_verify.dynamics_kernel`).
    par_true
        The true parameters per row, (rows or 1, slots).
    par_ctrl
        The controller's nominal parameters (D̄ of α1), (1, slots).
    par_info
        The parameters of the controller's acceleration estimate, (1, slots).
    measured
        True: the controller has the true q̈; False: its nominal model's estimate.
    x
        States (q, q̇, θ, θ̇), (rows, 4n).
    jdiag
        True rotor inertias per row, (rows or 1, n).
    qd, p1, p2, kbar, jbar, eps1, eps2
        The controller: setpoint, Lyapunov matrices, nominal K̄, J̄, boundary layers.
    code1, arg1, code2, arg2
        ρ1 and ρ2 as programs over :func:`env_names`.
    step1
        Relative step of the central differences of smooth model terms (with ``ct``: the
        nominal jerk q⃛ and the rate of C̄ q̇ + Ḡ; ``control.STEP1``).
    ct
        The computed-torque + robust structure.
    gains
        L11, L21, L12, L22 as the rows of a (4, n) array (read with ``ct``).
    step2
        Relative step of ü1's central difference of the exact u̇1 (``control.STEP2``;
        with ``ct``).
    out_ddq, out_ddth, out_u
        q̈, θ̈ and u, (rows, n) each.

    Returns
    -------
    None
        The results are written into the output arrays.
    """
    rows = x.shape[0]
    n = kind.shape[0]
    q = np.ascontiguousarray(x[:, :n])
    dq = np.ascontiguousarray(x[:, n:2 * n])
    th = np.ascontiguousarray(x[:, 2 * n:3 * n])
    none3 = np.empty((0, n, n))
    none2 = np.empty((0, n))
    dk.evaluate(dk.WANT_ACC, kind, const, par_true, q, dq, th, none3, none2, out_ddq)
    if measured:
        acc = out_ddq
    else:
        acc = np.empty((rows, n))
        dk.evaluate(dk.WANT_ACC, kind, const, par_info, q, dq, th, none3, none2, acc)
    # u1 and its exact rate u̇1 at every state
    u1s = np.empty((rows, n))
    u1d = np.empty((rows, n))
    l11, l21, l12, l22 = gains[0], gains[1], gains[2], gains[3]
    _u1_with_rate(q, qd, dq, acc, p1, kbar, eps1, code1, arg1, kind, const, par_ctrl, u1s,
                  u1d, ct, l11, l21, step1)
    if ct:
        u1dd = _u1_ddot(kind, const, par_ctrl, q, dq, th, x, qd, p1, kbar, eps1, code1, arg1,
                        l11, l21, step1, step2)
    z1 = np.empty(2 * n)
    z2 = np.empty(2 * n)
    env = np.empty(4 * n + 4)
    stack = np.empty(code2.shape[0] + 1)
    w = np.empty(n)
    for r in range(rows):
        for i in range(n):
            z1[i] = q[r, i] - qd[i]
            z1[n + i] = dq[r, i]
            z2[i] = th[r, i] - u1s[r, i]
            z2[n + i] = x[r, 3 * n + i] - u1d[r, i]
        _fill_env(z1, z2, n, env, True)
        rho = run_program(code2, arg2, env, stack)
        norm2 = 0.0
        for i in range(n):
            s = 0.0
            for j in range(2 * n):
                s += p2[n + i, j] * z2[j]
            w[i] = s / jbar[i] * rho           # μ = α2 ρ2
            norm2 += w[i] * w[i]
        norm = np.sqrt(norm2)
        scale = 1.0 / max(norm, 1e-300) if norm > eps2 else 1.0 / eps2
        pt = par_true[r] if par_true.shape[0] > 1 else par_true[0]
        jr = jdiag[r] if jdiag.shape[0] > 1 else jdiag[0]
        for i in range(n):
            u = -w[i] * (scale * rho)
            if ct:   # − h̄2 = − J̄ (L12 Z3 + L22 Z4 − K̄ (θ − q) / J̄ − ü1), nominal σ̇ = 0
                inner = (l12[i] * z2[i] + l22[i] * z2[n + i]
                         - kbar[i] * (th[r, i] - q[r, i]) / jbar[i] - u1dd[r, i])
                u = u - jbar[i] * inner
            out_u[r, i] = u
            k = pt[dk.N_SLOTS * i + 15]
            out_ddth[r, i] = (u - k * (th[r, i] - q[r, i])) / jr[i]


@_njit
def _nominal_jerk(kind, const, pc, q, dq, th, dth, step1):
    """The nominal model's q̈ and its jerk q⃛, a central difference along (q̇, q̈, θ̇) at the
    steps of ``control.link_jerk`` (the same in the computed-torque ü1 and the baseline)."""
    rows, n = q.shape
    none3 = np.empty((0, n, n))
    none2 = np.empty((0, n))
    acc = np.empty((rows, n))
    dk.evaluate(dk.WANT_ACC, kind, const, pc, q, dq, th, none3, none2, acc)
    pq = np.empty((2 * rows, n))
    pv = np.empty((2 * rows, n))
    pt = np.empty((2 * rows, n))
    hs = np.empty(rows)
    for r in range(rows):
        h = _rel_step(step1, r, q, dq, th, dq, acc, dth, 3)
        hs[r] = h
        for i in range(n):
            pq[r, i] = q[r, i] + h * dq[r, i]
            pv[r, i] = dq[r, i] + h * acc[r, i]
            pt[r, i] = th[r, i] + h * dth[r, i]
            pq[rows + r, i] = q[r, i] - h * dq[r, i]
            pv[rows + r, i] = dq[r, i] - h * acc[r, i]
            pt[rows + r, i] = th[r, i] - h * dth[r, i]
    a2 = np.empty((2 * rows, n))
    dk.evaluate(dk.WANT_ACC, kind, const, pc, pq, pv, pt, none3, none2, a2)
    jerk = np.empty((rows, n))
    for r in range(rows):
        for i in range(n):
            jerk[r, i] = (a2[r, i] - a2[rows + r, i]) / (2.0 * hs[r])
    return acc, jerk


@_njit
def _u1_ddot(kind, const, pc, q, dq, th, x, qd, p1, kbar, eps1, code1, arg1, l11, l21,
             step1, step2):
    """ü1 of h̄2 as control.h2_nominal computes it: the nominal model's q̈ and its jerk
    (link_jerk, a central difference along (q̇, q̈, θ̇)), then a central difference of the
    exact u̇1 at t ± h to second order (RobustController.u1_ddot, relative step ``step2``)."""
    rows, n = q.shape
    ddq, jerk = _nominal_jerk(kind, const, pc, q, dq, th, np.ascontiguousarray(x[:, 3 * n:]),
                              step1)
    pq = np.empty((2 * rows, n))
    pv = np.empty((2 * rows, n))
    pa = np.empty((2 * rows, n))
    hj = np.empty(rows)
    for r in range(rows):
        h = _rel_step(step2, r, q, dq, q, dq, ddq, dq, 2)
        hh = 0.5 * (h * h)
        for i in range(n):
            pq[r, i] = q[r, i] + h * dq[r, i] + hh * ddq[r, i]
            pv[r, i] = dq[r, i] + h * ddq[r, i] + hh * jerk[r, i]
            pa[r, i] = ddq[r, i] + h * jerk[r, i]
            pq[rows + r, i] = q[r, i] - h * dq[r, i] + hh * ddq[r, i]
            pv[rows + r, i] = dq[r, i] - h * ddq[r, i] + hh * jerk[r, i]
            pa[rows + r, i] = ddq[r, i] - h * jerk[r, i]
        hj[r] = h
    u1p = np.empty((2 * rows, n))
    u1r = np.empty((2 * rows, n))
    _u1_with_rate(pq, qd, pv, pa, p1, kbar, eps1, code1, arg1, kind, const, pc, u1p, u1r,
                  True, l11, l21, step1)
    out = np.empty((rows, n))
    for r in range(rows):
        h = hj[r]
        for i in range(n):
            out[r, i] = (u1r[r, i] - u1r[rows + r, i]) / (2.0 * h)
    return out


@_njit
def feedback_linearisation(kind, const, par_true, par_nom, x, jdiag, qd, gains, kbar, jbar,
                           step1, step2, out_ddq, out_ddth, out_u):
    """q̈, θ̈ and u of the closed loop with Spong's feedback linearisation (the baseline of
    section V) for every row of ``x``, by the arithmetic of
    :meth:`fjm_verify.feedback_linearisation.FeedbackLinearisation.u`: the nominal q̈, its
    jerk (a central difference along (q̇, q̈, θ̇)) and b (a second difference along the
    second-order path with θ̈ = 0), v = −k3 q⃛ − k2 q̈ − k1 q̇ − k0 e, θ̈* = K̄⁻¹ D̄ (v − b),
    u = J̄ θ̈* + K̄ (θ − q).

    Parameters
    ----------
    kind, const
        The chain (:mod:`fjm_verify.dynamics_kernel`).
    par_true
        The true parameters per row, (rows or 1, slots).
    par_nom
        The baseline's nominal parameters, (1, slots).
    x
        States (q, q̇, θ, θ̇), (rows, 4n).
    jdiag
        True rotor inertias per row, (rows or 1, n).
    qd, gains, kbar, jbar
        Setpoint, (n, 4) gains (k0, k1, k2, k3) per joint, nominal K̄ and J̄ diagonals.
    step1, step2
        Relative steps of the jerk's and of b's differences
        (``feedback_linearisation.STEP1``, ``STEP2``).
    out_ddq, out_ddth, out_u
        q̈, θ̈ and u, (rows, n) each.

    Returns
    -------
    None
        The results are written into the output arrays.
    """
    rows = x.shape[0]
    n = kind.shape[0]
    q = np.ascontiguousarray(x[:, :n])
    dq = np.ascontiguousarray(x[:, n:2 * n])
    th = np.ascontiguousarray(x[:, 2 * n:3 * n])
    dth = np.ascontiguousarray(x[:, 3 * n:])
    none3 = np.empty((0, n, n))
    none2 = np.empty((0, n))
    dk.evaluate(dk.WANT_ACC, kind, const, par_true, q, dq, th, none3, none2, out_ddq)
    acc, jerk = _nominal_jerk(kind, const, par_nom, q, dq, th, dth, step1)
    pq = np.empty((2 * rows, n))
    pv = np.empty((2 * rows, n))
    pt = np.empty((2 * rows, n))
    hs = np.empty(rows)
    for r in range(rows):
        h = _rel_step(step2, r, q, dq, th, dq, acc, dth, 3)
        hs[r] = h
        hh = 0.5 * h ** 2
        for i in range(n):
            pq[r, i] = q[r, i] + h * dq[r, i] + hh * acc[r, i]
            pq[rows + r, i] = q[r, i] - h * dq[r, i] + hh * acc[r, i]
            pv[r, i] = dq[r, i] + h * acc[r, i] + hh * jerk[r, i]
            pv[rows + r, i] = dq[r, i] - h * acc[r, i] + hh * jerk[r, i]
            pt[r, i] = th[r, i] + h * dth[r, i]
            pt[rows + r, i] = th[r, i] - h * dth[r, i]
    a2 = np.empty((2 * rows, n))
    dk.evaluate(dk.WANT_ACC, kind, const, par_nom, pq, pv, pt, none3, none2, a2)
    d = np.empty((rows, n, n))
    dk.evaluate(dk.WANT_D, kind, const, par_nom, q, dq, q, d, none2, none2)
    w = np.empty(n)
    for r in range(rows):
        h = hs[r]
        for i in range(n):
            four = (a2[r, i] - 2.0 * acc[r, i] + a2[rows + r, i]) / h ** 2
            v = -(gains[i, 3] * jerk[r, i] + gains[i, 2] * acc[r, i] + gains[i, 1] * dq[r, i]
                  + gains[i, 0] * (q[r, i] - qd[i]))
            w[i] = v - four
        pt_r = par_true[r] if par_true.shape[0] > 1 else par_true[0]
        jr = jdiag[r] if jdiag.shape[0] > 1 else jdiag[0]
        for i in range(n):
            s = 0.0
            for j in range(n):
                s += d[r, i, j] * w[j]
            u = jbar[i] * (s / kbar[i]) + kbar[i] * (th[r, i] - q[r, i])
            out_u[r, i] = u
            out_ddth[r, i] = (u - pt_r[dk.N_SLOTS * i + 15] * (th[r, i] - q[r, i])) / jr[i]


def polynomial_program(coeffs: tuple[float, ...], squared: bool, n: int
                       ) -> tuple[np.ndarray, np.ndarray]:
    """A polynomial in ‖z‖ (or in ‖z‖², ``squared``) as a program over :func:`env_names`,
    by Horner's rule as numpy's ``polyval`` evaluates it.

    Parameters
    ----------
    coeffs
        c0, c1, ... of c0 + c1 x + c2 x² + ...
    squared
        The variable is ‖z‖² (else ‖z‖ = its square root).
    n
        Number of joints.

    Returns
    -------
    tuple of ndarray
        Opcodes and arguments.
    """
    from .expr import OP_ADD, OP_CONST, OP_MUL, OP_VAR

    r2 = float(len(env_names(n)) - 1)
    codes: list[int] = []
    args: list[float] = []

    def base() -> None:
        codes.append(OP_VAR)
        args.append(r2)
        if not squared:
            codes.append(OP_FUNCTIONS["sqrt"])
            args.append(0.0)

    c = [float(v) for v in coeffs] or [0.0]
    codes.append(OP_CONST)
    args.append(c[-1])
    for cj in reversed(c[:-1]):
        base()
        codes.append(OP_MUL)
        args.append(0.0)
        codes.append(OP_CONST)
        args.append(cj)
        codes.append(OP_ADD)
        args.append(0.0)
    return np.asarray(codes, dtype=np.int64), np.asarray(args, dtype=np.float64)


def in_cache() -> bool:
    """Whether numba's cache holds the compiled closed loop for this source (its entry
    kernel :func:`robust`), so that the first simulation loads it instead of compiling it
    (the first run after an install). True without numba (nothing to compile)
    or when numba's cache index cannot be read (a progress message, nothing more, rests on
    it)."""
    if not AVAILABLE:
        return True
    try:
        return bool(robust._cache._cache_file._load_index())
    except Exception:   # noqa: BLE001 - numba's internals: assume cached, say nothing
        return True
