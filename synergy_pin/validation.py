"""Boundary checks shared by the public API: shapes, finiteness, ranges."""

from __future__ import annotations

from typing import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .exceptions import InvalidInputError


def as_float_array(
    name: str,
    value: ArrayLike,
    shape: Sequence[int | None],
    *,
    hint: str = "",
) -> NDArray[np.float64]:
    """Return ``value`` as a C-contiguous float64 array of the given shape.

    ``shape`` lists the expected sizes; ``None`` accepts any size on that axis.
    Raises :class:`InvalidInputError` naming ``name`` on a wrong shape, a
    non-numeric value, or NaN/inf entries.
    """
    try:
        arr = np.ascontiguousarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(f"{name} must be a numeric array ({exc})") from None
    expected = "(" + ", ".join("any" if s is None else str(s) for s in shape) + ")"
    if arr.ndim != len(shape) or any(s is not None and s != n for s, n in zip(shape, arr.shape)):
        extra = f"; {hint}" if hint else ""
        raise InvalidInputError(
            f"{name} has shape {tuple(arr.shape)}, expected {expected}{extra}"
        )
    if not np.all(np.isfinite(arr)):
        bad = np.argwhere(~np.isfinite(arr))[0]
        raise InvalidInputError(
            f"{name} contains NaN or inf (first at index {tuple(int(i) for i in bad)}); "
            "pass finite values"
        )
    return arr


def positive(name: str, value: float) -> float:
    """Return ``value`` as a float, raising unless it is finite and > 0."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InvalidInputError(f"{name} must be a number, got {value!r}") from None
    if not np.isfinite(v) or v <= 0:
        raise InvalidInputError(f"{name} must be a finite number > 0, got {value!r}")
    return v


def count(name: str, value: int, minimum: int) -> int:
    """Return ``value`` as an int, raising unless it is an integer >= ``minimum``."""
    if isinstance(value, bool) or int(value) != value:
        raise InvalidInputError(f"{name} must be an integer, got {value!r}")
    if int(value) < minimum:
        raise InvalidInputError(f"{name} must be at least {minimum}, got {value}")
    return int(value)
