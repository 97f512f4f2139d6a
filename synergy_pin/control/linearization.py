"""The arm's dynamics linearised along planned trajectories, and its one-step (ZOH) discretisation.

State ``x = (q, v)`` (2 nv) in joint coordinates (:mod:`synergy_pin.robot.chart`),
input ``u`` (nv) the joint torque. The continuous dynamics are those
:mod:`synergy_pin.dynamics` integrates::

    q̇ = v,   v̇ = a(q, v, u) = ABA(q, v, u − B v)        (B = diag(damping))

so about a sample ``(q, v, u)`` of a plan and its feedforward torque::

    A_c = [[0, I], [∂a/∂q, ∂a/∂v]],   B_c = [[0], [M⁻¹]],   ∂a/∂v = ∂ABA/∂v − M⁻¹ B,

with ``∂ABA/∂q``, ``∂ABA/∂v`` and ``M⁻¹`` from ``pinocchio.computeABADerivatives``
(its derivatives are taken in the tangent space, which for our joints, all on
R or SO(2), is the joint coordinate itself, unwrapped angles included).

Discretisation (:func:`step_matrices`)
--------------------------------------
The controller holds its feedback torque over each step of ``h = T/N`` (a
zero-order hold at the controller's rate), and the closed-loop simulation
(:mod:`synergy_pin.control.closed_loop`) integrates the arm over that step with
``s`` classical RK4 sub-steps. For a linear system with frozen ``A_c`` and an
input held over the step, one RK4 step of length ``η = h/s`` is *exactly*::

    x⁺ = T4(ηA) x + η (I + ηA/2 + (ηA)²/6 + (ηA)³/24) B u,   T4(Z) = I + Z + Z²/2 + Z³/6 + Z⁴/24,

so ``Φ = T4(ηA)^s`` and ``Γ = (I + T4 + … + T4^{s−1}) G4`` are the exact
one-step matrices of the integrator the arm is simulated with, for the
Jacobian frozen over the step. Freezing it (instead of differentiating every
RK4 stage, as :func:`synergy_pin.solver.refine.variational_sensitivities`
does) costs one Jacobian per step instead of four, and errs by O(h² ‖Ȧ_c‖)
relative: ~1e-6 at h = 1 ms for motions on the scale of 0.1 s. The gains only
need a few per cent.

Cheaper still, the Jacobians are evaluated on a coarser grid of *knots*
(every ``stride``-th sample and the last one, :func:`knot_samples`): Φ and Γ
are formed at the knots and interpolated linearly to each step's midpoint
``t_n + h/2`` (where a frozen Jacobian is second-order accurate). The plan's
Jacobian changes on the time scale of the movement, so a knot every 10 ms
changes the gains by ~1e-3 relative (scripts/feedback_study.py measures the
landing against ``stride = 1``).

Why not an exact exponential ``e^{A_c h}``: scipy's batched ``expm`` costs
~0.4 ms per 14 × 14 matrix here (a Python loop inside), 20x the Jacobian
itself; the RK4 polynomial is what the simulated arm actually does, and it is
four matrix products batched over all plans and knots.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from ..compiled import derivatives_runner
from ..exceptions import InvalidInputError
from ..kinematics import scratch_data
from ..robot import Robot

__all__ = [
    "Linearization",
    "knot_samples",
    "linearize",
    "step_matrices",
    "interpolate_knots",
    "growth_rate",
    "held_posture_growth_rate",
]


@dataclass(frozen=True)
class Linearization:
    """Continuous-time Jacobians of M plans at J knot samples.

    - ``knots``: (J,) sample indices n_j into the plan's grid (0 … N, increasing, last = N);
    - ``dadq``: (M, J, nv, nv) ∂a/∂q [1/s²]; ``dadv``: (M, J, nv, nv) ∂a/∂v [1/s], damping included;
    - ``minv``: (M, J, nv, nv) M(q)⁻¹ [1/(kg·m²)], the input matrix of the accelerations;
    - ``mass``: (M, J, nv, nv) M(q) [kg·m²], the inertia metric of the tracking costs.
    """

    knots: NDArray[np.intp]
    dadq: NDArray[np.float64]
    dadv: NDArray[np.float64]
    minv: NDArray[np.float64]
    mass: NDArray[np.float64]

    @property
    def nv(self) -> int:
        return int(self.dadq.shape[-1])

    def a_continuous(self) -> NDArray[np.float64]:
        """A_c (M, J, 2nv, 2nv) of ``ẋ = A_c x + B_c u``."""
        M, J, nv, _ = self.dadq.shape
        A = np.zeros((M, J, 2 * nv, 2 * nv))
        A[..., :nv, nv:] = np.eye(nv)
        A[..., nv:, :nv] = self.dadq
        A[..., nv:, nv:] = self.dadv
        return A

    def b_continuous(self) -> NDArray[np.float64]:
        """B_c (M, J, 2nv, nv)."""
        M, J, nv, _ = self.minv.shape
        B = np.zeros((M, J, 2 * nv, nv))
        B[..., nv:, :] = self.minv
        return B


def knot_samples(n_steps: int, stride: int) -> NDArray[np.intp]:
    """Knot sample indices (J,): 0, stride, 2·stride, … and N (always), for N = ``n_steps``."""
    if stride < 1:
        raise InvalidInputError(f"the linearisation stride must be a whole number of steps >= 1, got {stride}")
    k = np.arange(0, n_steps + 1, stride, dtype=np.intp)
    return k if k[-1] == n_steps else np.append(k, np.intp(n_steps))


def aba_jacobians(
    robot: Robot, q: NDArray[np.float64], v: NDArray[np.float64], u: NDArray[np.float64], knots: NDArray[np.intp]
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """∂a/∂q, ∂a/∂v (the URDF damping included) and M⁻¹, each (M, J, nv, nv), of the damped forward dynamics
    at the samples ``knots`` (J,) of M paths ``q``, ``v``, ``u`` (M, N+1, nv) [rad | m, rad/s | m/s, N·m | N].

    All states in one call of the compiled derivatives (:func:`~synergy_pin.compiled.derivatives_runner`, ~3 µs
    each on a 6-DOF arm) where the compiled engine is in use; else one ``pin.computeABADerivatives`` per path
    and knot (Pinocchio 4.1 has no batched version; ~11 µs each with its copies). Shared by the feedback's
    linearisation and refinement's sensitivities.
    """
    M, _, nv = q.shape
    J = knots.shape[0]
    lib = derivatives_runner(robot)
    if lib is not None:
        qk, vk, uk = (np.ascontiguousarray(x[:, knots]).reshape(M * J, nv) for x in (q, v, u))
        dq, dv, mi = lib.batch(qk, vk, uk, n_threads=robot.n_threads)
        return dq.reshape(M, J, nv, nv), dv.reshape(M, J, nv, nv), mi.reshape(M, J, nv, nv)
    model, data = robot.model, scratch_data(robot.model)
    qp = robot.to_pinocchio(np.ascontiguousarray(q[:, knots]))
    vk = np.ascontiguousarray(v[:, knots])
    damp = robot.damping
    tau = np.ascontiguousarray(u[:, knots] - damp * vk)
    dq = np.empty((M, J, nv, nv))
    dv = np.empty((M, J, nv, nv))
    mi = np.empty((M, J, nv, nv))
    for m in range(M):
        for j in range(J):
            pin.computeABADerivatives(model, data, qp[m, j], vk[m, j], tau[m, j])
            dq[m, j] = data.ddq_dq
            dv[m, j] = data.ddq_dv
            mi[m, j] = data.Minv  # upper triangle filled: symmetrised below
    mi = np.triu(mi) + np.swapaxes(np.triu(mi, 1), -1, -2)
    if robot.has_damping:
        dv -= mi * damp  # ∂/∂v of ABA(q, v, u − B v): M⁻¹'s columns scaled by the damping
    return dq, dv, mi


def linearize(
    robot: Robot,
    q: NDArray[np.float64],
    v: NDArray[np.float64],
    u: NDArray[np.float64],
    knots: NDArray[np.intp],
) -> Linearization:
    """Jacobians of the damped forward dynamics about M plans, at the samples ``knots``.

    ``q``, ``v``: (M, N+1, nv) the plans [rad | m, rad/s | m/s]; ``u``: (M, N+1, nv) their
    feedforward torques [N·m | N]; ``knots``: (J,) sample indices (:func:`knot_samples`).
    One ``pin.computeABADerivatives`` per plan and knot (Pinocchio 4.1 has no batched
    version; ~18 µs each on a 6-DOF arm).
    """
    dadq, dadv, minv = aba_jacobians(robot, q, v, u, knots)
    inv = np.linalg.inv(minv)
    mass: NDArray[np.float64] = np.asarray(0.5 * (inv + np.swapaxes(inv, -1, -2)), dtype=np.float64)
    return Linearization(np.asarray(knots, dtype=np.intp), dadq, dadv, minv, mass)


def step_matrices(
    lin: Linearization, h: float, substeps: int = 1
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """One controller step's Φ (M, J, 2nv, 2nv) and Γ (M, J, 2nv, nv) at each knot.

    Exact for ``substeps`` RK4 steps of length ``h / substeps`` [s] of the linearised
    system with the Jacobian frozen and the input held (see the module docstring).
    ``x_{n+1} − x̄_{n+1} ≈ Φ (x_n − x̄_n) + Γ (u_n − ū_n)``.
    """
    A = lin.a_continuous()
    Bc = lin.b_continuous()
    eta = h / substeps
    n = A.shape[-1]
    eye = np.eye(n)
    Z = eta * A
    Z2 = Z @ Z
    Z3 = Z2 @ Z
    T4 = eye + Z + Z2 / 2.0 + Z3 / 6.0 + (Z3 @ Z) / 24.0
    G4 = eta * ((eye + Z / 2.0 + Z2 / 6.0 + Z3 / 24.0) @ Bc)
    Phi, Gamma = T4, G4
    for _ in range(substeps - 1):
        Gamma = T4 @ Gamma + G4
        Phi = T4 @ Phi
    return Phi, Gamma


def interpolate_knots(values: NDArray[np.float64], knots: NDArray[np.intp], at: NDArray[np.float64]) -> NDArray[np.float64]:
    """Linear interpolation over the knot axis: ``values`` (M, J, ...) known at samples ``knots`` (J,).

    ``at``: (P,) fractional sample indices in [0, N] (e.g. ``n + 0.5`` for step midpoints).
    Returns (M, P, ...). With one knot, the value is held.
    """
    kn = knots.astype(float)
    if kn.shape[0] == 1:
        return np.repeat(values[:, :1], at.shape[0], axis=1)
    j = np.clip(np.searchsorted(kn, at, side="right") - 1, 0, kn.shape[0] - 2)
    w = (at - kn[j]) / (kn[j + 1] - kn[j])
    shape = (1, -1) + (1,) * (values.ndim - 2)
    w = w.reshape(shape)
    return (1.0 - w) * values[:, j] + w * values[:, j + 1]


def growth_rate(lin: Linearization) -> NDArray[np.float64]:
    """Largest real part [1/s] of the eigenvalues of A_c at each knot: (M, J).

    Positive: the linearised motion diverges from that state at this rate when
    nothing corrects it (× e^{rate · t} over t seconds).
    """
    return np.max(np.linalg.eigvals(lin.a_continuous()).real, axis=-1)


def held_posture_growth_rate(robot: Robot, q: NDArray[np.float64]) -> float:
    """Open-loop growth rate [1/s] of the arm held at rest at posture ``q`` (nv,) by its gravity torque.

    The largest real part of the eigenvalues of the continuous linearisation at
    ``(q, 0)`` with ``u = g(q)``; > 0 means the held posture is unstable open loop
    (an upright arm: about sqrt(g / l) for a link of length l).
    """
    from ..dynamics import gravity_torque

    qq = np.asarray(q, dtype=float).reshape(1, 1, robot.nv)
    zero = np.zeros_like(qq)
    g = gravity_torque(robot, qq)
    lin = linearize(robot, qq, zero, g, np.zeros(1, dtype=np.intp))
    return float(growth_rate(lin)[0, 0])
