"""Joint limits: ``lower ≤ q(t) ≤ upper`` on the plan and on refined reaches.

:class:`JointLimits` bounds the joint coordinates. Interpolation keeps the
planned path inside them (with a margin), refinement keeps the linearised
simulated path inside them, and every "inside the limits?" question in
synergy-pin is answered here, with one tolerance. :meth:`JointLimits.none`
constrains nothing and costs nothing.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from ..bounds import SampledBounds
from ..exceptions import JointLimitError
from .base import LIMITS, Limit, LimitViolation, PlanStage, StepStage, worst_per_joint

__all__ = ["JointLimits", "LIMIT_TOLERANCE", "PLAN_MARGIN"]

#: Slack [rad | m] allowed when asking whether a posture is inside the joint limits:
#: round-off of a posture that sits exactly on a limit must not count as a violation.
LIMIT_TOLERANCE = 1e-9
#: Margin [rad | m] a constrained plan keeps from each joint limit (at most 5 % of the joint's range):
#: a plan that grazes a limit leaves no room for the forward error.
PLAN_MARGIN = 0.005


@dataclass(frozen=True, eq=False)
class JointLimits(Limit):
    """Bounds on the joint coordinates.

    ``lower``, ``upper``: (nv,) [rad | m], ``±inf`` where a joint is unbounded;
    ``names``: (nv,) the joint owning each coordinate, for messages;
    ``margin``: [rad | m] kept from each finite bound by the constrained
    interpolation (:data:`PLAN_MARGIN`; a plan that grazes a limit leaves no room
    for the forward error). Refinement and the checks use the limits themselves.
    """

    lower: NDArray[np.float64]
    upper: NDArray[np.float64]
    names: tuple[str, ...] = ()
    margin: float = PLAN_MARGIN

    kind: ClassVar[str] = "joint"
    title: ClassVar[str] = "joint limits"

    @classmethod
    def none(cls, nv: int) -> "JointLimits":
        """Limits that constrain nothing: (−inf, inf) on all ``nv`` coordinates."""
        return cls(np.full(nv, -np.inf), np.full(nv, np.inf), tuple(f"joint {j}" for j in range(nv)))

    @property
    def nv(self) -> int:
        return int(self.lower.shape[0])

    @property
    def is_empty(self) -> bool:
        """True when no coordinate is bounded."""
        return not (np.isfinite(self.lower).any() or np.isfinite(self.upper).any())

    def with_margin(self, margin: float) -> "JointLimits":
        """The same limits asking plans to keep ``margin`` [rad | m] from them."""
        return JointLimits(self.lower, self.upper, self.names, float(margin))

    def margins(self) -> NDArray[np.float64]:
        """(nv,) the margin per joint: ``margin``, but at most 5 % of the joint's range."""
        return np.minimum(self.margin, 0.05 * (self.upper - self.lower))

    def inner_bounds(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """(nv,), (nv,) the limits moved in by :meth:`margins` (``±inf`` stay unbounded)."""
        m = self.margins()
        return self.lower + m, self.upper - m

    def inside(self, q: NDArray[np.float64], *, tol: float = LIMIT_TOLERANCE, axis: int | tuple[int, ...] | None = None) -> NDArray[np.bool_]:
        """Whether ``q`` (..., nv) lies within the limits (± ``tol``).

        ``axis``: the axes to reduce over besides the last (joints), e.g. ``1`` to
        ask, per trajectory of a (M, N+1, nv) batch, whether every sample is inside.
        """
        ok = (q >= self.lower - tol) & (q <= self.upper + tol)
        axes: tuple[int, ...] = (-1,)
        if axis is not None:
            axes = axes + ((axis,) if isinstance(axis, int) else tuple(axis))
        return np.all(ok, axis=axes)

    def first_violation(self, q: NDArray[np.float64], *, tol: float = LIMIT_TOLERANCE) -> tuple[tuple[int, ...], int] | None:
        """Index of the first sample (leading axes) and joint where ``q`` (..., nv) leaves the limits."""
        bad = np.argwhere((q < self.lower - tol) | (q > self.upper + tol))
        if bad.size == 0:
            return None
        first = bad[0]
        return tuple(int(i) for i in first[:-1]), int(first[-1])

    def check(self, name: str, q: NDArray[np.float64], *, tol: float = LIMIT_TOLERANCE, what: str = "choose a posture inside the joint limits") -> None:
        """Raise :class:`~synergy_pin.exceptions.JointLimitError` if ``q`` (nv,) is outside the limits."""
        hit = self.first_violation(q, tol=tol)
        if hit is None:
            return
        _, j = hit
        raise JointLimitError(
            f"{name}[{j}] = {q[j]:.6g} is outside the limits of joint '{self._name(j)}' "
            f"[{self.lower[j]:.6g}, {self.upper[j]:.6g}]; {what}",
            joint=self._name(j), value=float(q[j]), lower=float(self.lower[j]), upper=float(self.upper[j]),
        )

    def _name(self, j: int) -> str:
        return self.names[j] if j < len(self.names) else f"joint {j}"

    # ------------------------------------------------------------- the limit protocol
    def plan_rows(self, stage: PlanStage, q_target: NDArray[np.float64] | None = None) -> SampledBounds | None:
        """The limits as bounds on α for plans from ``stage.q0`` (to ``q_target``, if known).

        The margin is kept from every finite limit except where the start posture
        or the target lies closer to it than the margin (then the bound is moved
        out to that posture).
        """
        lo, hi = self.inner_bounds()
        ends = [stage.q0] if q_target is None else [stage.q0, q_target]
        for q in ends:
            lo = np.minimum(lo, q)
            hi = np.maximum(hi, q)
        c = np.broadcast_to(stage.q0, stage.dq.shape[:2])
        return SampledBounds(stage.dq, c, lo, hi, stage.t)

    def plan_leaves(self, q: NDArray[np.float64], v: NDArray[np.float64], start: NDArray[np.float64] | None = None) -> NDArray[np.bool_]:
        lo, hi = self.inner_bounds()
        if start is not None:
            lo, hi = np.minimum(lo, start), np.maximum(hi, start)
        return ~np.all((q >= lo) & (q <= hi), axis=(1, 2))

    def step_rows(self, stage: StepStage) -> SampledBounds | None:
        n1, nv = stage.q.shape
        lo = np.broadcast_to(np.minimum(self.lower, stage.q.min(axis=0)), (n1, nv))
        hi = np.broadcast_to(np.maximum(self.upper, stage.q.max(axis=0)), (n1, nv))
        return SampledBounds(stage.Sq, stage.q, lo, hi, stage.t)

    def path_excess(self, q: NDArray[np.float64], v: NDArray[np.float64]) -> float:
        with np.errstate(invalid="ignore"):
            return float(max(0.0, np.max(self.lower - q), np.max(q - self.upper)))

    def path_excess_many(self, q: NDArray[np.float64], v: NDArray[np.float64]) -> NDArray[np.float64]:
        with np.errstate(invalid="ignore"):
            return _python_max(np.max(self.lower - q, axis=(1, 2)), np.max(q - self.upper, axis=(1, 2)))

    def violations(self, t: NDArray[np.float64], q: NDArray[np.float64], v: NDArray[np.float64], u: NDArray[np.float64]) -> list[LimitViolation]:
        return worst_per_joint(self.kind, "rad", self._name, t, q, self.lower, self.upper, LIMIT_TOLERANCE)

    def explain(self, coord: int, side: str, bound: float, amount: float) -> tuple[str, dict[str, Any]]:
        name = self._name(coord)
        return (f"joint '{name}' would pass {amount:.3g} beyond its {side} limit {bound:.6g} (margin included)",
                {"joint": name, "side": side, "limit": bound, "violation": amount})


LIMITS.register("joint", lambda robot: robot.joint_limits)


def _python_max(*parts: NDArray[np.float64]) -> NDArray[np.float64]:
    """Elementwise ``max(0.0, *parts)`` with Python's ``max`` semantics: a NaN never wins a comparison, so
    each path gets the number :meth:`path_excess` gives it."""
    out = np.zeros(parts[0].shape)
    for p in parts:
        out = np.where(p > out, p, out)
    return out
