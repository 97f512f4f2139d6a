"""Point-to-point reaches: to a joint posture or to a hand position, at rest at both ends."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..kinematics import ee_positions, inverse_kinematics, inverse_kinematics_closest, task_target
from ..robot import Robot
from ..validation import as_float_array
from .base import HAND_MODES, TASKS, Goal, Setting, Task
from .conditions import Condition, HandAt, HandAtRest, PostureAt, Row, VelocityAt

__all__ = ["JointReach", "HandReach", "REACH_ROWS", "HAND_MODES", "check_joint_target", "joint_reach_conditions"]

#: At the target posture, at rest, at T.
REACH_ROWS: tuple[Row, ...] = ((-1, "q"), (-1, "v"))


def check_joint_target(robot: Robot, q_target: NDArray[np.float64], index: int | None = None) -> None:
    """Raise :class:`JointLimitError` naming the joint when ``q_target`` (nv,) is outside the limits."""
    which = "joint target" if index is None else f"joint target {index}"
    robot.joint_limits.check(which, q_target, what="choose a target inside the joint limits")


def joint_reach_conditions(q_target: NDArray[np.float64], nv: int) -> tuple[Condition, ...]:
    """At the posture ``q_target`` (nv,) at T, at rest: a joint reach's conditions."""
    return (PostureAt(-1, q_target), VelocityAt(-1, np.zeros(nv)))


@dataclass(frozen=True, eq=False)
class JointReach(Task):
    """Reach the joint posture ``q_target`` (nv,) [rad | m] at T, at rest.

    A continuous joint moves the short way round to its target angle.
    """

    q_target: ArrayLike

    def goal(self, at: Setting) -> Goal:
        robot = at.robot
        qt = as_float_array("q_target", self.q_target, (robot.nv,), hint=f"{robot.nv} joint values per target")
        check_joint_target(robot, qt)
        return Goal(self, joint_reach_conditions(qt, robot.nv), qt, ee_positions(robot, qt))


@dataclass(frozen=True, eq=False)
class HandReach(Task):
    """Bring the end effector to ``p_target`` [m] at T, at rest.

    ``p_target``: (3,) world point, or the arm's task coordinates for a planar
    arm (e.g. ``(x, y)``).

    ``mode`` says how the interpolation meets it:

    - ``"posture"``: the target is first turned into a joint posture by damped
      least-squares inverse kinematics from ``q0``
      (:func:`~synergy_pin.kinematics.inverse_kinematics`), which the responses
      then reach (the paper's joint-space solve);
    - ``"hand"``: the combinators are found from the hand constraint itself
      (:mod:`synergy_pin.solver.hand`), so on a redundant arm the synergies,
      not the IK heuristic, choose the final posture;
    - ``"auto"`` (default): the way the synergy set was developed, else
      ``"hand"`` on arms that are redundant for their task axes and
      ``"posture"`` otherwise (there both give the same reach, one posture per
      hand target).
    """

    p_target: ArrayLike
    mode: str = "auto"

    def goal(self, at: Setting) -> Goal:
        robot = at.robot
        hand_space = at.in_hand_space(self.mode, "HandReach")
        p = task_target(robot, self.p_target, "p_target")
        # A hand-space solve only starts from the IK posture and judges reachability itself.
        qt = inverse_kinematics(robot, p, q_init=at.q0, closest=hand_space)
        ee = p if hand_space else ee_positions(robot, qt)
        return Goal(self, (HandAt(-1, p, qt), HandAtRest(-1, np.zeros(robot.nv))), qt, ee, hand_space)

    @classmethod
    def goals(cls, tasks: Sequence[Task], at: Setting) -> list[Goal]:
        """The goals of many hand reaches: the starts of the hand-space ones from one batched inverse
        kinematics (:func:`~synergy_pin.kinematics.inverse_kinematics_closest`), the others one by one."""
        robot = at.robot
        # Task by task, in order, as the loop: every check that can raise (the mode, the target, a posture
        # task's whole goal) happens here, so the first bad task raises what the loop would; only the
        # hand-space starts' inverse kinematics, which never raises, is left for one batched call.
        out: list[Goal | None] = []
        points: dict[int, NDArray[np.float64]] = {}
        for i, t in enumerate(tasks):
            if type(t) is HandReach and at.in_hand_space(t.mode, "HandReach"):
                points[i] = task_target(robot, t.p_target, "p_target")
                out.append(None)
            else:
                out.append(t.goal(at))
        if points:
            starts = inverse_kinematics_closest(robot, np.array(list(points.values())), q_init=at.q0)
            for (i, p), qt in zip(points.items(), starts):
                out[i] = Goal(tasks[i], (HandAt(-1, p, qt), HandAtRest(-1, np.zeros(robot.nv))), qt, p, True)
        return [g for g in out if g is not None]


TASKS.register("joint-reach", JointReach)
TASKS.register("hand-reach", HandReach)
