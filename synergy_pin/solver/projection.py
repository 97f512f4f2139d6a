"""Step 3 within the torque limits: the projection as a QP when the free mix exceeds them.

``β = argmin ∫‖ũ − Φβ‖² dt`` subject to ``|Φ(t_n) β| ≤ effort`` at every sample
is a QP in β with the Gram matrix of the synergies,
``P = ∫ΦᵀΦ dt``, ``q = −∫Φᵀũ dt`` (trapezoidal weights). A mix that already
respects the limits is the QP's solution too and is kept as is, so unbounded
or inactive limits cost nothing.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..limits import TorqueLimits
from .bounds import SampledBounds

__all__ = ["TorqueBounds", "torque_bounds", "within_torque_limits"]


@dataclass(frozen=True, eq=False)
class TorqueBounds:
    """The torque limits as bounds on β, with the projection's Gram matrix.

    ``bounds``: |Φ(t_n) β| ≤ effort; ``gram``: (K, K) ∫ΦᵀΦ dt; ``sqrt_w``: (N+1, 1) √weights.
    """

    bounds: SampledBounds
    gram: NDArray[np.float64]
    phi: NDArray[np.float64]
    sqrt_w: NDArray[np.float64]


def torque_bounds(phi: NDArray[np.float64], weights: NDArray[np.float64], limits: TorqueLimits, t: NDArray[np.float64]) -> TorqueBounds:
    """Bounds and Gram matrix for synergies ``phi`` (K, N+1, nv), weights (N+1,) [s]."""
    K = phi.shape[0]
    R = np.ascontiguousarray(phi.transpose(1, 2, 0))  # (N+1, nv, K)
    bounds = SampledBounds(R, np.zeros(R.shape[:2]), -limits.effort, limits.effort, t)
    sqrt_w = np.sqrt(weights)[:, None]
    A = (phi * sqrt_w).reshape(K, -1)
    gram = A @ A.T
    return TorqueBounds(bounds, gram, phi, sqrt_w)


def within_torque_limits(tb: TorqueBounds, u_ideal: NDArray[np.float64], beta: NDArray[np.float64]) -> tuple[NDArray[np.float64], float, bool]:
    """β (K,) and err_P [N·m·s^½] for one task whose free projection ``beta`` may exceed the limits.

    ``u_ideal``: (N+1, nv) ũ. Returns the free ``beta`` untouched when it respects
    the limits; else the QP's solution, and whether the limits were active.
    """
    if tb.bounds.worst(beta) is None:
        return beta, float("nan"), False
    K = beta.shape[0]
    y = (u_ideal * tb.sqrt_w).ravel()
    A = (tb.phi * tb.sqrt_w[None]).reshape(K, -1)
    q = -(A @ y)
    # The Gram matrix is singular when synergies are (nearly) dependent; a tiny ridge keeps the QP strictly convex.
    P = tb.gram + 1e-12 * max(float(np.trace(tb.gram)) / K, 1e-300) * np.eye(K)
    res = tb.bounds.solve(P, q, None, None, beta)
    if res.x is None:  # the box |u| <= effort always contains beta = 0, so this is a solver failure
        return beta, float("nan"), False
    r = y - A.T @ res.x
    return res.x, float(np.sqrt(r @ r)), True
