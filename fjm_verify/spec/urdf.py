"""URDF robots: a URDF file -> the serial chain of Spong's model, as the spec's ``links``.

A spec may describe its robot by a URDF (``robot.urdf``, docs/urdf.md) instead of a list of
links. This module reads the file and turns it into the chain the rest of the tool knows:

* **Reading** (:func:`read_urdf`): the file's bytes within :data:`fjm_verify.limits.MAX_URDF_BYTES`,
  parsed by the standard library's XML parser through ``defusedxml`` with document type
  declarations refused (no entity, internal or external, is ever expanded: a URDF needs
  none), then walked without recursion (depth and element count bounded). Nothing in the
  file is executed or fetched: mesh references are ignored (no mesh is needed for the
  dynamics). Every number is parsed as a finite float.
* **The tree** (:func:`chain_of`): fixed joints, and the joints the spec lists under
  ``locked`` (held at 0: the joint's transform is its origin), merge their child's whole
  subtree rigidly into the parent body, so a gripper's mass counts. The remaining moving
  joints (revolute, continuous, prismatic) must form one serial chain from the root;
  ``tip_link`` selects it where the tree branches. ``mimic``, ``floating`` and ``planar``
  joints are refused where they would move.
* **The chain** (:func:`chain_links`): for joint k of the chain, its origin in the frame of
  the previous chain link (fixed transforms composed), its axis, its range (the URDF limits
  unless the spec gives one) and the merged body it moves: mass, centre of mass and inertia
  tensor about the centre of mass, in the child link's frame (parallel-axis theorem).
  The result is the data of the spec's ``origin-axis`` convention, which uses the URDF's own
  conventions (origin then motion about the axis; rotation Rz(yaw) Ry(pitch) Rx(roll)).

Errors are :class:`UrdfProblem` messages naming the URDF file and the element (``joint
'panda_joint3'``, ``<inertia>`` of link 'panda_link2'); the spec loader adds the spec's line
and field.
"""

from __future__ import annotations

import hashlib
import math
import re
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .. import limits

#: Joint types that move (a chain joint, unless locked).
MOVING = ("revolute", "continuous", "prismatic")

#: Every URDF joint type.
JOINT_TYPES = (*MOVING, "fixed", "floating", "planar")

#: Placeholder mass [kg] of a chain body that carries no inertial data at all (a massless
#: intermediate link): the spec's model needs a positive mass; 1e-12 kg at the joint origin
#: changes D by about 1e-12 kg m^2 (docs/urdf.md).
MASSLESS_PLACEHOLDER = 1.0e-12

Mat = NDArray[np.float64]

#: A number as urdfdom (the parser of ROS and pinocchio) reads one: ASCII decimal digits, an
#: optional sign, point and exponent (no '1_0', no other scripts' digits, no 'inf' or 'nan').
_NUMBER = re.compile(r"[+-]?([0-9]+\.?[0-9]*|\.[0-9]+)([eE][+-]?[0-9]+)?")


class UrdfProblem(ValueError):
    """The URDF cannot be used; ``problems`` are messages each naming the element."""

    def __init__(self, problems: Sequence[str]) -> None:
        self.problems = list(problems)
        super().__init__("; ".join(self.problems))


# ---- geometry -----------------------------------------------------------------------------

def rotation(rpy: Sequence[float]) -> Mat:
    """Rz(yaw) Ry(pitch) Rx(roll), the URDF's (and the spec's origin-axis) convention."""
    r, p, y = (float(v) for v in rpy)
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), \
        math.cos(y), math.sin(y)
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


def rpy_of(R: Mat) -> list[float]:
    """Roll, pitch, yaw of a rotation matrix, ``rotation(rpy_of(R)) == R`` to rounding.

    Yaw first, then pitch and roll from Rz(−yaw) R = Ry(pitch) Rx(roll), whose entries are
    well conditioned even where pitch is close to ±π/2 (there any yaw will do)."""
    yaw = math.atan2(float(R[1, 0]), float(R[0, 0]))
    c, s = math.cos(yaw), math.sin(yaw)
    r00 = c * float(R[0, 0]) + s * float(R[1, 0])
    r11 = -s * float(R[0, 1]) + c * float(R[1, 1])
    r12 = -s * float(R[0, 2]) + c * float(R[1, 2])
    pitch = math.atan2(-float(R[2, 0]), r00)
    roll = math.atan2(-r12, r11)
    return [roll, pitch, yaw]


