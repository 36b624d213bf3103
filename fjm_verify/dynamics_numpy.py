"""The rigid-link dynamics in numpy: the reference kernels of :class:`fjm_verify.model.RobotModel`.

A vectorised spatial-vector formulation in base-frame coordinates, arrays batch-last (see
``docs/model.md`` and the docstring of :mod:`fjm_verify.model`): forward kinematics and body
inertias (:func:`_chain`), then D (composite rigid bodies), the Christoffel matrix C, G,
C q̇ + G (recursive Newton-Euler), kinetic and potential energy. The model evaluates them chunk
by chunk; :mod:`fjm_verify.dynamics_kernel` is their compiled twin for D, C q̇ + G and q̈,
held to them by ``tests/test_dynamics_kernel.py``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, TypeAlias

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:
    from .model import _Joint

Scalar: TypeAlias = float | NDArray[np.float64]
"""A parameter value inside the model: a float, or an array of shape (B,) (one per sample)."""

_INERTIA_KEYS = ("xx", "yy", "zz", "xy", "xz", "yz")
# (row, column) of each inertia key in the 3x3 tensor
_INERTIA_POS = {"xx": (0, 0), "yy": (1, 1), "zz": (2, 2), "xy": (0, 1), "xz": (0, 2),
                "yz": (1, 2)}


# --------------------------------------------------------------------------------------------
# Small batched linear algebra; vectors are (3, b) arrays, matrices (3, 3, b), batch last
# --------------------------------------------------------------------------------------------


def _cross(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    """Cross product along axis -2 (the component axis)."""
    a0, a1, a2 = a[..., 0, :], a[..., 1, :], a[..., 2, :]
    b0, b1, b2 = b[..., 0, :], b[..., 1, :], b[..., 2, :]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-2)


def _dot(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    """Dot product along axis -2."""
    return np.einsum("...ib,...ib->...b", a, b)


def _combine(cols: NDArray[np.float64], coef: Sequence[Scalar]) -> NDArray[np.float64]:
    """Σ_j cols[:, j] coef[j]: a matrix (3, 3, b) times a vector of scalars/arrays."""
    out: NDArray[np.float64] = np.zeros((3, 1))
    for j, c in enumerate(coef):
        if isinstance(c, float) and c == 0.0:
            continue
        out = out + cols[:, j] * c
    return out


def _matmul_const(r: NDArray[np.float64], m: NDArray[np.float64]) -> NDArray[np.float64]:
    """R M with R (3, 3, b) batched and M a constant 3x3 matrix."""
    return np.einsum("ijb,jk->ikb", r, m)


def _inertia_apply(
    mass: NDArray[np.float64], h: NDArray[np.float64], io: NDArray[np.float64],
    s: NDArray[np.float64],
) -> NDArray[np.float64]:
    """Spatial inertia (mass m, first moment h = m c, rotational inertia I_O about the base
    origin) times motion vectors s = (ω; v): (I_O ω + h × v ; m v − h × ω).

    Shapes: mass (..., b), h (..., 3, b), io (..., 3, 3, b), s (..., 6, b).
    """
    w, v = s[..., :3, :], s[..., 3:, :]
    ang = np.einsum("...ijb,...jb->...ib", io, w) + _cross(h, v)
    lin = mass[..., None, :] * v - _cross(h, w)
    return np.concatenate([ang, lin], axis=-2)


def _motion_cross(s: NDArray[np.float64], t: NDArray[np.float64]) -> NDArray[np.float64]:
    """Spatial motion cross product s × t for s = (ω; v), t = (ω'; v')."""
    w, v = s[..., :3, :], s[..., 3:, :]
    wt, vt = t[..., :3, :], t[..., 3:, :]
    return np.concatenate([_cross(w, wt), _cross(w, vt) + _cross(v, wt)], axis=-2)


def _force_cross(s: NDArray[np.float64], f: NDArray[np.float64]) -> NDArray[np.float64]:
    """Spatial force cross product s ×* f for s = (ω; v), f = (n; f)."""
    w, v = s[..., :3, :], s[..., 3:, :]
    nf, ff = f[..., :3, :], f[..., 3:, :]
    return np.concatenate([_cross(w, nf) + _cross(v, ff), _cross(w, ff)], axis=-2)


def _suffix_sum(x: NDArray[np.float64]) -> NDArray[np.float64]:
    """Σ_{i >= k} x_i along axis 0 (composite bodies k..n)."""
    out = np.array(x, dtype=np.float64, copy=True)
    for k in range(out.shape[0] - 2, -1, -1):   # in place: much faster than a reversed cumsum
        out[k] += out[k + 1]
    return out


def _pair_matrix(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    """X_kj = a_k · b_j for a, b of shape (n, 6, B); returns (B, n, n)."""
    return np.einsum("kcb,jcb->bkj", a, b)


# --------------------------------------------------------------------------------------------
# Chunk kernels (all arrays batch-last)
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class _Chain:
    """Kinematic and inertial quantities of one chunk, base-frame coordinates, batch last."""

    s: NDArray[np.float64]         # (n, 6, b) unit twist of each joint (ω; v at base origin)
    mass: NDArray[np.float64]      # (n, b)
    h: NDArray[np.float64]         # (n, 3, b) first moment m c
    io: NDArray[np.float64]        # (n, 3, 3, b) rotational inertia about the base origin
    gravity: NDArray[np.float64]   # (3, b)

    def composite(self) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        return _suffix_sum(self.mass), _suffix_sum(self.h), _suffix_sum(self.io)


def _chain(joints: Sequence[_Joint], q: NDArray[np.float64], v: Mapping[str, Scalar],
           gravity_names: Sequence[str]) -> _Chain:
    """Forward kinematics and body inertias for q of shape (n, b)."""
    n, b = q.shape
    s = np.zeros((n, 6, b))
    mass = np.empty((n, b))
    h = np.empty((n, 3, b))
    io = np.empty((n, 3, 3, b))
    rot: NDArray[np.float64] = np.broadcast_to(np.eye(3)[:, :, None], (3, 3, b))
    pos: NDArray[np.float64] = np.zeros((3, b))
    eye = np.eye(3)[:, :, None]
    for i, jt in enumerate(joints):
        qi = q[i]
        if jt.convention == "dh":
            z = rot[:, 2]
            o = pos
            if jt.revolute:
                th: Scalar = qi + jt.offset
                d: Scalar = v[jt.d_name]
            else:
                th = np.full(b, jt.theta)
                d = qi + jt.offset
            ct, st = np.cos(th), np.sin(th)
            x1 = ct * rot[:, 0] + st * rot[:, 1]
            y1 = -st * rot[:, 0] + ct * rot[:, 1]
            ca, sa = jt.cos_alpha, jt.sin_alpha
            new_rot = np.stack([x1, ca * y1 + sa * z, -sa * y1 + ca * z], axis=1)
            new_pos = pos + d * z + v[jt.a_name] * x1
        else:
            rj = _matmul_const(rot, jt.rot)
            pj = pos + _combine(rot, [v[k] for k in jt.xyz_names]) if jt.xyz_names else pos
            z = _combine(rj, list(jt.axis))
            o = pj
            if jt.revolute:
                new_rot = (rj + np.sin(qi) * _matmul_const(rj, jt.axis_cross)
                           + (1.0 - np.cos(qi)) * _matmul_const(rj, jt.axis_cross2))
                new_pos = pj
            else:
                new_rot = rj
                new_pos = pj + qi * z
        if jt.revolute:
            s[i, :3] = z
            s[i, 3:] = _cross(o, z)
        else:
            s[i, 3:] = z
        m = v[jt.mass_name]
        c = new_pos + _combine(new_rot, [v[k] for k in jt.com_names])
        # R Ic Rᵀ, skipping zero entries (most tensors are diagonal)
        iw = np.zeros((3, 3, b))
        for key in _INERTIA_KEYS:
            val = v[jt.inertia_names[key]]
            if isinstance(val, float) and val == 0.0:
                continue
            r_, c_ = _INERTIA_POS[key]
            outer = new_rot[:, None, r_] * new_rot[None, :, c_]
            if r_ != c_:
                outer = outer + new_rot[:, None, c_] * new_rot[None, :, r_]
            iw += val * outer
        cc = c[:, None] * c[None, :]
        io[i] = iw + m * (np.einsum("iib->b", cc) * eye - cc)
        h[i] = m * c
        mass[i] = m
        rot, pos = new_rot, new_pos
    g = np.empty((3, b))
    for k, name in enumerate(gravity_names):
        g[k] = v[name]
    return _Chain(s=s, mass=mass, h=h, io=io, gravity=g)


def _inertia_kernel(ch: _Chain) -> NDArray[np.float64]:
    mc, hc, ioc = ch.composite()
    f = _inertia_apply(mc, hc, ioc, ch.s)                  # F_j = I^C_j s_j
    return _symmetric_upper(_pair_matrix(ch.s, f))


def _symmetric_upper(x: NDArray[np.float64]) -> NDArray[np.float64]:
    """Keep X_kj for k <= j and mirror it below the diagonal; x has shape (B, n, n)."""
    upper = np.triu(x)
    return upper + np.swapaxes(np.triu(x, 1), -1, -2)


def _coriolis_kernel(ch: _Chain, dq: NDArray[np.float64]) -> NDArray[np.float64]:
    """Christoffel matrix C = ½ (Ḋ + M − Mᵀ), M_kj = ∂(D q̇)_k / ∂q_j (exact)."""
    s = ch.s
    mc, hc, ioc = ch.composite()
    vel = np.cumsum(s * dq[:, None, :], axis=0)          # V_i, spatial velocity of body i
    sdot = _motion_cross(vel, s)                           # ṡ_k = V_k × s_k
    f = _inertia_apply(mc, hc, ioc, s)                     # F_k = I^C_k s_k
    g = _inertia_apply(mc, hc, ioc, sdot)                  # I^C_k ṡ_k
    mom = _suffix_sum(_inertia_apply(ch.mass, ch.h, ch.io, vel))   # H_k, subtree momentum
    y = _force_cross(s, mom) + g
    # M_km = F_k · ṡ_m (m <= k), s_k · Y_m (m > k)
    lower = _pair_matrix(f, sdot)
    upper = _pair_matrix(s, y)
    m_mat = np.tril(lower) + np.triu(upper, 1)
    # Ḋ: body inertia rates İ_i = V_i ×* I_i − I_i V_i ×, as (ḣ, İ_O) with ṁ = 0
    w, lv = vel[:, :3], vel[:, 3:]
    hdot = ch.mass[:, None, :] * lv + _cross(w, ch.h)
    x = np.stack([_cross(w, ch.io[:, :, k]) for k in range(3)], axis=2)   # [ω] I_O
    vh = _dot(lv, ch.h)
    iodot = (x + x.transpose(0, 2, 1, 3)
             + 2.0 * vh[:, None, None, :] * np.eye(3)[None, :, :, None]
             - ch.h[:, :, None] * lv[:, None, :] - lv[:, :, None] * ch.h[:, None, :])
    hdc, iodc = _suffix_sum(hdot), _suffix_sum(iodot)
    fdot = _inertia_apply(np.zeros_like(mc), hdc, iodc, s) + g     # Ḟ_k
    ddot = _symmetric_upper(_pair_matrix(sdot, f) + _pair_matrix(s, fdot))
    return 0.5 * (ddot + m_mat - np.swapaxes(m_mat, -1, -2))


def _gravity_kernel(ch: _Chain) -> NDArray[np.float64]:
    """G_k = ∂P/∂q_k = −(M^C_k gᵀ v_k + ω_k · (h^C_k × g)), P = −Σ m_i gᵀ c_i."""
    mc, hc, _ = ch.composite()
    w, lv = ch.s[:, :3], ch.s[:, 3:]
    g = ch.gravity[None]
    out = -(mc * _dot(lv, g) + _dot(w, _cross(hc, g)))
    return out.T


def _bias_kernel(ch: _Chain, dq: NDArray[np.float64]) -> NDArray[np.float64]:
    """C q̇ + G by the recursive Newton-Euler algorithm with q̈ = 0 (base-frame form)."""
    s = ch.s
    vel = np.cumsum(s * dq[:, None, :], axis=0)
    sdot = _motion_cross(vel, s)
    acc = np.cumsum(sdot * dq[:, None, :], axis=0)
    acc[:, 3:] -= ch.gravity[None]                        # base accelerates by −g
    hb = _inertia_apply(ch.mass, ch.h, ch.io, vel)
    force = _inertia_apply(ch.mass, ch.h, ch.io, acc) + _force_cross(vel, hb)
    return _dot(s, _suffix_sum(force)).T


def _kinetic_kernel(ch: _Chain, dq: NDArray[np.float64]) -> NDArray[np.float64]:
    vel = np.cumsum(ch.s * dq[:, None, :], axis=0)
    hb = _inertia_apply(ch.mass, ch.h, ch.io, vel)
    return 0.5 * _dot(vel, hb).sum(axis=0)


def _potential_kernel(ch: _Chain) -> NDArray[np.float64]:
    return -_dot(ch.h.sum(axis=0), ch.gravity)
