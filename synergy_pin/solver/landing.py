"""What forward refinement lands: the residual of a batch's conditions on simulated paths.

Each condition of a task gives its own residual
(:meth:`~synergy_pin.tasks.Condition.residual`): a joint posture
``q(t_n) ⊖ q*`` [rad], a joint velocity ``q̇(t_n) − v*`` [rad/s], a hand point
``h(q(t_n)) − p*`` [m], the arm at rest measured at the hand ``ℓ q̇(T)`` [m/s],
a final hand velocity ``J(q_T) q̇(T) − v*`` [m/s]. A task's residual is theirs
side by side, in the order of its conditions; refinement drives it to zero.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..robot import Robot
from ..tasks.conditions import Condition
from .batch import ReachBatch

__all__ = ["Landing"]


@dataclass(frozen=True, eq=False)
class Landing:
    """The conditions of M tasks as one residual each.

    ``conditions``: per task, its conditions (tasks of one batch share their kinds, so every
    residual of a batch has the same width); ``q_end``: (M, nv) the plans' final postures [rad | m].
    """

    conditions: tuple[tuple[Condition, ...], ...]
    q_end: NDArray[np.float64]

    @classmethod
    def of(cls, batch: ReachBatch, q_end: NDArray[np.float64]) -> "Landing":
        return cls(tuple(batch.conditions(i) for i in range(batch.size)), q_end)

    def samples(self, i: int, n_steps: int) -> NDArray[np.intp] | None:
        """The samples (sorted, in 0 … N) task ``i``'s residual reads, ``None`` when it may read any
        (a condition that is not :attr:`~synergy_pin.tasks.Condition.local`)."""
        conds = self.conditions[i]
        # Declared by the condition's own class: a subclass may read its paths elsewhere.
        if not all(c.local and "local" in type(c).__dict__ for c in conds):
            return None
        return np.array(sorted({n_steps if c.n < 0 else c.n for c in conds}), dtype=np.intp)

    def _one(self, robot: Robot, i: int, q: NDArray[np.float64], v: NDArray[np.float64]) -> NDArray[np.float64]:
        return np.concatenate([c.residual(robot, q, v, self.q_end[i]) for c in self.conditions[i]], axis=1)

    def _columns(self, idx: NDArray[np.intp]) -> list[list[Condition]] | None:
        """The conditions of tasks ``idx`` column by column (the j-th of every task), or ``None`` when there are
        no tasks or their counts differ."""
        if idx.size == 0:
            return None
        conds = [self.conditions[int(i)] for i in idx]
        width = len(conds[0])
        if any(len(c) != width for c in conds):
            return None
        return [[c[j] for c in conds] for j in range(width)]

    def _each(self, robot: Robot, q: NDArray[np.float64], v: NDArray[np.float64], idx: NDArray[np.intp]) -> NDArray[np.float64] | None:
        """The residuals of paths of several tasks condition by condition, each in one call
        (:meth:`~synergy_pin.tasks.Condition.residual_each`); ``None`` where a condition has no batched form."""
        columns = self._columns(idx)
        if columns is None:
            return None
        cols = []
        for col in columns:
            kind = type(col[0])
            if "residual_each" not in kind.__dict__ or any(type(c) is not kind for c in col):
                return None  # (a subclass that does not declare its own batched form is measured one by one)
            r = kind.residual_each(col, robot, q, v, self.q_end[idx])
            if r is None:
                return None
            cols.append(r)
        return np.concatenate(cols, axis=1)

    def jacobian_each(self, robot: Robot, q: NDArray[np.float64], v: NDArray[np.float64],
                      models: list[tuple[NDArray[np.float64], NDArray[np.float64]]], idx: NDArray[np.intp]
                      ) -> NDArray[np.float64] | None:
        """Jr (B, w, K) of B paths ``q``, ``v`` (B, N+1, nv), path k of task ``idx[k]`` with sensitivities
        ``models[k]`` = (Sq, Sv), each (N+1, nv, K): each condition's own derivative
        (:meth:`~synergy_pin.tasks.Condition.residual_jacobian_each`), column by column, in one call per
        condition. ``None`` where a condition has none, or is not local at one sample for all the tasks."""
        columns = self._columns(idx)
        if columns is None:
            return None
        n_steps = q.shape[1] - 1
        blocks = []
        for col in columns:
            kind = type(col[0])
            n = col[0].n
            if ("residual_jacobian_each" not in kind.__dict__ or not kind.local or "local" not in kind.__dict__
                    or any(type(c) is not kind or c.n != n for c in col)):
                return None
            s = n_steps if n < 0 else n
            Sq = np.stack([m[0][s] for m in models])  # (B, nv, K)
            Sv = np.stack([m[1][s] for m in models])
            J = kind.residual_jacobian_each(col, robot, q[:, s], v[:, s], Sq, Sv, self.q_end[idx])
            if J is None:
                return None
            blocks.append(J)
        return np.concatenate(blocks, axis=1)

    def residual_path(self, robot: Robot, q: NDArray[np.float64], v: NDArray[np.float64], idx: NDArray[np.intp]) -> NDArray[np.float64]:
        """Residuals (len(idx), w) of simulated paths ``q``, ``v`` (len(idx), N+1, nv); path k belongs to task ``idx[k]``."""
        idx = np.asarray(idx, dtype=np.intp)
        if idx.size and idx[0] == idx[-1] and bool(np.all(idx == idx[0])):
            return self._one(robot, int(idx[0]), q, v)  # every path of one task (a Jacobian's perturbations)
        batched = self._each(robot, q, v, idx)
        if batched is not None:
            return batched
        out: NDArray[np.float64] | None = None
        for i in np.unique(idx):
            rows = np.flatnonzero(idx == i)
            r = self._one(robot, int(i), q[rows], v[rows])
            if out is None:
                out = np.zeros((len(idx), r.shape[1]))
            out[rows] = r
        assert out is not None, "no paths to measure"
        return out