def transform(xyz: Sequence[float], rpy: Sequence[float]) -> Mat:
    """The 4x4 homogeneous transform of a URDF ``<origin>``.

    Parameters
    ----------
    xyz
        Translation [m].
    rpy
        Roll, pitch, yaw [rad] (:func:`rotation`).

    Returns
    -------
    ndarray
        Shape (4, 4).
    """
    T = np.eye(4)
    T[:3, :3] = rotation(rpy)
    T[:3, 3] = np.asarray(xyz, dtype=float)
    return T


# ---- the document -------------------------------------------------------------------------

@dataclass(frozen=True)
class Inertial:
    """A link's ``<inertial>``: mass, centre of mass and inertia about it, in the link frame."""

    mass: float
    com: Mat
    inertia: Mat
    problem: str | None = None
    """Why the tensor is not physical (checked only where the link moves), or None."""


@dataclass(frozen=True)
class UrdfJoint:
    """A ``<joint>``."""

    name: str
    type: str
    parent: str
    child: str
    origin: Mat
    axis: Mat
    lower: float | None
    upper: float | None
    mimic: tuple[str, float] | None
    """``<mimic joint=... offset=...>``: the joint it follows and its offset; None: none."""


@dataclass(frozen=True)
class UrdfDocument:
    """A parsed URDF: its links (name -> inertial or None) and joints, in file order."""

    path: str
    sha256: str
    name: str
    links: dict[str, Inertial | None]
    joints: dict[str, UrdfJoint]
    root: str = ""
    parent_joint: dict[str, str] = field(default_factory=dict)
    """Child link -> the joint whose child it is."""


def _numbers(text: str | None, count: int, where: str, default: Sequence[float] | None = None,
             unbounded: bool = False) -> list[float]:
    if text is None:
        if default is None:
            raise UrdfProblem([f"{where}: missing"])
        return list(default)
    parts = text.split()
    if len(parts) != count:
        raise UrdfProblem([f"{where}: expected {count} number(s), got {text.strip()[:60]!r}"])
    out = []
    for part in parts:
        if part.lower().lstrip("+-") in ("inf", "infinity", "nan"):
            raise UrdfProblem([f"{where}: expected finite numbers, got {part[:40]!r}"])
        if not _NUMBER.fullmatch(part):
            raise UrdfProblem([f"{where}: {part[:40]!r} is not a number (ASCII decimal "
                               "digits, as URDF parsers read them)"])
        v = float(part)
        if not math.isfinite(v):
            raise UrdfProblem([f"{where}: expected finite numbers, got {part[:40]!r}"])
        if abs(v) > limits.MAX_MAGNITUDE and not unbounded:
            raise UrdfProblem([f"{where}: {v:g} is beyond the largest magnitude accepted, "
                               f"{limits.MAX_MAGNITUDE:g} (SI units; docs/limits.md)"])
        out.append(v)
    return out


def _one(elem: Any, tag: str, where: str) -> Any:
    """The ``<tag>`` child of ``elem`` or None; two or more are refused (URDF parsers read
    the first and ignore the rest without a word, which in a verified model hides a typo)."""
    found = elem.findall(tag)
    if len(found) > 1:
        raise UrdfProblem([f"{where}: {len(found)} <{tag}> elements; a URDF parser reads only "
                           "the first: keep the one you mean"])
    return found[0] if found else None


def _origin(elem: Any, where: str) -> Mat:
    o = _one(elem, "origin", where)
    if o is None:
        return np.eye(4)
    xyz = _numbers(o.get("xyz"), 3, f"{where} <origin xyz>", (0.0, 0.0, 0.0))
    rpy = _numbers(o.get("rpy"), 3, f"{where} <origin rpy>", (0.0, 0.0, 0.0))
    return transform(xyz, rpy)


