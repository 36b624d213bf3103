"""Sound matrix arithmetic in floating point, vectorised over boxes: midpoint-radius
interval matrices (:class:`IM`) whose products keep the rounding error of every operation
(gamma_k bounds), a product of a chain that keeps cancellation (:func:`chain`), an
entrywise Neumann bound of the inverse of an interval matrix, and upper bounds of spectral
norms. :mod:`fjm_verify.brackets` builds the proofs of the assumption constants on these
(docs/proof.md)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from . import limits

Array = NDArray[np.float64]

_U = 2.0**-53
_TINY = np.finfo(float).tiny


def _gamma(k: int) -> float:
    return k * _U / (1.0 - k * _U)





def _mid_rad(lo: Array, hi: Array) -> tuple[Array, Array]:
    m = 0.5 * (lo + hi)
    r = np.maximum(hi - m, m - lo)
    return m, r * (1.0 + 4 * _U) + _TINY


def norm_up(a: Array) -> Array:
    """Upper bound of ||X||_2 for every X with |X| <= a entrywise (a (B, n, n) >= 0):
    sqrt(||a||_1 ||a||_inf), rounded up."""
    n = a.shape[-1]
    rows = a.sum(axis=-1).max(axis=-1)
    cols = a.sum(axis=-2).max(axis=-1)
    return np.sqrt(rows * cols) * (1.0 + (2 * n + 4) * _U) + _TINY


def lapack_norm_up(x: Array) -> Array:
    """||X||_2 from the SVD, with the backward-error allowance, never above norm_up(|X|)."""
    n = x.shape[-1]
    finite = np.all(np.isfinite(x), axis=(-2, -1))
    s = np.full(x.shape[:-2], np.inf)
    with np.errstate(all="ignore"):
        try:
            s[finite] = np.linalg.norm(x[finite], ord=2, axis=(-2, -1)) * (1.0 + 32 * n * _U) \
                + _TINY
        except np.linalg.LinAlgError:   # the SVD did not converge: the rigorous bound stands
            pass
    with np.errstate(all="ignore"):
        return np.minimum(s, np.where(finite, norm_up(np.abs(x)), np.inf))


@dataclass(frozen=True)
class IM:
    """An interval matrix in midpoint-radius form, batch first: |X - mid| <= rad entrywise
    for every X it stands for."""

    mid: Array
    rad: Array

    def __matmul__(self, o: IM) -> IM:
        n = self.mid.shape[-1]
        am, bm = np.abs(self.mid), np.abs(o.mid)
        mid = self.mid @ o.mid
        rad = am @ o.rad + self.rad @ bm + self.rad @ o.rad + _gamma(n + 2) * (am @ bm)
        return IM(mid, rad * (1.0 + _gamma(2 * n + 6)) + _TINY)

    def __sub__(self, o: IM) -> IM:
        mid = self.mid - o.mid
        return IM(mid, (self.rad + o.rad + _U * np.abs(mid)) * (1.0 + 4 * _U) + _TINY)

    def rows(self, s: Array) -> IM:
        """diag(s) X for an exact float vector s (n,)."""
        mid = self.mid * s[:, None]
        return IM(mid, (self.rad * np.abs(s)[:, None] + _U * np.abs(mid)) * (1.0 + 4 * _U))

    def cols(self, s: Array) -> IM:
        """X diag(s) for an exact float vector s (n,)."""
        mid = self.mid * s[None, :]
        return IM(mid, (self.rad * np.abs(s)[None, :] + _U * np.abs(mid)) * (1.0 + 4 * _U))

    def norm(self) -> Array:
        """Upper bound of ||X||_2 over the interval matrix."""
        return lapack_norm_up(self.mid) + norm_up(self.rad)


def chain(*fs: IM) -> IM:
    """The product f1 f2 ... fk of interval matrices, with the radius expanded term by term:
    for every non-empty set S of factors taken at their radius, the others at their midpoint,
    runs of consecutive midpoints are multiplied as point matrices before their absolute value
    is taken, so that cancellation inside a run is kept (much tighter than multiplying the
    intervals pairwise). The rounding of each point product is bounded by gamma_k |.| |.|."""
    with np.errstate(all="ignore"):   # inf radii of unbounded boxes: NaN, cleaned by maximise
        return _chain(fs)


def _chain(fs: Sequence[IM]) -> IM:
    k = len(fs)
    n = fs[0].mid.shape[-1]
    mid = fs[0].mid
    absprod = np.abs(fs[0].mid)
    for f in fs[1:]:
        mid = mid @ f.mid
        absprod = absprod @ np.abs(f.mid)
    g = _gamma(k * (n + 2))
    rad = g * absprod
    for mask in range(1, 2**k):  # noqa: PLR1702 - one loop per subset, written out
        term: Array | None = None
        run: Array | None = None
        run_abs: Array | None = None
        for j, f in enumerate(fs):
            if mask >> j & 1:
                if run is not None:
                    assert run_abs is not None
                    a = np.abs(run) + g * run_abs
                    term = a if term is None else term @ a
                    run = run_abs = None
                term = f.rad if term is None else term @ f.rad
            else:
                run = f.mid if run is None else run @ f.mid
                run_abs = np.abs(f.mid) if run_abs is None else run_abs @ np.abs(f.mid)
        if run is not None:
            assert run_abs is not None and term is not None
            term = term @ (np.abs(run) + g * run_abs)
        assert term is not None
        rad = rad + term
    return IM(mid, rad * (1.0 + _gamma(2**k + k * n + 4)) + _TINY)


def _im(lo: Array, hi: Array) -> IM:
    return IM(*_mid_rad(lo, hi))


@dataclass(frozen=True)
class _Inverse:
    """D^-1 over each box as an interval matrix, and whether it could be bounded."""

    y: IM
    ok: NDArray[np.bool_]


def _inverse(lo: Array, hi: Array) -> _Inverse:
    """Every D^-1 with D in [lo, hi]: M + (sum_k F^k) M with M = Dm^-1 computed and
    F = I - M D, |F| <= Fr entrywise; the entries of Fr^k are at most ||Fr||_inf^k."""
    dm, r = _mid_rad(lo, hi)
    b, n, _ = dm.shape
    finite = np.all(np.isfinite(lo) & np.isfinite(hi), axis=(-2, -1))
    dm = np.where(finite[:, None, None], dm, np.eye(n))
    eye = np.eye(n)
    with np.errstate(all="ignore"):
        cond = np.linalg.cond(dm)
        well = finite & np.isfinite(cond) & (cond <= limits.MAX_CONDITION_D)
        m = np.linalg.inv(np.where(well[:, None, None], dm, eye))
        am = np.abs(m)
        fr = (np.abs(eye - m @ dm) + _gamma(n + 2) * (eye + am @ np.abs(dm)) + am @ r)
        fr = fr * (1.0 + _gamma(2 * n + 6)) + _TINY
        f_inf = fr.sum(axis=-1).max(axis=-1) * (1.0 + 2 * n * _U)
        ok = well & (f_inf < 0.5)
        tail = np.where(ok, f_inf**2 / (1.0 - f_inf) * (1.0 + 8 * _U), np.inf)
        s = fr + tail[:, None, None]
        yr = (s @ am) * (1.0 + _gamma(2 * n + 4)) + _TINY
    yr = np.where(ok[:, None, None], yr, np.inf)
    return _Inverse(IM(m, yr), ok)
