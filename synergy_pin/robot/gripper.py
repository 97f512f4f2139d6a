"""Recognising a gripper on an arm, and the end of the arm's main chain.

A URDF arm often carries a gripper whose joints are not part of reaching: their
links are light, their travel is short, and a hand frame on a finger moves with
the finger. Gripper joints are recognised by

- ``<mimic>``: a joint that mimics another, and the joint it mimics;
- names: joint names with ``finger``, ``gripper``, ``jaw`` or ``claw``, and joints
  whose child link is named like a finger, jaw, claw or knuckle;
- prismatic fingers: a prismatic joint at the end of the tree with a prismatic
  sibling (the two jaws of a parallel gripper);

and every movable joint below a recognised one belongs to the gripper too. The
*main chain* is the chain of the remaining joints that goes deepest; its last
joint carries the default end effector (:func:`end_frame`), which is never a
link of the gripper.
"""

from __future__ import annotations

import re

import pinocchio as pin

from .urdf import UrdfFacts

__all__ = ["gripper_joints", "gripper_links", "main_chain_end", "end_frame", "GRIPPER_JOINT_NAME", "GRIPPER_LINK_NAME"]

#: Joint names that mark a gripper joint.
GRIPPER_JOINT_NAME = re.compile(r"finger|gripper|jaw|claw", re.IGNORECASE)
#: Link names that mark a moving gripper part (a frame so named is never the default end effector).
GRIPPER_LINK_NAME = re.compile(r"finger|jaw|claw|knuckle", re.IGNORECASE)


def _is_prismatic(jm: pin.JointModel) -> bool:
    return jm.shortname().startswith("JointModelP")


def gripper_joints(model: pin.Model, facts: UrdfFacts) -> dict[str, str]:
    """Joints of ``model`` that look like a gripper's, each with the reason (e.g. ``"mimic joint"``).

    Joints in file order; the reasons are joined with ``", "`` when several apply.
    """
    names = [str(model.names[j]) for j in range(1, model.njoints)]
    present = set(names)
    reasons: dict[str, list[str]] = {}

    def add(name: str, why: str) -> None:
        if name in present and why not in reasons.setdefault(name, []):
            reasons[name].append(why)

    children: dict[int, list[int]] = {j: [] for j in range(model.njoints)}
    for j in range(1, model.njoints):
        children[int(model.parents[j])].append(j)
    for j in range(1, model.njoints):
        name = names[j - 1]
        f = facts.joints.get(name)
        if f is not None and f.mimic:
            add(name, f"mimics {f.mimic}")
            add(f.mimic, f"mimicked by {name}")
        if GRIPPER_JOINT_NAME.search(name):
            add(name, "named like a gripper joint")
        if f is not None and GRIPPER_LINK_NAME.search(f.child):
            add(name, f"moves link '{f.child}'")
        jm = model.joints[j]
        if _is_prismatic(jm) and not children[j]:
            siblings = [k for k in children[int(model.parents[j])] if k != j]
            if any(_is_prismatic(model.joints[k]) and not children[k] for k in siblings):
                add(name, "prismatic finger")
    # Everything below a gripper joint moves with the gripper.
    ids = {model.getJointId(n) for n in reasons}
    for j in range(1, model.njoints):
        k = int(model.parents[j])
        while k > 0:
            if k in ids:
                add(names[j - 1], f"below {model.names[k]}")
                break
            k = int(model.parents[k])
    return {n: ", ".join(reasons[n]) for n in names if n in reasons}


def gripper_links(facts: UrdfFacts, joints: dict[str, str] | list[str]) -> set[str]:
    """Links moved by the gripper joints ``joints`` (their child links and everything below)."""
    out: set[str] = set()
    for name in joints:
        out.update(facts.subtree_links(name))
    return out


def main_chain_end(model: pin.Model, exclude: set[str]) -> int:
    """Index of the last joint of the main chain: the deepest joint not in ``exclude``.

    Depth counts the joint's ancestors that are not excluded; ties go to the
    joint that comes last in Pinocchio's depth-first order. 0 (the universe)
    when every joint is excluded.
    """
    best, best_depth = 0, -1
    for j in range(1, model.njoints):
        if model.names[j] in exclude:
            continue
        depth, k = 0, j
        while k > 0:
            if model.names[k] not in exclude:
                depth += 1
            k = int(model.parents[k])
        if depth >= best_depth:
            best, best_depth = j, depth
    return best


def end_frame(model: pin.Model, joint: int, exclude_links: set[str]) -> str | None:
    """The deepest body or operational frame carried by ``joint`` that is no gripper part.

    Frames in ``exclude_links`` or named like a finger, jaw, claw or knuckle are
    skipped; among the rest the one with the longest chain of parent frames
    wins (a tool frame hung below the flange), ties going to the last one.
    """
    kinds = (pin.FrameType.BODY, pin.FrameType.OP_FRAME)
    best, best_depth = None, -1
    for i, f in enumerate(model.frames):
        if f.parentJoint != joint or f.type not in kinds:
            continue
        if f.name in exclude_links or GRIPPER_LINK_NAME.search(f.name):
            continue
        depth, k = 0, i
        while k > 0 and model.frames[k].parentJoint == joint:
            k = int(model.frames[k].parentFrame)
            depth += 1
        if depth >= best_depth:
            best, best_depth = str(f.name), depth
    return best
