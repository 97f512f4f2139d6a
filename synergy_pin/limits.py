"""Joint and torque limits as constraint objects that the solver steps consume.

- :class:`JointLimits` bounds the joint coordinates, ``lower ≤ q(t) ≤ upper``;
  interpolation keeps the planned path inside them and every "inside the
  limits?" question in synergy-pin is answered here, with one tolerance.
- :class:`TorqueLimits` bounds the actuation, ``|u(t)| ≤ effort``; projection
  keeps the synergy mix inside it.

Both have an *empty* instance (:meth:`JointLimits.none`, :meth:`TorqueLimits.none`)
that constrains nothing and costs nothing.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np
from numpy.typing import NDArray

from .exceptions import JointLimitError

__all__ = ["JointLimits", "TorqueLimits", "LIMIT_TOLERANCE"]

#: Slack [rad | m] allowed when asking whether a posture is inside the joint limits:
#: round-off of a posture that sits exactly on a limit must not count as a violation.
LIMIT_TOLERANCE = 1e-9


@dataclass(frozen=True, eq=False)
class JointLimits:
    """Bounds on the joint coordinates.

    ``lower``, ``upper``: (nv,) [rad | m], ``±inf`` where a joint is unbounded;
    ``names``: (nv,) the joint owning each coordinate, for messages;
    ``margin``: [rad | m] kept from each finite bound by the constrained
    interpolation (a plan that grazes a limit leaves no room for the forward
    error).
    """

    lower: NDArray[np.float64]
    upper: NDArray[np.float64]
    names: tuple[str, ...] = ()
    margin: float = 0.0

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


@dataclass(frozen=True, eq=False)
class TorqueLimits:
    """Bounds on the actuation: ``|u_j(t)| ≤ effort_j`` at every sample.

    ``effort``: (nv,) [N·m | N], ``inf`` where a joint is unbounded (URDF
    ``<limit effort>`` of zero or absent). ``names`` as in :class:`JointLimits`.
    """

    effort: NDArray[np.float64]
    names: tuple[str, ...] = ()

    @classmethod
    def none(cls, nv: int) -> "TorqueLimits":
        return cls(np.full(nv, np.inf), tuple(f"joint {j}" for j in range(nv)))

    @classmethod
    def from_effort(cls, effort: Sequence[float] | NDArray[np.float64], names: Sequence[str] = ()) -> "TorqueLimits":
        """From URDF ``effort`` values: zero, negative or non-finite entries mean "no limit"."""
        e = np.asarray(effort, dtype=float).copy()
        e[~(np.isfinite(e) & (e > 0))] = np.inf
        return cls(e, tuple(names))

    @property
    def is_empty(self) -> bool:
        return not np.isfinite(self.effort).any()

    def inside(self, u: NDArray[np.float64], *, rtol: float = 1e-9, axis: int | tuple[int, ...] | None = None) -> NDArray[np.bool_]:
        """Whether the torques ``u`` (..., nv) respect the limits (relative slack ``rtol``)."""
        ok = np.abs(u) <= self.effort * (1.0 + rtol)
        axes: tuple[int, ...] = (-1,)
        if axis is not None:
            axes = axes + ((axis,) if isinstance(axis, int) else tuple(axis))
        return np.all(ok, axis=axes)
