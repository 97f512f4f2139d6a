"""The reach solver of one synergy set: the four steps with their factorisations cached."""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Sequence

import numpy as np
from numpy.typing import NDArray

from ..robot import Robot
from ..tasks import Goal, Task
from ..tasks.conditions import Row
from ..trajectory import Trajectory, trapezoid_weights
from .batch import ReachBatch, group_goals
from .kernels import Interpolator, Projector, combine
from .solution import Evaluation, Solution
from .steps import ForwardCheck, Interpolation, Projection, ideal_torques, interpolate, project, verify

__all__ = ["ReachSolver", "ReachResult"]


@dataclass(frozen=True, eq=False)
class ReachResult:
    """The four steps' results for one batch (``forward`` is ``None`` unless verified).

    ``within_limits`` (M,): whether each plan stays inside the robot's joint limits.
    """

    batch: ReachBatch
    interpolation: Interpolation
    projection: Projection
    forward: ForwardCheck | None
    within_limits: NDArray[np.bool_]

    def solutions(self, phi: NDArray[np.float64]) -> list[Solution]:
        """One :class:`Solution` per task of the batch."""
        b, interp, proj, fwd = self.batch, self.interpolation, self.projection, self.forward
        torques = fwd.torques if fwd is not None else combine(proj.beta, phi)
        t = interp.trajectory.t
        plan = interp.trajectory
        out = []
        for i in range(b.size):
            out.append(
                Solution(
                    robot=b.robot,
                    task=b.tasks[i] if b.tasks else None,
                    q0=b.q0,
                    q_target=b.q_target[i].copy(),
                    ee_target=b.ee_target[i],
                    alpha=interp.alpha[i],
                    beta=proj.beta[i],
                    torques=torques[i],
                    torques_ideal=proj.torques_ideal[i],
                    trajectory=Trajectory(t, plan.q[i : i + 1], plan.v[i : i + 1], plan.a[i : i + 1]),
                    forward=None if fwd is None else fwd.trajectory[i],
                    err_interpolation=float(interp.err_interpolation[i]),
                    err_projection=float(proj.err_projection[i]),
                    err_forward=None if fwd is None else float(fwd.err_forward[i]),
                    err_forward_ee=None if fwd is None else float(fwd.err_forward_ee[i]),
                    within_limits=bool(self.within_limits[i]),
                )
            )
        return out


class ReachSolver:
    """The four steps for one set of synergies Φ and responses Θ from rest at ``q0``.

    The constraint factorisation (one per distinct set of interpolation rows)
    and the projection's SVD are built on first use and reused by every solve.
    """

    def __init__(self, robot: Robot, phi: NDArray[np.float64], theta: Trajectory, q0: NDArray[np.float64], duration: float) -> None:
        self.robot, self.phi, self.theta, self.q0, self.duration = robot, phi, theta, q0, duration
        self._interpolators: dict[tuple[Row, ...], Interpolator] = {}

    def interpolator(self, rows: tuple[Row, ...]) -> Interpolator:
        """The factorised conditions ``rows`` on Θ."""
        interp = self._interpolators.get(rows)
        if interp is None:
            interp = self._interpolators[rows] = Interpolator.build(self.theta.q, self.theta.v, self.q0, rows)
        return interp

    @cached_property
    def projector(self) -> Projector:
        return Projector.build(self.phi, trapezoid_weights(self.duration, self.theta.n_steps))

    # ------------------------------------------------------------------ batches
    def batch(self, goals: Sequence[Goal]) -> ReachBatch:
        return ReachBatch.from_goals(self.robot, self.q0, goals)

    def joint_batch(self, q_targets: NDArray[np.float64]) -> ReachBatch:
        return ReachBatch.from_joint_targets(self.robot, self.q0, q_targets)

    def goals(self, tasks: Sequence[Task]) -> list[Goal]:
        return [t.resolve(self.robot, self.q0) for t in tasks]

    # ------------------------------------------------------------------- steps
    def interpolate(self, batch: ReachBatch) -> Interpolation:
        return interpolate(self.theta, batch, self.interpolator(batch.rows))

    def run(self, batch: ReachBatch, *, verify_forward: bool) -> ReachResult:
        """All four steps (the fourth with ``verify_forward``) for one batch."""
        interp = self.interpolate(batch)
        proj = project(self.projector, ideal_torques(self.robot, interp))
        fwd = verify(self.robot, self.phi, proj.beta, batch, self.duration) if verify_forward else None
        inside = self.robot.joint_limits.inside(interp.trajectory.q, axis=1)
        return ReachResult(batch, interp, proj, fwd, inside)

    def solve(self, tasks: Sequence[Task], *, verify_forward: bool = True) -> list[Solution]:
        """Solutions in the order of ``tasks``; tasks with different conditions run as separate batches."""
        goals = self.goals(tasks)
        out: list[Solution | None] = [None] * len(goals)
        for idx, group in group_goals(goals):
            sols = self.run(self.batch(group), verify_forward=verify_forward).solutions(self.phi)
            for i, s in zip(idx, sols):
                out[i] = s
        return [s for s in out if s is not None]

    def evaluate(self, q_targets: NDArray[np.float64], *, verify_forward: bool = False, chunk: int = 512) -> Evaluation:
        """Errors only, for many joint targets (M, nv), in batches of ``chunk``."""
        batch = self.joint_batch(q_targets)
        parts: dict[str, list[NDArray[np.float64]]] = {"i": [], "p": [], "f": [], "e": []}
        for s in range(0, batch.size, chunk):
            res = self.run(batch.take(slice(s, s + chunk)), verify_forward=verify_forward)
            parts["i"].append(res.interpolation.err_interpolation)
            parts["p"].append(res.projection.err_projection)
            if res.forward is not None:
                parts["f"].append(res.forward.err_forward)
                parts["e"].append(res.forward.err_forward_ee)
        cat = {k: np.concatenate(v) if v else None for k, v in parts.items()}
        assert cat["i"] is not None and cat["p"] is not None
        return Evaluation(cat["i"], cat["p"], cat["f"], cat["e"])
