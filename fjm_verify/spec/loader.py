"""Loading a spec: file or text -> validated, typed :class:`RobotSpec`.

``load_spec`` reads the file within the size limit, ``_compose`` (:mod:`.yaml_reader`) turns
it into data with a line map, and ``_validate`` evaluates the named constants, checks the
magnitudes of all numbers, validates the document (:mod:`.document`) with the context its
checks need and collects every problem, with its line, into one
:class:`~fjm_verify.errors.SpecError` (:mod:`.messages`). The result, :class:`RobotSpec`,
carries the document, the evaluated constants and setpoint, and every scalar physical
parameter as a :class:`ParameterInfo`: its spec path, its value, its role in the model and
the link it belongs to (``iter_parameters``). ``json_schema`` describes the format for editors.
"""

from __future__ import annotations

import hashlib
import keyword
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
from pydantic import ValidationError

from .. import expr, limits
from ..errors import SpecError
from .document import (
    _ALL_FIELDS,
    _INERTIA_KEYS,
    _RHO_VARIABLE,
    FORMAT,
    Param,
    Robot,
    SpecDocument,
    _evaluate,
    _expression,
    _finite_number,
)
from .messages import LineMap, Loc, _fmt_loc, _format_errors, _line_of, _num, _short
from .urdf_section import UrdfSource, resolve
from .yaml_reader import _compose

ParameterRole = Literal["gravity", "mass", "com", "inertia", "length", "stiffness",
                        "rotor_inertia"]
"""What a parameter is in Spong's model: ``gravity`` (a component of the gravity vector,
enters G only); the inertial and geometric parameters of a link, which enter D (and C, G):
``mass``, ``com`` (a centre-of-mass coordinate), ``inertia`` (an entry of the inertia
tensor), ``length`` (a DH ``a`` or ``d``, or a coordinate of a joint origin); ``stiffness``
(K_i, enters K only); ``rotor_inertia`` (J_i, enters J only)."""


@dataclass(frozen=True)
class ParameterInfo:
    """One scalar physical parameter of the robot, addressed by its path in the spec."""

    name: str
    """Path of the field below ``robot``, e.g. ``links[0].mass``; the key of ``params`` maps."""
    param: Param
    """The validated value: nominal, range, time variation."""
    role: ParameterRole
    """What the parameter is in the model (see :data:`ParameterRole`)."""
    link: int | None
    """Index of the link (and joint) it belongs to, from 0; None for gravity."""


@dataclass(frozen=True)
class RobotSpec:
    """A validated spec, ready for the model and the analysis stages."""

    path: str
    """File the spec was read from."""
    sha256: str
    """SHA-256 of the file's bytes."""
    doc: SpecDocument
    """The validated document."""
    constants: Mapping[str, float]
    """Evaluated named constants."""
    parameters: tuple[ParameterInfo, ...]
    """Every scalar physical parameter, in spec order."""
    setpoint: np.ndarray = field(repr=False)
    """q_d, evaluated."""
    urdf: UrdfSource | None = None
    """The URDF the robot was read from (``robot.urdf``), or None for a list of links."""

    @property
    def name(self) -> str:
        """The spec's name."""
        return self.doc.name

    @property
    def n(self) -> int:
        """Number of links (joints)."""
        return len(self.doc.robot.links)

    @property
    def u_max(self) -> np.ndarray | None:
        """Motor torque limits per joint (inf where a joint states none); None when no
        joint states one."""
        limits_ = [link.joint.u_max for link in self.doc.robot.links]
        if all(v is None for v in limits_):
            return None
        return np.array([math.inf if v is None else float(v) for v in limits_])

    @property
    def uncertain(self) -> tuple[ParameterInfo, ...]:
        """The parameters whose true value may differ from the nominal one (sigma)."""
        return tuple(p for p in self.parameters if p.param.is_uncertain)

    def parameter(self, name: str) -> Param:
        """The parameter at spec path ``name`` (e.g. ``links[0].mass``)."""
        return self.parameter_info(name).param

    def parameter_info(self, name: str) -> ParameterInfo:
        """The entry of :attr:`parameters` at spec path ``name``, with its role and link."""
        for p in self.parameters:
            if p.name == name:
                return p
        raise KeyError(name)

    def nominal_params(self) -> dict[str, float]:
        """Every parameter's nominal value, keyed by name."""
        return {p.name: p.param.nominal for p in self.parameters}


