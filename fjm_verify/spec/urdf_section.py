"""The ``robot`` section of a spec that points at a URDF, and its translation into links.

``robot.urdf`` (docs/urdf.md) names a URDF file relative to the spec; the section adds what a
URDF does not hold: each moving joint's spring and rotor (``joints``, with a ``default``),
optional uncertainty on the URDF's masses (``links``), the chain's end (``tip_link``), the
joints held at 0 (``locked``) and gravity. :func:`resolve` reads the URDF
(:mod:`.urdf`), validates the section against the chain it found (unknown joint and link
names, a joint without stiffness) and returns the spec data with the section replaced by the
equivalent ``origin-axis`` robot, which the document then validates like any other: every
later stage sees an ordinary list of links.
"""

from __future__ import annotations

import itertools
import os
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Annotated, Any

import numpy as np
from pydantic import Field, ValidationError, ValidationInfo, field_validator

from .document import Inertia, PositiveParam, Robot, Vec3, _context, _Model
from .messages import LineMap, Loc, _format_errors, _line_of, _raise
from .urdf import (
    MASSLESS_PLACEHOLDER,
    Chain,
    ChainLink,
    UrdfDocument,
    UrdfProblem,
    _close,
    chain_links,
    chain_of,
    merge,
    read_urdf,
)

_GRAVITY: Any = [0.0, 0.0, -9.81]


class UrdfJointData(_Model):
    """Elastic-joint data of a moving URDF joint (or of every one, under ``default``)."""

    stiffness: PositiveParam | None = Field(
        default=None, description="Spring stiffness K_i [N m/rad or N/m].")
    rotor_inertia: PositiveParam | None = Field(
        default=None, description="Rotor inertia J_i about its own axis, reflected to the link "
        "side (motor inertia x gear ratio^2) [kg m^2 or kg].")
    range: Annotated[list[float], Field(min_length=2, max_length=2)] | None = Field(
        default=None, description="Joint range [min, max] [rad or m]; default: the URDF's "
        "<limit lower upper>.")
    u_max: float | None = Field(
        default=None, gt=0, description="Motor torque (force) limit |u_i| <= u_max on the "
        "link side [N m or N]; default: none (the URDF's <limit effort> is not taken: it is "
        "often the link-side joint rating, not the motor's).")

    @field_validator("range")
    @classmethod
    def _range(cls, v: list[float] | None) -> list[float] | None:
        if v is not None and not v[0] < v[1]:
            raise ValueError(f"expected [min, max] with min < max, got {v}")
        return v


class UrdfLinkData(_Model):
    """Uncertainty on a URDF link's own inertial data."""

    mass: PositiveParam = Field(
        description="The link's own mass [kg] (nominal: the URDF's when omitted), varied at "
        "its centre of mass with its inertia tensor unchanged.")


class UrdfRobot(_Model):
    """A robot described by a URDF file plus its elastic-joint data."""

    urdf: str = Field(description="URDF file, relative to the spec file.")
    name: str | None = Field(default=None, description="Robot name for reports; default: "
                             "the URDF's <robot name>.")
    tip_link: str | None = Field(
        default=None, description="The link the chain ends at (required where the URDF's "
        "moving joints branch).")
    locked: list[str] = Field(default_factory=list, description="Moving joints held at 0 "
                              "(merged rigidly into their parent body, like fixed joints).")
    gravity: Vec3 = Field(default=_GRAVITY, description="Gravity in the URDF's root frame "
                          "[m/s^2].")
    joints: dict[str, UrdfJointData] = Field(
        default_factory=dict, description="Per moving joint (by URDF name) or 'default': "
        "stiffness, rotor_inertia, range.")
    links: dict[str, UrdfLinkData] = Field(
        default_factory=dict, description="Per URDF link: uncertainty of its mass.")

    @field_validator("joints")
    @classmethod
    def _joints(cls, v: dict[str, UrdfJointData], info: ValidationInfo
                ) -> dict[str, UrdfJointData]:
        chain: Chain | None = _context(info).get("urdf_chain")
        if chain is None:
            return v
        items: list[tuple[Loc, str]] = []
        for name in v:
            if name == "default" or name in chain.joints:
                continue
            j = chain.doc.joints.get(name)
            why = (f"is {j.type}" if j is not None and j.type not in ("revolute", "continuous",
                                                                       "prismatic")
                   else "is locked" if j is not None else "is no joint of the URDF")
            items.append(((name,), f"joint {name!r} {why}; only the chain's moving joints "
                          f"({', '.join(chain.joints)}) and 'default' take elastic-joint data"
                          + (_close(name, chain.joints) if j is None else "")))
        default = v.get("default")
        for name in chain.joints:
            own = v.get(name)
            for key in ("stiffness", "rotor_inertia"):
                if (own is None or getattr(own, key) is None) and (
                        default is None or getattr(default, key) is None):
                    items.append(((), f"joint {name!r} has no {key}: give joints.{name}.{key} "
                                  f"or joints.default.{key}"))
        _raise(items)
        return v


