"""The parameter signals σ(t) compiled: the compiled twin of
:meth:`fjm_verify.simulate.signals.SignalBank.values`.

Every right-hand side evaluation of a batch asks for σ at its rows' times; in numpy that
costs seven gathers by scenario, two ``einsum`` and the spec's variation expressions in the
expression evaluator, about as much as the compiled closed loop itself on the seed. Here one
pass per row computes the same sum in the same order,

    σ = c + Σ_m ΔL_m r((t − τ_m)/d_m) + Σ_k a_k sin(ω_k t + φ_k) [+ x(t)],

with the variation expressions x(t) as postfix programs of :func:`fjm_verify.expr.program`
(data, never code) run by :func:`fjm_verify.control_kernel.run_program`, with IEEE
arithmetic as numpy's (a zero-length ramp divides to inf or NaN, a NaN or infinite time
makes the terms that numpy multiplies by 0 NaN). The numpy method stays the reference and the
fallback (``FJM_VERIFY_COMPILED=0``, no numba); ``tests/test_simulate.py`` holds the two
together (to the last bits: numba's sin and cos are not numpy's, nor is einsum's order of
summation promised).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .. import control_kernel as ck
from ..dynamics_kernel import kernel_array

AVAILABLE = ck.AVAILABLE


@ck._njit     # error_model="numpy": x / 0 is inf or NaN, as in numpy
def values(t, idx, const, ramp_t, ramp_d, ramp_dl, sin_a, sin_w, sin_p, use_expr, codes,
           args, start, out):
    """σ of each row at its time, written into ``out``.

    Parameters
    ----------
    t, idx
        Time [s] and scenario of each row, shape (b,).
    const, use_expr
        Per scenario and parameter (S, P): the constant c, and 1 where the spec's variation
        expression is added.
    ramp_t, ramp_d, ramp_dl
        Ramp starts, durations and level changes, (S, P, M).
    sin_a, sin_w, sin_p
        Sinusoid amplitudes, angular frequencies and phases, (S, P, K).
    codes, args, start
        The variation programs of all parameters, concatenated; parameter p's is
        ``codes[start[p]:start[p + 1]]`` (empty: none), over the one variable t.
    out
        σ, (b, P), written.
    """
    b = t.shape[0]
    p_count = const.shape[1]
    m_count = ramp_t.shape[2]
    k_count = sin_a.shape[2]
    value = np.empty(1)
    stack = np.empty(max(codes.shape[0], 1))
    for i in range(b):
        s_i = idx[i]
        ti = t[i]
        value[0] = ti
        # a NaN time makes every ramp and sinusoid term NaN in numpy (0 * NaN for the unused
        # ones); an infinite one every sinusoid term (sin(inf) is NaN), the ramps clip
        if (ti != ti and (m_count or k_count)) or (k_count and abs(ti) == np.inf):
            for p in range(p_count):
                out[i, p] = np.nan
            continue
        for p in range(p_count):
            v = const[s_i, p]
            if m_count:
                acc = 0.0
                for m in range(m_count):
                    dl = ramp_dl[s_i, p, m]
                    if dl == 0.0:            # an unused ramp adds 0 * r = 0
                        continue
                    s = (ti - ramp_t[s_i, p, m]) / ramp_d[s_i, p, m]
                    if s <= 0.0:             # r = (1 - cos 0)/2 = 0 exactly
                        continue
                    if s >= 1.0:             # (1 - cos pi)/2 = 1 exactly in floating point
                        acc += dl
                    else:
                        acc += dl * (0.5 * (1.0 - np.cos(np.pi * s)))
                v += acc
            if k_count:
                acc = 0.0
                for k in range(k_count):
                    a = sin_a[s_i, p, k]
                    if a != 0.0:             # an unused sinusoid adds 0 * sin = 0
                        acc += a * np.sin(sin_w[s_i, p, k] * ti + sin_p[s_i, p, k])
                v += acc
            lo = start[p]
            hi = start[p + 1]
            if hi > lo and use_expr[s_i, p]:
                v += ck.run_program(codes[lo:hi], args[lo:hi], value, stack)
            out[i, p] = v


def programs(variation: tuple[str | None, ...], constants: dict[str, float]
             ) -> tuple[Any, Any, Any] | None:
    """The variation expressions as the kernel reads them: (codes, args, start), or None
    where an expression does not translate (the numpy evaluator then stays in charge).

    Parameters
    ----------
    variation
        The spec's variation expression per parameter (None: none).
    constants
        The spec's constants (substituted as numbers).

    Returns
    -------
    tuple of ndarray or None
        Concatenated opcodes (int64) and arguments (float64), and the start of each
        parameter's program (int64, P + 1 entries).
    """
    from .. import expr
    from ..errors import ExpressionError

    codes: list[Any] = []
    args: list[Any] = []
    start = [0]
    for text in variation:
        if text is not None:
            try:
                c, a = expr.program(text, ("t",), constants)
            except ExpressionError:
                return None
            codes.append(c)
            args.append(a)
        start.append(start[-1] + (len(codes[-1]) if text is not None else 0))
    cat = (np.concatenate(codes) if codes else np.zeros(0, dtype=np.int64),
           np.concatenate(args) if args else np.zeros(0))
    return (kernel_array(cat[0], np.int64), kernel_array(cat[1]),
            kernel_array(np.asarray(start), np.int64))
