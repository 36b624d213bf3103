"""Model stage: :class:`~fjm_verify.spec.RobotSpec` -> rigid-link dynamics of Spong's model.

The elastic-joint robot of the seed paper, eq. (2)-(3) (Spong's model)::

    D(q, σ) q̈ + C(q, q̇, σ) q̇ + G(q, σ) + K(σ) (q − θ) = 0
    J(σ) θ̈ + K(σ) (θ − q) = u

:func:`build_model` turns a validated spec into a :class:`RobotModel` that evaluates D, C, G,
K and J for batches of configurations and of parameter values. D is the inertia of the links
only; each rotor's inertia about its own axis is the diagonal matrix J.

Method (see ``docs/model.md``): a vectorised spatial-vector formulation in base-frame
coordinates. Forward kinematics gives each joint's unit twist s_k and each body's spatial
inertia about the base origin; composite inertias are suffix sums over the chain. Then

* D_kj = s_k · (I^C_j s_j) for k <= j (composite-rigid-body algorithm),
* C is the Christoffel-symbol matrix, assembled as C = ½ (Ḋ + M − Mᵀ) with M = ∂(D q̇)/∂q;
  Ḋ and M come from exact closed-form derivatives of the chain (no finite differences),
* G_k = ∂P/∂q_k from composite masses and first moments,
* C q̇ + G (``bias``) by the recursive Newton-Euler algorithm, O(n) per configuration.

Everything is O(n²) per configuration, evaluated with numpy on arrays whose last axis is the
batch; a loop runs over joints, never over samples. Large batches are processed in chunks of
:data:`CHUNK` configurations to bound memory. The kernels themselves are in
:mod:`fjm_verify.dynamics_numpy` (the reference) and :mod:`fjm_verify.dynamics_kernel` (their
compiled twin, used where numba is); this module describes the chain and batches the calls.

Units are SI: m, kg, kg m², rad, N m (N for prismatic joints).
"""

from __future__ import annotations

import difflib
import functools
import hashlib
import math
from collections import OrderedDict
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import dynamics_kernel as _kernel
from .dynamics_numpy import (
    _INERTIA_KEYS,
    Scalar,
    _bias_kernel,
    _chain,
    _coriolis_kernel,
    _gravity_kernel,
    _inertia_kernel,
    _kinetic_kernel,
    _potential_kernel,
)
from .errors import ModelError, NonFiniteError
from .spec import RobotSpec

#: Configurations evaluated per chunk; bounds the working memory (about 60 n² kB per chunk).
CHUNK = 4096

#: How many results of small evaluations of D and C q̇ + G the model keeps, keyed by their
#: exact inputs: the closed loop's derivatives of u1 evaluate the model at the same point
#: many times (58 % of the D evaluations of the computed-torque comparison are repeats).
MEMO_SIZE = 32
#: Batches larger than this are never kept (the samples of the constants: no repeats there).
MEMO_MAX_ROWS = 512



# --------------------------------------------------------------------------------------------
# Static description of the chain (built once per spec)
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class _Joint:
    """Geometry and parameter names of joint i and link i (everything that is not a number)."""

    revolute: bool
    convention: str
    # convention dh
    cos_alpha: float = 1.0
    sin_alpha: float = 0.0
    theta: float = 0.0        # fixed DH theta of a prismatic joint
    offset: float = 0.0
    a_name: str = ""
    d_name: str = ""
    # convention origin-axis
    rot: NDArray[np.float64] = field(default_factory=lambda: np.eye(3))  # joint frame in parent
    axis: NDArray[np.float64] = field(default_factory=lambda: np.array([0.0, 0.0, 1.0]))
    axis_cross: NDArray[np.float64] = field(default_factory=lambda: np.zeros((3, 3)))
    axis_cross2: NDArray[np.float64] = field(default_factory=lambda: np.zeros((3, 3)))
    xyz_names: tuple[str, ...] = ()
    # link
    mass_name: str = ""
    com_names: tuple[str, ...] = ()
    inertia_names: Mapping[str, str] = field(default_factory=dict)
    stiffness_name: str = ""
    rotor_name: str = ""


def _rpy_matrix(rpy: Sequence[float]) -> NDArray[np.float64]:
    """Rz(yaw) Ry(pitch) Rx(roll)."""
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = (math.cos(r), math.sin(r), math.cos(p), math.sin(p),
                              math.cos(y), math.sin(y))
    rz = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
    ry = np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])
    rx = np.array([[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]])
    return rz @ ry @ rx


