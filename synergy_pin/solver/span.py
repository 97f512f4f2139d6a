"""Can a set's responses meet a task at all? The span check of the plan, before any work.

The plan is a combination of the responses, ``q(t) = q0 + Δ(t) α``. Each
condition of a task is a block of rows on α: a posture at t_n is
``Δ(t_n) α = q* ⊖ q0``, a velocity is ``θ̇(t_n) α = v*``; a hand condition
solved in hand space is the same block seen through the hand Jacobian J at
its inverse-kinematics posture q* (``J Δ(t_n) α = J (q* ⊖ q0)`` to first
order for a point, ``J(q_T) θ̇(T) α = v*`` for a final hand velocity). Stacked,
the blocks are one linear system ``A α = b``; the responses *span* the task
when b lies in A's numerical range.

:func:`span_gaps` solves that system by least squares on A's singular
directions above :data:`SPAN_RTOL` of the largest (a direction the responses
reach only with combinators 10⁴ times larger than their main ones is no
direction a plan can use), and reports each task whose best combination still
misses one of its conditions by more than that condition's tolerance
(:class:`~synergy_pin.tasks.Tolerance`). That covers, from one rank test:

- a moving end with responses that all end at rest (their final velocities are
  zero to round-off: no mix of them ends moving), e.g. a hit with a set
  developed on point-to-point proto-tasks or explored by minimum-jerk reaches;
- a via-point the responses cannot pass together with the target;
- a joint target in joint directions the responses' final postures do not span
  (a set developed on hand targets of a redundant arm).

The check knows no task kinds: only the conditions' rows, their times and
values. :class:`SpanGap` says which condition fails, why (the rank of its
block), and what would help (:meth:`SpanGap.advice`, from how the set was made).
Planning runs it before any work and refuses such a task
(:class:`~synergy_pin.exceptions.SpanError`) unless asked for a best fit;
:func:`check_span` runs it on a set and tasks, for callers that refuse up front.
"""

from __future__ import annotations

import math

from dataclasses import dataclass, field, replace
from typing import Any, Protocol, Sequence

import numpy as np
from numpy.typing import NDArray

from ..kinematics import ee_jacobians
from ..robot import Robot
from ..tasks import Task
from ..tasks.conditions import START_ROWS, Condition
from ..tasks.tolerance import DEFAULT_TOLERANCE, Tolerance
from ..trajectory import Trajectory
from .batch import ReachBatch

__all__ = ["SPAN_RTOL", "SetMaking", "SpanGap", "span_gaps", "check_span", "refusal"]

#: Singular directions of the stacked conditions below this fraction of the largest count as not spanned (also
#: within one condition's rows: responses that end at rest to round-off, or to the integrator's 1e-5, give a
#: final-velocity block of no direction at all).
SPAN_RTOL = 1e-4
#: The span check judges planning, which meets its conditions to round-off at best: a tolerance finer than this
#: [m | rad | rad/s | m/s] is not a reason to refuse (the verdict then says the reach missed it).
SPAN_FLOOR = 1e-9


@dataclass(frozen=True)
class SetMaking:
    """How a set was made, for advice: its proto-task classes (``()``: not developed, an exploration set),
    its exploration signal kind, and how its proto-tasks were posed ("hand" or "posture", "" unknown)."""

    proto_tasks: tuple[str, ...] = ("point",)
    signals: str = ""
    mode: str = ""

    @classmethod
    def of(cls, info: dict[str, Any]) -> "SetMaking":
        """From a set's ``info`` (files from before proto-task classes were recorded: point proto-tasks)."""
        dev = info.get("development")
        expl = info.get("exploration")
        kind = str(expl.get("kind", "")) if isinstance(expl, dict) else ""
        if not isinstance(dev, dict):
            return cls((), kind, "")
        classes = dev.get("proto_task_classes", ["point"])
        return cls(tuple(str(c) for c in classes), kind, str(dev.get("mode", "")))


