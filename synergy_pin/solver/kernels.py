"""Numerical kernels of the reach solver (arrays in, arrays out).

Notation: K dynamic responses θ_k with velocities θ̇_k and accelerations θ̈_k,
sampled on N+1 points, each (K, N+1, nv); synergies φ_k = D(θ_k), (K, N+1, nv);
M tasks at once; combinators ``alpha`` (M, K) over the responses and ``beta``
(M, K) over the synergies.

Interpolation conditions are *rows* (see :mod:`synergy_pin.tasks.conditions`):
``(n, "q")`` asks the interpolant's posture at sample ``n`` to take a value,
``(n, "v")`` its velocity.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg
from numpy.typing import NDArray

from ..exceptions import InvalidInputError
from ..tasks.conditions import POINT_TO_POINT, Row

__all__ = [
    "constraint_matrix",
    "Interpolator",
    "Projector",
    "combine",
    "combine_about",
]


def constraint_matrix(
    theta_q: NDArray[np.float64],
    theta_v: NDArray[np.float64],
    q0: NDArray[np.float64],
    rows: tuple[Row, ...] = POINT_TO_POINT,
) -> NDArray[np.float64]:
    """Linear conditions on the interpolant: (len(rows) nv, K).

    A ``(n, "q")`` row block is θ(t_n) - q0, a ``(n, "v")`` block is θ̇(t_n); with
    the default rows: θ(0)-q0, θ̇(0), θ(T)-q0, θ̇(T).
    """
    blocks = []
    for n, quantity in rows:
        if quantity == "q":
            blocks.append((theta_q[:, n] - q0).T)
        elif quantity == "v":
            blocks.append(theta_v[:, n].T)
        else:
            raise InvalidInputError(f"unknown interpolation row quantity {quantity!r}; use 'q' or 'v'")
    return np.concatenate(blocks, axis=0)


@dataclass(frozen=True)
class Interpolator:
    """Minimum-norm least-squares combinators ``a`` meeting the boundary constraints.

    Responses are combined as displacements from the start posture,
    ``q(t) = q0 + Σ_k a_k (θ_k(t) - q0)``: the paper's Θa written in joint
    coordinates centred at q0. In raw coordinates the start constraint
    ``Σ_k a_k θ_k(0) = q0`` reads ``(Σa - 1) q0 = 0``: it forces Σa = 1 when
    q0 ≠ 0 and nothing when q0 = 0, so the minimum-norm ``a`` (and every error)
    would jump with where the URDF puts each joint's zero. Centred coordinates
    give the same answer for every description of the same body.

    ``C``: (R nv, K) from :func:`constraint_matrix`; ``pinv``: (K, R nv) its pseudo-inverse.

    Singular values below ``rtol`` times the largest are dropped: responses
    that end at rest leave final-velocity rows of size ~1e-10 that would
    otherwise be inverted into combinators of size ~1e10.
    """

    C: NDArray[np.float64]
    pinv: NDArray[np.float64]

    @classmethod
    def build(
        cls,
        theta_q: NDArray[np.float64],
        theta_v: NDArray[np.float64],
        q0: NDArray[np.float64],
        rows: tuple[Row, ...] = POINT_TO_POINT,
        rtol: float = 1e-9,
    ) -> "Interpolator":
        C = constraint_matrix(theta_q, theta_v, q0, rows)
        return cls(C, scipy.linalg.pinv(C, atol=0.0, rtol=rtol))

    def solve(self, rhs: NDArray[np.float64]) -> NDArray[np.float64]:
        """``alpha`` (M, K) for right-hand sides (M, R nv): per row block, qT - q0 or a velocity."""
        return (self.pinv @ np.ascontiguousarray(rhs.T)).T


def combine(c: NDArray[np.float64], theta: NDArray[np.float64]) -> NDArray[np.float64]:
    """Σ_k c_k θ_k: (M, K) combinators times (K, ...) responses or synergies -> (M, ...)."""
    K = theta.shape[0]
    return (c @ theta.reshape(K, -1)).reshape((c.shape[0],) + theta.shape[1:])


def combine_about(alpha: NDArray[np.float64], theta_q: NDArray[np.float64], q0: NDArray[np.float64]) -> NDArray[np.float64]:
    """q0 + Σ_k α_k (θ_k - q0) without forming θ - q0: (M, K), (K, N+1, nv) -> (M, N+1, nv)."""
    return combine(alpha, theta_q) + (1.0 - alpha.sum(axis=1))[:, None, None] * q0


@dataclass(frozen=True)
class Projector:
    """Least-squares projection of torques onto span(Φ) in the L2([0, T]) norm.

    With trapezoidal weights w (N+1,), ``b = argmin ∫ ||ũ - Φb||² dt`` is an
    ordinary least-squares problem on rows scaled by √w.
    ``coef`` maps the coordinates ``Uᵀy`` to ``beta``. We factor the scaled
    Φ once by a thin SVD (singular values below ``rtol · s_max`` dropped).

    With a ``metric`` W (nv, nv), the norm is ``∫ ||W (ũ - Φb)||² dt`` instead
    (e.g. W = M(q0)⁻¹: torque errors counted by the accelerations they cause).
    """

    sqrt_w: NDArray[np.float64]  # (N+1, 1)
    U: NDArray[np.float64]  # (L, r), L = (N+1) nv
    coef: NDArray[np.float64]  # (K, r): beta = coef @ (U.T y)
    metric: NDArray[np.float64] | None = None  # (nv, nv)

    @classmethod
    def build(
        cls, phi: NDArray[np.float64], weights: NDArray[np.float64], rtol: float | None = None,
        metric: NDArray[np.float64] | None = None,
    ) -> "Projector":
        K = phi.shape[0]
        sqrt_w = np.sqrt(weights)[:, None]
        X = phi if metric is None else phi @ metric.T
        A = (X * sqrt_w).reshape(K, -1).T  # (L, K)
        U, s, Vt = scipy.linalg.svd(A, full_matrices=False)
        tol = (rtol if rtol is not None else max(A.shape) * np.finfo(float).eps) * (s[0] if s.size else 0.0)
        r = int(np.sum(s > tol))
        return cls(sqrt_w, np.ascontiguousarray(U[:, :r]), (Vt[:r].T / s[:r]), metric)

    def project(self, u: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """``beta`` (M, K) and ``err_P`` (M,) [N·m·s^½] for torques u (M, N+1, nv).

        ``err_P = sqrt(∫ ||ũ - Φb||² dt)`` (in the metric, when there is one). By
        orthogonality it equals ``sqrt(||y||² - ||Uᵀy||²)``; that saves a second
        pass over U. The difference carries an absolute error of a few ε·||y||², so
        residuals below 1e-5 of ||y|| (where that could exceed 1e-5 relative) are
        recomputed explicitly as ``||y - U Uᵀ y||``.
        """
        beta, err, _ = self.project_with_norm(u)
        return beta, err

    def project_with_norm(self, u: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """:meth:`project`, and ``sqrt(∫ ||ũ||² dt)`` (M,) in the same metric (for relative errors)."""
        M = u.shape[0]
        x = u if self.metric is None else u @ self.metric.T
        y = (x * self.sqrt_w).reshape(M, -1)  # (M, L)
        c = y @ self.U  # (M, r)
        yy = np.einsum("ij,ij->i", y, y)
        err2 = yy - np.einsum("ij,ij->i", c, c)
        small = err2 < 1e-10 * yy
        err = np.sqrt(np.maximum(err2, 0.0))
        if np.any(small):
            ys, cs = y[small], c[small]
            err[small] = np.linalg.norm(ys - cs @ self.U.T, axis=1)
        return c @ self.coef.T, err, np.sqrt(yy)