def _skew(v: NDArray[np.float64]) -> NDArray[np.float64]:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def _param_is_zero(p: Any) -> bool:
    return p.nominal == 0.0 and p.min == 0.0 and p.max == 0.0


def _describe_joints(spec: RobotSpec) -> tuple[_Joint, ...]:
    robot = spec.doc.robot
    problems: list[str] = []
    joints = []
    for i, link in enumerate(robot.links):
        base = f"links[{i}]"
        j = link.joint
        revolute = j.type == "revolute"
        common: dict[str, Any] = {
            "revolute": revolute,
            "convention": robot.convention,
            "mass_name": f"{base}.mass",
            "com_names": tuple(f"{base}.com[{k}]" for k in range(3)),
            "inertia_names": {k: f"{base}.inertia.{k}" for k in _INERTIA_KEYS},
            "stiffness_name": f"{base}.joint.stiffness",
            "rotor_name": f"{base}.joint.rotor_inertia",
        }
        if robot.convention == "dh":
            dh = j.dh
            assert dh is not None  # guaranteed by the spec validator
            # The spec describes theta for prismatic and d for revolute joints only; a value
            # in the other field would be silently meaningless, so it is refused.
            if revolute and dh.theta != 0.0:
                problems.append(f"{base}.joint.dh.theta: a revolute joint's angle is q + "
                                f"offset; put the constant {dh.theta:g} in 'offset'")
            if not revolute and not _param_is_zero(dh.d):
                problems.append(f"{base}.joint.dh.d: a prismatic joint's d is q + offset; "
                                "put the constant in 'offset' (d must be 0)")
            joints.append(_Joint(
                cos_alpha=math.cos(dh.alpha), sin_alpha=math.sin(dh.alpha),
                theta=dh.theta, offset=dh.offset,
                a_name=f"{base}.joint.dh.a", d_name=f"{base}.joint.dh.d", **common))
        else:
            axis = np.asarray(j.axis, dtype=float)
            axis = axis / np.linalg.norm(axis)
            origin = j.origin
            rpy = origin.rpy if origin is not None else [0.0, 0.0, 0.0]
            if origin is not None:
                xyz_names = tuple(f"{base}.joint.origin.xyz[{k}]" for k in range(3))
            else:
                xyz_names = ()
            kx = _skew(axis)
            joints.append(_Joint(
                rot=_rpy_matrix(rpy), axis=axis, axis_cross=kx, axis_cross2=kx @ kx,
                xyz_names=xyz_names, **common))
    if problems:
        raise ModelError(f"{spec.path}: cannot build the model:\n" +
                         "\n".join(f"  {p}" for p in problems))
    return tuple(joints)


# --------------------------------------------------------------------------------------------
# The chain packed for the compiled kernel (fjm_verify.dynamics_kernel)
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class _Packed:
    """The chain as the compiled kernel reads it: joint kinds, constant geometry, and which
    parameter fills each slot of a parameter row (None: the constant 0)."""

    kind: NDArray[np.int64]
    const: NDArray[np.float64]
    slots: tuple[str | None, ...]
    columns: Mapping[str, tuple[int, ...]]
    """Parameter name -> the slots it fills."""


def _pack_chain(joints: Sequence[_Joint], gravity_names: Sequence[str]) -> _Packed:
    n = len(joints)
    kind = np.empty(n, dtype=np.int64)
    const = np.zeros((n, _kernel.N_CONST))
    slots: list[str | None] = []
    for i, jt in enumerate(joints):
        if jt.convention == "dh":
            kind[i] = _kernel.DH_REVOLUTE if jt.revolute else _kernel.DH_PRISMATIC
            const[i, :4] = (jt.cos_alpha, jt.sin_alpha, jt.theta, jt.offset)
            geometry: list[str | None] = [jt.a_name, jt.d_name, None, None, None]
        else:
            kind[i] = _kernel.AXIS_REVOLUTE if jt.revolute else _kernel.AXIS_PRISMATIC
            const[i, 4:13] = np.asarray(jt.rot).reshape(9)
            const[i, 13:16] = jt.axis
            const[i, 16:25] = np.asarray(jt.axis_cross).reshape(9)
            const[i, 25:34] = np.asarray(jt.axis_cross2).reshape(9)
            geometry = [None, None, *(jt.xyz_names or (None, None, None))]
        slots += [*geometry, jt.mass_name, *jt.com_names,
                  *(jt.inertia_names[k] for k in _INERTIA_KEYS), jt.stiffness_name]
    slots += list(gravity_names)
    columns: dict[str, list[int]] = {}
    for col, name in enumerate(slots):
        if name:
            columns.setdefault(name, []).append(col)
    return _Packed(kind=kind, const=const, slots=tuple(slots),
                   columns=MappingProxyType({k: tuple(v) for k, v in columns.items()}))


