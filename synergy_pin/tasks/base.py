"""What a task is to the solver: conditions on the interpolant.

A :class:`Task` says what a movement must do. On a robot it *resolves* to a
:class:`Goal`: conditions on the interpolant ``q(t) = q0 + Σ_k α_k (θ_k(t) − q0)``
at given samples of the time grid, each fixing a posture (``"q"`` rows) or a
velocity (``"v"`` rows). These conditions are linear in α, so tasks whose
goals share the same rows are solved together with one factorisation.

A new kind of task subclasses :class:`Task` and implements :meth:`Task.resolve`;
the solver needs nothing else.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..robot import Robot
from .conditions import Row

__all__ = ["Task", "Goal"]


@dataclass(frozen=True, eq=False)
class Goal:
    """A task resolved on a robot, for one start posture.

    - ``rows``: the task's conditions (the start, at rest at q0, is implied);
    - ``values``: (len(rows), nv) the posture [rad | m] or velocity [rad/s | m/s]
      each row asks for;
    - ``q_target``: (nv,) the final posture [rad | m] (for a hand reach solved in
      hand space: the inverse-kinematics posture the solve starts from);
    - ``ee_target``: (3,) the final hand position [m];
    - ``hand``: (3,) the hand target [m] of a hand reach, else ``None``: refinement
      then lands the hand, not a posture;
    - ``hand_space``: solve the interpolation from the hand constraint itself
      (see :mod:`synergy_pin.solver.hand`) rather than through ``q_target``.
    """

    task: "Task"
    rows: tuple[Row, ...]
    values: NDArray[np.float64]
    q_target: NDArray[np.float64]
    ee_target: NDArray[np.float64]
    hand: NDArray[np.float64] | None = None
    hand_space: bool = False


class Task(ABC):
    """A movement the synergies should produce, starting at rest at ``q0``."""

    @abstractmethod
    def resolve(self, robot: Robot, q0: NDArray[np.float64]) -> Goal:
        """The conditions on the interpolant for ``robot`` starting at ``q0`` (nv,).

        Raises :class:`~synergy_pin.exceptions.UnreachableTargetError` (or its
        subclass :class:`~synergy_pin.exceptions.JointLimitError`) when the task
        cannot be met within the joint limits.
        """
