"""The solver's steps for any task and any actuation model.

:meth:`ReachSolver.run <.reach.ReachSolver.run>` runs the paper's steps on
point-to-point batches with the torque from the inverse dynamics D. This module
runs the same steps (interpolation within the joint limits, actuation within
the torque limits, verification, refinement) when

- the tasks have conditions inside the movement or on the final hand velocity
  (via-points, hitting: :mod:`.paths`), and/or
- the synergy mix comes from another *actuation* than ``β = Φ⁺ D(Θα)``: a map
  learned from observed data (:mod:`synergy_pin.learning`), which never calls D.

Point-to-point tasks with the D model still go through ``ReachSolver.run``,
so their results do not change.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Callable, Sequence

import numpy as np

from ..dynamics import simulate
from ..robot import Robot
from ..tasks import Task
from ..tasks.via import PathGoal, TimedTask
from .batch import ReachBatch
from .kernels import combine
from .paths import PathConditions, PathTargets, interpolate_paths
from .reach import ReachResult, ReachSolver, SolveOptions
from .refine import RefineTargets, refine
from .solution import Solution
from .steps import Interpolation, Projection, forward_check, ideal_torques

__all__ = ["Actuation", "run", "solve_tasks", "resolve"]

#: How a plan becomes a synergy mix: (interpolation, options) -> projection (β, ũ, err_P, ...).
Actuation = Callable[[Interpolation, SolveOptions], Projection]


def _dynamics_actuation(solver: ReachSolver) -> Actuation:
    """The paper's steps 2-3: ũ = D(Θα), β = Φ⁺ũ (within the torque limits when asked)."""
    return lambda interp, options: solver.project(ideal_torques(solver.robot, interp), options)


def resolve(solver: ReachSolver, tasks: Sequence[Task]) -> list:
    """Each task resolved on the solver's robot, start posture and (for timed tasks) time grid.

    Hand tasks on ``mode="auto"`` take the set's own hand mode, as in :meth:`ReachSolver.goals`.
    """
    out = []
    for t in tasks:
        if isinstance(t, TimedTask):
            mode = getattr(t, "mode", None)
            if mode == "auto" and solver.hand_mode in ("hand", "posture"):
                t = t.with_mode(solver.hand_mode)  # type: ignore[attr-defined]
            out.append(t.resolve_on(solver.robot, solver.q0, solver.theta.t))
        else:
            out.extend(solver.goals([t]))
    return out


def run(
    solver: ReachSolver,
    batch: ReachBatch,
    options: SolveOptions = SolveOptions(),
    *,
    paths: PathConditions | None = None,
    actuation: Actuation | None = None,
) -> ReachResult:
    """All steps for one batch: ``paths`` adds via-points and final velocities, ``actuation`` replaces D."""
    robot: Robot = solver.robot
    interp = solver.interpolate(batch, options) if paths is None else interpolate_paths(solver, batch, paths, options)
    act = actuation or _dynamics_actuation(solver)
    proj = act(interp, options)
    assert batch.hand_space is not None and batch.hand is not None and interp.q_final is not None
    if paths is None:
        hand_goal = np.where(batch.hand_space[:, None], batch.hand, np.nan) if batch.hand_space.any() else None
    else:
        hand_goal = np.where(batch.is_hand[:, None], batch.hand, np.nan)
    fwd = open_loop = refinement = None
    if options.verify or options.refine:
        u = combine(proj.beta, solver.phi)
        sim = simulate(robot, u, solver.q0, solver.duration)
        fwd = forward_check(robot, sim, u, interp.q_final, hand_goal)
    if options.refine:
        assert fwd is not None
        targets: RefineTargets = (
            RefineTargets.build(robot, interp.q_final, batch.hand) if paths is None
            else PathTargets.for_paths(robot, interp.q_final, batch.hand, paths)
        )
        refinement = refine(
            robot, solver.phi, solver.q0, solver.duration, proj.beta, fwd.trajectory, targets,
            torque=solver.torque_bounds if options.torque_limits else None,
            joint_limits=robot.joint_limits if options.joint_limits else None,
            tol=options.refine_tol, max_iter=options.refine_max_iter,
        )
        open_loop = fwd
        hand_all = np.where(batch.is_hand[:, None], batch.hand, np.nan)
        fwd = forward_check(robot, refinement.forward, combine(refinement.beta, solver.phi), interp.q_final, hand_all)
    lim = robot.joint_limits
    inside = lim.inside(interp.trajectory.q, axis=1)
    if fwd is not None:
        inside = inside & lim.inside(fwd.trajectory.q, axis=1)
    return ReachResult(batch, interp, proj, fwd, inside, open_loop, refinement)


def solve_tasks(
    solver: ReachSolver,
    tasks: Sequence[Task],
    options: SolveOptions = SolveOptions(),
    *,
    actuation: Actuation | None = None,
    controller: str = "dynamics",
) -> list[Solution]:
    """Solutions in the order of ``tasks``, of any kind, with the given ``actuation`` (default: D).

    Tasks are grouped by their conditions; point-to-point groups with the D
    model run through :meth:`ReachSolver.run` unchanged.
    """
    goals = resolve(solver, tasks)
    groups: dict[tuple, tuple[list[int], list]] = {}
    for i, g in enumerate(goals):
        idx, gs = groups.setdefault((isinstance(g, PathGoal), g.rows), ([], []))
        idx.append(i)
        gs.append(g)
    out: list[Solution | None] = [None] * len(goals)
    for (is_path, _), (idx, group) in groups.items():
        batch = solver.batch(group)
        if is_path:
            res = run(solver, batch, options, paths=PathConditions.from_goals(solver.robot, group), actuation=actuation)
        elif actuation is None:
            res = solver.run(batch, options)
        else:
            res = run(solver, batch, options, actuation=actuation)
        for i, s in zip(idx, res.solutions(solver.phi)):
            out[i] = s if controller == "dynamics" else replace(s, controller=controller)
    return [s for s in out if s is not None]