# --------------------------------------------------------------------------------------------
# The model
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class RobotModel:
    """Rigid-link dynamics of an elastic-joint robot, eqs. (2)-(3) (Spong's model).

    Every method takes ``params``: ``None`` for the nominal values, or a mapping from parameter
    name (a spec path, see :attr:`param_names`) to a float or an array of shape (B,); missing
    names take their nominal values. ``q`` and ``dq`` have shape (n,) or (B, n). The batch of
    the result is the common batch of ``q`` and of every array in ``params`` (a parameter array
    of shape (B,) with ``q`` of shape (n,) gives B results); without any batch the leading axis
    is dropped.
    """

    n: int
    """Number of joints (links)."""
    joint_types: tuple[str, ...]
    """``"revolute"`` or ``"prismatic"`` per joint."""
    param_names: tuple[str, ...]
    """Every scalar parameter of the spec, in ``spec.parameters`` order."""
    nominal: Mapping[str, float]
    """Nominal value of every parameter (read-only)."""
    name: str = ""
    """Spec name, for messages."""
    _joints: tuple[_Joint, ...] = field(default=(), repr=False)
    _gravity_names: tuple[str, ...] = field(default=(), repr=False)
    _memo: OrderedDict[bytes, NDArray[np.float64]] = field(
        default_factory=OrderedDict, init=False, repr=False, compare=False)
    """Recent small results by their inputs (not an init field: a copy made with
    ``dataclasses.replace``, e.g. with other nominal values, starts with its own)."""
    compiled: bool = field(default=_kernel.AVAILABLE, repr=False, compare=False)
    """Evaluate D, C q̇ + G and q̈ with the compiled kernel (:mod:`fjm_verify.dynamics_kernel`);
    False: the numpy kernels below (the reference)."""
    _base_row: list[NDArray[np.float64]] = field(
        default_factory=list, init=False, repr=False, compare=False)
    """The parameter row of the nominal values, packed once (per copy: see ``_memo``)."""

    def __reduce__(self) -> tuple[Any, ...]:
        """Pickled by its fields (the nominal values as a plain dict; memo and caches are
        not sent): a worker process (fjm_verify.background) gets the same model."""
        return (_restore_model, (self.n, self.joint_types, self.param_names, dict(self.nominal),
                                 self.name, self._joints, self._gravity_names, self.compiled))

    @functools.cached_property
    def _packed(self) -> _Packed:
        return _pack_chain(self._joints, self._gravity_names)

    # ---- parameters ------------------------------------------------------------------------

    def resolve(self, params: Mapping[str, ArrayLike] | None = None) -> dict[str, Scalar]:
        """Complete a parameter mapping with the nominal values.

        Parameters
        ----------
        params
            ``None`` or a mapping from parameter name to a float or an array of shape (B,).

        Returns
        -------
        dict
            Every parameter name mapped to a float or a float64 array of shape (B,).

        Raises
        ------
        ModelError
            For an unknown name, a value that is not real and finite, or arrays whose
            lengths disagree.
        """
        values: dict[str, Scalar] = dict(self.nominal)
        if params is None:
            return values
        if not isinstance(params, Mapping):
            raise ModelError(f"params: expected a mapping from parameter name to value, got "
                             f"{type(params).__name__}")
        unknown = [k for k in params if k not in self.nominal]
        if unknown:
            lines = []
            for k in unknown:
                close = difflib.get_close_matches(str(k), self.param_names, n=1)
                hint = f" (did you mean {close[0]!r}?)" if close else ""
                lines.append(f"{k!r}{hint}")
            raise ModelError(f"{self.name}: unknown parameter name(s): {', '.join(lines)}")
        sizes = set()
        for k, raw in params.items():
            if isinstance(raw, bool):
                raise ModelError(f"params[{k!r}]: expected a number or an array, got a boolean")
            arr = np.asarray(raw)
            if np.iscomplexobj(arr) or not (np.issubdtype(arr.dtype, np.number)):
                raise ModelError(f"params[{k!r}]: expected real numbers, got dtype {arr.dtype}")
            arr = arr.astype(np.float64)
            if arr.ndim > 1:
                raise ModelError(f"params[{k!r}]: expected a number or shape (B,), got shape "
                                 f"{arr.shape}")
            if not np.all(np.isfinite(arr)):
                raise NonFiniteError(f"params[{k!r}]: expected finite values")
            if arr.ndim == 0:
                values[k] = float(arr)
            else:
                values[k] = arr
                sizes.add(arr.shape[0])
        if len(sizes - {1}) > 1:
            raise ModelError(f"params: parameter arrays have different lengths {sorted(sizes)}")
        return values

    @staticmethod
    def _param_batch(values: Mapping[str, Scalar]) -> int | None:
        sizes = {v.shape[0] for v in values.values() if isinstance(v, np.ndarray)}
        if not sizes:
            return None
        big = sizes - {1}
        return big.pop() if big else 1

    # ---- batching --------------------------------------------------------------------------

    def _as_config(self, x: ArrayLike, label: str) -> NDArray[np.float64]:
        if type(x) is np.ndarray and x.dtype == np.float64 and x.ndim in (1, 2) \
                and x.shape[-1] == self.n and np.isfinite(x).all():
            return x            # the common case, checked in one operation
        arr = np.asarray(x)
        if np.iscomplexobj(arr) or not np.issubdtype(arr.dtype, np.number):
            raise ModelError(f"{label}: expected real numbers, got dtype {arr.dtype}")
        arr = arr.astype(np.float64, copy=False)
        if arr.ndim not in (1, 2) or arr.shape[-1] != self.n:
            raise ModelError(f"{label}: expected shape ({self.n},) or (B, {self.n}), got "
                             f"{arr.shape}")
        if not np.all(np.isfinite(arr)):
            raise NonFiniteError(f"{label}: expected finite values")
        return arr

    def _memoised(self, tag: str, arrays: Sequence[ArrayLike],
                  params: Mapping[str, ArrayLike] | None,
                  compute: Callable[[], NDArray[np.float64]]) -> NDArray[np.float64]:
        """``compute()``, or a copy of its earlier result for exactly the same inputs (small
        batches only; the result is a pure function of them, so this changes no number)."""
        if self.compiled and params and any(
                isinstance(v, np.ndarray) and v.size > 1 for v in params.values()):
            return compute()        # per-row parameters: hashing them costs more than this
        key = _memo_key(tag, arrays, params)
        if key is None:
            return compute()
        hit = self._memo.get(key)
        if hit is not None:
            self._memo.move_to_end(key)
            return hit.copy()
        out = compute()
        self._memo[key] = out.copy()
        if len(self._memo) > MEMO_SIZE:
            self._memo.popitem(last=False)
        return out

    def _batch(self, values: Mapping[str, Scalar], arrays: Sequence[NDArray[np.float64]],
               configs: Sequence[tuple[ArrayLike, str]]) -> tuple[bool, int]:
        """(no batch at all, the common batch size) of the configurations and parameters."""
        batches = [a.shape[0] for a in arrays if a.ndim == 2]
        pb = self._param_batch(values)
        if pb is not None:
            batches.append(pb)
        big = set(batches) - {1}
        if len(big) > 1:
            raise ModelError(f"batch sizes disagree: {', '.join(lbl for _, lbl in configs)} "
                             f"and params give {sorted(set(batches))}")
        single = not batches
        total = (big.pop() if big else 1) if batches else 1
        return single, total

    def _run(
        self,
        kernel: Callable[..., NDArray[np.float64]],
        params: Mapping[str, ArrayLike] | None,
        configs: Sequence[tuple[ArrayLike, str]],
        tail: tuple[int, ...],
    ) -> NDArray[np.float64]:
        """Evaluate ``kernel(chain, *extra)`` chunk by chunk; result shape (B,) + tail."""
        values = self.resolve(params)
        arrays = [self._as_config(x, label) for x, label in configs]
        single, total = self._batch(values, arrays, configs)
        out = np.empty((total,) + tail)
        for start in range(0, total, CHUNK):
            stop = min(start + CHUNK, total)
            b = stop - start
            chunk_vals: dict[str, Scalar] = {}
            for k, val in values.items():
                if isinstance(val, np.ndarray):
                    chunk_vals[k] = (np.broadcast_to(val, (b,)) if val.shape[0] == 1
                                     else val[start:stop])
                else:
                    chunk_vals[k] = val
            cols = []
            for a in arrays:
                if a.ndim == 1 or a.shape[0] == 1:
                    cols.append(np.broadcast_to(a.reshape(-1)[:, None], (self.n, b)))
                else:
                    cols.append(np.ascontiguousarray(a[start:stop].T))
            chain = _chain(self._joints, cols[0], chunk_vals, self._gravity_names) \
                if cols else None
            out[start:stop] = kernel(chain, *cols[1:]) if cols else kernel(chunk_vals, b)
        return out[0] if single else out

    def _parameter_rows(self, params: Mapping[str, ArrayLike] | None) -> NDArray[np.float64]:
        """The kernel's parameter rows (1 or B, slots): the nominal row with ``params`` written
        over it. Float arrays are taken as they are and checked once, all together; anything
        else goes through :meth:`resolve` (which also gives every error its message)."""
        pk = self._packed
        if not self._base_row:
            self._base_row.append(np.array(
                [self.nominal[name] if name else 0.0 for name in pk.slots], dtype=np.float64))
        base = self._base_row[0]
        items = list((params or {}).items())
        plain = all(type(v) is float or (type(v) is np.ndarray and v.dtype == np.float64
                                         and v.ndim <= 1) for _, v in items) \
            if isinstance(params, Mapping) or params is None else False
        if not plain or any(k not in self.nominal for k, _ in items):
            values = self.resolve(params)
            items = [(k, values[k]) for k in (params or {})]
        sizes = {v.shape[0] for _, v in items if isinstance(v, np.ndarray) and v.ndim == 1}
        if len(sizes - {1}) > 1:
            self.resolve(params)          # raises: lengths disagree
        rows = max(sizes, default=1)
        par = np.empty((rows, base.size))
        par[:] = base
        for name, val in items:
            for col in pk.columns.get(name, ()):
                par[:, col] = val
        unpacked = [v for k, v in items if k not in pk.columns]
        if not np.isfinite(par).all() or not all(np.isfinite(v).all() for v in unpacked):
            self.resolve(params)          # raises with the parameter's name
            raise ModelError(f"{self.name}: parameter values must be finite")
        return par

    def _run_compiled(self, what: int, params: Mapping[str, ArrayLike] | None,
                      configs: Sequence[tuple[ArrayLike, str]]) -> NDArray[np.float64]:
        """D (``WANT_D``), C q̇ + G (``WANT_BIAS``) or q̈ (``WANT_ACC``) by the compiled kernel;
        ``configs`` are q, then dq and theta as the quantity needs; same shapes as
        :meth:`_run`."""
        arrays = [self._as_config(x, label) for x, label in configs]
        par = self._parameter_rows(params)
        values = {"": par[:, 0]} if par.shape[0] > 1 else {}
        single, total = self._batch(values, arrays, configs)
        pk = self._packed
        rowed = [_kernel.kernel_array(a.reshape(-1, self.n)) for a in arrays]
        while len(rowed) < 3:
            rowed.append(rowed[0])
        n = self.n
        empty2 = np.empty((0, n))
        matrix = what in (_kernel.WANT_D, _kernel.WANT_DDOT)
        out_d = np.empty((total, n, n)) if matrix else np.empty((0, n, n))
        out_b = np.empty((total, n)) if what == _kernel.WANT_BIAS else empty2
        out_a = np.empty((total, n)) if what in (_kernel.WANT_ACC, _kernel.WANT_SOLVE) \
            else empty2
        _kernel.evaluate(what, pk.kind, pk.const, par, rowed[0], rowed[1], rowed[2],
                         out_d, out_b, out_a)
        out = out_d if matrix else out_b if what == _kernel.WANT_BIAS else out_a
        return out[0] if single else out

    # ---- dynamics --------------------------------------------------------------------------

    def inertia(self, q: ArrayLike, params: Mapping[str, ArrayLike] | None = None
                ) -> NDArray[np.float64]:
        """Link inertia matrix D(q, σ) of eq. (2), shape (..., n, n); symmetric positive
        definite. Rotor inertia about the rotor axis is not included (it is J).

        Parameters
        ----------
        q
            Joint positions, shape (n,) or (B, n) [rad or m].
        params
            Parameter values by name (floats or arrays of shape (B,)); None: the nominal values.

        Returns
        -------
        ndarray
            D(q, σ), shape (B, n, n), or (n, n) without a batch [kg m², kg m or kg].
        """
        if self.compiled:
            return self._memoised("D", (q,), params, lambda: self._run_compiled(
                _kernel.WANT_D, params, [(q, "q")]))
        return self._memoised("D", (q,), params, lambda: self._run(
            _inertia_kernel, params, [(q, "q")], (self.n, self.n)))

    def coriolis(self, q: ArrayLike, dq: ArrayLike,
                 params: Mapping[str, ArrayLike] | None = None) -> NDArray[np.float64]:
        """Coriolis/centrifugal matrix C(q, q̇, σ) of eq. (2), the Christoffel-symbol form
        C_kj = Σ_i ½ (∂D_kj/∂q_i + ∂D_ki/∂q_j − ∂D_ij/∂q_k) q̇_i, shape (..., n, n).

        With this choice Ḋ − 2C is skew-symmetric.

        Parameters
        ----------
        q, dq
            Joint positions [rad or m] and velocities [rad/s or m/s], shape (n,) or (B, n).
        params
            Parameter values by name (floats or arrays of shape (B,)); None: the nominal values.

        Returns
        -------
        ndarray
            C(q, q̇, σ), shape (B, n, n), or (n, n) without a batch.
        """
        return self._run(lambda ch, dqc: _coriolis_kernel(ch, dqc), params,
                         [(q, "q"), (dq, "dq")], (self.n, self.n))

    def inertia_rate(self, q: ArrayLike, dq: ArrayLike,
                     params: Mapping[str, ArrayLike] | None = None) -> NDArray[np.float64]:
        """Ḋ = Σ_i ∂D/∂q_i q̇_i, the rate of the inertia matrix along q̇, exactly (no
        difference): C + Cᵀ of the Christoffel matrix (:meth:`coriolis`) in numpy, one
        kinematic pass in the compiled kernel (``dynamics_kernel.WANT_DDOT``).

        Parameters
        ----------
        q, dq
            Joint positions [rad or m] and velocities [rad/s or m/s], shape (n,) or (B, n).
        params
            Parameter values by name (floats or arrays of shape (B,)); None: the nominal values.

        Returns
        -------
        ndarray
            Ḋ(q, q̇, σ), shape (B, n, n), or (n, n) without a batch [kg m²/s].
        """
        if self.compiled:
            return self._run_compiled(_kernel.WANT_DDOT, params, [(q, "q"), (dq, "dq")])
        c = self.coriolis(q, dq, params)
        return c + np.swapaxes(c, -1, -2)

    def gravity(self, q: ArrayLike, params: Mapping[str, ArrayLike] | None = None
                ) -> NDArray[np.float64]:
        """Gravity vector G(q, σ) = ∂P/∂q of eq. (2), P = −Σ m_i gᵀ p_ci; shape (..., n).

        Parameters
        ----------
        q
            Joint positions, shape (n,) or (B, n) [rad or m].
        params
            Parameter values by name (floats or arrays of shape (B,)); None: the nominal values.

        Returns
        -------
        ndarray
            G(q, σ), shape (B, n), or (n,) without a batch [N m or N].
        """
        return self._run(_gravity_kernel, params, [(q, "q")], (self.n,))

    def bias(self, q: ArrayLike, dq: ArrayLike,
             params: Mapping[str, ArrayLike] | None = None) -> NDArray[np.float64]:
        """C(q, q̇) q̇ + G(q), shape (..., n), by recursive Newton-Euler (O(n), no matrix).

        Parameters
        ----------
        q, dq
            Joint positions [rad or m] and velocities [rad/s or m/s], shape (n,) or (B, n).
        params
            Parameter values by name (floats or arrays of shape (B,)); None: the nominal values.

        Returns
        -------
        ndarray
            C(q, q̇, σ) q̇ + G(q, σ), shape (B, n), or (n,) without a batch [N m or N].
        """
        if self.compiled:
            return self._memoised("bias", (q, dq), params, lambda: self._run_compiled(
                _kernel.WANT_BIAS, params, [(q, "q"), (dq, "dq")]))
        return self._memoised("bias", (q, dq), params, lambda: self._run(
            lambda ch, dqc: _bias_kernel(ch, dqc), params, [(q, "q"), (dq, "dq")], (self.n,)))

    def solve_inertia(self, q: ArrayLike, rhs: ArrayLike,
                      params: Mapping[str, ArrayLike] | None = None) -> NDArray[np.float64]:
        """x = D(q, σ)⁻¹ b, without forming the inverse.

        Parameters
        ----------
        q
            Joint positions, shape (n,) or (B, n) [rad or m].
        rhs
            The right-hand side b, shape (n,) or (B, n).
        params
            Parameter values by name (floats or arrays of shape (B,)); None: the nominal values.

        Returns
        -------
        ndarray
            D⁻¹ b, shape (B, n), or (n,) without a batch.
        """
        if self.compiled:
            return self._run_compiled(_kernel.WANT_SOLVE, params, [(q, "q"), (q, "q"),
                                                                   (rhs, "rhs")])
        d = self.inertia(q, params)
        b = np.asarray(rhs, dtype=float)
        return np.asarray(np.linalg.solve(d, b[..., None])[..., 0])

    def solve_inertia_with_rate(self, q: ArrayLike, dq: ArrayLike, rhs: ArrayLike,
                                drhs: ArrayLike, params: Mapping[str, ArrayLike] | None = None
                                ) -> tuple[NDArray[np.float64], ...]:
        """y = D⁻¹ b and its rate ẏ = D⁻¹ (ḃ − Ḋ y) along q̇, and Ḋ (u̇1's α̇1): one
        kinematic pass per row in the compiled kernel (``dynamics_kernel.solve_with_rate``),
        :meth:`solve_inertia` and :meth:`inertia_rate` in numpy.

        Parameters
        ----------
        q, dq
            Joint positions and velocities, shape (B, n).
        rhs, drhs
            b and ḃ, shape (B, n).
        params
            Parameter values by name (floats only: one parameter row); None: the nominal
            values.

        Returns
        -------
        tuple of ndarray
            (y, ẏ, Ḋ), shapes (B, n), (B, n), (B, n, n).
        """
        if self.compiled:
            qa = self._as_config(q, "q").reshape(-1, self.n)
            dqa = self._as_config(dq, "dq").reshape(-1, self.n)
            par = self._parameter_rows(params)
            if par.shape[0] == 1 and qa.shape == dqa.shape:
                rows, n = qa.shape
                y, dy = np.empty((rows, n)), np.empty((rows, n))
                rate = np.empty((rows, n, n))
                _kernel.solve_with_rate(
                    self._packed.kind, self._packed.const, par, _kernel.kernel_array(qa),
                    _kernel.kernel_array(dqa), _kernel.kernel_array(rhs),
                    _kernel.kernel_array(drhs), y, dy, np.empty((rows, n, n)), rate)
                return y, dy, rate
        rate = self.inertia_rate(q, dq, params)
        y = self.solve_inertia(q, rhs, params)
        dy = self.solve_inertia(q, np.asarray(drhs) - np.einsum("bij,bj->bi", rate, y), params)
        return y, dy, rate

    def acceleration(self, q: ArrayLike, dq: ArrayLike, theta: ArrayLike,
                     params: Mapping[str, ArrayLike] | None = None) -> NDArray[np.float64]:
        """Link acceleration q̈ = D⁻¹ (K (θ − q) − C q̇ − G) of the first line of (3).

        Parameters
        ----------
        q, dq
            Joint positions [rad or m] and velocities [rad/s or m/s], shape (n,) or (B, n).
        theta
            Motor positions [rad or m], shape (n,) or (B, n).
        params
            Parameter values by name (floats or arrays of shape (B,)); None: the nominal values.

        Returns
        -------
        ndarray
            q̈, shape (B, n), or (n,) without a batch [rad/s² or m/s²].
        """
        if self.compiled:
            return self._run_compiled(_kernel.WANT_ACC, params,
                                      [(q, "q"), (dq, "dq"), (theta, "theta")])
        qa, tha = np.asarray(q, dtype=float), np.asarray(theta, dtype=float)
        d = self.inertia(q, params)
        k = np.diagonal(self.stiffness(params), axis1=-2, axis2=-1)
        rhs = k * (tha - qa) - self.bias(q, dq, params)
        return np.asarray(np.linalg.solve(d, rhs[..., None])[..., 0])

    def kinetic_energy(self, q: ArrayLike, dq: ArrayLike,
                       params: Mapping[str, ArrayLike] | None = None) -> NDArray[np.float64]:
        """Link kinetic energy ½ q̇ᵀ D(q) q̇, shape (...,).

        Parameters
        ----------
        q, dq
            Joint positions [rad or m] and velocities [rad/s or m/s], shape (n,) or (B, n).
        params
            Parameter values by name (floats or arrays of shape (B,)); None: the nominal values.

        Returns
        -------
        ndarray
            Kinetic energy of the links, shape (B,), or a 0-d array without a batch [J].
        """
        return self._run(lambda ch, dqc: _kinetic_kernel(ch, dqc), params,
                         [(q, "q"), (dq, "dq")], ())

    def potential_energy(self, q: ArrayLike, params: Mapping[str, ArrayLike] | None = None
                         ) -> NDArray[np.float64]:
        """Gravity potential energy P = −Σ m_i gᵀ p_ci (base-frame origin as datum), (...,).

        Parameters
        ----------
        q
            Joint positions, shape (n,) or (B, n) [rad or m].
        params
            Parameter values by name (floats or arrays of shape (B,)); None: the nominal values.

        Returns
        -------
        ndarray
            Gravity potential energy, shape (B,), or a 0-d array without a batch [J].
        """
        return self._run(_potential_kernel, params, [(q, "q")], ())

    def stiffness(self, params: Mapping[str, ArrayLike] | None = None) -> NDArray[np.float64]:
        """Joint stiffness K(σ) of eq. (2) as a diagonal matrix, shape (..., n, n)."""
        names = [jt.stiffness_name for jt in self._joints]
        return self._run(lambda v, b: _diagonal(v, names, b), params, [], (self.n, self.n))

    def rotor_inertia(self, params: Mapping[str, ArrayLike] | None = None
                      ) -> NDArray[np.float64]:
        """Rotor inertia J(σ) of eq. (2) as a diagonal matrix, shape (..., n, n)."""
        names = [jt.rotor_name for jt in self._joints]
        return self._run(lambda v, b: _diagonal(v, names, b), params, [], (self.n, self.n))


