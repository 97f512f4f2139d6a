"""What a task asks of a movement, as *conditions* at samples of the time grid.

A task resolves to a :class:`~synergy_pin.tasks.Goal`: a tuple of conditions,
each at a sample ``n`` of the time grid (``-1`` is the last sample, t = T):

- :class:`PostureAt` / :class:`VelocityAt`: the joint posture [rad | m] or
  velocity [rad/s | m/s] at sample n, linear in the combinators α;
- :class:`HandAt` / :class:`HandVelocityAt`: the hand position [m] or hand
  velocity [m/s] at sample n, nonlinear in α: solved by the hand-space solvers
  when the goal is in hand space, else through their joint-space form (an
  inverse-kinematics posture, a minimum-norm joint velocity ``J⁺v``);
- :class:`HandAtRest`: the arm at rest, measured at the hand (its speed [m/s]).

Each condition kind knows

- its *row*: the linear condition ``(n, "q")`` or ``(n, "v")`` of its joint-space
  form and the value that row asks for (the solver's linear system, see
  :mod:`synergy_pin.solver.kernels`);
- its hand-space form, when it has one (:meth:`Condition.hand_point`,
  :meth:`Condition.hand_velocity`);
- its *residual* on simulated paths, which forward refinement drives to zero;
- its *error* on a trajectory, with a name and a unit (``hand_error`` [m],
  ``hand_speed`` [m/s], ``err_via`` [m], ``err_final_velocity`` [m/s], ...),
  and the tolerance it is held to (:class:`~synergy_pin.tasks.tolerance.Tolerance`).

The solver, refinement and :class:`~synergy_pin.solver.Solution` only ever ask
these questions; goals are batched by their :meth:`Condition.key` signature.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any, ClassVar, Sequence

import numpy as np
from numpy.typing import NDArray

from ..kinematics import ee_jacobians, ee_positions, ee_velocities
from ..robot import Robot
from .tolerance import Tolerance

__all__ = [
    "Row",
    "START_ROWS",
    "POINT_TO_POINT",
    "QUANTITIES",
    "Condition",
    "PostureAt",
    "VelocityAt",
    "HandAt",
    "HandAtRest",
    "HandVelocityAt",
    "Measured",
]

#: One interpolation condition: (sample index, "q" for a posture or "v" for a velocity).
Row = tuple[int, str]
QUANTITIES = ("q", "v")
#: At rest at q0 at t = 0: every task's first conditions (met by construction).
START_ROWS: tuple[Row, ...] = ((0, "q"), (0, "v"))
#: The paper's point-to-point reach: at rest at q0 at t = 0 and at the target at T.
POINT_TO_POINT: tuple[Row, ...] = START_ROWS + ((-1, "q"), (-1, "v"))

#: Paths a condition is measured on: ``q``, ``v`` (B, N+1, nv) and their grid ``t`` (N+1,) [s].
Paths = tuple[NDArray[np.float64], NDArray[np.float64]]


@dataclass(frozen=True)
class Measured:
    """One condition's error on a trajectory: ``name``, ``error`` in ``unit``, the ``tolerance`` it is
    held to (same unit), whether it is ``met``, and the time ``t`` [s] it applies at."""

    name: str
    error: float
    unit: str
    tolerance: float
    t: float

    @property
    def met(self) -> bool:
        return bool(np.isfinite(self.error) and self.error <= self.tolerance)

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, "error": self.error, "unit": self.unit, "tolerance": self.tolerance,
                "met": self.met, "t": self.t}


@dataclass(frozen=True, eq=False)
class Condition(ABC):
    """One condition at sample ``n`` of the time grid (``-1``: t = T), asking for ``target``."""

    n: int
    target: NDArray[np.float64]

    #: The quantity of the joint-space row: "q" (a posture) or "v" (a velocity).
    quantity: ClassVar[str] = "q"
    #: Nonlinear in α: the hand-space solvers meet it when the goal is in hand space.
    on_hand: ClassVar[bool] = False
    #: The unit of :meth:`measure`.
    unit: ClassVar[str] = ""
    #: Whether :meth:`residual` reads the paths at sample ``n`` only (then a solver may fill no other);
    #: solvers trust it only where the condition's own class declares it.
    local: ClassVar[bool] = False

    # ------------------------------------------------------------ the solver's view
    @property
    def row(self) -> Row:
        """The linear row of the joint-space form: ``(n, quantity)``."""
        return (self.n, self.quantity)

    @property
    def row_value(self) -> NDArray[np.float64]:
        """(nv,) the posture [rad | m] or velocity [rad/s | m/s] the joint-space row asks for."""
        return self.target

    def key(self) -> tuple[str, int]:
        """This condition's part of a goal's signature: goals with equal signatures share a batch."""
        return (type(self).__name__, self.n)

    def hand_point(self) -> tuple[int, NDArray[np.float64]] | None:
        """``(n, p)``: the hand at ``p`` (3,) [m] at sample n, for the hand-space solvers; ``None`` if not a hand point."""
        return None

    def hand_velocity(self) -> NDArray[np.float64] | None:
        """(3,) the final hand velocity [m/s], for the hand-space solvers; ``None`` if not one."""
        return None

    def final_hand(self) -> NDArray[np.float64] | None:
        """(3,) the hand position [m] this condition asks for at T, else ``None``."""
        return None

    # ------------------------------------------------------------ checking a result
    @abstractmethod
    def residual(self, robot: Robot, q: NDArray[np.float64], v: NDArray[np.float64], q_end: NDArray[np.float64]) -> NDArray[np.float64]:
        """(B, w) what refinement drives to zero on B simulated paths ``q``, ``v`` (B, N+1, nv).

        ``q_end`` (nv,): the plan's final posture (weights a hand task's rest term).
        """

    @classmethod
    def residual_each(
        cls, conditions: Sequence["Condition"], robot: Robot, q: NDArray[np.float64], v: NDArray[np.float64],
        q_end: NDArray[np.float64],
    ) -> NDArray[np.float64] | None:
        """(B, w) the residuals of B paths ``q``, ``v`` (B, N+1, nv), path k against ``conditions[k]`` (all of
        this class, at one sample) with ``q_end[k]`` (B, nv): what :meth:`residual` gives each, in one call.
        ``None`` (the default) when the class has no batched form: then each is measured on its own."""
        return None

    @classmethod
    def residual_jacobian_each(
        cls, conditions: Sequence["Condition"], robot: Robot, q: NDArray[np.float64], v: NDArray[np.float64],
        Sq: NDArray[np.float64], Sv: NDArray[np.float64], q_end: NDArray[np.float64],
    ) -> NDArray[np.float64] | None:
        """(B, w, K) how the residuals of B paths move with β: path k against ``conditions[k]`` (all of this class,
        local, at one sample n), given the paths at n, ``q``, ``v`` (B, nv), their sensitivities there, ``Sq``,
        ``Sv`` (B, nv, K) [per unit of β], and ``q_end`` (B, nv): ∂r/∂q · Sq + ∂r/∂v · Sv. ``None`` (the default)
        when the class has no such form: refinement then differences :meth:`residual` along the sensitivities."""
        return None

    @abstractmethod
    def measure(self, robot: Robot, q: NDArray[np.float64], v: NDArray[np.float64]) -> NDArray[np.float64]:
        """(B,) the error [``unit``] of B paths ``q``, ``v`` (B, N+1, nv) at this condition."""

    @abstractmethod
    def name(self) -> str:
        """The error's name in reports (``hand_error``, ``err_via``, ...)."""

    @abstractmethod
    def tolerance(self, tol: Tolerance) -> float:
        """The largest error [``unit``] that meets the condition under ``tol``."""

    def plan_residual(self, robot: Robot, q: NDArray[np.float64], v: NDArray[np.float64], hand_space: bool) -> NDArray[np.float64]:
        """(B, w) how far planned paths miss this condition in the form the plan was solved in.

        The joint-space row (a wrapped posture difference, or a velocity difference);
        hand conditions of a hand-space plan override this with their hand form.
        """
        if self.quantity == "q":
            return robot.difference(np.broadcast_to(self.row_value, q[:, self.n].shape), q[:, self.n])
        return v[:, self.n] - self.row_value

    def check(self, robot: Robot, t: NDArray[np.float64], q: NDArray[np.float64], v: NDArray[np.float64], tol: Tolerance) -> Measured:
        """The error of one path ``q``, ``v`` (N+1, nv) on the grid ``t`` [s], against ``tol``."""
        err = float(self.measure(robot, q[None], v[None])[0])
        return Measured(self.name(), err, self.unit, float(self.tolerance(tol)), float(t[self.n]))

    def report(self, robot: Robot, t: NDArray[np.float64], runs: Sequence[tuple[str, NDArray[np.float64], NDArray[np.float64]]]) -> dict[str, Any]:
        """Extra flat keys for :meth:`Solution.to_dict` (``err_via``, ...), per run ``(suffix, q, v)``; none by default."""
        return {}

    @property
    def at_end(self) -> bool:
        return self.n == -1