class _Section(_Model):
    robot: UrdfRobot


@dataclass(frozen=True)
class UrdfSource:
    """The URDF a spec's robot was read from (for the certificate and the manifest)."""

    path: str
    """As resolved (the spec's folder joined with ``robot.urdf``)."""
    sha256: str
    """SHA-256 of its bytes."""
    chain: tuple[str, ...]
    """The moving joints, root first."""


#: Most links with a mass range in one merged body (the enclosure samples a grid over them).
MAX_UNCERTAIN_PARTS = 6


def _field_loc(msg: str) -> Loc:
    """The spec location a message 'robot.joints.j1: ...' is about (robot.urdf otherwise)."""
    head = msg.split(": ", 1)[0]
    if not head.startswith("robot.") or " " in head:
        return ("robot", "urdf")
    return ("robot", *head.split(".")[1:])


def _where(path: str, lines: LineMap, loc: Loc) -> str:
    line = _line_of(loc, lines)
    return f"{path}:{line}" if line else path


def resolve(data: Mapping[str, Any], lines: LineMap, path: str, context: Mapping[str, Any]
            ) -> tuple[dict[str, Any], UrdfSource | None, list[tuple[int, str]]]:
    """Replace a URDF ``robot`` section by the equivalent list of links.

    Parameters
    ----------
    data
        The spec's data (its ``robot`` holds ``urdf``).
    lines
        Line of every location of the spec.
    path
        The spec file (``robot.urdf`` is relative to its folder).
    context
        The validation context of the rest of the spec (constants, horizon).

    Returns
    -------
    tuple
        (the data with ``robot`` translated, the URDF's source, problems (line, message)).
        With problems, the data's robot is left as given.
    """
    raw = dict(data["robot"])
    problems: list[tuple[int, str]] = []

    def fail(loc: Loc, msg: str) -> tuple[dict[str, Any], None, list[tuple[int, str]]]:
        problems.append((_line_of(loc, lines) or 0, f"{_where(path, lines, loc)}: {msg}"))
        return dict(data), None, problems

    def check_types() -> list[tuple[int, str]]:
        try:
            _Section.model_validate({"robot": raw}, context=context)
        except ValidationError as exc:
            return _format_errors(exc, lines, path, sorted(
                set(UrdfRobot.model_fields) | set(UrdfJointData.model_fields)))
        return []

    urdf, tip, locked = raw.get("urdf"), raw.get("tip_link"), raw.get("locked", [])
    if not (isinstance(urdf, str) and urdf and (tip is None or isinstance(tip, str))
            and isinstance(locked, list) and all(isinstance(x, str) for x in locked)):
        problems.extend(check_types())
        if not problems:
            return fail(("robot", "urdf"), "robot.urdf: expected the name of a URDF file")
        return dict(data), None, problems
    base = os.path.dirname(path) if path != "<string>" else ""
    file = os.path.normpath(os.path.join(base, os.path.expanduser(urdf)))
    try:
        doc = read_urdf(file)
    except UrdfProblem as exc:
        for msg in exc.problems:
            fail(("robot", "urdf"), f"robot.urdf: {msg}")
        return dict(data), None, problems
    try:
        chain = chain_of(doc, tip, locked)
        bodies = chain_links(chain)
    except UrdfProblem as exc:
        for msg in exc.problems:
            fail(_field_loc(msg), msg)
        return dict(data), None, problems
    if "default" in chain.joints:
        fail(("robot", "joints"), f"robot.joints: {doc.path} has a moving joint named "
             "'default', the name of the entry every joint takes its missing data from; "
             "rename the joint in the URDF")
    for name in locked:
        j = doc.joints[name]
        if j.lower is not None and j.upper is not None and not j.lower <= 0.0 <= j.upper:
            fail(("robot", "locked"), f"robot.locked: joint {name!r} is held at 0, outside its "
                 f"URDF limits [{j.lower:g}, {j.upper:g}]")
    if problems:
        return dict(data), None, problems
    by_link = {p.link: b for b in bodies for p in b.parts} | {b.child: b for b in bodies}
    links_raw = raw.get("links")
    if isinstance(links_raw, Mapping):
        raw["links"] = _link_entries(links_raw, doc, by_link, fail)
    ctx = {**context, "urdf_chain": chain}
    try:
        section = _Section.model_validate({"robot": raw}, context=ctx).robot
    except ValidationError as exc:
        problems.extend(_format_errors(exc, lines, path, sorted(
            set(UrdfRobot.model_fields) | set(UrdfJointData.model_fields))))
        return dict(data), None, problems
    if problems:
        return dict(data), None, problems
    links = []
    for b in bodies:
        try:
            links.append(_link(section, b, doc.path))
        except UrdfProblem as exc:
            for msg in exc.problems:
                fail(_field_loc(msg), msg)
            continue
    if problems:
        return dict(data), None, problems
    robot = {"name": section.name or doc.name or os.path.splitext(os.path.basename(file))[0],
             "convention": "origin-axis", "gravity": section.gravity, "links": links}
    try:
        Robot.model_validate(robot, context={**context, "convention": "origin-axis",
                                             "n": len(links)})
    except ValidationError as exc:
        for err in exc.errors(include_url=False):
            loc = tuple(err["loc"])
            k = loc[1] if len(loc) > 1 and isinstance(loc[1], int) else None
            where = (f"the body moved by joint {bodies[k].joint!r} (links "
                     f"{', '.join(p.link for p in bodies[k].parts) or 'none'})"
                     if k is not None else "the robot")
            fail(("robot", "urdf"), f"robot.urdf: {doc.path}: {where}: "
                 f"{'.'.join(str(p) for p in loc[2:])}: {err['msg']}")
        return dict(data), None, problems
    return ({**data, "robot": robot}, UrdfSource(doc.path, doc.sha256, chain.joints), problems)