@dataclass(frozen=True)
class SpanGap:
    """Why no combination of a set's responses meets one task.

    ``task``: its index in the batch; ``condition``: the name of the condition missed (``hand_error``,
    ``err_via``, ``err_final_velocity``, ``joint_error``, ...); ``t``: its time [s]; ``miss``: how far the best
    combination misses it and ``tolerance`` the most it may, both in ``unit`` (for a hand condition solved
    in hand space: to first order); ``moving_end``: the condition asks for a nonzero velocity at T;
    ``inside``: it is inside the movement (0 < t < T); ``block_rank``/``block_size``: how many independent
    directions the responses give that condition, of how many it has (0: none at all); ``what``: the
    condition in words; ``making``: how the set was made; ``stack_rank``: how many independent directions
    the responses give all of the task's conditions together.
    """

    task: int
    condition: str
    t: float
    miss: float
    tolerance: float
    unit: str
    moving_end: bool
    inside: bool
    block_rank: int
    block_size: int
    what: str
    making: SetMaking = field(default_factory=SetMaking)
    stack_rank: int = 0

    @property
    def blocks_refinement(self) -> bool:
        """Whether refinement cannot close the gap either: the responses miss some direction of the condition
        itself (all of them, for a moving end with responses that end at rest). Refinement corrects the mix
        near the plan; it does not create a direction no response has at that time. A condition whose own
        directions are all there, but not together with the task's other conditions (a via-point with a
        point-to-point set), is left to refinement, which meets it in simulation where it can."""
        return self.block_rank < self.block_size

    def reason(self) -> str:
        """Why, from the rank of the condition's rows."""
        if self.block_rank == 0:
            if self.moving_end:
                return "every response of this set ends at rest, so no mix of them ends moving"
            return f"no response of this set moves at t = {self.t:.3g} s"
        if self.block_rank < self.block_size:
            return f"the responses span only {self.block_rank} of its {self.block_size} directions"
        return (f"the responses give only {self.stack_rank} independent directions for all of the task's "
                "conditions together")

    def advice(self) -> str:
        """What to use instead, from the failing condition and how the set was made."""
        m = self.making
        has = set(m.proto_tasks)
        if self.moving_end:
            tips = []
            if "hitting" not in has:
                tips.append("synthesize a set with hitting proto-tasks (synergy-pin synthesize --proto-tasks "
                            "point,hitting; DevelopmentSettings(proto_tasks=('point', 'hitting')))")
            if m.signals == "minimum-jerk":
                tips.append("explore with --signals random (minimum-jerk exploration ends every response at rest)")
            if not tips:
                tips.append("synthesize with more synergies (--max-synergies)")
            text = "; ".join(tips)
        elif self.inside:
            text = ("synthesize a set with via-point proto-tasks (synergy-pin synthesize --proto-tasks point,via; "
                    "DevelopmentSettings(proto_tasks=('point', 'via')))" if "via" not in has else
                    "move the via-point nearer the straight path, or synthesize with more synergies (--max-synergies)")
        elif self.condition == "joint_error" and m.mode == "hand":
            text = ("this set was developed on hand targets: give the hand target instead (--target / HandReach), "
                    "or synthesize a set on postures (--dev-mode posture"
                    + (", explored with --signals random: minimum-jerk exploration moves the joints only as the hand "
                       "path needs" if m.signals == "minimum-jerk" else "") + ")")
        else:
            text = "synthesize with more synergies (--max-synergies) or a finer development grid (--grid)"
        if not self.blocks_refinement:
            text += "; or solve with refinement (--refine), which meets the task in simulation where it can"
        return text

    def message(self) -> str:
        """One line for the user: what cannot be met, by how much, why, and what to do."""
        return (f"this set cannot plan task {self.task}: the closest combination of its responses misses {self.what} "
                f"by {self.miss:.3g} {self.unit} ({self.condition}, tolerance {self.tolerance:.3g}): {self.reason()}; "
                f"{self.advice()}")

    def to_dict(self) -> dict[str, Any]:
        return {"task": self.task, "condition": self.condition, "t": self.t, "miss": self.miss,
                "tolerance": self.tolerance, "unit": self.unit, "reason": self.reason(), "advice": self.advice()}


class _Solver(Protocol):
    robot: Robot
    theta: Trajectory
    q0: NDArray[np.float64]


def _words(c: Condition, t: float, T: float, hand_form: bool) -> str:
    """The condition in words (a hand condition met through its joint-space form says so)."""
    at = "at T" if abs(t - T) < 1e-12 else f"at t = {t:.3g} s"
    value = np.round(np.asarray(c.target, dtype=float), 4).tolist()
    joint_form = "" if hand_form or not c.on_hand else " (as its inverse-kinematics joint form)"
    if c.quantity == "v":
        if not np.any(c.target):
            return f"the arm at rest {at}"
        return (f"the final hand velocity {value} m/s" if c.on_hand else f"the final joint velocity {value}") + joint_form
    if c.on_hand:
        return ("the via-point" if abs(t - T) > 1e-12 else "the hand target") + f" {value} m {at}" + joint_form
    return ("the via posture" if abs(t - T) > 1e-12 else "the joint target") + f" {at}"


