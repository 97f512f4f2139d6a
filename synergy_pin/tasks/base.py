"""What a task is to the solver: a :class:`Goal` of conditions, resolved in a :class:`Setting`.

A :class:`Task` says what a movement must do. In a :class:`Setting` (the robot,
the start posture q0, the time grid and how the synergy set meets hand targets)
it *resolves* to a :class:`Goal`: a tuple of conditions
(:mod:`synergy_pin.tasks.conditions`) on the interpolant
``q(t) = q0 + Σ_k α_k (θ_k(t) − q0)`` at samples of the time grid. The solver,
refinement and the result checks only ask the conditions; goals with the same
:attr:`Goal.signature` are solved together as one batch.

A new kind of task subclasses :class:`Task`, implements :meth:`Task.goal`
from the conditions there are, and registers a factory in :data:`TASKS`
(see docs/extending.md).
"""

from __future__ import annotations

import inspect
from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np
from numpy.typing import NDArray

from ..exceptions import InvalidInputError
from ..plugins import Registry
from ..robot import Robot
from .conditions import Condition, Row

__all__ = ["Task", "Goal", "Setting", "TASKS", "build_task", "task_fields", "via_sample", "HAND_MODES"]

#: How a hand target is interpolated: see :class:`~synergy_pin.tasks.HandReach`.
HAND_MODES = ("auto", "hand", "posture")


def via_sample(t: NDArray[np.float64], t_via: float) -> int:
    """The sample index (1..N) nearest ``t_via`` [s] on the grid ``t`` (N+1,); raises outside (0, T]."""
    try:
        tv = float(t_via)
    except (TypeError, ValueError):
        raise InvalidInputError(f"the via-point time must be a number of seconds, got {t_via!r}") from None
    T = float(t[-1])
    if not np.isfinite(tv) or not 0.0 < tv <= T * (1 + 1e-12):
        raise InvalidInputError(
            f"the via-point time {t_via!r} s lies outside the movement (0, {T:g}] s; give a time between the "
            "start and the end of the reach"
        )
    n = int(np.argmin(np.abs(t - tv)))
    if n == 0:
        raise InvalidInputError(
            f"the via-point time {tv:g} s rounds to the start on the time grid (step {t[1] - t[0]:g} s); "
            "the hand is at rest at q0 then; choose a later time"
        )
    return n


@dataclass(frozen=True, eq=False)
class Setting:
    """Where a task resolves: ``robot``, start posture ``q0`` (nv,) [rad | m], the time grid ``t``
    (N+1,) [s] (``None``: not known, for tasks with conditions at T only), and ``hand_mode``: how
    the synergy set meets hand targets left on ``mode="auto"`` ("hand", "posture", or "auto": by
    the arm's redundancy)."""

    robot: Robot
    q0: NDArray[np.float64]
    t: NDArray[np.float64] | None = None
    hand_mode: str = "auto"

    def grid(self, what: str) -> NDArray[np.float64]:
        """The time grid; a task with conditions inside the movement (``what``) cannot resolve without it."""
        if self.t is None:
            raise InvalidInputError(
                f"{what} has conditions at given times and resolves on a time grid; solve it with a synergy set "
                "(SynergySet.solve), or pass the grid: task.resolve(robot, q0, t=...)"
            )
        return self.t

    @property
    def last(self) -> int:
        """N, the last sample index (-1 when the grid is not known)."""
        return -1 if self.t is None else len(self.t) - 1

    def sample(self, t_via: float, what: str) -> int:
        """The sample (1..N) nearest ``t_via`` [s] (see :func:`via_sample`)."""
        return via_sample(self.grid(what), t_via)

    def in_hand_space(self, mode: str, what: str) -> bool:
        """Whether a hand task on ``mode`` is solved from its hand conditions (else through IK postures)."""
        if mode not in HAND_MODES:
            raise InvalidInputError(f"{what} mode {mode!r} is unknown; choose one of {', '.join(HAND_MODES)}")
        if mode == "auto" and self.hand_mode in ("hand", "posture"):
            mode = self.hand_mode
        redundant = self.robot.nv > len(self.robot.task_axes)
        return mode == "hand" or (mode == "auto" and redundant)


