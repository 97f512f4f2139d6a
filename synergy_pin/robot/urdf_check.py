"""Check that a URDF describes a kinematic tree before Pinocchio parses it.

Pinocchio's URDF parser crashes the process (a segmentation fault) on a
kinematic loop, e.g. a joint whose child link is an ancestor of its parent.
:func:`check_urdf` reads the file first with the standard library's expat
parser and refuses, with a message that names the links and joints involved:

- a file larger than :data:`MAX_URDF_BYTES`, or not a regular file;
- a document type declaration or an entity declaration (URDF needs neither,
  and refusing them rules out entity-expansion attacks such as "billion
  laughs" without the ``defusedxml`` dependency);
- XML that is not well formed, or whose root element is not ``<robot>``;
- duplicate link or joint names, a joint without a parent or a child link,
  or naming a link the file does not define;
- a link with two parent joints, a joint that connects a link to itself, a
  closed loop of joints, or more than one root link.

Only the structure is checked here; masses, inertias and joint types are
checked once the model is built.
"""

from __future__ import annotations

import os
import xml.parsers.expat
from dataclasses import dataclass, field
from typing import Any

from ..exceptions import RobotLoadError
from ..fileio import check_input_file

__all__ = ["check_urdf", "check_urdf_text", "MAX_URDF_BYTES"]

#: The largest URDF read [bytes]. Meshes live in their own files; the largest
#: arm descriptions in example-robot-data are well under 1 MiB.
MAX_URDF_BYTES = 32 * 2**20


@dataclass
class _Joint:
    name: str
    line: int
    parent: str | None = None
    child: str | None = None


@dataclass
class _Structure:
    root_tag: str | None = None
    links: dict[str, int] = field(default_factory=dict)  # name -> line
    joints: list[_Joint] = field(default_factory=list)
    duplicate_links: list[tuple[str, int]] = field(default_factory=list)


class _Refused(Exception):
    """Raised inside expat handlers to stop parsing."""


def check_urdf(path: str | os.PathLike[str]) -> None:
    """Raise :class:`RobotLoadError` unless the URDF file at ``path`` describes a kinematic tree."""
    p = check_input_file(path, "URDF file", error=RobotLoadError, max_bytes=MAX_URDF_BYTES)
    try:
        data = p.read_bytes()
    except OSError as exc:
        raise RobotLoadError(f"cannot read URDF file '{p}': {exc.strerror or exc}") from None
    check_urdf_text(data, str(p))


def check_urdf_text(data: bytes, where: str) -> None:
    """As :func:`check_urdf`, for the bytes of a URDF; ``where`` names it in messages."""
    if len(data) > MAX_URDF_BYTES:
        raise RobotLoadError(f"URDF '{where}' is larger than {MAX_URDF_BYTES // 2**20} MiB; is it the right file?")
    structure = _parse(data, where)
    _check_tree(structure, where)


def _parse(data: bytes, where: str) -> _Structure:
    s = _Structure()
    stack: list[str] = []
    current: list[_Joint | None] = [None]
    parser = xml.parsers.expat.ParserCreate()

    def refuse_dtd(*_: Any) -> None:
        raise _Refused(
            f"URDF '{where}' has a document type declaration (<!DOCTYPE ...>) at line {parser.CurrentLineNumber}; "
            "URDF needs none, and synergy-pin does not read DTDs or entities (they can expand without bound): "
            "remove it"
        )

    def refuse_entity(name: str, *_: Any) -> None:
        raise _Refused(f"URDF '{where}' declares the entity '{name}'; synergy-pin does not read entities: remove it")

    def start(tag: str, attrs: dict[str, str]) -> None:
        depth = len(stack)
        stack.append(tag)
        line = parser.CurrentLineNumber
        if depth == 0:
            s.root_tag = tag
        elif depth == 1 and tag == "link":
            name = attrs.get("name", "")
            if name in s.links:
                s.duplicate_links.append((name, line))
            s.links.setdefault(name, line)
        elif depth == 1 and tag == "joint":
            joint = _Joint(attrs.get("name", ""), line)
            s.joints.append(joint)
            current[0] = joint
        elif depth == 2 and stack[1] == "joint" and tag in ("parent", "child") and current[0] is not None:
            setattr(current[0], tag, attrs.get("link"))

    def end(tag: str) -> None:
        stack.pop()
        if len(stack) == 1:
            current[0] = None

    parser.StartDoctypeDeclHandler = refuse_dtd
    parser.EntityDeclHandler = refuse_entity
    parser.StartElementHandler = start
    parser.EndElementHandler = end
    try:
        parser.Parse(data, True)
    except _Refused as exc:
        raise RobotLoadError(str(exc)) from None
    except xml.parsers.expat.ExpatError as exc:
        reason = xml.parsers.expat.ErrorString(exc.code) if exc.code else str(exc)
        raise RobotLoadError(
            f"could not parse URDF '{where}': it is not well-formed XML (line {exc.lineno}, column {exc.offset}: {reason})"
        ) from None
    return s