def _link_entries(entries: Mapping[Any, Any], doc: UrdfDocument,
                  bodies: Mapping[str, ChainLink], fail: Callable[[Loc, str], Any]
                  ) -> dict[Any, Any]:
    """The ``links`` entries that name a moving URDF link with a mass, each mass range without
    a nominal value given the URDF's; a problem for every other entry (dropped)."""
    kept = {}
    for name, entry in entries.items():
        where = f"robot.links.{name}"
        loc: Loc = ("robot", "links", name)
        own = doc.links.get(name) if isinstance(name, str) else None
        if not isinstance(name, str) or name not in doc.links:
            fail(loc, f"{where}: {name!r} is no link of {doc.path}"
                 + (_close(name, doc.links) if isinstance(name, str) else ""))
            continue
        if name not in bodies:
            fail(loc, f"{where}: link {name!r} does not move (it is part of the fixed base): "
                 "its mass does not enter the dynamics")
            continue
        if own is None or own.mass == 0:
            fail(loc, f"{where}: link {name!r} has no <inertial> mass in {doc.path} to vary")
            continue
        mass = entry.get("mass") if isinstance(entry, Mapping) else None
        if isinstance(mass, Mapping) and "nominal" not in mass:
            lo, hi = mass.get("min"), mass.get("max")
            if (isinstance(lo, (int, float)) and isinstance(hi, (int, float))
                    and not isinstance(lo, bool) and not isinstance(hi, bool)
                    and lo <= hi and not lo <= own.mass <= hi and not mass.get("biased")):
                fail(loc + ("mass",), f"{where}.mass: the URDF's mass of {name!r}, "
                     f"{own.mass:g} kg (the nominal value when none is given), lies outside "
                     f"[{lo:g}, {hi:g}]; widen the range, or give 'nominal' (with 'biased: "
                     "true' if the controller's model is meant to be off)")
                continue
            entry = {**entry, "mass": {"nominal": own.mass, **mass}}
        kept[name] = entry
    return kept