def span_gaps(
    solver: _Solver, batch: ReachBatch, tolerance: Tolerance = DEFAULT_TOLERANCE, making: SetMaking = SetMaking(),
) -> list[SpanGap | None]:
    """For each task of ``batch``: ``None`` when the responses of ``solver`` span its conditions, else the
    :class:`SpanGap` of the condition its best combination misses most (relative to its tolerance).

    The tasks whose conditions are a point reach in hand space (the hand at a posture at T, the arm at rest
    there) are checked together first (:func:`_point_reaches_spanned`); the others, and any of those that
    misses, task by task."""
    assert batch.hand_space is not None
    spanned = _point_reaches_spanned(solver, batch, tolerance)
    return [None if spanned[i] else _gap(solver, batch, i, tolerance, making) for i in range(batch.size)]


def _point_reaches_spanned(solver: _Solver, batch: ReachBatch, tolerance: Tolerance) -> NDArray[np.bool_]:
    """(M,) True for each task that is a point reach in hand space whose blocks the responses span.

    Such a task's conditions (beyond the start's) are a hand posture at T seen through its Jacobian and the
    joint velocities at T, zero: the same two blocks :func:`_gap` stacks, here for all such tasks at once
    (one batched Jacobian, one batched SVD). A task that misses is left False, for :func:`_gap` to say how.
    """
    robot, theta, q0 = solver.robot, solver.theta, solver.q0
    N = theta.n_steps
    out = np.zeros(batch.size, dtype=bool)
    assert batch.hand_space is not None
    rows: list[int] = []
    postures: list[NDArray[np.float64]] = []
    tols: list[float] = []
    for i in range(batch.size):
        cs = [c for c in batch.conditions(i) if c.row not in START_ROWS]
        if not (batch.hand_space[i] and len(cs) == 2):
            continue
        hand, rest = cs
        if not (hand.on_hand and hand.quantity == "q" and hand.n in (-1, N) and not rest.on_hand
                and rest.quantity == "v" and rest.n in (-1, N) and not np.any(np.asarray(rest.row_value))):
            continue
        rows.append(i)
        postures.append(np.asarray(hand.row_value, dtype=float))
        tols.append(max(float(hand.tolerance(tolerance)), SPAN_FLOOR))
    if not rows:
        return out
    axes = list(robot.task_axes)
    q_at = np.stack(postures)  # (P, nv)
    J = ee_jacobians(robot, q_at)[:, axes]  # (P, m, nv)
    Dq = theta.q[:, N].T - q0[:, None]  # (nv, K)
    Dv = theta.v[:, N].T
    B = J @ Dq  # (P, m, K)
    b = np.einsum("pmi,pi->pm", J, robot.difference(q_at, q0))
    A = np.concatenate([B, np.broadcast_to(Dv, (len(rows),) + Dv.shape)], axis=1)
    U, s, Vt = np.linalg.svd(A, full_matrices=False)
    keep = s > SPAN_RTOL * s[:, :1]
    c = np.einsum("pri,pr->pi", U[:, :B.shape[1]], b)  # Uᵀ rhs: the rest rows' right-hand side is zero
    alpha = np.einsum("pik,pi->pk", Vt, np.where(keep, c / np.where(keep, s, 1.0), 0.0))
    miss_hand = np.linalg.norm(np.einsum("pmk,pk->pm", B, alpha) - b, axis=1)
    miss_rest = np.linalg.norm(alpha @ Dv.T, axis=1)
    ok = (miss_hand <= np.array(tols)) & (miss_rest <= max(float(tolerance.joint_speed), SPAN_FLOOR))
    out[np.array(rows)[ok]] = True
    return out