def iter_parameters(robot: Robot) -> list[ParameterInfo]:
    """Every scalar :class:`Param` of ``robot`` with its spec path, role and link, in a fixed
    order."""
    out: list[ParameterInfo] = []
    for k, g in enumerate(robot.gravity):
        out.append(ParameterInfo(f"gravity[{k}]", g, "gravity", None))
    for i, link in enumerate(robot.links):
        base = f"links[{i}]"
        out.append(ParameterInfo(f"{base}.mass", link.mass, "mass", i))
        for k, c in enumerate(link.com):
            out.append(ParameterInfo(f"{base}.com[{k}]", c, "com", i))
        for key in _INERTIA_KEYS:
            out.append(ParameterInfo(f"{base}.inertia.{key}", getattr(link.inertia, key),
                                     "inertia", i))
        j = link.joint
        if j.dh is not None:
            out.append(ParameterInfo(f"{base}.joint.dh.a", j.dh.a, "length", i))
            out.append(ParameterInfo(f"{base}.joint.dh.d", j.dh.d, "length", i))
        if j.origin is not None:
            for k, c in enumerate(j.origin.xyz):
                out.append(ParameterInfo(f"{base}.joint.origin.xyz[{k}]", c, "length", i))
        out.append(ParameterInfo(f"{base}.joint.stiffness", j.stiffness, "stiffness", i))
        out.append(ParameterInfo(f"{base}.joint.rotor_inertia", j.rotor_inertia,
                                 "rotor_inertia", i))
    return out


def _reserved_name(name: str) -> str | None:
    if not name.isidentifier() or keyword.iskeyword(name):
        return "is not a valid name (letters, digits and '_', not starting with a digit)"
    if name == "t":
        return "is reserved for time in variations"
    if name in expr.CONSTANTS:
        return "is a built-in constant of expressions"
    if name in expr.FUNCTIONS:
        return "is a function of expressions"
    if _RHO_VARIABLE.fullmatch(name):
        return "is reserved for the error-state variables of rho expressions"
    return None


def _eval_constants(
    raw: Any, lines: LineMap, path: str, problems: list[tuple[int, str]]
) -> tuple[dict[str, float], frozenset[str]]:
    """Evaluate ``constants`` in order; returns the good ones and the names of the bad ones."""
    consts: dict[str, float] = {}
    bad: set[str] = set()
    if not isinstance(raw, Mapping):
        return consts, frozenset()
    for name, value in raw.items():
        loc: Loc = ("constants", name)
        line = _line_of(loc, lines) or 0
        where = f"{path}:{line}: constants.{name}"
        reason = _reserved_name(name)
        if reason:
            problems.append((line, f"{where}: {name!r} {reason}; choose another name"))
            bad.add(name)
            continue
        if isinstance(value, bool) or not isinstance(value, (int, float, str)):
            bad.add(name)
            continue  # pydantic reports the type
        if isinstance(value, str):
            ctx = {"constants": consts, "bad_constants": frozenset(bad)}
            e, msg = _expression(value, frozenset(), ctx, "a constant")
            if e is None:
                if msg:
                    problems.append((line, f"{where}: {msg}"))
                bad.add(name)
                continue
            result = _evaluate(e, consts)
            v = float(result) if result.shape == () else math.nan
        else:
            try:
                v = _finite_number(value)
            except ValueError:
                bad.add(name)
                continue  # pydantic reports it
        if not math.isfinite(v):
            problems.append((line, f"{where}: {_short(value, 40)} evaluates to {v!r}, not a "
                             "finite number"))
            bad.add(name)
            continue
        consts[name] = v
    return consts, frozenset(bad)


def load_spec(path: str | Path) -> RobotSpec:
    """Read, validate and type a spec file.

    Parameters
    ----------
    path
        The YAML file.

    Returns
    -------
    RobotSpec
        The validated spec; its ``sha256`` is the hash of the file's bytes.

    Raises
    ------
    SpecError
        With every problem found, each naming the file, line and field.
    """
    path = str(path)
    text, raw_bytes = read_text(path)
    data, lines = _compose(text, path)
    return _validate(data, lines, path, hashlib.sha256(raw_bytes).hexdigest())