@dataclass(frozen=True, eq=False)
class Goal:
    """A task resolved in a :class:`Setting`: its conditions, and where the plan should end.

    - ``conditions``: what the movement must do, in time order (the start, at rest at q0, is implied);
    - ``q_target``: (nv,) the final posture [rad | m] of the joint-space form (for a hand
      task: the inverse-kinematics posture a hand-space solve starts from);
    - ``ee_target``: (3,) the hand position [m] the paper's err_F at the hand is measured at;
    - ``hand_space``: the hand conditions are met by the hand-space solvers
      (:mod:`synergy_pin.solver.hand`, :mod:`synergy_pin.solver.hand_path`), not through
      their joint-space rows.
    """

    task: "Task"
    conditions: tuple[Condition, ...]
    q_target: NDArray[np.float64]
    ee_target: NDArray[np.float64]
    hand_space: bool = False

    @property
    def rows(self) -> tuple[Row, ...]:
        """The joint-space rows of the conditions."""
        return tuple(c.row for c in self.conditions)

    @property
    def values(self) -> NDArray[np.float64]:
        """(len(rows), nv) the posture [rad | m] or velocity [rad/s | m/s] each row asks for."""
        return np.stack([c.row_value for c in self.conditions])

    @property
    def hand(self) -> NDArray[np.float64] | None:
        """(3,) the hand position [m] the task asks for at T, ``None`` for a joint task."""
        for c in self.conditions:
            p = c.final_hand()
            if p is not None:
                return p
        return None

    @property
    def signature(self) -> tuple[bool, tuple[tuple[str, int], ...]]:
        """Goals with equal signatures (hand space or not, the same kinds of conditions at the same
        samples) are solved in one batch."""
        return (self.hand_space, tuple(c.key() for c in self.conditions))


class Task(ABC):
    """A movement the synergies should produce, starting at rest at ``q0``."""

    @abstractmethod
    def goal(self, at: Setting) -> Goal:
        """The conditions of this task in the setting ``at``.

        Raises :class:`~synergy_pin.exceptions.UnreachableTargetError` (or its
        subclass :class:`~synergy_pin.exceptions.JointLimitError`) when the task
        cannot be met within the joint limits, and
        :class:`~synergy_pin.exceptions.InvalidInputError` for bad arguments.
        """

    @classmethod
    def goals(cls, tasks: Sequence["Task"], at: Setting) -> list[Goal]:
        """The goals of several tasks of this class in ``at``, in order: ``[t.goal(at) for t in tasks]``.

        A class may do their work together (:class:`~synergy_pin.tasks.HandReach` batches its inverse
        kinematics); the goals, and the first error raised, must be those of the loop.
        """
        return [t.goal(at) for t in tasks]

    def resolve(
        self, robot: Robot | Setting, q0: NDArray[np.float64] | None = None, *,
        t: NDArray[np.float64] | None = None, hand_mode: str = "auto",
    ) -> Goal:
        """The goal for ``robot`` from ``q0`` (nv,) (default: the robot's q0) on the time grid ``t`` (N+1,) [s]
        (or for a :class:`Setting` given whole)."""
        if isinstance(robot, Setting):
            return self.goal(robot)
        start = robot.q0 if q0 is None else np.asarray(q0, dtype=float)
        return self.goal(Setting(robot, start, None if t is None else np.asarray(t, dtype=float), hand_mode))


#: Task kinds by name (``"joint-reach"``, ``"hand-reach"``, ``"via"``, ...): factories building a task from
#: keyword arguments (a JSON task file, the command line). Installed packages add theirs through the
#: ``synergy_pin.tasks`` entry-point group (:mod:`synergy_pin.plugins`).
TASKS: Registry[Callable[..., Task]] = Registry("task")


def task_fields(factory: Callable[..., Task]) -> tuple[list[str], list[str], bool] | None:
    """The keyword fields of a task ``factory``: (every field, the required ones, whether it takes any
    keyword besides them); ``None`` when its signature cannot be read."""
    try:
        params = inspect.signature(factory).parameters.values()
    except (TypeError, ValueError):
        return None
    named = [p for p in params if p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY)]
    required = [p.name for p in named if p.default is p.empty]
    return [p.name for p in named], required, any(p.kind is p.VAR_KEYWORD for p in params)


def build_task(kind: str, **arguments: Any) -> Task:
    """The task ``kind`` (a name in :data:`TASKS`) built from keyword ``arguments``.

    A field the kind does not have, or a required one missing, is an
    :class:`~synergy_pin.exceptions.InvalidInputError` naming the kind, the field and the kind's fields.
    The values themselves are checked when the task resolves (:meth:`Task.resolve`).
    """
    factory = TASKS.get(kind)
    fields = task_fields(factory)
    if fields is not None:
        every, required, open_ended = fields
        listing = f"its fields: {', '.join(every)}" if every else "it takes no field"
        unknown = [name for name in arguments if name not in every]
        if unknown and not open_ended:
            raise InvalidInputError(
                f"task {kind!r} has no field {', '.join(map(repr, unknown))} ({listing}; required: "
                f"{', '.join(required) or 'none'})"
            )
        missing = [name for name in required if name not in arguments]
        if missing:
            raise InvalidInputError(
                f"task {kind!r} needs the field{'s' if len(missing) > 1 else ''} {', '.join(map(repr, missing))} "
                f"({listing})"
            )
    try:
        task = factory(**arguments)
    except TypeError as exc:
        raise InvalidInputError(f"task {kind!r} cannot be built from {sorted(arguments)}: {exc}") from None
    if not isinstance(task, Task):
        raise InvalidInputError(f"the factory of task {kind!r} returned {type(task).__name__}, not a Task")
    return task