def _enclosure(values: np.ndarray) -> dict[str, float] | float:
    """A Param (as data) spanning ``values``' first entry (the nominal) and their range,
    widened by 1 % of the range (the merged body's parameters are smooth functions of the
    part masses, sampled on a grid: the margin covers what lies between grid points)."""
    nominal = float(values[0])
    lo, hi = float(values.min()), float(values.max())
    if hi - lo <= 1e-15 * max(1.0, abs(nominal)):
        return nominal
    pad = 0.01 * (hi - lo)
    return {"nominal": nominal, "min": lo - pad, "max": hi + pad}


def _link(section: UrdfRobot, b: ChainLink, urdf: str) -> dict[str, Any]:
    """The spec data of chain link ``b``: joint (origin-axis) and merged body."""
    own = section.joints.get(b.joint)
    default = section.joints.get("default")

    def pick(key: str) -> Any:
        value = getattr(own, key) if own is not None else None
        return value if value is not None else (getattr(default, key) if default else None)

    rng = pick("range")
    if rng is None and b.range is not None:
        if not b.range[0] < b.range[1]:
            raise UrdfProblem([f"robot.joints: {urdf}: joint {b.joint!r} <limit lower upper> = "
                               f"[{b.range[0]:g}, {b.range[1]:g}] is empty; give "
                               f"robot.joints.{b.joint}.range"])
        rng = list(b.range)
    if b.type == "prismatic" and rng is None:
        raise UrdfProblem([f"robot.joints: {urdf}: prismatic joint {b.joint!r} has no <limit>; "
                           f"give robot.joints.{b.joint}.range [min, max] [m]"])
    joint: dict[str, Any] = {"type": b.type, "origin": {"xyz": b.xyz, "rpy": b.rpy},
                             "axis": b.axis, "stiffness": pick("stiffness"),
                             "rotor_inertia": pick("rotor_inertia")}
    if rng is not None:
        joint["range"] = list(rng)
    if pick("u_max") is not None:
        joint["u_max"] = pick("u_max")
    name = f"{b.child} (joint {b.joint})"
    if not b.parts:
        zero = {"xx": 0.0, "yy": 0.0, "zz": 0.0}
        return {"name": name, "joint": joint, "mass": MASSLESS_PLACEHOLDER,
                "com": [0.0, 0.0, 0.0], "inertia": zero}
    uncertain = [(i, section.links[p.link].mass) for i, p in enumerate(b.parts)
                 if p.link in section.links]
    if not uncertain:
        m, c, inertia = merge(b.parts)
        return {"name": name, "joint": joint, "mass": m if m > 0 else MASSLESS_PLACEHOLDER,
                "com": c.tolist(), "inertia": _tensor(inertia)}
    massive = [p for p in b.parts if p.mass > 0]
    if len(b.parts) == 1 or (len(massive) == 1 and len(uncertain) == 1
                             and b.parts[uncertain[0][0]].mass > 0):
        # one massive part: its mass is the body's, exactly (time variation included)
        (i, param), = uncertain
        m, c, inertia = merge(b.parts, [param.nominal if k == i else p.mass
                                        for k, p in enumerate(b.parts)])
        return {"name": name, "joint": joint, "mass": param, "com": c.tolist(),
                "inertia": _tensor(inertia)}
    for i, param in uncertain:
        if param.is_time_varying:
            raise UrdfProblem([f"robot.links: {urdf}: link {b.parts[i].link!r} is merged with "
                               f"{', '.join(p.link for p in b.parts if p is not b.parts[i])} "
                               f"into the body moved by joint {b.joint!r}: a time-varying mass "
                               "of one part of a merged body is not supported (give it a "
                               "constant range)"])
    others = ", ".join(p.link for p in b.parts if p.link not in section.links)
    if len(uncertain) > MAX_UNCERTAIN_PARTS:
        raise UrdfProblem([f"robot.links: {len(uncertain)} links merged into the body moved by "
                           f"joint {b.joint!r} have a mass range, more than "
                           f"{MAX_UNCERTAIN_PARTS}; give ranges to fewer of them"])
    # several massive parts: the merged mass, centre of mass and inertia over the box of the
    # uncertain part masses, enclosed by ranges (a box around the exact set: conservative)
    per = max(2, int(4096 ** (1 / len(uncertain)) + 1e-9))
    grids = [np.linspace(param.min, param.max, per) for _, param in uncertain]

    def row(masses: list[float]) -> np.ndarray:
        m, c, inertia = merge(b.parts, masses)
        return np.r_[m, c, inertia[0, 0], inertia[1, 1], inertia[2, 2], inertia[0, 1],
                     inertia[0, 2], inertia[1, 2]]

    nominal = [p.mass for p in b.parts]
    for i, param in uncertain:
        nominal[i] = param.nominal
    samples = [row(nominal)]
    for combo in itertools.product(*grids):
        masses = [p.mass for p in b.parts]
        for (i, _), value in zip(uncertain, combo, strict=True):
            masses[i] = float(value)
        samples.append(row(masses))
    arr = np.array(samples)
    mass = {"nominal": float(arr[0, 0]), "min": float(arr[:, 0].min()),
            "max": float(arr[:, 0].max())}  # the mass is exact: a sum
    com = [_enclosure(arr[:, 1 + k]) for k in range(3)]
    keys = ("xx", "yy", "zz", "xy", "xz", "yz")
    tensor = {key: _enclosure(arr[:, 4 + k]) for k, key in enumerate(keys)}
    for key in ("xx", "yy", "zz"):
        t = tensor[key]
        if isinstance(t, dict):
            t["min"] = max(t["min"], 0.0)
    try:
        Inertia.model_validate(tensor)
    except ValidationError as exc:
        varied = ", ".join(b.parts[i].link for i, _ in uncertain)
        why = exc.errors(include_url=False)[0]["msg"].removeprefix("Value error, ")
        raise UrdfProblem([f"robot.links.{b.parts[uncertain[0][0]].link}: the mass range of "
                           f"{varied} (merged with {others or 'massless links'} into the body "
                           f"moved by joint {b.joint!r}) moves that body's centre of mass and "
                           "inertia too far to be enclosed by independent ranges of its "
                           f"inertia tensor ({why}); narrow the range"]) from None
    return {"name": name, "joint": joint, "mass": mass, "com": com, "inertia": tensor}


def _tensor(inertia: np.ndarray) -> dict[str, float]:
    out = {"xx": float(inertia[0, 0]), "yy": float(inertia[1, 1]), "zz": float(inertia[2, 2]),
           "xy": float(inertia[0, 1]), "xz": float(inertia[0, 2]), "yz": float(inertia[1, 2])}
    for key in ("xx", "yy", "zz"):  # round-off of a merged tensor below zero
        if -1e-15 < out[key] < 0:
            out[key] = 0.0
    return out