def _diagonal(values: Mapping[str, Scalar], names: Sequence[str], b: int) -> NDArray[np.float64]:
    out = np.zeros((b, len(names), len(names)))
    for i, name in enumerate(names):
        out[:, i, i] = values[name]
    return out


def _restore_model(n: int, joint_types: tuple[str, ...], param_names: tuple[str, ...],
                   nominal: dict[str, float], name: str, joints: tuple[_Joint, ...],
                   gravity_names: tuple[str, ...], compiled: bool) -> RobotModel:
    """The model of :meth:`RobotModel.__reduce__` (compiled only where the kernel is)."""
    return RobotModel(n=n, joint_types=joint_types, param_names=param_names,
                      nominal=MappingProxyType(nominal), name=name, _joints=joints,
                      _gravity_names=gravity_names, compiled=compiled and _kernel.AVAILABLE)


def build_model(spec: RobotSpec) -> RobotModel:
    """Build the dynamics model of a validated spec.

    Parameters
    ----------
    spec
        The spec, from :func:`fjm_verify.load_spec`.

    Returns
    -------
    RobotModel
        Evaluates D, C, G, K, J of eq. (2) for batches of configurations and parameters.

    Raises
    ------
    ModelError
        If the geometry is ambiguous (a DH field that the joint type does not use is set).
    """
    joints = _describe_joints(spec)
    names = tuple(p.name for p in spec.parameters)
    nominal = MappingProxyType({p.name: float(p.param.nominal) for p in spec.parameters})
    return RobotModel(
        n=spec.n,
        joint_types=tuple(link.joint.type for link in spec.doc.robot.links),
        param_names=names,
        nominal=nominal,
        name=spec.name,
        _joints=joints,
        _gravity_names=tuple(f"gravity[{k}]" for k in range(3)),
    )


def _memo_key(tag: str, arrays: Sequence[ArrayLike], params: Mapping[str, ArrayLike] | None
              ) -> bytes | None:
    """A digest of the exact inputs of a small evaluation; None when it is not to be kept
    (a large batch, or inputs that are not plain numbers: the evaluation checks those)."""
    try:
        values = [np.asarray(a) for a in arrays]
        items = sorted((params or {}).items())
        extra = [(k, np.asarray(v)) for k, v in items]
    except (TypeError, ValueError):
        return None
    for arr in [*values, *(v for _, v in extra)]:
        if arr.dtype.kind not in "fiu" or arr.size > MEMO_MAX_ROWS * 64 or \
                (arr.ndim >= 1 and arr.shape[0] > MEMO_MAX_ROWS):
            return None
    h = hashlib.blake2b(tag.encode(), digest_size=20)
    for arr in values:
        h.update(repr(arr.shape).encode())
        h.update(np.ascontiguousarray(arr, dtype=np.float64).tobytes())
    for k, arr in extra:
        h.update(k.encode())
        h.update(repr(arr.shape).encode())
        h.update(np.ascontiguousarray(arr, dtype=np.float64).tobytes())
    return h.digest()