def read_text(path: str) -> tuple[str, bytes]:
    """A spec file's text and bytes, within :data:`~fjm_verify.limits.MAX_SPEC_BYTES`.

    Parameters
    ----------
    path
        The YAML file.

    Returns
    -------
    tuple
        (the text, decoded as UTF-8 with an optional BOM; the bytes, for the hash).

    Raises
    ------
    SpecError
        An unreadable or oversized file, or one that is not UTF-8.
    """
    raw = limits.read_limited(path, limits.MAX_SPEC_BYTES, "spec",
                              lambda msg: SpecError(path, [f"{path}: {msg}"]))
    try:
        return raw.decode("utf-8-sig"), raw
    except UnicodeDecodeError:
        raise SpecError(path, [f"{path}: the spec is not UTF-8 text"]) from None


def load_spec_text(text: str, path: str = "<string>") -> RobotSpec:
    """Validate a spec given as YAML text (for tests and tools); ``sha256`` hashes its UTF-8.

    Parameters
    ----------
    text
        The YAML text.
    path
        The name its messages give the spec.

    Returns
    -------
    RobotSpec
        The validated spec.

    Raises
    ------
    SpecError
        With every problem found, each naming the file, line and field.
    """
    if len(text.encode("utf-8", "surrogatepass")) > limits.MAX_SPEC_BYTES:
        raise SpecError(path, [f"{path}: the spec is more than the limit of "
                               f"{limits.MAX_SPEC_BYTES} bytes (docs/limits.md)"])
    data, lines = _compose(text, path)
    return _validate(data, lines, path, hashlib.sha256(text.encode()).hexdigest())


#: Fields whose numbers must be positive: below limits.MIN_POSITIVE they are refused too.
_POSITIVE_FIELDS = frozenset({"mass", "stiffness", "rotor_inertia", "u_max", "L11", "L21", "L12",
                              "L22", "eps1", "eps2", "z_radius", "horizon"})


def _magnitude_problems(data: Any, lines: LineMap, path: str) -> list[tuple[int, str]]:
    """Numbers beyond limits.MAX_MAGNITUDE anywhere, and positive quantities below
    limits.MIN_POSITIVE (docs/limits.md); walked without recursion."""
    out: list[tuple[int, str]] = []
    stack: list[tuple[Loc, Any]] = [((), data)]
    while stack:
        loc, v = stack.pop()
        if isinstance(v, Mapping):
            stack.extend((loc + (k,), x) for k, x in v.items())
        elif isinstance(v, list):
            stack.extend((loc + (i,), x) for i, x in enumerate(v))
        elif isinstance(v, (int, float)) and not isinstance(v, bool):
            try:
                size = abs(float(v))
            except OverflowError:
                size = math.inf
            line = _line_of(loc, lines) or 0
            where = f"{path}:{line}: {_fmt_loc(loc)}"
            if isinstance(v, int) and not math.isfinite(size):   # beyond any float
                # the words of a number field's own refusal (messages.py), so that the two
                # are one problem there, and an integer field (a seed) refuses it too
                out.append((line, f"{where}: number too large: {_short(v, 30)}"))
            elif size > limits.MAX_MAGNITUDE and math.isfinite(size):
                out.append((line, f"{where}: {_num(v)} is beyond the largest magnitude "
                            f"accepted, {limits.MAX_MAGNITUDE:g} (SI units; docs/limits.md)"))
            elif 0 < size < limits.MIN_POSITIVE and any(
                    part in _POSITIVE_FIELDS for part in loc if isinstance(part, str)):
                out.append((line, f"{where}: {_num(v)} is below the smallest positive value "
                            f"accepted, {limits.MIN_POSITIVE:g} (docs/limits.md)"))
    return out


