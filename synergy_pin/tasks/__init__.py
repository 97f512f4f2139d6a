"""Tasks the synergies solve, as objects the solver combines.

- :class:`JointReach`, :class:`HandReach`: point-to-point reaches (the paper's task);
- :class:`Task` / :class:`Goal`: what a new kind of task implements
  (see :mod:`.base`);
- :class:`JointViaPoint`, :class:`ViaPoint`, :class:`Hitting`: via-points and
  hitting (the paper's future work; see :mod:`.via`);
- :func:`circle_targets`: the paper's 13 targets on a circle.
"""

from __future__ import annotations

from .base import Goal, Task
from .conditions import POINT_TO_POINT, START_ROWS, Row
from .reach import HandReach, JointReach
from .sets import circle_targets, reach_targets
from .via import Hitting, JointViaPoint, PathGoal, TimedTask, ViaPoint

__all__ = ["Task", "Goal", "JointReach", "HandReach", "JointViaPoint", "ViaPoint", "Hitting", "TimedTask", "PathGoal", "circle_targets", "reach_targets", "Row", "START_ROWS", "POINT_TO_POINT"]