def _inertial(link: Any, where: str) -> Inertial | None:
    el = _one(link, "inertial", where)
    if el is None:
        return None
    here = f"{where} <inertial>"
    mass_el = _one(el, "mass", here)
    if mass_el is None:
        raise UrdfProblem([f"{here}: no <mass>"])
    (mass,) = _numbers(mass_el.get("value"), 1, f"{here} <mass value>")
    if mass < 0:
        raise UrdfProblem([f"{here} <mass value>: expected a mass >= 0, got {mass:g}"])
    inertia_el = _one(el, "inertia", here)
    if inertia_el is None:
        raise UrdfProblem([f"{here}: no <inertia>"])
    keys = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
    # all six are required, as urdfdom requires them (a missing one is no zero)
    v = {k: _numbers(inertia_el.get(k), 1, f"{here} <inertia {k}>")[0] for k in keys}
    tensor = np.array([[v["ixx"], v["ixy"], v["ixz"]], [v["ixy"], v["iyy"], v["iyz"]],
                       [v["ixz"], v["iyz"], v["izz"]]])
    lam = np.linalg.eigvalsh(tensor)
    tol = 1e-12 * max(1.0, float(np.abs(tensor).max()))
    moments = ", ".join(f"{x:.6g}" for x in lam)
    problem = None
    if 0 < mass < limits.MIN_POSITIVE:   # as for a spec's own masses (0: a massless frame)
        problem = (f"{here} <mass value>: {mass:g} is below the smallest positive value "
                   f"accepted, {limits.MIN_POSITIVE:g} (docs/limits.md); 0 means massless")
    elif lam.min() < -tol:
        problem = (f"{here} <inertia>: not positive semidefinite (principal moments "
                   f"{moments}): no rigid body has it")
    elif 2 * lam.max() > lam.sum() + tol:
        problem = (f"{here} <inertia>: breaks the triangle inequality (principal moments "
                   f"{moments}: each must be <= the sum of the other two)")
    T = _origin(el, here)
    R = T[:3, :3]
    return Inertial(mass, T[:3, 3].copy(), R @ tensor @ R.T, problem)


def _check_tree(root_el: Any, path: str) -> None:
    """Depth and size of the element tree, walked without recursion."""
    stack = [(root_el, 1)]
    count = 0
    while stack:
        el, depth = stack.pop()
        count += 1
        if depth > limits.MAX_URDF_DEPTH:
            raise UrdfProblem([f"{path}: elements nested deeper than {limits.MAX_URDF_DEPTH} "
                               "levels (a URDF needs about 5)"])
        if count > limits.MAX_URDF_ELEMENTS:
            raise UrdfProblem([f"{path}: more than {limits.MAX_URDF_ELEMENTS} XML elements "
                               "(docs/limits.md)"])
        stack.extend((child, depth + 1) for child in el)