def _via_keys(cond: Condition, robot: Robot, t: NDArray[np.float64], runs: Sequence[tuple[str, NDArray[np.float64], NDArray[np.float64]]], name: str) -> dict[str, Any]:
    n = cond.n if cond.n >= 0 else len(t) - 1
    out: dict[str, Any] = {"t_via": float(t[n])}
    for suffix, q, v in runs:
        out[name + suffix] = float(cond.measure(robot, q[None], v[None])[0])
    return out


def _one_sample(conditions: Sequence["Condition"]) -> tuple[int, NDArray[np.float64]] | None:
    """The sample n all ``conditions`` sit at and their targets stacked (len, dim), or ``None`` when they differ."""
    n = conditions[0].n
    if any(c.n != n for c in conditions):
        return None
    return n, np.stack([np.asarray(c.target, dtype=float) for c in conditions])


@dataclass(frozen=True, eq=False)
class PostureAt(Condition):
    """The joint posture ``target`` (nv,) [rad | m] at sample n (continuous joints the short way round).

    ``via``: the task's via-point (reported as ``err_via_q`` [rad | m] with ``t_via``).
    """

    via: bool = False
    unit: ClassVar[str] = "rad"
    local: ClassVar[bool] = True

    def residual(self, robot: Robot, q: NDArray[np.float64], v: NDArray[np.float64], q_end: NDArray[np.float64]) -> NDArray[np.float64]:
        return robot.difference(q[:, self.n], np.broadcast_to(self.target, q[:, self.n].shape))

    @classmethod
    def residual_each(cls, conditions: Sequence[Condition], robot: Robot, q: NDArray[np.float64], v: NDArray[np.float64],
                      q_end: NDArray[np.float64]) -> NDArray[np.float64] | None:
        same = _one_sample(conditions)
        if same is None:
            return None
        n, targets = same
        return robot.difference(q[:, n], targets)

    @classmethod
    def residual_jacobian_each(cls, conditions: Sequence[Condition], robot: Robot, q: NDArray[np.float64],
                               v: NDArray[np.float64], Sq: NDArray[np.float64], Sv: NDArray[np.float64],
                               q_end: NDArray[np.float64]) -> NDArray[np.float64] | None:
        return Sq  # the wrapped difference moves with the posture itself

    def measure(self, robot: Robot, q: NDArray[np.float64], v: NDArray[np.float64]) -> NDArray[np.float64]:
        return np.asarray(np.linalg.norm(self.residual(robot, q, v, self.target), axis=1), dtype=np.float64)

    def name(self) -> str:
        return "joint_error" if self.at_end else "err_via_q"

    def tolerance(self, tol: Tolerance) -> float:
        return tol.joint

    def report(self, robot: Robot, t: NDArray[np.float64], runs: Sequence[tuple[str, NDArray[np.float64], NDArray[np.float64]]]) -> dict[str, Any]:
        return _via_keys(self, robot, t, runs, "err_via_q") if (self.via or not self.at_end) else {}


