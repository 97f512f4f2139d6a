"""Standard sets of reaching targets."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from ..exceptions import InvalidInputError, UnreachableTargetError
from ..kinematics import ee_positions, inverse_kinematics
from ..robot import Robot
from ..validation import count, positive
from ..validation import seed as check_seed

__all__ = ["circle_targets", "reach_targets"]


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


def reach_targets(
    robot: Robot,
    n: int = 25,
    distance: tuple[float, float] = (0.08, 0.20),
    *,
    seed: int = 0,
    q0: NDArray[np.float64] | None = None,
    max_draws: int = 50,
) -> tuple[NDArray[np.float64], int]:
    """``n`` reachable hand targets at ``distance`` [m] (min, max) from the start hand position.

    Directions are uniform on the task axes (a circle for a planar arm, a
    sphere for a 3-D one) and distances uniform in the range, drawn with
    ``seed``. A target is kept when inverse kinematics from ``q0`` finds a
    posture inside the robot's workspace box (its joint limits, around q0 by
    the workspace span). Returns the targets (n, 3) and how many draws were
    rejected as out of reach.
    """
    count("number of targets", n, 1)
    check_seed(seed)
    d_min, d_max = (positive("distance", d) for d in distance)
    if d_min > d_max:
        raise InvalidInputError(f"distance range ({d_min}, {d_max}) is empty; give (min, max) with min <= max")
    start = robot.q0 if q0 is None else q0
    p0 = ee_positions(robot, start)
    axes = list(robot.task_axes)
    lo, hi = robot.workspace_box()
    rng = np.random.default_rng(seed)
    out: list[NDArray[np.float64]] = []
    rejected = 0
    for _ in range(max_draws * n):
        if len(out) == n:
            break
        u = rng.normal(size=len(axes))
        p = p0.copy()
        p[axes] += rng.uniform(d_min, d_max) * u / np.linalg.norm(u)
        try:
            q = inverse_kinematics(robot, p, q_init=start, restarts=0)
        except UnreachableTargetError:
            rejected += 1
            continue
        if np.all((q >= lo - 1e-9) & (q <= hi + 1e-9)):
            out.append(p)
        else:
            rejected += 1
    if len(out) < n:
        raise UnreachableTargetError(
            f"found only {len(out)} of {n} reachable hand targets {d_min:g}-{d_max:g} m from the start in "
            f"{max_draws * n} draws; choose shorter distances or another start posture"
        )
    return np.stack(out), rejected
