"""Step 3 within the torque limits: the projection as a QP when the free mix exceeds them.

``β = argmin ∫‖ũ − Φβ‖² dt`` subject to ``|Φ(t_n) β| ≤ effort`` at every sample
is a QP in β with the Gram matrix of the synergies,
``P = ∫ΦᵀΦ dt``, ``q = −∫Φᵀũ dt`` (trapezoidal weights). A mix that already
respects the limits is the QP's solution too and is kept as is, so unbounded
or inactive limits cost nothing.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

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
    metric: NDArray[np.float64] | None = None


def torque_bounds(
    phi: NDArray[np.float64], weights: NDArray[np.float64], limits: TorqueLimits, t: NDArray[np.float64],
    metric: NDArray[np.float64] | None = None,
) -> TorqueBounds:
    """Bounds and Gram matrix for synergies ``phi`` (K, N+1, nv), weights (N+1,) [s], in the projection's ``metric``."""
    K = phi.shape[0]
    R = np.ascontiguousarray(phi.transpose(1, 2, 0))  # (N+1, nv, K)
    bounds = SampledBounds(R, np.zeros(R.shape[:2]), -limits.effort, limits.effort, t)
    sqrt_w = np.sqrt(weights)[:, None]
    X = phi if metric is None else phi @ metric.T
    A = (X * sqrt_w).reshape(K, -1)
    gram = A @ A.T
    return TorqueBounds(bounds, gram, phi, sqrt_w, metric)


def within_torque_limits(
    tb: TorqueBounds, u_ideal: NDArray[np.float64], beta: NDArray[np.float64], offset: NDArray[np.float64] | None = None
) -> tuple[NDArray[np.float64], float, bool]:
    """β (K,) and err_P [N·m·s^½] for one task whose free projection ``beta`` may exceed the limits.

    ``u_ideal``: (N+1, nv) the torque Φβ approximates (ũ, or its phasic part ũ − τ_tonic);
    ``offset``: (N+1, nv) the torque added to Φβ (τ_tonic), so the limits bound
    ``offset + Φβ``. Returns the free ``beta`` untouched when it respects the
    limits; else the QP's solution (in the projection's metric), its residual
    in that metric, and whether the limits were active.
    """
    bounds = tb.bounds if offset is None else replace(tb.bounds, c=np.asarray(offset, dtype=float))
    if bounds.worst(beta) is None:
        return beta, float("nan"), False
    K = beta.shape[0]
    x = u_ideal if tb.metric is None else u_ideal @ tb.metric.T
    X = tb.phi if tb.metric is None else tb.phi @ tb.metric.T
    y = (x * tb.sqrt_w).ravel()
    A = (X * tb.sqrt_w[None]).reshape(K, -1)
    q = -(A @ y)
    # The Gram matrix is singular when synergies are (nearly) dependent; a tiny ridge keeps the QP strictly convex.
    P = tb.gram + 1e-12 * max(float(np.trace(tb.gram)) / K, 1e-300) * np.eye(K)
    res = bounds.solve(P, q, None, None, beta)
    if res.x is None:  # the box |u| <= effort always contains beta = 0, so this is a solver failure
        return beta, float("nan"), False
    r = y - A.T @ res.x
    return res.x, float(np.sqrt(r @ r)), True
