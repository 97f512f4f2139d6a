"""Exponential Runge–Kutta pieces for stiff joint damping: φ-functions, damping modes, the tableau.

Pure kernels (arrays in, arrays out) used by :func:`synergy_pin.dynamics.simulate`
when the joint damping is too stiff for explicit RK4. The scheme itself is
described in :mod:`synergy_pin.dynamics`; this module holds its linear algebra.

The linear part
---------------
Over one step from ``(q_n, v_n)`` the damping is frozen at the step's start
posture: ``ẏ = A y + R(t, y)`` with ``y = (q, v)``,
``A = [[0, I], [0, -L]]``, ``L = M(q_n)⁻¹ B`` and ``B = diag(damping)``; the
remainder ``R = (0, a + L v)`` holds everything else (``a`` is ABA's
acceleration). ``L`` is diagonalisable with real eigenvalues: the generalised
symmetric problem ``B w = λ M w`` gives ``L = W diag(λ) P`` with
``P = W⁻¹ = Wᵀ M`` (:func:`damping_modes`). Every matrix function the scheme
needs is then a scalar function of ``z = -h λ`` per mode, and for the block
matrix ``A``

    φ_k(c h A) (0, g) = (c h W φ_{k+1}(c z) P g,  W φ_k(c z) P g),

because ``(c h A)^m = [[0, c h X^{m-1}], [0, X^m]]`` with ``X = -c h L``.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

__all__ = ["phi_functions", "damping_modes", "HO_STAGES", "HO_NODES", "tableau_weights"]

#: Below this |z| the φ-functions come from their Taylor series (the forward
#: recurrence φ_{k+1} = (φ_k - 1/k!) / z cancels there); above it from exp(z).
_TAYLOR_BELOW = 2.0
#: Taylor terms beyond φ_p's leading one: |z|^20 / 24! < 2e-18 at |z| = 2.
_TAYLOR_TERMS = 20


def phi_functions(z: NDArray[np.float64], order: int) -> NDArray[np.float64]:
    """φ_0 … φ_order of real ``z`` (any shape): (order+1, *z.shape).

    ``φ_0(z) = e^z`` and ``φ_{k+1}(z) = (φ_k(z) - 1/k!) / z``, ``φ_k(0) = 1/k!``
    (so ``φ_k(z) = Σ_m z^m / (m+k)!``). For ``|z| < 2``, φ_order is summed by
    Horner's rule and the lower orders follow from the stable backward recurrence
    ``φ_k = z φ_{k+1} + 1/k!``; elsewhere the forward recurrence from ``exp(z)``
    loses at most a factor ~2 in relative accuracy. Relative error ≲ 1e-15.
    Both branches are evaluated on the whole array (cheaper than masking the
    small arrays of the integrator) and merged.
    """
    z = np.asarray(z, dtype=float)
    small = np.abs(z) < _TAYLOR_BELOW
    big = np.empty((order + 1,) + z.shape)
    zs = np.where(small, 1.0, z)
    big[0] = np.exp(np.minimum(z, 700.0))
    for k in range(order):
        big[k + 1] = (big[k] - 1.0 / math.factorial(k)) / zs
    zt = np.where(small, z, 0.0)
    taylor = np.empty_like(big)
    acc = np.full(z.shape, 1.0 / math.factorial(order + _TAYLOR_TERMS))
    for m in range(_TAYLOR_TERMS - 1, -1, -1):
        acc *= zt
        acc += 1.0 / math.factorial(order + m)
    taylor[order] = acc
    for k in range(order - 1, -1, -1):
        taylor[k] = taylor[k + 1] * zt + 1.0 / math.factorial(k)
    return np.where(small, taylor, big)


def damping_modes(
    M: NDArray[np.float64], damping: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Modes of ``L = M⁻¹ diag(damping)`` for a batch of inertia matrices.

    ``M``: (K, nv, nv) symmetric positive definite [kg·m² | kg]; ``damping``: (nv,)
    [N·m·s/rad | N·s/m]. Returns ``lam`` (K, nv) [1/s], ``W`` and ``P`` (K, nv, nv)
    with ``P = W⁻¹ = Wᵀ M`` and ``L = W diag(lam) P``.

    Through the Cholesky factor ``M = C Cᵀ``: ``S = C⁻¹ B C⁻ᵀ = U diag(lam) Uᵀ``,
    ``W = C⁻ᵀ U``, ``P = Uᵀ Cᵀ``. Undamped joints give ``lam = 0`` modes.
    Raises ``numpy.linalg.LinAlgError`` when some ``M`` is not positive definite.
    """
    C = np.linalg.cholesky(M)
    Ci = np.linalg.inv(C)
    S = np.matmul(Ci * damping, np.swapaxes(Ci, -1, -2))
    lam, U = np.linalg.eigh(S)
    W = np.matmul(np.swapaxes(Ci, -1, -2), U)
    P = np.matmul(np.swapaxes(U, -1, -2), np.swapaxes(C, -1, -2))
    return lam, W, P


