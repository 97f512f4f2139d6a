"""Conditions on the interpolant, as rows of the solver's linear system.

A row ``(n, "q")`` fixes the interpolant's posture at sample ``n`` of the time
grid (``-1`` is the last sample, t = T); ``(n, "v")`` fixes its velocity.
"""

from __future__ import annotations

__all__ = ["Row", "START_ROWS", "POINT_TO_POINT", "QUANTITIES"]

#: One interpolation condition: (sample index, "q" for a posture or "v" for a velocity).
Row = tuple[int, str]
QUANTITIES = ("q", "v")
#: At rest at q0 at t = 0: every task's first conditions (met by construction).
START_ROWS: tuple[Row, ...] = ((0, "q"), (0, "v"))
#: The paper's point-to-point reach: at rest at q0 at t = 0 and at the target at T.
POINT_TO_POINT: tuple[Row, ...] = START_ROWS + ((-1, "q"), (-1, "v"))