@dataclass(frozen=True, eq=False)
class VelocityAt(Condition):
    """The joint velocity ``target`` (nv,) [rad/s | m/s] at sample n (zero: at rest)."""

    quantity: ClassVar[str] = "v"
    unit: ClassVar[str] = "rad/s"
    local: ClassVar[bool] = True

    @property
    def at_rest(self) -> bool:
        return not bool(np.any(self.target))

    def key(self) -> tuple[str, int]:
        # At rest or moving: the same row, but different errors and tolerances.
        return ("VelocityAt" if self.at_rest else "VelocityAt!=0", self.n)

    def residual(self, robot: Robot, q: NDArray[np.float64], v: NDArray[np.float64], q_end: NDArray[np.float64]) -> NDArray[np.float64]:
        return np.asarray(v[:, self.n] - self.target, dtype=np.float64)

    @classmethod
    def residual_each(cls, conditions: Sequence[Condition], robot: Robot, q: NDArray[np.float64], v: NDArray[np.float64],
                      q_end: NDArray[np.float64]) -> NDArray[np.float64] | None:
        same = _one_sample(conditions)
        if same is None:
            return None
        n, targets = same
        return np.asarray(v[:, n] - targets, dtype=np.float64)

    @classmethod
    def residual_jacobian_each(cls, conditions: Sequence[Condition], robot: Robot, q: NDArray[np.float64],
                               v: NDArray[np.float64], Sq: NDArray[np.float64], Sv: NDArray[np.float64],
                               q_end: NDArray[np.float64]) -> NDArray[np.float64] | None:
        return Sv

    def measure(self, robot: Robot, q: NDArray[np.float64], v: NDArray[np.float64]) -> NDArray[np.float64]:
        return np.asarray(np.linalg.norm(v[:, self.n] - self.target, axis=1), dtype=np.float64)

    def name(self) -> str:
        return "joint_speed" if self.at_rest else "err_final_joint_velocity"

    def tolerance(self, tol: Tolerance) -> float:
        return tol.joint_speed if self.at_rest else tol.velocity * float(np.linalg.norm(self.target))

    def report(self, robot: Robot, t: NDArray[np.float64], runs: Sequence[tuple[str, NDArray[np.float64], NDArray[np.float64]]]) -> dict[str, Any]:
        if self.at_rest:
            return {}
        speed = float(np.linalg.norm(self.target))
        out: dict[str, Any] = {"final_joint_velocity_target": self.target.tolist()}
        for suffix, q, v in runs:
            e = float(self.measure(robot, q[None], v[None])[0])
            out["err_final_joint_velocity" + suffix] = e
            out["err_final_joint_velocity_rel" + suffix] = e / speed
            if not suffix:
                out["final_joint_velocity"] = v[self.n].tolist()
        return out


