"""Synergy synthesis: reduction by proto-tasks and adaptive development.

*Reduction* (paper, Sec. 2.2): solve a few reaches (proto-tasks) with the full
exploration set Θ0; each solution Θ0 a becomes a dynamic response (with its
exact derivatives Θ̇0 a, Θ̈0 a) and its inverse dynamics D(Θ0 a) the synergy.

*Development*: start from two proto-tasks drawn at random, evaluate the
projection error of the reduced set over a grid of targets covering the
workspace, add a proto-task where it is highest, and repeat until the mean
error is below a target or a maximum number of synergies is reached.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np
from numpy.typing import NDArray

from .exceptions import InvalidInputError, UnreachableTargetError
from .kinematics import ee_positions, inverse_kinematics, sample_workspace
from .robot import Robot
from .synergies import SynergySet
from .trajectory import Trajectory
from .validation import count, positive

__all__ = ["reduce", "develop", "held_out_report", "Development", "DevelopmentStep", "WorkspaceGrid", "workspace_grid"]


@dataclass(frozen=True)
class WorkspaceGrid:
    """Joint targets covering the reachable workspace within the joint limits.

    ``q``: (G, nv) joint targets [rad | m]; ``p``: (G, 3) their hand positions [m];
    ``shape``: ``(n0, n1)`` when ``q`` is a regular grid over two joints (so maps
    can be drawn as a mesh), else ``None``.
    """

    q: NDArray[np.float64]
    p: NDArray[np.float64]
    shape: tuple[int, int] | None

    @property
    def size(self) -> int:
        return int(self.q.shape[0])


def workspace_grid(robot: Robot, n: int = 900, *, seed: int = 0, margin: float = 0.02) -> WorkspaceGrid:
    """About ``n`` targets over the robot's workspace box shrunk by ``margin`` (fraction of range).

    - A two-joint arm gets a regular ``√n × √n`` grid in joint space; its image
      is the whole reachable workspace and each hand target has one posture.
    - Other arms get postures from a seeded scrambled Halton sample of the box
      (see :func:`~synergy_pin.kinematics.sample_workspace`), mapped to the end
      effector. When the arm is redundant for its task space, each hand
      target is then solved back to joints by
      :func:`~synergy_pin.kinematics.inverse_kinematics` from q0, so the joint
      targets follow the same redundancy resolution as every other hand
      target (a sampled posture's null-space component is arbitrary and
      would not be reachable by combining responses). Targets whose IK fails
      within the limits are dropped.
    """
    count("grid size", n, 4)
    if robot.nv == 2:
        side = max(2, int(round(np.sqrt(n))))
        lo, hi = robot.workspace_box(margin)
        a = np.linspace(lo[0], hi[0], side)
        b = np.linspace(lo[1], hi[1], side)
        A, B = np.meshgrid(a, b, indexing="ij")
        q = np.stack([A.ravel(), B.ravel()], axis=1)
        return WorkspaceGrid(q, ee_positions(robot, q), (side, side))
    q = sample_workspace(robot, n, seed=seed, margin=margin)
    p = ee_positions(robot, q)
    if robot.nv > len(robot.task_axes):
        keep, sols = [], []
        for i, target in enumerate(p):
            try:
                sols.append(inverse_kinematics(robot, target, restarts=0))
                keep.append(i)
            except UnreachableTargetError:
                continue
        if not sols:
            raise InvalidInputError("no workspace target could be solved by inverse kinematics from q0")
        q = np.stack(sols)
        p = ee_positions(robot, q)
    return WorkspaceGrid(q, p, None)


def reduce(full: SynergySet, proto_targets: NDArray[np.float64], *, info: dict[str, Any] | None = None) -> SynergySet:
    """The reduced set for proto-tasks ``proto_targets`` (P, nv) [rad | m]: P synergies.

    Θ_k = Θ0 a_k with its exact derivatives; Φ_k = D(Θ_k).
    """
    qt = full.targets_from(proto_targets, None)
    _, q, v, acc = full.interpolate(qt)
    theta = Trajectory(full.t, q, v, acc)
    meta = dict(full.info)
    meta.update(info or {})
    meta["proto_tasks"] = qt.tolist()
    meta["n_exploration_signals"] = full.n_synergies
    return SynergySet.from_responses(full.robot, theta, full.q0, info=meta)


@dataclass(frozen=True)
class DevelopmentStep:
    """One stage of development: the proto-tasks so far and the error map they give."""

    proto_tasks: NDArray[np.float64]  # (P, nv) joint targets
    error_map: NDArray[np.float64]  # (G,) err_projection over the grid
    added: int | None  # grid index of the proto-task added at this step (None at the start)

    @property
    def n_synergies(self) -> int:
        return int(self.proto_tasks.shape[0])

    @property
    def mean_error(self) -> float:
        return float(np.mean(self.error_map))

    @property
    def max_error(self) -> float:
        return float(np.max(self.error_map))


@dataclass
class Development:
    """Result of :func:`develop`: the final reduced set and the history that led to it."""

    synergies: SynergySet
    grid: WorkspaceGrid
    steps: list[DevelopmentStep]
    target_error: float
    max_synergies: int
    full_error_map: NDArray[np.float64] | None = None  # err_P of the full exploration set
    forward_error_map: NDArray[np.float64] | None = None  # err_forward_ee of the final set
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def converged(self) -> bool:
        return self.steps[-1].mean_error < self.target_error

    def history(self) -> list[dict[str, Any]]:
        """JSON-friendly history: per step the proto-tasks, mean and max error, the map."""
        robot = self.synergies.robot
        out = []
        for s in self.steps:
            out.append(
                {
                    "n_synergies": s.n_synergies,
                    "proto_tasks_q": s.proto_tasks.tolist(),
                    "proto_tasks_hand": ee_positions(robot, s.proto_tasks).tolist(),
                    "added_grid_index": s.added,
                    "mean_err_projection": s.mean_error,
                    "max_err_projection": s.max_error,
                    "median_err_projection": float(np.median(s.error_map)),
                    "error_map": s.error_map.tolist(),
                }
            )
        return out

    def summary(self) -> dict[str, Any]:
        last = self.steps[-1]
        out: dict[str, Any] = {
            "n_synergies": last.n_synergies,
            "n_exploration_signals": self.synergies.info.get("n_exploration_signals"),
            "mean_err_projection": last.mean_error,
            "max_err_projection": last.max_error,
            "target_error": self.target_error,
            "max_synergies": self.max_synergies,
            "converged": self.converged,
            "grid_size": self.grid.size,
        }
        if self.full_error_map is not None:
            out["full_set_mean_err_projection"] = float(np.mean(self.full_error_map))
        if self.forward_error_map is not None:
            out["mean_err_forward_ee"] = float(np.mean(self.forward_error_map))
            out["max_err_forward_ee"] = float(np.max(self.forward_error_map))
        return out


def develop(
    full: SynergySet,
    *,
    target_error: float = 1e-3,
    max_synergies: int = 12,
    grid: WorkspaceGrid | None = None,
    grid_size: int = 900,
    seed: int = 0,
    n_initial: int = 2,
    on_step: Callable[[DevelopmentStep], None] | None = None,
) -> Development:
    """Grow a reduced synergy set from ``full`` until the mean grid error < ``target_error``.

    The first ``n_initial`` proto-tasks are grid targets drawn with ``seed``;
    each later one is the grid target with the highest projection error of the
    current set. Stops at ``max_synergies`` at the latest. ``on_step`` is called
    after every evaluation (e.g. to advance a progress bar).
    """
    tol = positive("target error", target_error)
    cap = count("max synergies", max_synergies, 1)
    g = grid if grid is not None else workspace_grid(full.robot, grid_size, seed=seed)
    if g.size < 2:
        raise InvalidInputError("the workspace grid needs at least 2 targets")
    rng = np.random.default_rng(seed)
    chosen = list(rng.choice(g.size, size=min(n_initial, cap, g.size), replace=False))
    steps: list[DevelopmentStep] = []
    added: int | None = None
    while True:
        reduced = reduce(full, g.q[chosen])
        errs = reduced.evaluate(g.q)["err_projection"]
        step = DevelopmentStep(g.q[chosen].copy(), errs, added)
        steps.append(step)
        if on_step is not None:
            on_step(step)
        if step.mean_error < tol or len(chosen) >= cap:
            break
        masked = errs.copy()
        masked[chosen] = -np.inf
        added = int(np.argmax(masked))
        chosen.append(added)
    reduced.info["development"] = {
        "seed": int(seed),
        "target_error": tol,
        "max_synergies": cap,
        "grid_size": g.size,
        "mean_err_projection": steps[-1].mean_error,
        "max_err_projection": steps[-1].max_error,
        "history_mean": [s.mean_error for s in steps],
    }
    return Development(reduced, g, steps, tol, cap)


def held_out_report(syn: SynergySet, seed: int, n: int = 25) -> dict[str, Any]:
    """Errors (mean and max) on ``n`` forward-checked reaches to targets off the development grid.

    Targets come from the Halton sample with seed ``seed + 1000`` (margin 5%);
    for redundant arms they are resolved by IK as in :func:`workspace_grid`.
    A two-joint arm's development grid is regular, so its Halton postures are
    off it already and are used directly.
    """
    if syn.robot.nv == 2:
        q = sample_workspace(syn.robot, n, seed=seed + 1000, margin=0.05)
    else:
        q = workspace_grid(syn.robot, n, seed=seed + 1000, margin=0.05).q
    e = syn.evaluate(q, verify=True)
    return {
        "n_targets": int(q.shape[0]),
        "seed": seed + 1000,
        **{f"{k}_mean": float(np.mean(v)) for k, v in e.items()},
        **{f"{k}_max": float(np.max(v)) for k, v in e.items()},
    }
