"""What a URDF says per link and per joint that the Pinocchio model no longer shows.

Pinocchio merges every link hung on a fixed joint into its parent body (so a
bad inertia can no longer be named), parses ``<mimic>`` as an independent joint
unless asked otherwise, and keeps ``<dynamics friction>`` without applying it.
The checks (:mod:`.checks`), the gripper recognition (:mod:`.gripper`) and
``synergy-pin inspect`` need those per-link and per-joint facts with their
names, so this module reads them from the URDF's XML with the standard
library's ElementTree (the URDF has already been accepted by Pinocchio's
parser, so this reads, it does not validate).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

__all__ = ["LinkFacts", "JointFacts", "UrdfFacts", "read_facts"]


@dataclass(frozen=True)
class LinkFacts:
    """A link's ``<inertial>``: ``mass`` [kg] and ``inertia`` (3, 3) [kg·m²] about its centre of mass.

    ``declared``: whether the link has an ``<inertial>`` element at all (a link
    without one is a massless frame, which is normal for tool and base frames).
    """

    name: str
    declared: bool = False
    mass: float = 0.0
    inertia: NDArray[np.float64] = field(default_factory=lambda: np.zeros((3, 3)))


@dataclass(frozen=True)
class JointFacts:
    """A URDF joint: ``type`` (revolute, continuous, prismatic, fixed, ...), ``parent`` and
    ``child`` links, ``mimic`` (the joint it mimics, or ``None``), ``friction`` and
    ``damping`` from ``<dynamics>`` [N·m | N] and [N·m·s/rad | N·s/m], ``lower``,
    ``upper`` [rad | m] and ``effort`` [N·m | N] from ``<limit>`` (0 where absent)."""

    name: str
    type: str
    parent: str
    child: str
    mimic: str | None = None
    friction: float = 0.0
    damping: float = 0.0
    lower: float = 0.0
    upper: float = 0.0
    effort: float = 0.0


@dataclass(frozen=True)
class UrdfFacts:
    """Links and joints of a URDF in file order (``readable``: whether the XML could be read)."""

    links: dict[str, LinkFacts]
    joints: dict[str, JointFacts]
    readable: bool = True

    def child_joints(self, link: str) -> list[JointFacts]:
        """The joints whose parent is ``link``."""
        return [j for j in self.joints.values() if j.parent == link]

    def subtree_links(self, joint: str) -> list[str]:
        """The child link of ``joint`` and every link below it."""
        if joint not in self.joints:
            return []
        out: list[str] = []
        stack = [self.joints[joint].child]
        seen: set[str] = set()
        while stack:
            link = stack.pop()
            if link in seen:  # a malformed file with a loop: read each link once
                continue
            seen.add(link)
            out.append(link)
            stack.extend(j.child for j in self.child_joints(link))
        return out


def read_facts(path: str | Path | None) -> UrdfFacts:
    """The links and joints of the URDF at ``path`` (empty and not ``readable`` when it cannot be read)."""
    if path is None:
        return UrdfFacts({}, {}, readable=False)
    try:
        root = ET.parse(str(path)).getroot()
    except (OSError, ET.ParseError, ValueError):
        return UrdfFacts({}, {}, readable=False)
    links: dict[str, LinkFacts] = {}
    for el in root.findall("link"):
        name = el.get("name", "")
        links[name] = _link(name, el.find("inertial"))
    joints: dict[str, JointFacts] = {}
    for el in root.findall("joint"):
        name = el.get("name", "")
        parent = el.find("parent")
        child = el.find("child")
        mimic = el.find("mimic")
        dyn = el.find("dynamics")
        lim = el.find("limit")
        joints[name] = JointFacts(
            name=name,
            type=el.get("type", ""),
            parent="" if parent is None else parent.get("link", ""),
            child="" if child is None else child.get("link", ""),
            mimic=None if mimic is None else mimic.get("joint"),
            friction=_number(None if dyn is None else dyn.get("friction")),
            damping=_number(None if dyn is None else dyn.get("damping")),
            lower=_number(None if lim is None else lim.get("lower")),
            upper=_number(None if lim is None else lim.get("upper")),
            effort=_number(None if lim is None else lim.get("effort")),
        )
    return UrdfFacts(links, joints)


def _link(name: str, inertial: ET.Element | None) -> LinkFacts:
    if inertial is None:
        return LinkFacts(name)
    m = inertial.find("mass")
    mass = _number(None if m is None else m.get("value"))
    I = np.zeros((3, 3))
    el = inertial.find("inertia")
    if el is not None:
        xx, yy, zz, xy, xz, yz = (_number(el.get(k)) for k in ("ixx", "iyy", "izz", "ixy", "ixz", "iyz"))
        I = np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])
    return LinkFacts(name, True, mass, I)


def _number(text: str | None) -> float:
    if text is None:
        return 0.0
    try:
        v = float(text)
    except ValueError:
        return math.nan
    return v
