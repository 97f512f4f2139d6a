"""Slow, obvious twins of synergy-pin's fast kernels (Crocoddyl's ``unittest/bindings/factory.py`` idea).

Each function here does one thing the plain way: one signal and one sample
at a time, Pinocchio's single-sample algorithms, ``numpy.linalg.lstsq``,
central finite differences. The tests hold the batched fast paths against
them; ``scripts/benchmark.py`` times the naive RK4 against ``simulate`` and MuJoCo.
Nothing here is imported by the package.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np
import pinocchio as pin
import scipy.linalg
from numpy.typing import NDArray

import synergy_pin as sp

__all__ = [
    "cubic_midpoint",
    "naive_rk4",
    "naive_rnea",
    "naive_exponential",
    "naive_simulate",
    "ReachReference",
    "naive_reach",
    "fd_jacobian",
    "fd_jdot_qdot",
    "fd_path_derivatives",
]


# ------------------------------------------------------------------ dynamics
def cubic_midpoint(u: NDArray[np.float64], n: int) -> NDArray[np.float64]:
    """Value at t_n + h/2 of the Lagrange cubic through the 4 samples nearest that interval.

    ``u``: (N+1, nv). With fewer than 4 samples: the mean of the two neighbours.
    """
    n1 = u.shape[0]
    if n1 < 4:
        return 0.5 * (u[n] + u[n + 1])
    lo = min(max(n - 1, 0), n1 - 4)
    nodes = np.arange(lo, lo + 4)
    tm = n + 0.5
    weights = [np.prod([(tm - m) / (j - m) for m in nodes if m != j]) for j in nodes]
    return sum(w * u[j] for w, j in zip(weights, nodes))


def naive_rk4(
    robot: sp.Robot,
    torques: NDArray[np.float64],
    q0: NDArray[np.float64] | None = None,
    duration: float = 1.0,
    *,
    midpoint: Callable[[NDArray[np.float64], int], NDArray[np.float64]] = cubic_midpoint,
    v0: NDArray[np.float64] | None = None,
    hold: bool = False,
) -> NDArray[np.float64]:
    """Joint trajectories (K, N+1, nv): one signal at a time, plain RK4 around ``pin.aba``.

    ``torques``: (K, N+1, nv) [N·m]; the midpoint stages use ``midpoint(u_k, n)``
    (default: the cubic through the 4 nearest samples, as :func:`synergy_pin.simulate`),
    called for n = 0, 1, ..., N-1 in order for each signal;
    URDF damping enters as ``u - damping * v``, as in :mod:`synergy_pin.dynamics`.
    ``hold=True`` holds sample n over the whole step instead (a zero-order hold,
    like MuJoCo's ``ctrl``; ``midpoint`` is then not called).
    """
    model, data = robot.model, robot.model.createData()
    K, n1, nv = torques.shape
    h = duration / (n1 - 1)
    start = robot.q0 if q0 is None else q0
    out = np.empty((K, n1, nv))

    def f(q: NDArray[np.float64], v: NDArray[np.float64], u: NDArray[np.float64]) -> NDArray[np.float64]:
        return pin.aba(model, data, robot.to_pinocchio(q), v, u - robot.damping * v)

    for k in range(K):
        q, v = start.copy(), (np.zeros(nv) if v0 is None else np.array(v0[k], dtype=float))
        out[k, 0] = q
        for n in range(n1 - 1):
            u0 = torques[k, n]
            u1, um = (u0, u0) if hold else (torques[k, n + 1], midpoint(torques[k], n))
            a1 = f(q, v, u0)
            q2, v2 = q + h / 2 * v, v + h / 2 * a1
            a2 = f(q2, v2, um)
            q3, v3 = q + h / 2 * v2, v + h / 2 * a2
            a3 = f(q3, v3, um)
            q4, v4 = q + h * v3, v + h * a3
            a4 = f(q4, v4, u1)
            q = q + h / 6 * (v + 2 * v2 + 2 * v3 + v4)
            v = v + h / 6 * (a1 + 2 * a2 + 2 * a3 + a4)
            out[k, n + 1] = q
    return out


def naive_rnea(robot: sp.Robot, q: NDArray[np.float64], v: NDArray[np.float64], a: NDArray[np.float64]) -> NDArray[np.float64]:
    """D sample by sample: ``pin.rnea`` plus URDF damping, (..., nv) -> (..., nv)."""
    data = robot.model.createData()
    out = np.empty_like(np.asarray(q, dtype=float))
    for idx in np.ndindex(q.shape[:-1]):
        out[idx] = pin.rnea(robot.model, data, robot.to_pinocchio(q[idx]), v[idx], a[idx]) + robot.damping * v[idx]
    return out



def _phi_blocks(X: NDArray[np.float64], p: int) -> list[NDArray[np.float64]]:
    """φ_0(X) … φ_p(X) of a square matrix, from one exponential of Saad's augmented matrix.

    ``expm([[X, I, 0, …], [0, 0, I, …], …, [0, …, 0]])`` has ``φ_j(X)`` as its j-th block in the top block row.
    """
    n = X.shape[0]
    Z = np.zeros((n * (p + 1), n * (p + 1)))
    Z[:n, :n] = X
    for j in range(p):
        Z[j * n:(j + 1) * n, (j + 1) * n:(j + 2) * n] = np.eye(n)
    E = scipy.linalg.expm(Z)
    return [E[:n, j * n:(j + 1) * n] for j in range(p + 1)]


def naive_exponential(
    robot: sp.Robot,
    torques: NDArray[np.float64],
    q0: NDArray[np.float64] | None = None,
    duration: float = 1.0,
    *,
    v0: NDArray[np.float64] | None = None,
) -> NDArray[np.float64]:
    """Joint trajectories (K, N+1, nv) by Hochbruck & Ostermann's exponential RK, one signal at a time.

    The twin of ``simulate(..., method="exponential")`` written the plain way:
    per step, ``M = pin.crba(q_n)``, ``L = M⁻¹ diag(damping)`` and the full
    2nv × 2nv linear part ``A = [[0, I], [0, -L]]``, whose φ-functions come from
    ``scipy.linalg.expm`` of an augmented matrix (no modes, no φ series); the
    stages call ``pin.aba`` on ``R(y) = (0, ABA(q, v, u - damping v) + L v)``.
    Midpoint torques as :func:`naive_rk4` (cubic).
    """
    model, data = robot.model, robot.model.createData()
    K, n1, nv = torques.shape
    h = duration / (n1 - 1)
    start = robot.q0 if q0 is None else q0
    B = np.diag(robot.damping)
    out = np.empty((K, n1, nv))
    for k in range(K):
        y = np.concatenate([start, np.zeros(nv) if v0 is None else np.asarray(v0[k], dtype=float)])
        out[k, 0] = y[:nv]
        for n in range(n1 - 1):
            q_pin = robot.to_pinocchio(y[:nv])
            M = pin.crba(model, data, q_pin)
            M = np.triu(M) + np.triu(M, 1).T
            L = np.linalg.solve(M, B)
            A = np.block([[np.zeros((nv, nv)), np.eye(nv)], [np.zeros((nv, nv)), -L]])
            e1, p1, p2, p3 = _phi_blocks(h * A, 3)
            eh, q1, q2, q3 = _phi_blocks(0.5 * h * A, 3)  # φ_j(hA/2)
            u0, um, u1 = torques[k, n], cubic_midpoint(torques[k], n), torques[k, n + 1]

            def R(yy: NDArray[np.float64], uu: NDArray[np.float64]) -> NDArray[np.float64]:
                qq, vv = yy[:nv], yy[nv:]
                acc = pin.aba(model, data, robot.to_pinocchio(qq), vv, uu - robot.damping * vv)
                return np.concatenate([np.zeros(nv), acc + L @ vv])

            R1 = R(y, u0)
            R2 = R(eh @ y + h * (0.5 * q1) @ R1, um)
            R3 = R(eh @ y + h * ((0.5 * q1 - q2) @ R1 + q2 @ R2), um)
            R4 = R(e1 @ y + h * ((p1 - 2 * p2) @ R1 + p2 @ (R2 + R3)), u1)
            a52 = 0.5 * q2 - p3 + 0.25 * p2 - 0.5 * q3
            a54 = 0.25 * q2 - a52
            R5 = R(eh @ y + h * ((0.5 * q1 - 2 * a52 - a54) @ R1 + a52 @ (R2 + R3) + a54 @ R4), um)
            y = e1 @ y + h * ((p1 - 3 * p2 + 4 * p3) @ R1 + (-p2 + 4 * p3) @ R4 + (4 * p2 - 8 * p3) @ R5)
            out[k, n + 1] = y[:nv]
    return out


def naive_simulate(
    robot: sp.Robot,
    torques: NDArray[np.float64],
    q0: NDArray[np.float64] | None = None,
    duration: float = 1.0,
    *,
    v0: NDArray[np.float64] | None = None,
) -> NDArray[np.float64]:
    """The twin of ``simulate(..., method="auto")``: :func:`naive_rk4` or :func:`naive_exponential`.

    The choice is the package's own (``integration_method``, tested on its own);
    the twin checks the integration.
    """
    start = robot.q0 if q0 is None else q0
    method = sp.dynamics.integration_method(robot, start, duration, torques.shape[1] - 1)
    twin = naive_exponential if method == "exponential" else naive_rk4
    return twin(robot, torques, start, duration, v0=v0)

# ------------------------------------------------------------------- solver
@dataclass
class ReachReference:
    """The four steps done the obvious way, for one joint target."""

    alpha: NDArray[np.float64]
    q: NDArray[np.float64]
    v: NDArray[np.float64]
    a: NDArray[np.float64]
    torques_ideal: NDArray[np.float64]
    beta: NDArray[np.float64]
    err_interpolation: float
    err_projection: float
    forward_q: NDArray[np.float64] | None
    err_forward: float | None


def naive_reach(syn: sp.SynergySet, q_target: NDArray[np.float64], *, simulate: bool = False) -> ReachReference:
    """Solve one joint-space reach with ``numpy.linalg.lstsq`` and per-sample RNEA.

    1. interpolate: the minimum-norm α with Σ α_k (θ_k(t) − q0) meeting
       [θ(0) − q0, θ̇(0), θ(T) − q0, θ̇(T)] α = [0, 0, qT − q0, 0];
    2. ũ = D(q, q̇, q̈) sample by sample;
    3. β = argmin Σ_n w_n ‖ũ_n − Φ_n β‖² (trapezoidal weights) by lstsq on √w-scaled rows;
    4. optionally simulate Φβ with :func:`naive_simulate`.
    """
    robot, q0 = syn.robot, syn.q0
    th = syn.theta
    K = syn.n_synergies
    C = np.concatenate([(th.q[:, 0] - q0).T, th.v[:, 0].T, (th.q[:, -1] - q0).T, th.v[:, -1].T])
    disp = q_target - q0
    disp[robot.continuous] = robot.difference(q_target, q0)[robot.continuous]  # the short way round
    d = np.concatenate([np.zeros(2 * robot.nv), disp, np.zeros(robot.nv)])
    alpha = np.linalg.lstsq(C, d, rcond=1e-9)[0]
    q = q0 + np.einsum("k,knj->nj", alpha, th.q - q0)
    v = np.einsum("k,knj->nj", alpha, th.v)
    a = np.einsum("k,knj->nj", alpha, th.a)
    res = np.concatenate([robot.difference(q_target, q[-1]), v[-1], q[0] - q0, v[0]])
    u = naive_rnea(robot, q, v, a)
    N = syn.n_steps
    w = np.full(N + 1, syn.duration / N)
    w[[0, -1]] /= 2
    sw = np.sqrt(w)[:, None]
    A = np.stack([(syn.phi[k] * sw).ravel() for k in range(K)], axis=1)
    beta = np.linalg.lstsq(A, (u * sw).ravel(), rcond=None)[0]
    resid = u - np.einsum("k,knj->nj", beta, syn.phi)
    err_p = float(np.sqrt(np.sum(w * np.sum(resid**2, axis=1))))
    fq, err_f = None, None
    if simulate:
        uu = np.einsum("k,knj->nj", beta, syn.phi)[None]
        fq = naive_simulate(robot, uu, q0, syn.duration)[0]
        # final velocity by the fast integrator would need v; compare postures only
        err_f = float(np.linalg.norm(robot.difference(fq[-1], q_target)))
    return ReachReference(alpha, q, v, a, u, beta, float(np.linalg.norm(res)), err_p, fq, err_f)


# ---------------------------------------------------------------- kinematics
def _hand(robot: sp.Robot, q: NDArray[np.float64]) -> NDArray[np.float64]:
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, robot.to_pinocchio(q))
    return data.oMf[robot.ee_frame_id].translation.copy()


def fd_jacobian(robot: sp.Robot, q: NDArray[np.float64], eps: float = 1e-6) -> NDArray[np.float64]:
    """Hand Jacobian (3, nv) [m/rad] by central differences of the hand position."""
    J = np.empty((3, robot.nv))
    for j in range(robot.nv):
        dq = np.zeros(robot.nv)
        dq[j] = eps
        J[:, j] = (_hand(robot, q + dq) - _hand(robot, q - dq)) / (2 * eps)
    return J


def fd_jdot_qdot(robot: sp.Robot, q: NDArray[np.float64], v: NDArray[np.float64], eps: float = 1e-5) -> NDArray[np.float64]:
    """``J̇(q, v) v`` (3,) [m/s²]: the hand acceleration at zero joint acceleration,
    as the second central difference of the hand position along ``q + s v``."""
    return (_hand(robot, q + eps * v) - 2 * _hand(robot, q) + _hand(robot, q - eps * v)) / eps**2


def fd_path_derivatives(s: NDArray[np.float64], q: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """First and second derivatives (S+1, nv) of knots ``q`` (S+1, nv) in ``s`` by ``numpy.gradient`` (2nd order)."""
    dq = np.gradient(q, s, axis=0, edge_order=2)
    ddq = np.gradient(dq, s, axis=0, edge_order=2)
    return dq, ddq