def parse_urdf(data: bytes, path: str) -> UrdfDocument:
    """Parse URDF bytes (see :func:`read_urdf`).

    Parameters
    ----------
    data
        The file's content.
    path
        The file's name, for the messages.

    Returns
    -------
    UrdfDocument
        Links, joints, the root link and each link's parent joint.

    Raises
    ------
    UrdfProblem
        Not XML, a document type declaration, not a ``<robot>``, a malformed element, a
        link with two parents, no single root.
    """
    from xml.etree.ElementTree import ParseError

    from defusedxml import DefusedXmlException
    from defusedxml.ElementTree import fromstring

    try:
        root_el = fromstring(data, forbid_dtd=True, forbid_entities=True,
                             forbid_external=True)
    except DefusedXmlException:
        raise UrdfProblem([f"{path}: a document type declaration (<!DOCTYPE>, <!ENTITY>) is "
                           "not accepted in a URDF (none is needed; entities are never "
                           "expanded)"]) from None
    except ParseError as exc:
        raise UrdfProblem([f"{path}: not well-formed XML: {exc}"]) from None
    except (ValueError, UnicodeError, LookupError) as exc:
        raise UrdfProblem([f"{path}: not readable as XML: {exc}"]) from None
    _check_tree(root_el, path)
    if root_el.tag != "robot":
        raise UrdfProblem([f"{path}: the top element is <{str(root_el.tag)[:40]}>, a URDF's is "
                           "<robot>"])
    problems: list[str] = []
    links: dict[str, Inertial | None] = {}
    for el in root_el.findall("link"):
        name = el.get("name")
        if not name:
            problems.append(f"{path}: a <link> has no name")
            continue
        where = f"{path}: link {name!r}"
        if name in links:
            problems.append(f"{where}: defined twice")
            continue
        try:
            links[name] = _inertial(el, where)
        except UrdfProblem as exc:
            problems.extend(exc.problems)
            links[name] = None
    joints: dict[str, UrdfJoint] = {}
    parent_joint: dict[str, str] = {}
    for el in root_el.findall("joint"):
        name = el.get("name")
        if not name:
            problems.append(f"{path}: a <joint> has no name")
            continue
        where = f"{path}: joint {name!r}"
        try:
            joints[name] = _joint(el, name, where, links, joints)
        except UrdfProblem as exc:
            problems.extend(exc.problems)
            continue
        child = joints[name].child
        if child in parent_joint:
            problems.append(f"{where}: link {child!r} is already the child of joint "
                            f"{parent_joint[child]!r}; a URDF is a tree (one parent per link)")
        parent_joint[child] = name
    if problems:
        raise UrdfProblem(problems)
    if not links:
        raise UrdfProblem([f"{path}: the URDF has no <link>"])
    roots = [n for n in links if n not in parent_joint]
    if len(roots) != 1:
        listed = ", ".join(repr(r) for r in roots[:5])
        raise UrdfProblem([f"{path}: {len(roots)} root links ({listed or 'none: a cycle'}); "
                           "a URDF has exactly one link that is no joint's child"])
    doc = UrdfDocument(path, hashlib.sha256(data).hexdigest(), root_el.get("name") or "",
                       links, joints, roots[0], parent_joint)
    _reachable(doc)
    return doc


def _joint(el: Any, name: str, where: str, links: Mapping[str, Any],
           joints: Mapping[str, UrdfJoint]) -> UrdfJoint:
    if name in joints:
        raise UrdfProblem([f"{where}: defined twice"])
    kind = el.get("type")
    if kind not in JOINT_TYPES:
        raise UrdfProblem([f"{where}: type {str(kind)[:30]!r} is not a URDF joint type "
                           f"({', '.join(JOINT_TYPES)})"])
    ends = {}
    for end in ("parent", "child"):
        e = _one(el, end, where)
        link = e.get("link") if e is not None else None
        if not link:
            raise UrdfProblem([f"{where}: no <{end} link=...>"])
        if link not in links:
            raise UrdfProblem([f"{where}: <{end} link={link[:60]!r}> names no <link> of the "
                               "URDF"])
        ends[end] = link
    axis_el = _one(el, "axis", where)
    axis = np.array(_numbers(axis_el.get("xyz") if axis_el is not None else None, 3,
                             f"{where} <axis xyz>", (1.0, 0.0, 0.0)))
    norm = float(np.linalg.norm(axis))
    if kind in MOVING and not norm > 1e-12:
        raise UrdfProblem([f"{where} <axis xyz>: expected a non-zero vector, got "
                           f"{axis.tolist()}"])
    lower = upper = None
    lim = _one(el, "limit", where)
    if lim is not None and kind in ("revolute", "prismatic"):
        if lim.get("lower") is not None or lim.get("upper") is not None:
            lower = _numbers(lim.get("lower"), 1, f"{where} <limit lower>", (0.0,), True)[0]
            upper = _numbers(lim.get("upper"), 1, f"{where} <limit upper>", (0.0,), True)[0]
    mimic_el = _one(el, "mimic", where)
    mimic = None if mimic_el is None else (
        str(mimic_el.get("joint") or ""),
        _numbers(mimic_el.get("offset"), 1, f"{where} <mimic offset>", (0.0,), True)[0])
    return UrdfJoint(name, kind, ends["parent"], ends["child"], _origin(el, where),
                     axis / norm if norm > 0 else axis, lower, upper, mimic)