def translate_urdf(data: dict[str, Any], lines: LineMap, path: str
                   ) -> tuple[dict[str, Any], UrdfSource | None]:
    """``data`` with a URDF ``robot`` section replaced by the list of links it translates
    to (as loading does); other data unchanged.

    Parameters
    ----------
    data
        The spec's data.
    lines
        Line of every location of the spec.
    path
        The spec file (``robot.urdf`` is relative to its folder).

    Returns
    -------
    tuple
        (the data, the URDF's source or None).

    Raises
    ------
    SpecError
        The problems of the URDF section (or of the constants it may use).
    """
    robot = data.get("robot")
    if not isinstance(robot, Mapping) or "urdf" not in robot:
        return data, None
    problems: list[tuple[int, str]] = []
    consts, bad = _eval_constants(data.get("constants"), lines, path, problems)
    out, urdf, found = resolve(data, lines, path, {"constants": consts, "bad_constants": bad,
                                                   "horizon": _horizon(data)})
    if problems or found:
        raise SpecError(path, [text for _, text in sorted(problems + found,
                                                          key=lambda p: p[0])])
    return dict(out), urdf


def _validate(data: Any, lines: LineMap, path: str, sha: str, equations: bool = True
              ) -> RobotSpec:
    if not isinstance(data, Mapping):
        raise SpecError(path, [f"{path}:1: the spec must be a mapping of fields, got "
                               f"{type(data).__name__}"])
    problems: list[tuple[int, str]] = list(_magnitude_problems(data, lines, path))
    consts, bad = _eval_constants(data.get("constants"), lines, path, problems)
    robot = data.get("robot")
    robot = robot if isinstance(robot, Mapping) else {}
    horizon = _horizon(data)
    urdf: UrdfSource | None = None
    if "urdf" in robot:
        data, urdf, found = resolve(data, lines, path, {"constants": consts,
                                                        "bad_constants": bad,
                                                        "horizon": horizon})
        if found:
            raise SpecError(path, [text for _, text in
                                   sorted(problems + found, key=lambda p: p[0])])
        robot = data["robot"]
    links = robot.get("links")
    if isinstance(links, list) and len(links) > limits.MAX_LINKS:
        line = _line_of(("robot", "links"), lines) or 1
        raise SpecError(path, [f"{path}:{line}: robot.links: {len(links)} links, more than the "
                               f"limit of {limits.MAX_LINKS} (docs/limits.md)"])
    n = len(links) if isinstance(links, list) and links else None
    convention = robot.get("convention")
    controller = data.get("controller")
    controller_keys = frozenset(controller) if isinstance(controller, Mapping) else None
    context = {"n": n, "convention": convention, "constants": consts, "bad_constants": bad,
               "horizon": horizon, "z_radius": _z_radius(data)}
    if controller_keys is not None:
        context["controller_keys"] = controller_keys
    doc: SpecDocument | None = None
    try:
        doc = SpecDocument.model_validate(data, context=context)
    except ValidationError as exc:
        problems.extend(_format_errors(exc, lines, path, _ALL_FIELDS))
    if problems or doc is None:
        texts = [text for _, text in sorted(problems, key=lambda p: p[0])]
        raise SpecError(path, list(dict.fromkeys(texts)))     # each problem once
    setpoint = np.array(
        [float(_evaluate(expr.parse(s), consts)) if isinstance(s, str) else float(s)
         for s in doc.controller.setpoint]
    )
    outside = []
    q_error = doc.controller.region.initial.q_error or [0.0] * len(setpoint)
    for i, (link, qd, w) in enumerate(zip(doc.robot.links, setpoint, q_error, strict=True)):
        rng = link.joint.range
        if rng is None:
            continue
        where = (f"URDF joint {urdf.chain[i]!r}: its <limit> or "
                 f"robot.joints.{urdf.chain[i]}.range" if urdf is not None
                 else f"robot.links[{i}].joint.range")
        if not rng[0] <= qd <= rng[1]:
            line = _line_of(("controller", "setpoint", i), lines) or 0
            outside.append(f"{path}:{line}: controller.setpoint[{i}]: {qd:g} lies outside the "
                           f"range [{rng[0]:g}, {rng[1]:g}] of joint {i + 1} ({where}), the "
                           "configuration set on which the constants are computed")
            continue
        # the initial states too: the constants (and so the theorem) say nothing of the
        # configurations beyond the range (a rounding error's worth of slack at its ends)
        slack = 1e-12 * max(1.0, abs(rng[0]), abs(rng[1]))
        lo, hi = qd - float(w), qd + float(w)
        if lo < rng[0] - slack or hi > rng[1] + slack:
            loc = ("controller", "region", "initial", "q_error", i)
            line = _line_of(loc, lines) or 0
            outside.append(f"{path}:{line}: controller.region.initial.q_error[{i}]: the initial "
                           f"set reaches q{i + 1} in [{lo:.6g}, {hi:.6g}] (setpoint {qd:.6g} "
                           f"+- {float(w):g}), beyond the range [{rng[0]:g}, {rng[1]:g}] of "
                           f"joint {i + 1} ({where}), the configuration set on which the "
                           "constants are computed: narrow the initial set or widen the range")
    if equations:   # (25), (37) solved as the analysis will solve them (milliseconds)
        from ..as_specified import equation_problems

        outside += [f"{path}:{_line_of(('controller', name), lines) or 0}: controller.{name}: "
                    f"{why}" for name, why in equation_problems(doc.controller, len(setpoint))]
    if outside:
        raise SpecError(path, outside)
    return RobotSpec(
        path=path,
        sha256=sha,
        doc=doc,
        constants=consts,
        parameters=tuple(iter_parameters(doc.robot)),
        setpoint=setpoint,
        urdf=urdf,
    )