@dataclass(frozen=True, eq=False)
class HandAt(Condition):
    """The hand at ``target`` (3,) [m] at sample n; ``posture`` (nv,): its inverse-kinematics posture,
    the joint-space form. ``via``: the task's via-point (reported as ``err_via`` [m] with ``t_via``)."""

    posture: NDArray[np.float64]
    via: bool = False
    on_hand: ClassVar[bool] = True
    unit: ClassVar[str] = "m"
    local: ClassVar[bool] = True

    @property
    def row_value(self) -> NDArray[np.float64]:
        return self.posture

    def hand_point(self) -> tuple[int, NDArray[np.float64]] | None:
        return (self.n, self.target)

    def final_hand(self) -> NDArray[np.float64] | None:
        return self.target if self.at_end else None

    def residual(self, robot: Robot, q: NDArray[np.float64], v: NDArray[np.float64], q_end: NDArray[np.float64]) -> NDArray[np.float64]:
        return np.asarray(ee_positions(robot, q[:, self.n]) - self.target, dtype=np.float64)

    @classmethod
    def residual_each(cls, conditions: Sequence[Condition], robot: Robot, q: NDArray[np.float64], v: NDArray[np.float64],
                      q_end: NDArray[np.float64]) -> NDArray[np.float64] | None:
        same = _one_sample(conditions)
        if same is None:
            return None
        n, targets = same
        return np.asarray(ee_positions(robot, q[:, n]) - targets, dtype=np.float64)

    @classmethod
    def residual_jacobian_each(cls, conditions: Sequence[Condition], robot: Robot, q: NDArray[np.float64],
                               v: NDArray[np.float64], Sq: NDArray[np.float64], Sv: NDArray[np.float64],
                               q_end: NDArray[np.float64]) -> NDArray[np.float64] | None:
        return np.asarray(ee_jacobians(robot, q) @ Sq, dtype=np.float64)  # J(q_n) S_q: the hand's (B, 3, K)

    def measure(self, robot: Robot, q: NDArray[np.float64], v: NDArray[np.float64]) -> NDArray[np.float64]:
        return np.asarray(np.linalg.norm(ee_positions(robot, q[:, self.n]) - self.target, axis=1), dtype=np.float64)

    def plan_residual(self, robot: Robot, q: NDArray[np.float64], v: NDArray[np.float64], hand_space: bool) -> NDArray[np.float64]:
        if not hand_space:
            return super().plan_residual(robot, q, v, hand_space)
        return np.asarray((self.target - ee_positions(robot, q[:, self.n]))[:, list(robot.task_axes)], dtype=np.float64)

    def name(self) -> str:
        return "hand_error" if self.at_end else "err_via"

    def tolerance(self, tol: Tolerance) -> float:
        return tol.hand if self.at_end else tol.via

    def report(self, robot: Robot, t: NDArray[np.float64], runs: Sequence[tuple[str, NDArray[np.float64], NDArray[np.float64]]]) -> dict[str, Any]:
        return _via_keys(self, robot, t, runs, "err_via") if (self.via or not self.at_end) else {}