def _reachable(doc: UrdfDocument) -> None:
    children: dict[str, list[str]] = {}
    for j in doc.joints.values():
        children.setdefault(j.parent, []).append(j.child)
    seen = {doc.root}
    stack = [doc.root]
    while stack:
        for c in children.get(stack.pop(), []):
            if c not in seen:
                seen.add(c)
                stack.append(c)
    lost = [n for n in doc.links if n not in seen]
    if lost:
        raise UrdfProblem([f"{doc.path}: link {lost[0]!r} is not connected to the root link "
                           f"{doc.root!r} (a cycle of joints?)"])


def read_urdf(path: str) -> UrdfDocument:
    """Read and parse a URDF file (size-limited; see :func:`parse_urdf`).

    Parameters
    ----------
    path
        The file.

    Returns
    -------
    UrdfDocument
        The parsed document; ``sha256`` hashes the file's bytes.

    Raises
    ------
    UrdfProblem
        The file cannot be read or used.
    """
    data = limits.read_limited(path, limits.MAX_URDF_BYTES, "URDF",
                               lambda msg: UrdfProblem([f"{path}: {msg}"]))
    return parse_urdf(data, path)


# ---- the chain ----------------------------------------------------------------------------

@dataclass(frozen=True)
class Chain:
    """The moving joints of the model, root first, and the joints held rigid."""

    doc: UrdfDocument
    joints: tuple[str, ...]
    """The chain's joints, root first: q_1 .. q_n."""
    rigid: frozenset[str]
    """Every other joint (fixed and locked): its child is merged into its parent's body."""


def _ancestors(doc: UrdfDocument, link: str) -> list[str]:
    """Joints from ``link`` up to the root, nearest first."""
    out = []
    while link in doc.parent_joint:
        j = doc.parent_joint[link]
        out.append(j)
        link = doc.joints[j].parent
    return out