def _z_radius(data: Mapping[str, Any]) -> float | None:
    """The operating radius when it is a valid number (rho1's smoothness is checked on its
    ball), else None (the field reports its own problem; the check waits for it)."""
    node: Any = data
    for key in ("controller", "region", "operating", "z_radius"):
        node = node.get(key) if isinstance(node, Mapping) else None
    if isinstance(node, (int, float)) and not isinstance(node, bool) \
            and limits.MIN_POSITIVE <= node <= limits.MAX_MAGNITUDE:
        return float(node)
    return None


def _horizon(data: Mapping[str, Any]) -> float:
    """The spec's simulated horizon when it is a valid number (the variations are checked
    over it), else the default."""
    ver = data.get("verification")
    if isinstance(ver, Mapping):
        h = ver.get("horizon")
        if (isinstance(h, (int, float)) and not isinstance(h, bool)
                and 0 < h <= limits.MAX_HORIZON):
            return float(h)
    return 20.0


def json_schema() -> dict[str, Any]:
    """JSON Schema (draft 2020-12) of the spec format, for editors (``fjm-verify schema``).

    A field typed as a parameter accepts a plain number too; the schema says so. The schema
    checks structure and types only; physical sense, dimensions and expressions are checked by
    :func:`load_spec`.
    """
    schema = SpecDocument.model_json_schema()
    schema["$schema"] = "https://json-schema.org/draft/2020-12/schema"
    schema["title"] = "fjm-verify spec, format " + FORMAT
    defs = schema.setdefault("$defs", {})
    # robot: a list of links, or a URDF with its elastic-joint data (docs/urdf.md)
    from .urdf_section import UrdfRobot

    urdf = UrdfRobot.model_json_schema(ref_template="#/$defs/{model}")
    defs.update(urdf.pop("$defs", {}))
    defs["UrdfRobot"] = urdf
    robot = schema["properties"]["robot"]
    schema["properties"]["robot"] = {"anyOf": [{"$ref": robot.get("$ref", "#/$defs/Robot")},
                                               {"$ref": "#/$defs/UrdfRobot"}],
                                     "description": robot.get("description", "")
                                     + " A list of links, or a URDF (robot.urdf)."}
    if "Param" in defs:
        param = defs.pop("Param")
        defs["Param"] = {"anyOf": [{"type": "number"}, param],
                         "description": "A physical parameter: a number, or "
                         "{nominal, min, max[, variation, rate, time_varying, biased]}."}
        # a URDF link's mass range may omit the nominal value (the URDF's is taken)
        ranged = {**param, "required": [k for k in param.get("required", [])
                                        if k != "nominal"]}
        defs["UrdfLinkData"]["properties"]["mass"] = {
            "anyOf": [{"type": "number"}, ranged],
            "description": "The link's own mass [kg]: a number, or {[nominal,] min, max} "
            "(nominal: the URDF's when omitted)."}
    return schema
