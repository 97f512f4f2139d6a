"""Do the reaches land? Held-out hand reaches solved open loop and refined, every refined reach checked.

:func:`landing_report` is issue 8's test of a synergy set: ``n`` held-out hand
targets at a given distance from the start hand position
(:func:`~synergy_pin.tasks.reach_targets`), solved with the paper's four steps
(hand-space interpolation and the joint and torque limits included), and
again with forward refinement. A refined reach *lands* when its hand ends
within ``land`` [m] of the target at most ``speed`` [m/s], its simulated path
stays inside the joint limits and its torques within the effort limits.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .solver import SolveOptions
from .synergies import SynergySet
from .tasks import HandReach, reach_targets

__all__ = ["LandingReport", "landing_report", "LAND_M", "SPEED_M_S"]

#: Issue 8's landing requirements for refined reaches: distance [m] and hand speed [m/s].
LAND_M, SPEED_M_S = 1e-4, 1e-3


@dataclass(frozen=True)
class LandingReport:
    """Open-loop and refined landings of held-out hand reaches.

    ``targets`` (n, 3) [m]; ``open_loop`` / ``refined``: (n,) hand misses [m];
    ``speed``: (n,) refined final hand speeds [m/s]; ``inside``, ``in_effort``,
    ``landed``: (n,) checks of the refined reaches; ``iterations`` (n,);
    ``rejected``: target draws out of reach; ``hand_space``: how they were interpolated.
    """

    targets: NDArray[np.float64]
    open_loop: NDArray[np.float64]
    refined: NDArray[np.float64]
    speed: NDArray[np.float64]
    inside: NDArray[np.bool_]
    in_effort: NDArray[np.bool_]
    landed: NDArray[np.bool_]
    iterations: NDArray[np.int64]
    rejected: int
    hand_space: bool
    seconds: float
    torque_limits_active: int
    joint_limits_active: int

    def record(self) -> dict[str, Any]:
        n = int(self.targets.shape[0])
        return {
            "n": n,
            "rejected_draws": self.rejected,
            "hand_mode": "hand" if self.hand_space else "posture",
            "open_loop_hand_mean": float(np.mean(self.open_loop)),
            "open_loop_hand_max": float(np.max(self.open_loop)),
            "refined_hand_max": float(np.max(self.refined)),
            "refined_speed_max": float(np.max(self.speed)),
            "refined_inside_joint_limits": int(self.inside.sum()),
            "refined_within_effort": int(self.in_effort.sum()),
            "failures": int(n - self.landed.sum()),
            "iterations_mean": float(np.mean(self.iterations)),
            "iterations_max": int(np.max(self.iterations)),
            "seconds_refined": self.seconds,
            "torque_limits_active": self.torque_limits_active,
            "joint_limits_active": self.joint_limits_active,
        }


def landing_report(
    syn: SynergySet,
    n: int = 25,
    distance: tuple[float, float] = (0.08, 0.20),
    *,
    seed: int = 1000,
    land: float = LAND_M,
    speed: float = SPEED_M_S,
) -> LandingReport:
    """``n`` held-out hand reaches ``distance`` [m] (min, max) from the start, open loop and refined."""
    robot = syn.robot
    targets, rejected = reach_targets(robot, n, distance, seed=seed)
    tasks = [HandReach(p) for p in targets]
    open_loop = np.array([s.hand_error for s in syn.solve_many(tasks, options=SolveOptions())])
    t0 = time.perf_counter()
    sols = syn.solve_many(tasks, options=SolveOptions(refine=True))
    seconds = time.perf_counter() - t0
    hand = np.array([s.hand_error for s in sols])
    fast = np.array([s.hand_speed for s in sols])
    inside = np.array([s.within_limits for s in sols])
    in_effort = np.array([bool(np.all(np.abs(s.torques) <= robot.effort * (1 + 1e-6))) for s in sols])
    landed = (hand <= land) & (fast <= speed) & inside & in_effort
    return LandingReport(
        targets, open_loop, hand, fast, inside, in_effort, landed, np.array([s.iterations for s in sols]),
        rejected, bool(sols[0].hand_space), seconds,
        int(sum(s.torque_limits_active for s in sols)), int(sum(s.joint_limits_active for s in sols)),
    )