def chain_of(doc: UrdfDocument, tip_link: str | None, locked: Iterable[str]) -> Chain:
    """The serial chain of ``doc`` (see the module's docstring).

    Parameters
    ----------
    doc
        The URDF.
    tip_link
        The link the chain ends at, or None (the moving joints must then form one chain).
    locked
        Joints held at 0.

    Returns
    -------
    Chain
        The chain's joints and the rigid ones.

    Raises
    ------
    UrdfProblem
        Each message starts with the spec field it concerns (``robot.locked``,
        ``robot.tip_link``, ``robot.urdf``).
    """
    locked = list(locked)
    problems = []
    for name in locked:
        j = doc.joints.get(name)
        if j is None:
            problems.append(f"robot.locked: {name!r} is no joint of {doc.path}"
                            + _close(name, doc.joints))
        elif j.type not in MOVING:
            problems.append(f"robot.locked: joint {name!r} of {doc.path} is {j.type}; only "
                            f"{', '.join(MOVING)} joints can be locked")
    if tip_link is not None and tip_link not in doc.links:
        problems.append(f"robot.tip_link: {tip_link!r} is no link of {doc.path}"
                        + _close(tip_link, doc.links))
    if problems:
        raise UrdfProblem(problems)
    held = set(locked)
    twice = sorted({n for n in locked if locked.count(n) > 1})
    if twice:
        raise UrdfProblem([f"robot.locked: joint {twice[0]!r} is listed twice"])
    moving = [n for n, j in doc.joints.items() if j.type in MOVING and n not in held]
    if len(moving) > limits.MAX_LINKS:   # every moving joint not locked is on the chain
        raise UrdfProblem([f"robot.urdf: {doc.path} has {len(moving)} moving joints that are "
                           f"not locked, more than the limit of {limits.MAX_LINKS} links "
                           "(docs/limits.md); lock the others (robot.locked)"])
    for n, j in doc.joints.items():
        if j.type in ("floating", "planar"):
            raise UrdfProblem([f"robot.urdf: joint {n!r} of {doc.path} is {j.type}: fjm-verify "
                               "models fixed-base serial arms (a floating or planar base has no "
                               "spring and no motor); remove it, or start the URDF at the "
                               "arm's base"])
    if tip_link is not None:
        path = list(reversed(_ancestors(doc, tip_link)))
        on_path = set(path)
        outside = [n for n in moving if n not in on_path]
        if outside:
            raise UrdfProblem([f"robot.tip_link: moving joint {outside[0]!r} of {doc.path} is "
                               f"not on the chain from {doc.root!r} to {tip_link!r}; add it to "
                               "robot.locked (held at 0) or choose another tip_link"])
        chain = [n for n in path if n in set(moving)]
    else:
        # the moving joints must be totally ordered by ancestry: one path from the root
        deepest = max(moving, key=lambda n: len(_ancestors(doc, doc.joints[n].child)),
                      default=None)
        line = set(_ancestors(doc, doc.joints[deepest].child)) if deepest else set()
        off = [n for n in moving if n not in line]
        if off:
            a, b = deepest, off[0]
            raise UrdfProblem([f"robot.tip_link: the moving joints of {doc.path} branch "
                               f"({a!r} and {b!r} are on different branches); set "
                               "robot.tip_link to the link the chain ends at and list the "
                               "other branch's joints under robot.locked"])
        chain = [n for n in reversed(_ancestors(doc, doc.joints[deepest].child))
                 if n in set(moving)] if deepest else []
    if not chain:
        raise UrdfProblem([f"robot.urdf: {doc.path} has no moving joint (revolute, continuous "
                           "or prismatic) that is not locked"])
    if len(chain) > limits.MAX_LINKS:
        raise UrdfProblem([f"robot.urdf: the chain of {doc.path} has {len(chain)} joints, more "
                           f"than the limit of {limits.MAX_LINKS} (docs/limits.md)"])
    for n in chain:
        if doc.joints[n].mimic:
            raise UrdfProblem([f"robot.urdf: joint {n!r} of {doc.path} has <mimic>: a joint "
                               "driven by another has no spring and motor of its own in "
                               "Spong's model, and fjm-verify does not model the coupling; "
                               "remove the <mimic> to verify it as a joint of its own"])
    for n in held:
        # a locked joint is held at 0; a mimic follows its leader (times a multiplier, plus
        # its offset): the same only while the leader is held at 0 too and the offset is 0
        follow = doc.joints[n].mimic
        if follow is None:
            continue
        leader, offset = follow
        if leader not in held or offset != 0.0:
            why = (f"follows joint {leader!r}, which moves" if leader not in held else
                   f"has the offset {offset:g}")
            raise UrdfProblem([f"robot.locked: joint {n!r} of {doc.path} has <mimic> and "
                               f"{why}: locked, it would be held at 0 while the real joint "
                               "moves with its leader (a wrong inertia matrix), and "
                               "fjm-verify does not model the coupling; lock its leader too "
                               "(with offset 0), or remove the <mimic>"])
    rigid = frozenset(n for n in doc.joints if n not in set(chain))
    return Chain(doc, tuple(chain), rigid)


def _close(name: str, names: Iterable[str]) -> str:
    import difflib

    close = difflib.get_close_matches(name, list(names), n=1)
    return f" (did you mean {close[0]!r}?)" if close else ""


@dataclass(frozen=True)
class Part:
    """A URDF link's inertial as part of a chain body, in the body's (child link's) frame."""

    link: str
    mass: float
    com: Mat
    inertia: Mat
    """About the part's own centre of mass, in the body's axes."""


@dataclass(frozen=True)
class ChainLink:
    """Joint k of the chain and the body it moves."""

    joint: str
    child: str
    type: str
    """'revolute' (continuous included) or 'prismatic'."""
    continuous: bool
    xyz: list[float]
    rpy: list[float]
    axis: list[float]
    range: tuple[float, float] | None
    parts: tuple[Part, ...]
    """The URDF links rigidly attached to the body, with inertial data, the child first."""


