"""The replay's timeline: every animation frame's joint coordinates, computed before meshcat is touched.

Pure: arrays in, arrays out (pinocchio's forward kinematics for the joint
origins and hand paths). No meshcat here, so a replay that fails validation or
planning never starts a server.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from ..kinematics import ee_positions
from ..robot import Robot
from ..solver import Solution
from ..trajectory import Trajectory

__all__ = ["PAUSE", "Plan", "make_plan", "resample", "trajectory_of"]

#: Seconds the final pose of each reach is held before the next reach starts.
PAUSE = 0.5


@dataclass
class Plan:
    """Everything the scene needs, computed before meshcat is touched."""

    x: NDArray[np.float64]  # (F, nv) joint coordinates per animation frame [rad or m]
    reach_start: list[int]  # first frame of each reach
    reach_end: list[int]  # last frame of each reach (pause included)
    paths: list[NDArray[np.float64]]  # (N+1, 3) hand positions of each reach [m]
    targets: NDArray[np.float64]  # (M, 3) hand targets [m]
    joint_pos: NDArray[np.float64]  # (F, njoints, 3) joint origins per frame [m]
    fps: float  # animation frames per second of simulated time [1/s]


def trajectory_of(sol: Solution) -> Trajectory:
    """The executed (forward-simulated) reach when it was verified, else the planned one."""
    return sol.forward if sol.forward is not None else sol.trajectory


def resample(traj: Trajectory, fps: float) -> NDArray[np.float64]:
    """Joint coordinates at ``fps`` frames per second of simulated time: (F, nv)."""
    t = np.asarray(traj.t, dtype=float)
    q = np.asarray(traj.q[0], dtype=float)
    T = float(t[-1] - t[0])
    n = int(np.floor(T * fps + 1e-9))
    times = t[0] + np.arange(n + 1) / fps
    if times[-1] < t[-1] - 1e-9:
        times = np.append(times, t[-1])
    return np.stack([np.interp(times, t, q[:, j]) for j in range(q.shape[1])], axis=1)


def make_plan(robot: Robot, sols: list[Solution], fps: float) -> Plan:
    """The reaches one after another, with a :data:`PAUSE` between them, at ``fps`` [1/s]."""
    hold = int(round(PAUSE * fps))
    chunks: list[NDArray[np.float64]] = []
    starts: list[int] = []
    ends: list[int] = []
    paths: list[NDArray[np.float64]] = []
    f = 0
    for i, s in enumerate(sols):
        traj = trajectory_of(s)
        xs = resample(traj, fps)
        if i < len(sols) - 1 and hold > 0:
            xs = np.concatenate([xs, np.repeat(xs[-1:], hold, axis=0)])
        starts.append(f)
        f += xs.shape[0]
        ends.append(f - 1)
        chunks.append(xs)
        paths.append(ee_positions(robot, np.asarray(traj.q[0], dtype=float)))
    x = np.concatenate(chunks)
    m = robot.model
    d = m.createData()
    qs = robot.to_pinocchio(x)
    joint_pos = np.empty((x.shape[0], m.njoints, 3))
    for k in range(x.shape[0]):
        pin.forwardKinematics(m, d, qs[k])
        for j in range(m.njoints):
            joint_pos[k, j] = d.oMi[j].translation
    targets = np.stack([np.asarray(s.ee_target, dtype=float).reshape(3) for s in sols])
    return Plan(x, starts, ends, paths, targets, joint_pos, fps)
