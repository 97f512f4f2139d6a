"""The exponential integrator's linear algebra: φ-functions and damping modes against exact values."""

from __future__ import annotations

import math
from decimal import Decimal, localcontext

import numpy as np

from synergy_pin.expint import HO_NODES, damping_modes, phi_functions, tableau_weights


def _phi_exact(z: float, k: int) -> float:
    """φ_k(z) = (e^z - Σ_{m<k} z^m/m!) / z^k in 120-digit decimal arithmetic."""
    if z == 0.0:
        return 1.0 / math.factorial(k)
    with localcontext() as ctx:
        ctx.prec = 120
        x = Decimal(z)
        return float((x.exp() - sum(x**m / math.factorial(m) for m in range(k))) / x**k)


def test_phi_functions_match_exact_values() -> None:
    z = np.concatenate([-np.logspace(-12, 7, 60), np.logspace(-12, 2.5, 30), [0.0, -2.0, 2.0, -1.999999, 1.999999]])
    phi = phi_functions(z, 4)
    assert phi.shape == (5, z.size)
    np.testing.assert_allclose(phi[0], np.exp(z), rtol=1e-15, atol=0)
    for k in range(1, 5):
        exact = np.array([_phi_exact(x, k) for x in z])
        np.testing.assert_allclose(phi[k], exact, rtol=4e-15, atol=0, err_msg=f"phi_{k}")


def test_damping_modes_diagonalise_the_damping() -> None:
    rng = np.random.default_rng(5)
    X = rng.normal(size=(7, 4, 4))
    M = X @ X.transpose(0, 2, 1) + 0.1 * np.eye(4)
    b = np.array([2.0, 0.0, 0.5, 30.0])  # one undamped joint
    lam, W, P = damping_modes(M, b)
    np.testing.assert_allclose(W @ P, np.broadcast_to(np.eye(4), (7, 4, 4)), atol=1e-12)
    L = np.linalg.solve(M, np.broadcast_to(np.diag(b), (7, 4, 4)))
    np.testing.assert_allclose((W * lam[:, None, :]) @ P, L, atol=1e-9 * np.abs(L).max())
    assert np.all(lam > -1e-12) and np.all(np.sum(lam < 1e-9, axis=1) == 1)


def test_tableau_reduces_to_a_runge_kutta_method_without_damping() -> None:
    """At λ = 0 every φ_j is 1/j!: the stage velocity weights must sum to the node (consistency)."""
    h = 0.01
    w = tableau_weights(np.zeros((1, 1)), h)[..., 0, 0]  # (5, 2, 6)
    nodes = list(HO_NODES[1:]) + [1.0]
    for r, c in enumerate(nodes):
        assert w[r, 1, 0] == 1.0  # e^{0} v_n
        assert math.isclose(w[r, 1, 1:].sum(), c, rel_tol=1e-14)  # Σ_j a_rj(0) = c_r
        assert math.isclose(w[r, 0, 0], c * h, rel_tol=1e-14)  # q moves by c h v_n
        assert math.isclose(w[r, 0, 1:].sum(), c * c * h / 2, rel_tol=1e-14)  # and c² h²/2 a
