"""How a simulated reach moves when its mix β moves: the variational equations on a coarse grid of knots.

Refinement needs ``S = ∂x(t)/∂β`` along each simulated reach (the residual's
Jacobian and the joint-limit rows of each step). Finite differences cost K
simulations of the whole reach per Jacobian. Here S comes from the dynamics
linearised along the reach instead::

    d/dt [δq; δv] = [[0, I], [∂a/∂q, ∂a/∂v]] [δq; δv] + M(q)⁻¹ Φ(t),      δq(0) = δv(0) = 0,

(``a = ABA(q, v, u − B v)``, B the URDF damping, Φ(t) the synergies, one
column per β_k), integrated by classical RK4 on a grid of *knots* much coarser
than the reach's own: the Jacobians (``pin.computeABADerivatives``) are taken at
the knots only, the stage at an interval's midpoint uses their average, and S
between knots is interpolated linearly. The arm's Jacobian changes on the
time scale of the movement, so knots every T/20 (50 ms for a 1 s reach)
give S to ~1e-3 relative on ur5 (5e-4 to 4e-3 from 10 to 100 ms, measured
against finite differences); refinement only needs a few per cent, since each
step's own simulation measures the true residual and a step that fails falls
back to finite differences.

Cost: one ABA derivative per knot and reach (21 by default, ~20 µs each on a
6-DOF arm) and a few batched matrix products per knot, against K whole-reach
simulations: on ur5 with 17 synergies 0.7 ms instead of 1.7 ms per reach at
N = 100 steps and instead of 16 ms at N = 1000 (compiled engine).

Where the linear model is stiff on the coarse grid (``H ρ > STIFF``, ρ a bound
on the spectral radius of the linearised dynamics and H the knot spacing: light
wrist links, strong joint damping on light links, fast motions),
:func:`coarse_sensitivities` says so per reach; :func:`model_sensitivities`
then tries grids twice and four times as fine, down to every sample (panda's
light wrist needs knots every 20 ms: ρ ≈ 17 /s by the bound, 7 /s in fact), and
refinement measures by finite differences only the reaches no grid resolves.

The kernel repeats what :func:`synergy_pin.control.linearize` does (one
``computeABADerivatives`` per sample) because the solver sits below the control
layer (docs/architecture.md).
"""

from __future__ import annotations

import weakref
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..compiled import variational_runner
from ..control.linearization import aba_jacobians
from ..robot import Robot
from ..trajectory import midpoint_samples

__all__ = ["KNOTS", "STIFF", "knot_grid", "coarse_sensitivities", "model_sensitivities", "interpolate_knots"]

#: Knot intervals over the reach (knots every T/KNOTS; fewer when the reach has fewer steps).
KNOTS = 20
#: Largest H·ρ (knot spacing times the bound on the linearised dynamics' spectral radius) the model is used at.
STIFF = 0.5


def knot_grid(n_steps: int, knots: int = KNOTS) -> NDArray[np.intp]:
    """Knot sample indices (J,): every ``round(N / knots)``-th sample of 0 … N, and N itself."""
    stride = max(1, int(round(n_steps / knots)))
    k = np.arange(0, n_steps + 1, stride, dtype=np.intp)
    return k if k[-1] == n_steps else np.append(k, np.intp(n_steps))


#: The last synergies' inputs at the knots: (a weak reference to Φ, the knots, Φ at the knots, at the midpoints).
_INPUTS: list[tuple[Any, NDArray[np.intp], NDArray[np.float64], NDArray[np.float64]]] = []


