"""Joint-velocity limits: ``|q̇_j(t)| ≤ velocity_j`` on the plan and on refined reaches.

The URDF's ``<limit velocity>`` (Pinocchio's ``model.velocityLimit``) bounds how
fast each joint may move. The plan's velocity ``q̇(t_n) = θ̇(t_n) α`` is linear in
the combinators, so the limits are rows of the interpolation QP; a refinement
step moves the simulated velocity by ``S_v δβ`` to first order, so they are
rows of each step's QP too. They do not bound the synergy mix itself.

Not among the default limits (:data:`synergy_pin.limits.DEFAULT_LIMITS`): a
URDF's velocity is often a motor rating or a placeholder, and the paper keeps
only the joint and torque limits. Ask for them by name,
``limits=["joint", "torque", "joint-velocity"]``. On the bundled planar arms
(100 rad/s) they never bind: the paper's reaches move their joints at a few
rad/s at most, so asking for them changes no result.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from ..bounds import SampledBounds
from .base import LIMITS, Limit, LimitViolation, PlanStage, StepStage, worst_per_joint

__all__ = ["JointVelocityLimits", "VELOCITY_RTOL"]

#: Relative slack allowed when asking whether a joint velocity is within its limit.
VELOCITY_RTOL = 1e-9


@dataclass(frozen=True, eq=False)
class JointVelocityLimits(Limit):
    """``|q̇_j(t)| ≤ velocity_j`` at every sample: ``velocity`` (nv,) [rad/s | m/s], ``inf`` where a
    joint is unbounded; ``names``: the joint owning each coordinate, for messages; ``margin``: the
    fraction of each limit a plan keeps free (the simulated reach follows the plan only nearly),
    as the joint limits keep a margin from their bounds."""

    velocity: NDArray[np.float64]
    names: tuple[str, ...] = ()
    margin: float = 0.01

    kind: ClassVar[str] = "joint-velocity"
    title: ClassVar[str] = "joint-velocity limits"

    @classmethod
    def from_robot(cls, robot: Any) -> "JointVelocityLimits":
        """The URDF ``<limit velocity>`` of ``robot``'s joints; zero, negative or absent means "no limit"."""
        v = np.asarray(robot.model.velocityLimit, dtype=float).copy()
        v[~(np.isfinite(v) & (v > 0))] = np.inf
        return cls(v, tuple(robot.joint_names))

    @property
    def nv(self) -> int:
        return int(self.velocity.shape[0])

    @property
    def is_empty(self) -> bool:
        return not np.isfinite(self.velocity).any()

    def plan_rows(self, stage: PlanStage, q_target: NDArray[np.float64] | None = None) -> SampledBounds | None:
        inner = (1.0 - self.margin) * self.velocity
        return SampledBounds(stage.dv, np.zeros(stage.dv.shape[:2]), -inner, inner, stage.t)

    def plan_leaves(self, q: NDArray[np.float64], v: NDArray[np.float64], start: NDArray[np.float64] | None = None) -> NDArray[np.bool_]:
        return ~np.all(np.abs(v) <= (1.0 - self.margin) * self.velocity, axis=(1, 2))

    def step_rows(self, stage: StepStage) -> SampledBounds | None:
        n1, nv = stage.v.shape
        lo = np.broadcast_to(np.minimum(-self.velocity, stage.v.min(axis=0)), (n1, nv))
        hi = np.broadcast_to(np.maximum(self.velocity, stage.v.max(axis=0)), (n1, nv))
        return SampledBounds(stage.Sv, stage.v, lo, hi, stage.t)

    def path_excess(self, q: NDArray[np.float64], v: NDArray[np.float64]) -> float:
        with np.errstate(invalid="ignore"):
            return float(max(0.0, np.max(np.abs(v) - self.velocity)))

    def path_excess_many(self, q: NDArray[np.float64], v: NDArray[np.float64]) -> NDArray[np.float64]:
        with np.errstate(invalid="ignore"):
            worst = np.max(np.abs(v) - self.velocity, axis=(1, 2))
        return np.where(worst > 0.0, worst, 0.0)  # max(0.0, worst): a NaN never wins, as in path_excess

    def violations(self, t: NDArray[np.float64], q: NDArray[np.float64], v: NDArray[np.float64], u: NDArray[np.float64]) -> list[LimitViolation]:
        tol = VELOCITY_RTOL * np.where(np.isfinite(self.velocity), self.velocity, 0.0)
        return worst_per_joint(self.kind, "rad/s", self._name, t, v, -self.velocity, self.velocity, tol)

    def explain(self, coord: int, side: str, bound: float, amount: float) -> tuple[str, dict[str, Any]]:
        name = self._name(coord)
        return (f"joint '{name}' would move {amount:.3g} rad/s faster than its velocity limit {abs(bound):.6g} rad/s "
                "(margin included)",
                {"joint": name, "side": side, "limit": bound, "violation": amount})

    def _name(self, j: int) -> str:
        return self.names[j] if j < len(self.names) else f"joint {j}"


LIMITS.register("joint-velocity", JointVelocityLimits.from_robot)