# Hochbruck & Ostermann's five-stage exponential Runge–Kutta method of stiff
# order 4 ("Explicit exponential Runge–Kutta methods for semilinear parabolic
# problems", SIAM J. Numer. Anal. 43 (2005) 1069–1090; the same tableau is
# ``hochost4`` in Berland, Skaflestad & Wright's EXPINT package), written for
# Y_i = e^{c_i hA} y_n + h Σ_j a_ij(hA) R(Y_j),  y_{n+1} = e^{hA} y_n + h Σ_i b_i(hA) R(Y_i),
# with coefficients combinations of φ_j(c hA), c ∈ {1/2, 1}:
#   a21 = ½φ1(½)
#   a31 = ½φ1(½) − φ2(½),   a32 = φ2(½)
#   a41 = φ1(1) − 2φ2(1),   a42 = a43 = φ2(1)
#   a52 = a53 = ½φ2(½) − φ3(1) + ¼φ2(1) − ½φ3(½),   a54 = ¼φ2(½) − a52,
#   a51 = ½φ1(½) − 2a52 − a54
#   b1 = φ1(1) − 3φ2(1) + 4φ3(1),   b2 = b3 = 0,   b4 = −φ2(1) + 4φ3(1),   b5 = 4φ2(1) − 8φ3(1).
#: Stage nodes c_1..c_5 (as fractions of the step).
HO_NODES = (0.0, 0.5, 0.5, 1.0, 0.5)
_HALF, _ONE = 0, 1  # index of the scaling c ∈ {1/2, 1}
_A52 = ((_HALF, 2, 0.5), (_ONE, 3, -1.0), (_ONE, 2, 0.25), (_HALF, 3, -0.5))
_A54 = ((_HALF, 2, 0.25),) + tuple((s, j, -k) for s, j, k in _A52)
_A51 = ((_HALF, 1, 0.5),) + tuple((s, j, -2.0 * k) for s, j, k in _A52) + tuple((s, j, -k) for s, j, k in _A54)
#: Row r = stages 2..5 and the step (r = 4); column 0 is the e^{c hA} y_n term
#: (φ_0 at the row's node), columns 1..5 multiply h R(Y_1..Y_5). Entries: (scale, j, coefficient).
HO_STAGES: tuple[tuple[tuple[tuple[int, int, float], ...], ...], ...] = (
    (((_HALF, 0, 1.0),), ((_HALF, 1, 0.5),)),
    (((_HALF, 0, 1.0),), ((_HALF, 1, 0.5), (_HALF, 2, -1.0)), ((_HALF, 2, 1.0),)),
    (((_ONE, 0, 1.0),), ((_ONE, 1, 1.0), (_ONE, 2, -2.0)), ((_ONE, 2, 1.0),), ((_ONE, 2, 1.0),)),
    (((_HALF, 0, 1.0),), _A51, _A52, _A52, _A54),
    (((_ONE, 0, 1.0),), ((_ONE, 1, 1.0), (_ONE, 2, -3.0), (_ONE, 3, 4.0)), (), (),
     ((_ONE, 2, -1.0), (_ONE, 3, 4.0)), ((_ONE, 2, 4.0), (_ONE, 3, -8.0))),
)
_SCALES = (0.5, 1.0)
_PHI_ORDER = 4  # the q-part of φ_3 needs φ_4


def _coefficient_tensor() -> NDArray[np.float64]:
    """(5 rows, 6 columns, 2 scales, 4 orders) coefficients of HO_STAGES."""
    kappa = np.zeros((len(HO_STAGES), 6, len(_SCALES), _PHI_ORDER))
    for r, row in enumerate(HO_STAGES):
        for c, entries in enumerate(row):
            for s, j, k in entries:
                kappa[r, c, s, j] += k
    return kappa


_KAPPA = _coefficient_tensor()


def tableau_weights(lam: NDArray[np.float64], h: float) -> NDArray[np.float64]:
    """Per-mode weights of the five-stage scheme at step ``h`` [s] for modes ``lam`` (K, nv) [1/s].

    Returns (5, 2, 6, K, nv): row r builds stage r+2 (r = 4: the step); along
    the second axis, 0 gives the modal displacement ``P (q - q_n)`` and 1 the
    modal velocity ``P v``; column 0 multiplies the modal velocity ``P v_n`` and
    column c ≥ 1 multiplies ``h P R(Y_c)``. For an operator ``φ_j(c hA)`` the
    velocity weight is ``φ_j(c z)`` and the displacement weight
    ``c h φ_{j+1}(c z)``, with ``z = -h lam``.
    """
    z = -h * np.asarray(lam, dtype=float)
    phi = np.moveaxis(phi_functions(np.multiply.outer(_SCALES, z), _PHI_ORDER), 0, 1)  # (2, 5, K, nv)
    scale = np.asarray(_SCALES).reshape(2, 1, *([1] * z.ndim))
    per_part = np.stack([h * scale * phi[:, 1:], phi[:, :_PHI_ORDER]])  # (2 parts, 2 scales, 4 orders, ...)
    flat = _KAPPA.reshape(-1, len(_SCALES) * _PHI_ORDER)  # (30, 8)
    w = flat @ per_part.reshape(2, len(_SCALES) * _PHI_ORDER, -1)  # (2, 30, K*nv)
    w = w.reshape((2,) + _KAPPA.shape[:2] + z.shape)
    return np.ascontiguousarray(np.moveaxis(w, 0, 1))
