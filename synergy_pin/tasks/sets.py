"""Standard sets of reaching targets."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from ..kinematics import ee_positions
from ..robot import Robot

__all__ = ["circle_targets"]


def circle_targets(robot: Robot, n: int = 13, radius: float = 0.15, q0: NDArray[np.float64] | None = None) -> NDArray[np.float64]:
    """``n`` hand targets equally spaced on a circle around the start hand position: (n, 3) [m].

    The circle lies in the plane of the first two task axes (the arm's plane for
    a planar arm, horizontal for a 3-D arm); the first target is along +axis0.
    """
    start = robot.q0 if q0 is None else q0
    p0 = ee_positions(robot, start)
    axes = robot.task_axes[:2]
    ang = 2.0 * np.pi * np.arange(n) / n
    out = np.repeat(p0[None], n, axis=0)
    out[:, axes[0]] += radius * np.cos(ang)
    out[:, axes[1]] += radius * np.sin(ang)
    return out
