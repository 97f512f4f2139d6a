"""What a limit is to the solver: rows for each of its QPs, and a check of a result.

The solver meets limits in three QPs, each on its own unknowns:

- the interpolation (step 1) on the combinators α of the plan
  ``q(t_n) = q0 + Δq(t_n) α``, ``q̇(t_n) = Δv(t_n) α`` (:class:`PlanStage`);
- the projection (step 3) on the synergy mix β of the actuation
  ``u(t_n) = offset(t_n) + Φ(t_n) β`` (:class:`MixStage`);
- each refinement step on the correction δβ of a simulated reach,
  ``q(t_n) + S_q(t_n) δβ``, ``q̇(t_n) + S_v(t_n) δβ``, ``u(t_n) + Φ(t_n) δβ``
  (:class:`StepStage`).

A :class:`Limit` gives its rows to the stages it constrains, as
:class:`~synergy_pin.bounds.SampledBounds` (``lo ≤ R x + c ≤ hi`` at every
sample), and ``None`` to the others; the solver stacks the rows of every limit
of a solve into one QP per stage. A limit also checks a result: where a plan
or a simulated reach leaves it (:meth:`Limit.violations`), in the manner of
pink's limits, which give their inequalities to one QP and know nothing of it.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any, Callable, ClassVar

import numpy as np
from numpy.typing import NDArray

from ..bounds import SampledBounds
from ..plugins import Registry

__all__ = ["Limit", "PlanStage", "MixStage", "StepStage", "LimitViolation", "LIMITS", "worst_per_joint"]


@dataclass(frozen=True, eq=False)
class PlanStage:
    """What bounds on a plan need: ``t`` (N+1,) [s], the start ``q0`` (nv,) [rad | m], and the plan's
    rows ``dq`` = θ(t_n) − q0 and ``dv`` = θ̇(t_n), each (N+1, nv, K)."""

    t: NDArray[np.float64]
    q0: NDArray[np.float64]
    dq: NDArray[np.float64]
    dv: NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class MixStage:
    """What bounds on the actuation need: ``t`` (N+1,) [s] and ``phi`` = Φ(t_n) (N+1, nv, K) [N·m]."""

    t: NDArray[np.float64]
    phi: NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class StepStage:
    """One refinement step about a simulated reach: its path ``q``, ``v`` and actuation ``u``
    (N+1, nv), their sensitivities to β ``Sq``, ``Sv`` (N+1, nv, K) and ``phi`` (N+1, nv, K)."""

    t: NDArray[np.float64]
    q: NDArray[np.float64]
    v: NDArray[np.float64]
    u: NDArray[np.float64]
    Sq: NDArray[np.float64]
    Sv: NDArray[np.float64]
    phi: NDArray[np.float64]


@dataclass(frozen=True)
class LimitViolation:
    """Where a result leaves a limit: ``limit`` (its kind), ``joint``, the time ``t`` [s] of the worst
    excess, by ``amount`` [``unit``] beyond ``bound``; ``value`` is what the result reached there."""

    limit: str
    joint: str
    t: float
    amount: float
    value: float
    bound: float
    unit: str

    def to_dict(self) -> dict[str, Any]:
        return {"limit": self.limit, "joint": self.joint, "t": self.t, "amount": self.amount,
                "value": self.value, "bound": self.bound, "unit": self.unit}

    def __str__(self) -> str:
        return (f"joint '{self.joint}' reaches {self.value:.6g} {self.unit} at t = {self.t:.3f} s, "
                f"{self.amount:.3g} beyond its {self.limit} limit {self.bound:.6g}")


class Limit(ABC):
    """A limit the solver keeps: rows for the QPs of the stages it constrains, and a check of results.

    Every method has a default that constrains nothing, except :meth:`violations`.
    """

    #: The registry name of this kind of limit ("joint", "torque", ...).
    kind: ClassVar[str] = ""
    #: How messages name it ("joint limits", ...).
    title: ClassVar[str] = ""

    @property
    def is_empty(self) -> bool:
        """True when this limit bounds nothing (the solver then skips it at no cost)."""
        return False

    # --------------------------------------------------------------- the plan (α)
    def plan_rows(self, stage: PlanStage, q_target: NDArray[np.float64] | None = None) -> SampledBounds | None:
        """Rows on α for plans from ``stage.q0`` (to ``q_target`` (nv,), if known); ``None``: no plan rows."""
        return None

    def plan_leaves(self, q: NDArray[np.float64], v: NDArray[np.float64], start: NDArray[np.float64] | None = None) -> NDArray[np.bool_]:
        """(M,) which plans ``q``, ``v`` (M, N+1, nv) may leave this limit's plan rows, relaxed to keep ``start``
        (nv,) inside when given. The default says "all": each plan is then checked on the rows themselves;
        a quick test here saves that for plans inside."""
        return np.ones(q.shape[0], dtype=bool)

    # ---------------------------------------------------------------- the mix (β)
    def mix_rows(self, stage: MixStage, offset: NDArray[np.float64] | None = None) -> SampledBounds | None:
        """Rows on β for the actuation ``offset + Φβ`` (``offset`` (N+1, nv) [N·m], e.g. a tonic torque)."""
        return None

    def mix_exceeds(self, u: NDArray[np.float64]) -> NDArray[np.bool_]:
        """(M,) which actuations ``u`` (M, N+1, nv) [N·m] may exceed this limit's mix rows (the default: all,
        each mix is then checked on the rows themselves; a quick test here saves that)."""
        return np.ones(u.shape[0], dtype=bool)

    # ------------------------------------------------------- a refinement step (δβ)
    def step_rows(self, stage: StepStage) -> SampledBounds | None:
        """Rows on δβ for one refinement step (linearised about the simulated reach of ``stage``).

        Convention: a step never has to do better than the path it starts from,
        so bounds the path already exceeds are relaxed to where it is.
        """
        return None

    def path_excess(self, q: NDArray[np.float64], v: NDArray[np.float64]) -> float:
        """How far a simulated path ``q``, ``v`` (N+1, nv) goes beyond this limit (0 inside); refinement
        accepts no step that increases it. Limits held exactly by their rows on β return 0."""
        return 0.0

    def path_excess_many(self, q: NDArray[np.float64], v: NDArray[np.float64]) -> NDArray[np.float64]:
        """(M,) :meth:`path_excess` of M paths ``q``, ``v`` (M, N+1, nv), each the number it gives (the default
        asks it path by path; a limit may do all at once)."""
        return np.array([self.path_excess(q[m], v[m]) for m in range(q.shape[0])], dtype=float)

    # ------------------------------------------------------------- checking results
    @abstractmethod
    def violations(self, t: NDArray[np.float64], q: NDArray[np.float64], v: NDArray[np.float64], u: NDArray[np.float64]) -> list[LimitViolation]:
        """Where one result leaves this limit: path ``q``, ``v`` and actuation ``u`` (N+1, nv) on the grid ``t``;
        the worst excess of each joint that leaves it."""

    def explain(self, coord: int, side: str, bound: float, amount: float) -> tuple[str, dict[str, Any]]:
        """Why a plan cannot meet its conditions within this limit: a clause naming the joint (for
        :class:`~synergy_pin.exceptions.JointLimitError`) and the error's context."""
        return (f"coordinate {coord} would pass {amount:.3g} beyond its {side} {self.kind} limit {bound:.6g}",
                {"coord": coord, "side": side, "limit": bound, "violation": amount})