def _check_tree(s: _Structure, where: str) -> None:
    if s.root_tag != "robot":
        raise RobotLoadError(f"'{where}' is not a URDF: its root element is <{s.root_tag}>, expected <robot>")
    if "" in s.links:
        raise RobotLoadError(f"URDF '{where}': the <link> at line {s.links['']} has no name")
    if s.duplicate_links:
        name, line = s.duplicate_links[0]
        raise RobotLoadError(f"URDF '{where}' defines link '{name}' twice (lines {s.links[name]} and {line})")
    if not s.links:
        raise RobotLoadError(f"URDF '{where}' defines no <link>")
    seen: dict[str, int] = {}
    parent_joint: dict[str, _Joint] = {}
    for j in s.joints:
        label = f"joint '{j.name}'" if j.name else f"the <joint> at line {j.line}"
        if not j.name:
            raise RobotLoadError(f"URDF '{where}': {label} has no name")
        if j.name in seen:
            raise RobotLoadError(f"URDF '{where}' defines joint '{j.name}' twice (lines {seen[j.name]} and {j.line})")
        seen[j.name] = j.line
        for role in ("parent", "child"):
            link = getattr(j, role)
            if not link:
                raise RobotLoadError(f"URDF '{where}': {label} (line {j.line}) has no <{role} link=\"...\"/>")
            if link not in s.links:
                raise RobotLoadError(
                    f"URDF '{where}': {label} (line {j.line}) names {role} link '{link}', which the file does not define"
                )
        assert j.parent is not None and j.child is not None
        if j.parent == j.child:
            raise RobotLoadError(
                f"URDF '{where}': {label} (line {j.line}) connects link '{j.child}' to itself; "
                "a URDF must be a tree"
            )
        if j.child in parent_joint:
            first = parent_joint[j.child]
            raise RobotLoadError(
                f"URDF '{where}': link '{j.child}' has two parents, joint '{first.name}' (from link '{first.parent}', "
                f"line {first.line}) and joint '{j.name}' (from link '{j.parent}', line {j.line}); "
                "a URDF must be a tree, each link with at most one parent joint (closed kinematic loops "
                "are not supported): remove one of the joints"
            )
        parent_joint[j.child] = j
    _check_no_cycle(parent_joint, where)
    roots = [name for name in s.links if name not in parent_joint]
    if len(roots) > 1:
        shown = ", ".join(f"'{r}'" for r in roots[:5]) + (" ..." if len(roots) > 5 else "")
        raise RobotLoadError(
            f"URDF '{where}' has {len(roots)} root links ({shown}): every link but one must be the child of "
            "a joint; connect them, or remove the links that hang free"
        )


def _check_no_cycle(parent_joint: dict[str, _Joint], where: str) -> None:
    """With at most one parent per link, a loop shows as a walk up the parents that comes back (no root)."""
    done: set[str] = set()
    for start in parent_joint:
        path: list[str] = []
        on_path: set[str] = set()
        link: str | None = start
        while link is not None and link not in done:
            if link in on_path:
                loop = path[path.index(link):]
                joints = [parent_joint[x] for x in reversed(loop)]
                chain = " -> ".join(f"'{j.parent}'" for j in joints) + f" -> '{joints[0].parent}'"
                names = ", ".join(f"'{j.name}'" for j in joints)
                raise RobotLoadError(
                    f"URDF '{where}': joints {names} form a closed loop (links {chain}); "
                    "a URDF must be a tree: remove one of these joints"
                )
            path.append(link)
            on_path.add(link)
            j = parent_joint.get(link)
            link = j.parent if j is not None else None
        done.update(path)
