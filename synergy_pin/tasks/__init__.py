"""Tasks the synergies solve, as objects the solver combines.

- :class:`JointReach`, :class:`HandReach`: point-to-point reaches (the paper's task);
- :class:`Task` / :class:`Goal`: what a new kind of task implements
  (see :mod:`.base`);
- :func:`circle_targets`: the paper's 13 targets on a circle.
"""

from __future__ import annotations

from .base import Goal, Task
from .conditions import POINT_TO_POINT, START_ROWS, Row
from .reach import HandReach, JointReach
from .sets import circle_targets, reach_targets

__all__ = ["Task", "Goal", "JointReach", "HandReach", "circle_targets", "reach_targets", "Row", "START_ROWS", "POINT_TO_POINT"]