def _gap(solver: _Solver, batch: ReachBatch, i: int, tolerance: Tolerance, making: SetMaking) -> SpanGap | None:
    """:func:`span_gaps` for task ``i`` alone: its blocks stacked, solved, and the condition missed most."""
    robot, theta, q0 = solver.robot, solver.theta, solver.q0
    N = theta.n_steps
    T = float(theta.t[-1])
    axes = list(robot.task_axes)
    assert batch.hand_space is not None
    hand_space = bool(batch.hand_space[i])
    blocks: list[tuple[Condition, NDArray[np.float64], NDArray[np.float64], float, str, bool]] = []
    for c in batch.conditions(i):
        if c.row in START_ROWS:
            continue
        n = N if c.n < 0 else c.n
        D = theta.q[:, n].T - q0[:, None] if c.quantity == "q" else theta.v[:, n].T  # (nv, K)
        if hand_space and c.on_hand:
            q_at = np.asarray(c.row_value if c.quantity == "q" else batch.q_target[i], dtype=float)
            J = ee_jacobians(robot, q_at)[axes]
            B = J @ D
            b = J @ robot.difference(q_at, q0) if c.quantity == "q" else np.asarray(c.target, dtype=float)[axes]
            tol, unit, hand = float(c.tolerance(tolerance)), c.unit, True
        else:
            B = D
            b = robot.difference(np.asarray(c.row_value, dtype=float), q0) if c.quantity == "q" \
                else np.asarray(c.row_value, dtype=float)
            moving = c.quantity == "v" and bool(np.any(b))
            tol = float(tolerance.joint if c.quantity == "q"
                        else (tolerance.velocity * float(np.linalg.norm(b)) if moving else tolerance.joint_speed))
            unit, hand = ("rad" if c.quantity == "q" else "rad/s"), False
        blocks.append((c, B, b, max(tol, SPAN_FLOOR), unit, hand))
    if not blocks:
        return None
    A = np.vstack([B for _, B, _, _, _, _ in blocks])
    rhs = np.concatenate([b for _, _, b, _, _, _ in blocks])
    U, s, Vt = np.linalg.svd(A, full_matrices=False)
    top = float(s[0]) if s.size else 0.0
    keep = s > SPAN_RTOL * top
    alpha = Vt[keep].T @ ((U[:, keep].T @ rhs) / s[keep])
    worst: SpanGap | None = None
    worst_ratio = 1.0
    for c, B, b, tol, unit, hand in blocks:
        r = B @ alpha - b
        miss = math.sqrt(float(r.dot(r)))  # np.linalg.norm's own arithmetic for a vector
        ratio = miss / max(tol, 1e-300)
        if ratio <= worst_ratio:
            continue
        sb = np.linalg.svd(B, compute_uv=False)
        rank = int(np.sum(sb > SPAN_RTOL * top))  # the condition's own directions, on the stack's scale
        n = N if c.n < 0 else c.n
        t = float(theta.t[n])
        moving_end = c.quantity == "v" and n == N and bool(np.any(np.asarray(c.target)))
        worst_ratio = ratio
        worst = SpanGap(i, c.name(), t, miss, tol, unit, moving_end, 0 < n < N, rank, B.shape[0],
                        _words(c, t, T, hand), making, int(np.sum(keep)))
    return worst


def check_span(synergies: Any, tasks: Sequence[Task], tolerance: Tolerance = DEFAULT_TOLERANCE) -> list[SpanGap | None]:
    """:func:`span_gaps` for ``tasks`` on a :class:`~synergy_pin.SynergySet` (or a ReachSolver), in the
    order of ``tasks``: ``None`` for each task its responses span, else why not and what would help.

    Cheap (one small SVD per task, no simulation): for refusing a combination up front."""
    solver = getattr(synergies, "solver", synergies)
    info = getattr(synergies, "info", None)
    making = SetMaking.of(info) if isinstance(info, dict) else getattr(solver, "making", SetMaking())
    goals = solver.goals(list(tasks))
    out: list[SpanGap | None] = []
    for k, goal in enumerate(goals):
        gap = span_gaps(solver, solver.batch([goal]), tolerance, making)[0]
        out.append(None if gap is None else replace(gap, task=k))
    return out


def refusal(gaps: Sequence[SpanGap | None], *, refine: bool = False) -> str | None:
    """The one-line refusal for the first gap that blocks solving (and how many more tasks have one), or ``None``.

    Open loop every gap blocks; with ``refine`` only gaps refinement cannot close either
    (:attr:`SpanGap.blocks_refinement`: directions of the condition no response has), since refinement
    meets the others in simulation where it can (its verdict says when it does not).
    """
    found = [g for g in gaps if g is not None and (not refine or g.blocks_refinement)]
    if not found:
        return None
    more = len(found) - 1
    return found[0].message() + (f" ({more} more task{'s' * (more > 1)} of this batch cannot be planned either)" if more else "")