#: Limit kinds by name: factories ``f(robot) -> Limit``, each registered by the module that defines
#: the kind. Installed packages add theirs through the ``synergy_pin.limits`` entry-point group
#: (:mod:`synergy_pin.plugins`).
LIMITS: Registry[Callable[..., Limit]] = Registry("limit")


def worst_per_joint(
    kind: str, unit: str, name: Callable[[int], str], t: NDArray[np.float64], x: NDArray[np.float64],
    lower: NDArray[np.float64], upper: NDArray[np.float64], tol: NDArray[np.float64] | float,
) -> list[LimitViolation]:
    """The worst excess of each coordinate of ``x`` (N+1, n) beyond ``[lower, upper]`` (± ``tol``), as
    :class:`LimitViolation` objects (``name(j)``: coordinate j's joint)."""
    with np.errstate(invalid="ignore"):
        over = np.maximum(x - upper, lower - x)  # (N+1, n), > 0 outside
    out: list[LimitViolation] = []
    for j in np.flatnonzero(np.any(over > tol, axis=0)):
        n = int(np.argmax(over[:, j]))
        bound = float(upper[j] if x[n, j] > upper[j] else lower[j])
        out.append(LimitViolation(kind, name(int(j)), float(t[n]), float(over[n, j]), float(x[n, j]), bound, unit))
    return out
