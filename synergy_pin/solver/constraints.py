"""The limits of one solve, on one solver: their rows stacked per QP, and who owns which row.

A solve keeps a list of :class:`~synergy_pin.limits.Limit` objects
(``SolveOptions.limits``, resolved by :func:`~synergy_pin.limits.resolve_limits`).
:class:`ActiveLimits` asks each of them for its rows at each stage and stacks
them (:meth:`~synergy_pin.bounds.SampledBounds.stack`) into one QP per stage;
:class:`LimitRows` remembers which limit gave which samples, so an infeasible
QP is reported in the words of the limit that blocks it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np
from numpy.typing import NDArray

from ..bounds import SampledBounds
from ..limits import Limit, LimitViolation, MixStage, PlanStage, StepStage

__all__ = ["LimitRows", "ActiveLimits"]

_UNSET = object()


@dataclass(frozen=True, eq=False)
class LimitRows:
    """Rows of several limits stacked for one QP: ``bounds``, the ``limits`` that gave them and the
    first stacked sample of each (``starts``)."""

    bounds: SampledBounds
    limits: tuple[Limit, ...]
    starts: tuple[int, ...]

    @classmethod
    def stack(cls, parts: Sequence[tuple[Limit, SampledBounds | None]]) -> "LimitRows | None":
        """The non-empty ``parts`` as one set of rows; ``None`` when no limit gave any."""
        kept = [(lim, b) for lim, b in parts if b is not None]
        if not kept:
            return None
        starts, s = [], 0
        for _, b in kept:
            starts.append(s)
            s += b.shape[0]
        return cls(SampledBounds.stack([b for _, b in kept]), tuple(lim for lim, _ in kept), tuple(starts))

    def owner(self, sample: int) -> tuple[Limit, int]:
        """The limit that owns stacked ``sample``, and the sample in its own rows."""
        k = int(np.searchsorted(np.asarray(self.starts), sample, side="right") - 1)
        return self.limits[k], sample - self.starts[k]

    @property
    def title(self) -> str:
        """How messages name these limits together ("the joint limits", "the joint and torque limits")."""
        words = [lim.title.removesuffix(" limits") or lim.kind for lim in self.limits]
        return "the " + (" and ".join(words) if len(words) < 3 else ", ".join(words[:-1]) + " and " + words[-1]) + " limits"


class ActiveLimits:
    """The limits of one solve on one solver's stages (rows built on demand, none when no limit applies)."""

    def __init__(self, limits: Sequence[Limit], plan: PlanStage, mix: Callable[[], MixStage]) -> None:
        self.limits = tuple(limits)
        self._plan = plan
        self._mix = mix
        self._plan_free = LimitRows.stack([(lim, lim.plan_rows(plan)) for lim in self.limits])
        self._mix_free: object = _UNSET

    @property
    def names(self) -> list[str]:
        return [lim.kind for lim in self.limits]

    # ----------------------------------------------------------------- the plan
    @property
    def on_plan(self) -> bool:
        """Whether any limit bounds the plan."""
        return self._plan_free is not None

    def plan_rows(self, q_target: NDArray[np.float64] | None = None) -> LimitRows | None:
        """Rows on α for plans from q0 (to ``q_target`` (nv,), if known)."""
        if q_target is None:
            return self._plan_free
        return LimitRows.stack([(lim, lim.plan_rows(self._plan, q_target)) for lim in self.limits])

    def plan_leaves(self, q: NDArray[np.float64], v: NDArray[np.float64], start: NDArray[np.float64] | None = None) -> NDArray[np.bool_]:
        """(M,) which plans (M, N+1, nv) may leave the plan rows of a limit that gives some (see :meth:`Limit.plan_leaves`)."""
        out = np.zeros(q.shape[0], dtype=bool)
        for lim in () if self._plan_free is None else self._plan_free.limits:
            out |= lim.plan_leaves(q, v, start)
        return out

    # ------------------------------------------------------------------ the mix
    @property
    def mix_stage(self) -> MixStage:
        return self._mix()

    @property
    def on_mix(self) -> bool:
        """Whether any limit bounds the synergy mix."""
        return self.mix_rows() is not None

    def mix_rows(self, offset: NDArray[np.float64] | None = None) -> LimitRows | None:
        if offset is None and self._mix_free is not _UNSET:
            return self._mix_free  # type: ignore[return-value]
        stage = self._mix()
        rows = LimitRows.stack([(lim, lim.mix_rows(stage, offset)) for lim in self.limits])
        if offset is None:
            self._mix_free = rows  # the rows without offset, built once (every solve asks for them)
        return rows

    def mix_exceeds(self, u: NDArray[np.float64]) -> NDArray[np.bool_]:
        """(M,) which actuations (M, N+1, nv) may exceed the mix rows of a limit that gives some."""
        out = np.zeros(u.shape[0], dtype=bool)
        rows = self.mix_rows()
        for lim in () if rows is None else rows.limits:
            out |= lim.mix_exceeds(u)
        return out

    # ------------------------------------------------------- a refinement step
    def step_rows(self, stage: StepStage) -> LimitRows | None:
        return LimitRows.stack([(lim, lim.step_rows(stage)) for lim in self.limits])

    def step_rows_exceeded(self, stage: StepStage, x: NDArray[np.float64]) -> LimitRows | None:
        """The step rows, as :meth:`step_rows`, when the step ``x`` (X,) exceeds one of them; ``None`` when
        it keeps every row (exactly when ``step_rows(stage).bounds.worst(x)`` is ``None``).

        Each limit's rows are checked on their own, so the common case (a step inside every limit) never
        stacks them (a copy of every row of every limit).
        """
        parts = [(lim, lim.step_rows(stage)) for lim in self.limits]
        values = [(b, b.values(x)) for _, b in parts if b is not None]  # (S, n): R x + c
        # val − hi > 0 exactly when val > hi (and lo − val > 0 when val < lo); ±inf bounds never bind, and a
        # NaN exceeds nothing.
        if not any(bool(np.any(val > b.hi) or np.any(val < b.lo)) for b, val in values):
            return None
        for b, val in values:
            if np.isnan(val).any():
                bounded = np.isfinite(np.broadcast_to(b.hi, val.shape)) | np.isfinite(np.broadcast_to(b.lo, val.shape))
                if np.any(np.isnan(val) & bounded):
                    return None  # as the stacked worst(): a NaN on a bounded row reports no violation
        return LimitRows.stack(parts)

    def path_excess(self, q: NDArray[np.float64], v: NDArray[np.float64]) -> tuple[float, ...]:
        """How far a path (N+1, nv) goes beyond each limit (0 inside)."""
        return tuple(lim.path_excess(q, v) for lim in self.limits)

    def path_excess_many(self, q: NDArray[np.float64], v: NDArray[np.float64]) -> NDArray[np.float64]:
        """(M, L) :meth:`path_excess` of M paths (M, N+1, nv), one column per limit (each limit all at once)."""
        return np.stack([lim.path_excess_many(q, v) for lim in self.limits], axis=1) if self.limits \
            else np.zeros((q.shape[0], 0))

    # ------------------------------------------------------------------ results
    def violations(self, t: NDArray[np.float64], q: NDArray[np.float64], v: NDArray[np.float64], u: NDArray[np.float64]) -> list[LimitViolation]:
        """Where one result (path ``q``, ``v``, actuation ``u``, each (N+1, nv)) leaves any limit."""
        out: list[LimitViolation] = []
        for lim in self.limits:
            out.extend(lim.violations(t, q, v, u))
        return out