def _hand_scales(robot: Robot, q_end: NDArray[np.float64]) -> NDArray[np.float64]:
    """ℓ [m/rad] at each posture ``q_end`` (M, nv): the spectral norm of the hand Jacobian on the task axes (M,)."""
    J = ee_jacobians(robot, q_end)[:, list(robot.task_axes)]
    return np.asarray(np.linalg.norm(J, ord=2, axis=(1, 2)), dtype=np.float64)


def _hand_scale(robot: Robot, q_end: NDArray[np.float64]) -> float:
    """ℓ [m/rad] at one posture ``q_end`` (nv,) (:func:`_hand_scales`)."""
    return float(_hand_scales(robot, q_end[None])[0])


@dataclass(frozen=True, eq=False)
class HandAtRest(Condition):
    """The arm at rest at sample n (``target``: (nv,) zeros), measured at the hand: its speed [m/s].

    Refinement weighs the joint velocity by ℓ, the hand Jacobian's norm at the
    plan's end, so ‖ℓ q̇‖ bounds the hand speed and the rest term is in metres
    per second like the hand task's other terms are in metres.
    """

    quantity: ClassVar[str] = "v"
    unit: ClassVar[str] = "m/s"
    local: ClassVar[bool] = True

    def residual(self, robot: Robot, q: NDArray[np.float64], v: NDArray[np.float64], q_end: NDArray[np.float64]) -> NDArray[np.float64]:
        return np.asarray(self._scale(robot, q_end) * v[:, self.n], dtype=np.float64)

    def _scale(self, robot: Robot, q_end: NDArray[np.float64]) -> float:
        # ℓ is the same at every refinement step of a reach (one q_end): kept from the last call, since a
        # Jacobian and its SVD cost more than the rest of the residual.
        kept = self._kept_scale(robot, q_end)
        return kept if kept is not None else self._keep_scale(robot, q_end, _hand_scale(robot, q_end))

    def _kept_scale(self, robot: Robot, q_end: NDArray[np.float64]) -> float | None:
        last = self.__dict__.get("_scale_at")
        if last is not None and last[0] is robot and np.array_equal(last[1], q_end):
            return float(last[2])
        return None

    def _keep_scale(self, robot: Robot, q_end: NDArray[np.float64], scale: float) -> float:
        self.__dict__["_scale_at"] = (robot, np.array(q_end, dtype=float), scale)
        return scale

    @classmethod
    def residual_each(cls, conditions: Sequence[Condition], robot: Robot, q: NDArray[np.float64], v: NDArray[np.float64],
                      q_end: NDArray[np.float64]) -> NDArray[np.float64] | None:
        n = conditions[0].n
        rest = [c for c in conditions if isinstance(c, HandAtRest) and c.n == n]
        if len(rest) != len(conditions):
            return None
        kept = [c._kept_scale(robot, q_end[k]) for k, c in enumerate(rest)]
        new = [k for k, x in enumerate(kept) if x is None]
        if new:  # the tasks' first residual: every ℓ from one batch of Jacobians (the same numbers as one by one)
            for k, scale in zip(new, _hand_scales(robot, q_end[new])):
                kept[k] = rest[k]._keep_scale(robot, q_end[k], float(scale))
        scales = np.array(kept, dtype=np.float64)
        return np.asarray(scales[:, None] * v[:, n], dtype=np.float64)

    @classmethod
    def residual_jacobian_each(cls, conditions: Sequence[Condition], robot: Robot, q: NDArray[np.float64],
                               v: NDArray[np.float64], Sq: NDArray[np.float64], Sv: NDArray[np.float64],
                               q_end: NDArray[np.float64]) -> NDArray[np.float64] | None:
        rest = [c for c in conditions if isinstance(c, HandAtRest)]
        if len(rest) != len(conditions):
            return None
        scales = np.array([c._scale(robot, q_end[k]) for k, c in enumerate(rest)], dtype=np.float64)  # ℓ, kept
        return np.asarray(scales[:, None, None] * Sv, dtype=np.float64)  # ℓ q̇ is linear in q̇

    def measure(self, robot: Robot, q: NDArray[np.float64], v: NDArray[np.float64]) -> NDArray[np.float64]:
        return np.asarray(np.linalg.norm(ee_velocities(robot, q[:, self.n], v[:, self.n]), axis=1), dtype=np.float64)

    def name(self) -> str:
        return "hand_speed"

    def tolerance(self, tol: Tolerance) -> float:
        return tol.hand_speed