def _subtree(doc: UrdfDocument, top: str, rigid: frozenset[str]) -> list[tuple[str, Mat]]:
    """``top`` and every link attached to it through rigid joints, with its pose in
    ``top``'s frame (breadth first, file order)."""
    children: dict[str, list[UrdfJoint]] = {}
    for j in doc.joints.values():
        children.setdefault(j.parent, []).append(j)
    out = [(top, np.eye(4))]
    k = 0
    while k < len(out):
        link, T = out[k]
        for j in children.get(link, []):
            if j.name in rigid:
                out.append((j.child, T @ j.origin))
        k += 1
    return out


def chain_links(chain: Chain) -> list[ChainLink]:
    """The chain's joints with their geometry and merged bodies (see the module docstring).

    Parameters
    ----------
    chain
        From :func:`chain_of`.

    Returns
    -------
    list of ChainLink
        Root first.
    """
    doc = chain.doc
    out = []
    poses = dict(_subtree(doc, doc.root, chain.rigid))  # the base body, in the root frame
    for name in chain.joints:
        j = doc.joints[name]
        parent_pose = poses.get(j.parent)
        if parent_pose is None:  # cannot happen for a chain from the root
            raise UrdfProblem([f"robot.urdf: joint {name!r}: its parent {j.parent!r} is not "
                               "on the chain"])
        T = parent_pose @ j.origin
        body = _subtree(doc, j.child, chain.rigid)
        parts = []
        for link, P in body:
            inertial = doc.links.get(link)
            if inertial is None or (inertial.mass == 0 and not inertial.inertia.any()):
                continue
            if inertial.problem is not None:
                raise UrdfProblem([f"robot.urdf: {inertial.problem}"])
            R = P[:3, :3]
            parts.append(Part(link, inertial.mass, R @ inertial.com + P[:3, 3],
                              R @ inertial.inertia @ R.T))
        rng = None
        if j.type in ("revolute", "prismatic") and j.lower is not None:
            rng = (float(j.lower), float(j.upper if j.upper is not None else 0.0))
            # the stops are kept whatever their width (a setpoint, an initial set or a
            # guaranteed ball beyond them is checked against them); only a placeholder beyond
            # every magnitude a spec may hold (urdfdom writes +-1e16 for "none") means none
            if j.type == "revolute" and max(abs(rng[0]), abs(rng[1])) > limits.MAX_MAGNITUDE:
                rng = None
        out.append(ChainLink(name, j.child, "prismatic" if j.type == "prismatic" else
                             "revolute", j.type == "continuous", [float(v) for v in T[:3, 3]],
                             rpy_of(T[:3, :3]), [float(v) for v in j.axis], rng,
                             tuple(parts)))
        poses = dict(body)
    return out


def merge(parts: Sequence[Part], masses: Sequence[float] | None = None
          ) -> tuple[float, Mat, Mat]:
    """Mass, centre of mass and inertia about it of rigidly joined parts.

    Parameters
    ----------
    parts
        The parts (poses already in a common frame).
    masses
        Masses to use instead of the parts' own (same order), or None. A part's inertia
        about its own centre of mass is kept (as the spec's ``mass`` of a link varies the
        mass at the centre of mass, the inertia tensor unchanged).

    Returns
    -------
    tuple
        (mass, centre of mass (3,), inertia about it (3, 3)); for parts without mass, 0,
        the origin and the sum of their inertia tensors.
    """
    if not parts:
        return 0.0, np.zeros(3), np.zeros((3, 3))
    ms = [p.mass for p in parts] if masses is None else [float(m) for m in masses]
    m = float(sum(ms))
    if m <= 0:   # massless parts with rotational inertia only
        return 0.0, np.zeros(3), sum((p.inertia for p in parts), np.zeros((3, 3)))
    c = sum(mi * p.com for mi, p in zip(ms, parts, strict=True)) / m
    inertia = np.zeros((3, 3))
    for mi, p in zip(ms, parts, strict=True):
        d = p.com - c
        inertia += p.inertia + mi * (float(d @ d) * np.eye(3) - np.outer(d, d))
    return m, np.asarray(c, dtype=float), 0.5 * (inertia + inertia.T)
