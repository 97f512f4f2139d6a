"""Via-point and hitting tasks in the solver: their batch, step 1, refinement targets and errors.

A batch of :class:`~synergy_pin.tasks.via.PathGoal` objects is an ordinary
:class:`~.batch.ReachBatch` (their linear rows in joint space, through
inverse-kinematics postures for hand tasks) plus :class:`PathConditions`: the
via-points and final hand velocities, per task.

- Step 1 (:func:`interpolate_paths`): the joint-space solve of the linear rows
  (within the joint limits), then, for hand-space tasks, the hand-path solve
  of :mod:`.hand_path` from there;
- refinement (:class:`PathTargets`): the landing residual of
  :mod:`.refine`, plus the via-point miss at t_v and, for hitting, the final
  hand velocity error instead of the rest condition;
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np
from numpy.typing import NDArray

from ..kinematics import ee_positions, ee_velocities
from ..robot import Robot
from ..tasks.conditions import START_ROWS, Row
from ..tasks.via import PathGoal
from ..trajectory import Trajectory
from .hand_path import hand_path_conditions, solve_hand_path
from .interpolation import combine_plan
from .kernels import constraint_matrix
from .refine import RefineTargets
from .steps import Interpolation

__all__ = ["PathConditions", "PathTargets", "interpolate_paths"]


@dataclass(frozen=True, eq=False)
class PathConditions:
    """The conditions of M path tasks beyond their linear rows.

    ``via_sample``: (M,) sample index of the via-point (−1: none); ``via_q``:
    (M, nv) joint via-points [rad | m] (NaN rows: none; for hand via-points,
    their IK postures); ``via_hand``: (M, 3) hand via-points [m] (NaN: none or
    a joint via-point); ``velocity``: (M, 3) final hand velocities [m/s] (NaN: at rest).
    """

    via_sample: NDArray[np.int64]
    via_q: NDArray[np.float64]
    via_hand: NDArray[np.float64]
    velocity: NDArray[np.float64]

    @classmethod
    def from_goals(cls, robot: Robot, goals: Sequence[PathGoal]) -> "PathConditions":
        nan3, nanq = np.full(3, np.nan), np.full(robot.nv, np.nan)
        return cls(
            np.array([-1 if g.via_sample is None else g.via_sample for g in goals], dtype=np.int64),
            np.stack([nanq if g.via_q is None else g.via_q for g in goals]),
            np.stack([nan3 if g.via_hand is None else g.via_hand for g in goals]),
            np.stack([nan3 if g.velocity is None else g.velocity for g in goals]),
        )

    @property
    def hitting(self) -> NDArray[np.bool_]:
        """(M,) tasks with a final hand velocity."""
        return ~np.isnan(self.velocity[:, 0])


def _hand_points(c: PathConditions, i: int, hand: NDArray[np.float64], N: int) -> list[tuple[int, NDArray[np.float64]]]:
    pts: list[tuple[int, NDArray[np.float64]]] = []
    n = int(c.via_sample[i])
    if n >= 0 and n != N and not np.isnan(c.via_hand[i, 0]):
        pts.append((n, c.via_hand[i]))
    pts.append((N, hand[i]))
    return pts


def interpolate_paths(
    free: Interpolation,
    batch: Any,
    cond: PathConditions,
    theta: Trajectory,
    q0: NDArray[np.float64],
    robot: Robot,
    *,
    bounds: Any | None,
    metric: NDArray[np.float64] | None,
    best_fit: bool,
) -> Interpolation:
    """Step 1 for the hand-space tasks of a batch of path tasks (a :class:`~.batch.ReachBatch` with their linear rows).

    ``free``: the joint-space solve of the batch's linear rows (within the joint
    limits when asked), where every task starts; hand-space tasks then solve their
    hand conditions (:func:`~.hand_path.solve_hand_path`) in the criterion's
    ``metric`` within ``bounds`` (the joint limits on the plan, or ``None``).
    err_I of a hand-space task is ‖[hand misses, velocity miss, linear rows]‖ [m, m/s, rad/s].
    """
    hand_space = np.asarray(batch.hand_space, dtype=bool)
    N = theta.n_steps
    alpha = free.alpha.copy()
    err = free.err_interpolation.copy()
    assert free.limits_active is not None and free.q_final is not None and free.hand_iterations is not None
    active = free.limits_active.copy()
    iters = free.hand_iterations.copy()
    mats: dict[tuple[Row, ...], NDArray[np.float64]] = {}
    for i in np.flatnonzero(hand_space):
        vel = None if np.isnan(cond.velocity[i, 0]) else cond.velocity[i]
        rows = START_ROWS if vel is not None else START_ROWS + ((-1, "v"),)
        if rows not in mats:
            mats[rows] = constraint_matrix(theta.q, theta.v, q0, rows)
        C = mats[rows]
        conditions = hand_path_conditions(robot, theta, q0, _hand_points(cond, int(i), batch.hand, N), vel)
        sol = solve_hand_path(
            conditions, C, np.zeros(C.shape[0]), alpha[i], metric=metric, bounds=bounds, best_fit=best_fit,
            what=f"the hand conditions of task {i} (via-point, target{', final velocity' if vel is not None else ''})",
        )
        rest = C @ sol.alpha
        alpha[i], iters[i] = sol.alpha, sol.iterations
        active[i] = sol.limits_active
        err[i] = float(np.sqrt(sol.hand_error**2 + rest @ rest))
    idx = np.flatnonzero(hand_space)
    plan = combine_plan(theta, q0, alpha[idx])
    tr = free.trajectory
    q, v, a = tr.q.copy(), tr.v.copy(), tr.a.copy()
    q[idx], v[idx], a[idx] = plan.q, plan.v, plan.a
    q_final = free.q_final.copy()
    q_final[idx] = plan.q[:, -1]
    return Interpolation(alpha, Trajectory(tr.t, q, v, a), err, q_final, active, iters)


@dataclass(frozen=True)
class PathTargets(RefineTargets):
    """Refinement targets with via-points and final hand velocities (see :class:`PathConditions`).

    The residual of a task is that of :class:`~.refine.RefineTargets`, except
    that a hitting task's rest term ``ℓ q̇(T)`` becomes ``J(q_T) q̇(T) − v*``
    [m/s], followed by the via-point miss at its sample: ``h(q(t_v)) − p_v`` [m]
    for a hand via-point, ``q(t_v) ⊖ q_v`` [rad | m] for a joint via-point.
    """

    via_sample: NDArray[np.int64]
    via_q: NDArray[np.float64]
    via_hand: NDArray[np.float64]
    velocity: NDArray[np.float64]

    @classmethod
    def for_paths(cls, robot: Robot, q_target: NDArray[np.float64], hand: NDArray[np.float64], cond: PathConditions) -> "PathTargets":
        base = RefineTargets.build(robot, q_target, hand)
        return cls(base.q_target, base.hand, base.scale, cond.via_sample, cond.via_q, cond.via_hand, cond.velocity)

    def residual_path(self, robot: Robot, q: NDArray[np.float64], v: NDArray[np.float64], idx: NDArray[np.intp]) -> NDArray[np.float64]:
        qT, vT = q[:, -1], v[:, -1]
        nv = robot.nv
        r0 = self.residual(robot, qT, vT, idx)
        base = np.zeros((len(idx), max(r0.shape[1], 6)))  # room for a 3-D velocity miss on any arm
        base[:, : r0.shape[1]] = r0
        hit = ~np.isnan(self.velocity[idx, 0])
        if np.any(hit):
            j = np.flatnonzero(hit)
            base[j, 3 : 3 + nv] = 0.0
            base[j, 3:6] = ee_velocities(robot, qT[j], vT[j]) - self.velocity[idx[j]]
        n = self.via_sample[idx]
        extra = np.zeros((len(idx), max(3, nv)))
        rows = np.arange(len(idx))
        has = n >= 0
        hand_via = has & ~np.isnan(self.via_hand[idx, 0])
        joint_via = has & ~hand_via
        if np.any(hand_via):
            j = np.flatnonzero(hand_via)
            extra[j, :3] = ee_positions(robot, q[rows[j], n[j]]) - self.via_hand[idx[j]]
        if np.any(joint_via):
            j = np.flatnonzero(joint_via)
            extra[j, :nv] = robot.difference(q[rows[j], n[j]], self.via_q[idx[j]])
        return np.concatenate([base, extra], axis=1)
