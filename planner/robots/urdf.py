"""URDF checks before any native parser sees the text: pure Python (``xml.etree``), no Pinocchio.

    inspection = inspect_urdf(text, tip="hand")
    inspection.chain                  # the movable joints from the root to the tip: name, type, axis, limits (signs kept)
    inspection.link_count, inspection.depth
    inspection.pinocchio_urdf()       # the document Pinocchio reads: links and joints only, rebuilt from the checked values

``inspect_urdf`` refuses (``InvalidProblem``, loc ("robot", "urdf") or ("robot", "tip")) what Pinocchio's URDF parser
would crash on or misread: a DOCTYPE or ENTITY declaration, more links or joints than ``PLANNER_MAX_URDF_LINKS``, a
tree deeper than ``PLANNER_MAX_URDF_DEPTH`` (Pinocchio's parser recurses along the tree and overflows the stack of
its thread past a few thousand joints), a link with two parent joints, a cycle, several roots, a joint naming an
unknown link, a malformed or non-finite number, a zero axis, a missing <limit>, a tip that is not a link or joint
(Pinocchio's world frame "universe" included), a tip not moved by any joint, and on the way to the tip a continuous,
floating or planar joint or a mimic joint. Mimic joints are refused there, not modelled: a follower on the chain
would be planned as an independent joint. Off the chain they are kept in ``followers`` and locked with the branch.

Position limits keep their sign: ``lower="-1e308"`` or ``"-1e400"`` (past ``NO_LIMIT``) is -inf, unbounded below, never +inf.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from xml.etree import ElementTree
from xml.sax.saxutils import quoteattr

from ..caps import CAPS
from ..errors import InvalidProblem
from ..messages import bounded_text, shown_value

MAX_URDF_LINKS = CAPS.max_urdf_links
"""Largest number of links (and of joints) of one URDF (``PLANNER_MAX_URDF_LINKS``)."""
MAX_URDF_DEPTH = CAPS.max_urdf_depth
"""Largest number of joints on a root-to-leaf path of one URDF (``PLANNER_MAX_URDF_DEPTH``)."""
JOINT_TYPES = ("revolute", "continuous", "prismatic", "fixed", "floating", "planar")
MOVABLE_TYPES = ("revolute", "continuous", "prismatic", "floating", "planar")
NO_LIMIT = 1e300
"""A URDF position bound of this magnitude or more means no bound on that side (Pinocchio's own "no limit" is the largest double)."""
WORLD_FRAME = "universe"
"""Pinocchio's name of the world frame: never a tip, never a link or joint name."""
SHOWN_FRAMES = 40
_NUMBER = re.compile(r"[+-]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][+-]?\d+)?")
"""A decimal number as URDF writes it (no hex, no inf/nan words, no digit separators)."""
_DECLARATION = re.compile(r"<!\s*(DOCTYPE|ENTITY)")
_LARGEST = 1.7976931348623157e308
"""An infinite bound as Pinocchio's reader gets it (it parses no 'inf'); the Robot takes its bounds from here."""
_URDF = ("robot", "urdf")
_TIP = ("robot", "tip")


@dataclass(frozen=True)
class URDFJoint:
    """One URDF joint as checked. origin: (x, y, z [m], roll, pitch, yaw [rad]); axis: (3,), non-zero for a movable
    joint; lower, upper: position limits [rad or m] with their signs (-inf / +inf: unbounded), None where the type has
    none; velocity, effort: the <limit> values or None; mimic: the leader's name or None."""

    name: str
    type: str
    parent: str
    child: str
    origin: tuple[float, ...]
    axis: tuple[float, float, float]
    lower: float | None = None
    upper: float | None = None
    velocity: float | None = None
    effort: float | None = None
    mimic: str | None = None


@dataclass(frozen=True)
class URDFInspection:
    """What ``inspect_urdf`` found. chain: the movable joints from the root to the tip, in order; locked: the other
    movable joints (branches off the chain, held at their neutral value); followers: mimic joints off the chain
    (follower, leader); depth: joints on the longest root-to-leaf path."""

    robot_name: str
    tip: str
    root: str
    links: tuple[str, ...]
    joints: tuple[URDFJoint, ...]
    chain: tuple[URDFJoint, ...]
    locked: tuple[str, ...]
    followers: tuple[tuple[str, str], ...]
    depth: int

    @property
    def link_count(self) -> int:
        return len(self.links)

    @property
    def joint_count(self) -> int:
        return len(self.joints)

    @property
    def joint_names(self) -> tuple[str, ...]:
        return tuple(j.name for j in self.chain)

    @property
    def joint_types(self) -> tuple[str, ...]:
        return tuple(j.type for j in self.chain)

    @property
    def axes(self) -> tuple[tuple[float, float, float], ...]:
        return tuple(j.axis for j in self.chain)

    @property
    def position_limits(self) -> tuple[tuple[float, float], ...]:
        """(lower, upper) of each chain joint, signs kept."""
        return tuple((j.lower, j.upper) for j in self.chain)

    def pinocchio_urdf(self) -> str:
        """The document a native URDF reader gets: the robot's links and joints rebuilt from the checked values (no
        declarations, visuals, inertias or mimic tags; infinite bounds written as the largest double)."""
        parts = [f"<robot name={quoteattr(self.robot_name)}>", *(f"<link name={quoteattr(name)}/>" for name in self.links)]
        for joint in self.joints:
            parts.append(
                f"<joint name={quoteattr(joint.name)} type={quoteattr(joint.type)}>"
                f'<origin xyz="{_text(joint.origin[:3])}" rpy="{_text(joint.origin[3:])}"/>'
                f"<parent link={quoteattr(joint.parent)}/><child link={quoteattr(joint.child)}/>"
            )
            if joint.type != "fixed":
                parts.append(f'<axis xyz="{_text(joint.axis)}"/>')
            if joint.type in ("revolute", "prismatic"):
                lower, upper = (max(-_LARGEST, min(_LARGEST, bound)) for bound in (joint.lower, joint.upper))
                parts.append(f'<limit lower="{lower!r}" upper="{upper!r}" effort="{joint.effort!r}" velocity="{joint.velocity!r}"/>')
            parts.append("</joint>")
        parts.append("</robot>")
        return "".join(parts)


def _text(values) -> str:
    return " ".join(repr(float(v)) for v in values)


def _fail(message: str, loc: tuple = _URDF) -> InvalidProblem:
    return InvalidProblem(f"robot.{loc[-1]}: {message}", loc=loc)


def _name(value: str | None) -> str:
    return shown_value(value) if value is not None else "(no name)"


def _names(names, limit: int = SHOWN_FRAMES) -> str:
    names = list(names)
    shown = ", ".join(bounded_text(n, 80) for n in names[:limit])
    return shown + (f", ... ({len(names)} in all)" if len(names) > limit else "")


def _number(text: str | None, what: str, *, default: float | None = None, finite: bool = True) -> float:
    """A URDF number; ``finite=False`` lets an out-of-range one through as +-inf (its sign kept)."""
    if text is None:
        if default is None:
            raise _fail(f"{what} is missing: give a number")
        return default
    if not _NUMBER.fullmatch(text.strip()):
        raise _fail(f"{what} = {shown_value(text)} is not a number: write it as a decimal such as -1.57 or 2e-3")
    value = float(text)
    if finite and not math.isfinite(value):
        raise _fail(f"{what} = {shown_value(text)} is out of range: give a finite number")
    return value


def _vector(text: str | None, what: str, default: tuple[float, ...]) -> tuple[float, ...]:
    if text is None:
        return default
    parts = text.split()
    if len(parts) != len(default):
        raise _fail(f"{what} = {shown_value(text)} must be {len(default)} numbers separated by spaces")
    return tuple(_number(part, what) for part in parts)


def _document(text: str) -> ElementTree.Element:
    if len(text) > CAPS.max_urdf_chars:
        raise _fail(f"{len(text)} characters, above the cap of {CAPS.max_urdf_chars} (PLANNER_MAX_URDF_CHARS)")
    if _DECLARATION.search(text):
        raise _fail("a <!DOCTYPE> or <!ENTITY> declaration is not accepted (entities may expand without bound): remove it; a URDF needs none")
    try:
        root = ElementTree.fromstring(text)
    except ElementTree.ParseError as error:
        raise _fail(f"not well-formed XML ({bounded_text(str(error), 200)}): give a URDF document") from None
    if root.tag != "robot":
        raise _fail(f"the root element is <{bounded_text(str(root.tag), 40)}>; a URDF document is one <robot name=...> element")
    if root.find("link") is None:
        raise _fail("the <robot> element has no <link>: a URDF needs links joined by joints")
    return root


def _check_counts(links: list, joints: list) -> None:
    for what, count in (("links", len(links)), ("joints", len(joints))):
        if count > MAX_URDF_LINKS:
            raise _fail(f"{count} {what}, above the cap of {MAX_URDF_LINKS} (PLANNER_MAX_URDF_LINKS): give the robot's kinematic tree only")


def _link_names(elements: list) -> list[str]:
    names, seen = [], set()
    for element in elements:
        name = element.get("name")
        if not name:
            raise _fail("a <link> has no name: give every link a unique name")
        if name in seen:
            raise _fail(f"link {_name(name)} is declared twice: link names must be unique")
        if name == WORLD_FRAME:
            raise _fail(f"link name {WORLD_FRAME!r} is the world frame's name in the kinematics library: rename the link")
        seen.add(name)
        names.append(name)
    return names


def _joint(element: ElementTree.Element, links: set[str]) -> URDFJoint:
    name = element.get("name")
    if not name:
        raise _fail("a <joint> has no name: give every joint a unique name")
    if name == WORLD_FRAME:
        raise _fail(f"joint name {WORLD_FRAME!r} is the world frame's name in the kinematics library: rename the joint")
    where = f"joint {_name(name)}"
    kind = element.get("type")
    if kind not in JOINT_TYPES:
        raise _fail(f"{where} has type {_name(kind)}: give one of {', '.join(JOINT_TYPES)}")
    ends = {}
    for end in ("parent", "child"):
        tag = element.find(end)
        link = tag.get("link") if tag is not None else None
        if link is None:
            raise _fail(f'{where} has no <{end} link="..."/>: name its {end} link')
        if link not in links:
            raise _fail(
                f"{where} names {end} link {_name(link)}, which is not a link of the URDF: declare <link name={_name(link)}/> or fix the name"
            )
        ends[end] = link
    if ends["parent"] == ends["child"]:
        raise _fail(f"{where} joins link {_name(ends['parent'])} to itself: a joint joins a parent link to another child link")
    origin_tag = element.find("origin")
    origin = (0.0,) * 6
    if origin_tag is not None:
        origin = _vector(origin_tag.get("xyz"), f"{where} <origin xyz>", (0.0,) * 3) + _vector(
            origin_tag.get("rpy"), f"{where} <origin rpy>", (0.0,) * 3
        )
    axis_tag = element.find("axis")
    axis = (1.0, 0.0, 0.0)
    if axis_tag is not None and kind != "fixed":
        axis = _vector(axis_tag.get("xyz"), f"{where} <axis xyz>", axis)
        if kind in MOVABLE_TYPES and kind != "floating" and not math.hypot(*axis) > 0:
            raise _fail(f'{where} has axis {_text(axis)}, a zero vector that moves nothing: give its direction, e.g. <axis xyz="0 0 1"/>')
    values: dict[str, float | None] = {}
    limit = element.find("limit")
    if kind in ("revolute", "prismatic"):  # a continuous joint's <limit> (effort, velocity) never reaches the planner: refused on the chain
        if limit is None:
            raise _fail(f'{where} is {kind} but has no <limit>: give <limit lower="..." upper="..." effort="..." velocity="..."/>')
        for key in ("effort", "velocity"):
            values[key] = _number(limit.get(key), f"{where} <limit {key}>")
            if values[key] < 0:
                raise _fail(f"{where} <limit {key}> = {values[key]:g} is negative: give a bound >= 0")
        for key in ("lower", "upper"):  # URDF's default is 0; a bound past NO_LIMIT keeps its sign: -1e308 and -1e400 are -inf
            bound = _number(limit.get(key), f"{where} <limit {key}>", default=0.0, finite=False)
            values[key] = math.copysign(math.inf, bound) if abs(bound) >= NO_LIMIT else bound
        if values["lower"] > values["upper"]:
            raise _fail(f"{where} <limit> has lower {values['lower']:g} above upper {values['upper']:g}: give lower <= upper")
    mimic = element.find("mimic")
    leader = None
    if mimic is not None:
        leader = mimic.get("joint")
        if not leader:
            raise _fail(f'{where} has a <mimic> without joint="...": name the joint it follows')
        for key in ("multiplier", "offset"):
            _number(mimic.get(key), f"{where} <mimic {key}>", default=1.0 if key == "multiplier" else 0.0)
    return URDFJoint(name, kind, ends["parent"], ends["child"], origin, axis, mimic=leader, **values)


def _tree(links: list[str], joints: list[URDFJoint]) -> tuple[str, dict[str, URDFJoint], int]:
    """(root link, {child link: its parent joint}, depth): one parent per link, one root, no cycle; iterative."""
    parent_joint: dict[str, URDFJoint] = {}
    for joint in joints:
        other = parent_joint.get(joint.child)
        if other is not None:
            raise _fail(
                f"link {_name(joint.child)} is the child of two joints ({_name(other.name)} and {_name(joint.name)}): in a URDF tree each "
                "link has one parent joint; remove one of them or give it another child link"
            )
        parent_joint[joint.child] = joint
    roots = [link for link in links if link not in parent_joint]
    if len(roots) > 1:
        raise _fail(
            f"{len(roots)} root links (links no joint has as its child): {_names(roots, 10)}; a URDF tree has one root: join the others to "
            "it with joints, or remove the unused links"
        )
    children: dict[str, list[str]] = {}
    for joint in joints:
        children.setdefault(joint.parent, []).append(joint.child)
    depth_of = {roots[0]: 0} if roots else {}
    stack = list(depth_of)
    while stack:
        link = stack.pop()
        for child in children.get(link, ()):
            depth_of[child] = depth_of[link] + 1
            stack.append(child)
    if len(depth_of) < len(links):
        cycle = next(link for link in links if link not in depth_of)
        raise _fail(
            f"the joints form a cycle through link {_name(cycle)} (each of its links is the child of another): a URDF is a tree; "
            "remove the joint that closes the loop"
        )
    depth = max(depth_of.values())
    if depth > MAX_URDF_DEPTH:
        raise _fail(
            f"the tree is {depth} joints deep, above the cap of {MAX_URDF_DEPTH} (PLANNER_MAX_URDF_DEPTH): give the robot's kinematic "
            "chain, not a chain of thousands of links"
        )
    return roots[0], parent_joint, depth


def _tip_link(tip: str, links: list[str], joints: list[URDFJoint]) -> str:
    """The link whose frame the tip names (a link, or the child link of a joint of that name)."""
    named = {j.name: j for j in joints}
    if tip == WORLD_FRAME:
        raise _fail(
            f"{WORLD_FRAME!r} is the world frame, which no joint moves: give a link or joint after a movable joint (the links are "
            f"{_names(links, 20)})",
            _TIP,
        )
    if tip in named and tip in links and named[tip].child != tip:
        raise _fail(
            f"{_name(tip)} names both a link and a joint of the URDF (joint {_name(tip)} moves link {_name(named[tip].child)}): rename one of them",
            _TIP,
        )
    if tip in links:
        return tip
    if tip in named:
        return named[tip].child
    raise _fail(f"{_name(tip)} is not a frame of the URDF; its frames are {_names([*links, *named])}", _TIP)


def _chain_error(joint: URDFJoint) -> InvalidProblem | None:
    where = f"joint {_name(joint.name)} on the way to the tip"
    if joint.type == "continuous":
        what = "continuous (an unbounded revolute joint)"
    elif joint.type in ("floating", "planar"):
        what = f"a {joint.type} joint ({6 if joint.type == 'floating' else 3} degrees of freedom)"
    elif joint.mimic is not None:
        return _fail(
            f"{where} mimics joint {_name(joint.mimic)} (<mimic>): mimic joints are not modelled, and planning it as an independent "
            "joint would be wrong; remove its <mimic> tag to plan it as its own joint, or make it fixed"
        )
    else:
        return None
    return _fail(
        f"{where} is {what}; only 1-dof revolute joints with <limit> and prismatic joints are supported: give it "
        'type="revolute" with its <limit lower upper velocity effort>'
    )


def inspect_urdf(text: str, tip: str | None = None) -> URDFInspection:
    """Check a URDF document (and its tip, a link or joint name) without any native parser; see the module's docstring.

    Raises InvalidProblem naming the rule broken (loc ("robot", "urdf"), or ("robot", "tip") for the tip). Without a tip,
    the chain is empty and the tree alone is checked."""
    from .schema import MAX_ROBOT_JOINTS

    root = _document(text)
    link_elements, joint_elements = root.findall("link"), root.findall("joint")
    _check_counts(link_elements, joint_elements)
    links = _link_names(link_elements)
    link_set = set(links)
    joints = [_joint(element, link_set) for element in joint_elements]
    seen: set[str] = set()
    for joint in joints:
        if joint.name in seen:
            raise _fail(f"joint {_name(joint.name)} is declared twice: joint names must be unique")
        seen.add(joint.name)
    for joint in joints:
        if joint.mimic is not None and (joint.mimic not in seen or joint.mimic == joint.name):
            raise _fail(f"joint {_name(joint.name)} mimics {_name(joint.mimic)}, which is not another joint of the URDF: fix the name")
    root_link, parent_joint, depth = _tree(links, joints)
    chain: list[URDFJoint] = []
    if tip is not None:
        link = _tip_link(tip, links, joints)
        while link in parent_joint:
            joint = parent_joint[link]
            if joint.type != "fixed":
                chain.append(joint)
            link = joint.parent
        chain.reverse()
        if not chain:
            raise _fail(f"{_name(tip)} is not moved by any joint of the URDF: give a frame after a joint", _TIP)
        for joint in chain:
            error = _chain_error(joint)
            if error is not None:
                raise error
        if len(chain) > MAX_ROBOT_JOINTS:
            raise _fail(f"{len(chain)} joints move the tip, above the cap {MAX_ROBOT_JOINTS} (PLANNER_MAX_JOINTS)")
    on_chain = {j.name for j in chain}
    off_chain = [j for j in joints if j.type != "fixed" and j.name not in on_chain]
    return URDFInspection(
        robot_name=root.get("name") or "urdf",
        tip=tip or "",
        root=root_link,
        links=tuple(links),
        joints=tuple(joints),
        chain=tuple(chain),
        locked=tuple(j.name for j in off_chain),
        followers=tuple((j.name, j.mimic) for j in off_chain if j.mimic is not None),
        depth=depth,
    )