@dataclass(frozen=True, eq=False)
class HandVelocityAt(Condition):
    """The hand moving at ``target`` (3,) [m/s] at T (hitting); ``velocity`` (nv,): the minimum-norm
    joint velocity ``J⁺v`` at the target posture, the joint-space form."""

    velocity: NDArray[np.float64]
    quantity: ClassVar[str] = "v"
    on_hand: ClassVar[bool] = True
    unit: ClassVar[str] = "m/s"
    local: ClassVar[bool] = True

    @property
    def row_value(self) -> NDArray[np.float64]:
        return self.velocity

    def hand_velocity(self) -> NDArray[np.float64] | None:
        return self.target

    def residual(self, robot: Robot, q: NDArray[np.float64], v: NDArray[np.float64], q_end: NDArray[np.float64]) -> NDArray[np.float64]:
        return np.asarray(ee_velocities(robot, q[:, self.n], v[:, self.n]) - self.target, dtype=np.float64)

    def measure(self, robot: Robot, q: NDArray[np.float64], v: NDArray[np.float64]) -> NDArray[np.float64]:
        return np.asarray(np.linalg.norm(self.residual(robot, q, v, q[0, -1]), axis=1), dtype=np.float64)

    def plan_residual(self, robot: Robot, q: NDArray[np.float64], v: NDArray[np.float64], hand_space: bool) -> NDArray[np.float64]:
        if not hand_space:
            return super().plan_residual(robot, q, v, hand_space)
        return np.asarray(self.residual(robot, q, v, q[0, -1])[:, list(robot.task_axes)], dtype=np.float64)

    def name(self) -> str:
        return "err_final_velocity"

    def tolerance(self, tol: Tolerance) -> float:
        speed = float(np.linalg.norm(self.target))
        return tol.velocity * speed if speed > 0 else tol.hand_speed  # a "hit" at zero speed is a stop

    def report(self, robot: Robot, t: NDArray[np.float64], runs: Sequence[tuple[str, NDArray[np.float64], NDArray[np.float64]]]) -> dict[str, Any]:
        speed = float(np.linalg.norm(self.target))
        out: dict[str, Any] = {"final_velocity": self.target.tolist()}
        for suffix, q, v in runs:
            pd = ee_velocities(robot, q[self.n], v[self.n])
            e = float(np.linalg.norm(pd - self.target))
            out["err_final_velocity" + suffix] = e
            out["err_final_velocity_rel" + suffix] = e / speed if speed > 0 else None
            if not suffix:
                out["final_hand_velocity"] = pd.tolist()
        return out