def _inputs(phi: NDArray[np.float64], knots: NDArray[np.intp]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Φ at the knots and at the knot intervals' midpoints, (J, nv, K) and (J-1, nv, K); kept for the last Φ.

    A midpoint is a sample, or halfway between two, where the simulation's own cubic rule gives Φ
    (linear interpolation would err by ~h²Φ''/8, 1e-4 relative at h = 10 ms).
    """
    if _INPUTS and _INPUTS[0][0]() is phi and np.array_equal(_INPUTS[0][1], knots):
        return _INPUTS[0][2], _INPUTS[0][3]
    n1 = phi.shape[1]
    pk = np.ascontiguousarray(phi.transpose(1, 2, 0))  # (N+1, nv, K)
    pm = midpoint_samples(pk)  # (N, nv, K): Φ halfway between samples
    a, b = knots[:-1], knots[1:]
    p_mid = np.where(((b - a) % 2 == 0)[:, None, None], pk[(a + b) // 2], pm[np.minimum((a + b) // 2, n1 - 2)])
    p_knot = np.ascontiguousarray(pk[knots])
    _INPUTS[:] = [(weakref.ref(phi), knots.copy(), p_knot, p_mid)]
    return p_knot, p_mid


def coarse_sensitivities(
    robot: Robot,
    phi: NDArray[np.float64],
    q: NDArray[np.float64],
    v: NDArray[np.float64],
    u: NDArray[np.float64],
    duration: float,
    knots: NDArray[np.intp],
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_]]:
    """∂q/∂β and ∂q̇/∂β at the knots of M simulated reaches, and whether the model is usable for each.

    ``phi``: (K, N+1, nv) the synergies [N·m]; ``q``, ``v``: (M, N+1, nv) the simulated paths
    [rad | m, rad/s | m/s]; ``u``: (M, N+1, nv) their actuation [N·m] (tonic part included);
    ``duration``: T [s]; ``knots``: (J,) sample indices (:func:`knot_grid`).
    Returns ``Sq``, ``Sv`` (M, J, nv, K) [rad | m per unit of β, and per second] and ``ok`` (M,):
    False where H·ρ > :data:`STIFF` on some interval (the coarse RK4 would be inaccurate there).
    """
    K, n1, nv = phi.shape
    h = duration / (n1 - 1)
    Aq, Av, Mi = aba_jacobians(robot, q, v, u, knots)
    H = np.diff(knots).astype(float) * h  # (J-1,) knot intervals [s]
    # ρ(A) ≤ sqrt(‖∂a/∂q‖∞) + ‖∂a/∂v‖∞ (the ∞-norm of A after scaling the velocity block by sqrt(‖∂a/∂q‖∞))
    rho = np.sqrt(np.abs(Aq).sum(axis=-1).max(axis=-1)) + np.abs(Av).sum(axis=-1).max(axis=-1)  # (M, J)
    ok = np.all(np.maximum(rho[:, :-1], rho[:, 1:]) * H[None, :] <= STIFF, axis=1)
    p_knot, p_mid = _inputs(phi, knots)
    L = np.concatenate([Aq, Av], axis=-1)  # (M, J, nv, 2nv): the lower block row of A = [[0, I], [∂a/∂q, ∂a/∂v]]
    Bk = Mi @ p_knot[None]  # (M, J, nv, K): the input M⁻¹Φ at the knots
    bm = 0.5 * (Mi[:, :-1] + Mi[:, 1:]) @ p_mid[None]
    lib = variational_runner(robot)
    S = _propagate(L, Bk, bm, H) if lib is None else lib.propagate(L, Bk, bm, H, robot.n_threads)
    return S[:, :, :nv], S[:, :, nv:], ok


def _propagate(L: NDArray[np.float64], Bk: NDArray[np.float64], bm: NDArray[np.float64], H: NDArray[np.float64]
               ) -> NDArray[np.float64]:
    """S (M, J, 2nv, K) at the knots: one classical RK4 step of ``y' = A(t) y + b(t)`` per knot interval, from
    y = 0 (numpy; :mod:`synergy_pin.compiled.variational` is the same in C). ``L`` (M, J, nv, 2nv) the lower
    block row of A at the knots, ``Bk`` (M, J, nv, K) the input at the knots, ``bm`` (M, J-1, nv, K) at the
    intervals' midpoints, ``H`` (J-1,) the intervals [s]."""
    M, J, nv, _ = L.shape
    K = Bk.shape[-1]
    n = 2 * nv
    L0, L1, Lm = L[:, :-1], L[:, 1:], 0.5 * (L[:, :-1] + L[:, 1:])
    b0, b1 = Bk[:, :-1], Bk[:, 1:]
    Hc = H[None, :, None, None]

    def f(Lx: NDArray[np.float64], X: NDArray[np.float64], bx: NDArray[np.float64] | None) -> NDArray[np.float64]:
        """A X (+ [0; b]) for X (..., 2nv, c), using A's structure: its top block row is [0, I]."""
        lower = Lx @ X
        if bx is not None:
            lower += bx
        return np.concatenate([X[..., nv:, :], lower], axis=-2)

    # One classical RK4 step of y' = A(t) y + b(t) over each interval is affine, y⁺ = T y + G: its four
    # stages applied to the identity (T) and to y = 0 with the input (G), for every interval at once.
    X0 = np.zeros((M, J - 1, n, n + K))
    X0[..., :, :n] = np.eye(n)
    Z = np.zeros((M, J - 1, nv, n))
    bz = [np.concatenate([Z, bx], axis=-1) for bx in (bm, b1)]
    # The first stage at X0 = [I | 0] needs no product: A X0 + [0; b0] = [[0, I, 0], [∂a/∂q, ∂a/∂v, b0]].
    k1 = np.zeros(X0.shape)
    k1[..., :nv, nv:n] = np.eye(nv)
    k1[..., nv:, :n] = L0
    k1[..., nv:, n:] = b0
    k2 = f(Lm, X0 + 0.5 * Hc * k1, bz[0])
    k3 = f(Lm, X0 + 0.5 * Hc * k2, bz[0])
    k4 = f(L1, X0 + Hc * k3, bz[1])
    TG = X0 + Hc / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    T, G = TG[..., :n], TG[..., n:]  # (M, J-1, 2nv, 2nv), (M, J-1, 2nv, K)
    S = np.zeros((M, J, n, K))
    for j in range(J - 1):
        nxt = S[:, j + 1]
        np.matmul(T[:, j], S[:, j], out=nxt)
        nxt += G[:, j]
    return S


def model_sensitivities(
    robot: Robot,
    phi: NDArray[np.float64],
    q: NDArray[np.float64],
    v: NDArray[np.float64],
    u: NDArray[np.float64],
    duration: float,
    n_steps: int,
) -> list[tuple[NDArray[np.float64], NDArray[np.float64]] | None]:
    """Each of M reaches' ``Sq``, ``Sv`` (N+1, nv, K) at every sample, from the variational equations on the
    coarsest knot grid its model is usable on; ``None`` where none is (refinement then measures them).

    The grids are :data:`KNOTS` intervals, then twice and four times as many, down to every sample: a reach
    whose arm is faster than the default knots resolve (H·ρ > :data:`STIFF`, e.g. light wrist links) takes
    the first grid that resolves it, still far cheaper than K simulations of the reach. Arguments as
    :func:`coarse_sensitivities` (``n_steps``: N).
    """
    out: list[tuple[NDArray[np.float64], NDArray[np.float64]] | None] = [None] * q.shape[0]
    todo = np.arange(q.shape[0])
    count = KNOTS
    lib = variational_runner(robot)
    while todo.size:
        knots = knot_grid(n_steps, count)
        Sqk, Svk, ok = coarse_sensitivities(robot, phi, q[todo], v[todo], u[todo], duration, knots)
        rows = np.flatnonzero(ok)
        if lib is not None and rows.size:
            j, w, _ = _weights(knots, n_steps)
            Sq_all, Sv_all = lib.interpolate(np.concatenate([Sqk[rows], Svk[rows]], axis=2), j, w, robot.n_threads)
            for k, row in enumerate(rows):
                out[int(todo[row])] = (Sq_all[k], Sv_all[k])
        else:
            for row in rows:
                Sq, Sv = interpolate_knots(np.stack([Sqk[row], Svk[row]], axis=1), knots, n_steps).transpose(1, 0, 2, 3)
                out[int(todo[row])] = (Sq, Sv)
        todo = todo[~ok]
        if knots.shape[0] == n_steps + 1:
            break  # every sample is a knot: no finer grid
        count *= 2
    return out


def interpolate_knots(S: NDArray[np.float64], knots: NDArray[np.intp], n_steps: int) -> NDArray[np.float64]:
    """Values (J, ...) at the knots, linearly interpolated to every sample: (N+1, ...)."""
    j, w, w1 = _weights(knots, n_steps)
    shape = (-1,) + (1,) * (S.ndim - 1)
    out: NDArray[np.float64] = w1.reshape(shape) * S[j] + w.reshape(shape) * S[j + 1]
    return out


#: The last knot grid's interpolation: (knots, N, the interval of each sample, its weight w, 1 − w).
_WEIGHTS: list[tuple[NDArray[np.intp], int, NDArray[np.intp], NDArray[np.float64], NDArray[np.float64]]] = []


def _weights(knots: NDArray[np.intp], n_steps: int) -> tuple[NDArray[np.intp], NDArray[np.float64], NDArray[np.float64]]:
    """Each sample's knot interval j (N+1,) and linear weights w, 1 − w (N+1,), kept for the last grid."""
    last = _WEIGHTS[0] if _WEIGHTS else None  # one read: another thread may replace the entry
    if last is not None and last[1] == n_steps and np.array_equal(last[0], knots):
        return last[2], last[3], last[4]
    n = np.arange(n_steps + 1)
    j = np.clip(np.searchsorted(knots, n, side="right") - 1, 0, knots.shape[0] - 2)
    w = (n - knots[j]) / (knots[j + 1] - knots[j])
    w1 = 1.0 - w
    for a in (j, w, w1):
        a.setflags(write=False)
    _WEIGHTS[:] = [(knots.copy(), n_steps, j, w, w1)]
    return j, w, w1
