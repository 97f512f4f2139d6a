"""The joint-coordinate chart: one scalar coordinate per degree of freedom.

Naming rule, used throughout synergy-pin
----------------------------------------
- ``q`` (..., nv): *joint coordinates* [rad | m], one per degree of freedom. For
  revolute and prismatic joints this is Pinocchio's own ``q``. A ``continuous``
  joint, which Pinocchio stores as ``(cos θ, sin θ)`` (``nq = 2``, ``nv = 1``), is
  represented by its *unwrapped* angle θ.
- ``q_pin`` (..., nq): Pinocchio's configuration vector, only at calls into
  Pinocchio. ``q_pin = pin.integrate(model, pin.neutral(model), q)``.
- ``v``, ``a`` (..., nv): joint velocities and accelerations, as in Pinocchio.

All joints we accept live on abelian groups (R or SO(2)), so the chart is a
global covering in which velocities and accelerations are plain time
derivatives and linear combinations of trajectories are well defined. The
combinators of the synergy method are therefore never called ``a``: they are
``alpha`` (kinematic, over the responses) and ``beta`` (over the synergies).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

__all__ = ["JointChart", "is_continuous_joint"]


def is_continuous_joint(jm: pin.JointModel) -> bool:
    """True for Pinocchio's unbounded revolute joints (URDF ``continuous``: nq = 2, nv = 1)."""
    s = jm.shortname()
    return jm.nq == 2 and jm.nv == 1 and ("RUB" in s or "RevoluteUnbounded" in s)


@dataclass(frozen=True, eq=False)
class JointChart:
    """Index maps between joint coordinates ``q`` (nv) and Pinocchio's ``q_pin`` (nq).

    ``angular`` (nv,) marks coordinates that are angles (their differences wrap);
    ``continuous`` (nv,) marks unwrapped continuous-joint angles.
    """

    nq: int
    nv: int
    lin_q: NDArray[np.intp]  # q_pin entries that equal a q entry
    lin_v: NDArray[np.intp]  # the matching q entries
    cos_q: NDArray[np.intp]  # q_pin entries holding cos(theta) of a continuous joint
    sin_q: NDArray[np.intp]
    cont_v: NDArray[np.intp]  # q entries that are unwrapped continuous angles
    angular: NDArray[np.bool_]

    @classmethod
    def of(cls, model: pin.Model) -> "JointChart":
        """The chart of a model whose joints are all revolute, continuous or prismatic."""
        lin_q: list[int] = []
        lin_v: list[int] = []
        cos_q: list[int] = []
        sin_q: list[int] = []
        cont_v: list[int] = []
        angular: list[bool] = []
        for j in range(1, model.njoints):
            jm = model.joints[j]
            if is_continuous_joint(jm):
                cos_q.append(jm.idx_q)
                sin_q.append(jm.idx_q + 1)
                cont_v.append(jm.idx_v)
            else:
                lin_q += list(range(jm.idx_q, jm.idx_q + jm.nq))
                lin_v += list(range(jm.idx_v, jm.idx_v + jm.nv))
            angular += [not jm.shortname().startswith("JointModelP")] * jm.nv

        def arr(v: list[int]) -> NDArray[np.intp]:
            return np.array(v, dtype=np.intp)

        return cls(model.nq, model.nv, arr(lin_q), arr(lin_v), arr(cos_q), arr(sin_q), arr(cont_v),
                   np.array(angular, dtype=bool))

    @property
    def identity(self) -> bool:
        """True when ``q_pin`` and ``q`` are the same vector (no continuous joints)."""
        return self.nq == self.nv and self.cont_v.size == 0

    @property
    def continuous(self) -> NDArray[np.bool_]:
        out = np.zeros(self.nv, dtype=bool)
        out[self.cont_v] = True
        return out

    def to_pinocchio(self, q: NDArray[np.float64]) -> NDArray[np.float64]:
        """Joint coordinates (..., nv) -> Pinocchio configurations (..., nq).

        Same as ``pin.integrate(model, pin.neutral(model), q)`` per sample, but
        vectorised (the tests check it against ``pin.integrate``).
        """
        if self.identity:
            return q
        out = np.empty(q.shape[:-1] + (self.nq,))
        out[..., self.lin_q] = q[..., self.lin_v]
        out[..., self.cos_q] = np.cos(q[..., self.cont_v])
        out[..., self.sin_q] = np.sin(q[..., self.cont_v])
        return out

    def from_pinocchio(self, q_pin: NDArray[np.float64]) -> NDArray[np.float64]:
        """Pinocchio configurations (..., nq) -> joint coordinates (..., nv).

        Continuous-joint angles come back wrapped to (-π, π].
        """
        if self.identity:
            return np.array(q_pin, dtype=float)
        out = np.empty(q_pin.shape[:-1] + (self.nv,))
        out[..., self.lin_v] = q_pin[..., self.lin_q]
        out[..., self.cont_v] = np.arctan2(q_pin[..., self.sin_q], q_pin[..., self.cos_q])
        return out

    def difference(self, q1: NDArray[np.float64], q2: NDArray[np.float64]) -> NDArray[np.float64]:
        """``q1 - q2`` with angle differences wrapped to (-π, π]: (..., nv) -> (..., nv).

        The vectorised equivalent of ``pin.difference`` on revolute joints, applied
        to every angle so that errors never count a full turn.
        """
        d = np.asarray(q1, dtype=float) - np.asarray(q2, dtype=float)
        if self.angular.any():
            wrapped = np.pi - np.mod(np.pi - d, 2.0 * np.pi)
            d = np.where(self.angular, wrapped, d)
        return d
