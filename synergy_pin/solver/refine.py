"""Forward refinement: correct β until the simulated reach lands.

The paper's four steps are open loop: the synergy mix Φβ only approximates
the ideal torque ũ, so the simulated arm ends near, not at, the target. The
paper suggests that existing solutions "could be modified by means of a
gradient descent"; refinement does that with the controller's own forward
model. It practises the reach in simulation and corrects β by damped
Gauss–Newton (Levenberg–Marquardt) on the landing residual of the task's conditions
(:class:`~.landing.Landing`), e.g.

- hand reach: ``r = [p(T) − p*, ℓ q̇(T)]`` [m] (ℓ: the hand Jacobian's norm at
  the target, so ‖ℓ q̇‖ bounds the hand speed and the arm ends at rest);
- joint reach: ``r = [q(T) ⊖ q_T, q̇(T)]`` [rad, rad/s];
- via-points and final velocities add their own terms.

Each step solves ``min ‖r + S δ‖² + λ δᵀGδ`` (G: the synergies' Gram matrix,
so the correction is small in torque) as a QP within every limit's step rows
(:meth:`~synergy_pin.limits.Limit.step_rows`: e.g. the torque limits on
Φ(β + δ) and the joint limits on the linearised simulated path). The
sensitivities S = ∂x(t)/∂β come, by default (``sensitivities="variational"``),
from the variational equations along the simulated reach on a coarse grid of
knots (:mod:`.sensitivities`: ~20 ABA derivatives per reach instead of K
simulations), and the residual's Jacobian from the conditions' residuals on
the paths ``x + ε S_k``. Where that linear model cannot be trusted (a stiff
coarse grid, the exponential integrator of stiff damping) or its step fails,
S is measured by finite differences: one batched simulation of the K
perturbed mixes per task (all tasks and directions in lockstep; the only
method with ``sensitivities="finite-differences"``). The exact stage-by-stage
variational equations (:func:`variational_sensitivities`) are kept for
comparison. After a step that cuts the residual tenfold (the near-linear
regime of most reaches) the Jacobian of the landing residual is updated by
Broyden's rank-one rule from that step's own simulation, and measured afresh
after slower steps or when a secant step fails, so most steps cost one
simulation. The best iterate is kept, so a refined reach is never worse than
the open-loop one.
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from ..dynamics import integration_method, simulate
from ..exceptions import InvalidInputError
from ..limits import StepStage
from ..robot import Robot
from ..trajectory import Trajectory, midpoint_samples
from .constraints import ActiveLimits
from .kernels import combine
from .landing import Landing
from .sensitivities import model_sensitivities

__all__ = ["Refinement", "refine", "variational_sensitivities", "DEFAULT_TOL", "SENSITIVITIES", "check_sensitivities"]

#: Default landing tolerance on ‖r‖: 1 µm at the hand (the requirement is 0.1 mm).
DEFAULT_TOL = 1e-6
#: An accepted step that cuts the residual at least this much updates the Jacobian by Broyden's rule;
#: a slower one has it measured afresh by finite differences.
SECANT_RATIO = 0.1
#: A step with a model Jacobian that cuts the residual less than this (or not at all) sends the reach
#: to finite differences: the linear model is then too coarse for it.
MODEL_RATIO = 0.5
#: How refinement gets the sensitivities (:class:`~synergy_pin.solver.SolveOptions` ``refine_sensitivities``).
SENSITIVITIES = ("variational", "finite-differences")
#: The size of the path perturbation [rad | m] along which a model Jacobian's residual is differenced.
MODEL_EPS = 1e-6


def check_sensitivities(name: str) -> str:
    if name not in SENSITIVITIES:
        raise InvalidInputError(f"refinement sensitivities {name!r} are unknown; choose one of {', '.join(SENSITIVITIES)}")
    return name


@dataclass(frozen=True)
class Refinement:
    """Refined mixes and their simulation.

    ``beta``: (M, K); ``forward``: the simulated reaches (M signals); ``iterations``:
    (M,) Gauss–Newton steps taken; ``residual``: (M,) final ‖r‖; ``residual_open_loop``:
    (M,) ‖r‖ of the starting β; ``converged``: (M,) ‖r‖ ≤ tol.
    """

    beta: NDArray[np.float64]
    forward: Trajectory
    iterations: NDArray[np.int64]
    residual: NDArray[np.float64]
    residual_open_loop: NDArray[np.float64]
    converged: NDArray[np.bool_]


def _fd_steps(phi: NDArray[np.float64], beta: NDArray[np.float64]) -> NDArray[np.float64]:
    """Finite-difference steps (M, K): each moves the torque by ~1e-6 of its peak."""
    peak_phi = np.max(np.abs(phi), axis=(1, 2))  # (K,)
    u = combine(beta, phi)
    peak_u = np.max(np.abs(u), axis=(1, 2))  # (M,)
    scale = np.maximum(peak_u, 1e-3 * float(peak_phi.max()))
    return 1e-6 * scale[:, None] / np.maximum(peak_phi, 1e-300)[None, :]


def refine(
    robot: Robot,
    phi: NDArray[np.float64],
    q0: NDArray[np.float64],
    duration: float,
    beta0: NDArray[np.float64],
    forward0: Trajectory,
    targets: Landing,
    *,
    limits: ActiveLimits | None,
    tol: float = DEFAULT_TOL,
    max_iter: int = 8,
    tonic: NDArray[np.float64] | None = None,
    sensitivities: str = "variational",
) -> Refinement:
    """Refine M mixes ``beta0`` (M, K) whose open-loop simulation is ``forward0``.

    ``limits``: the limits every step keeps (``None``: none); ``tonic``: (M, N+1, nv) [N·m] tonic torques
    added to each mix (the actuation is ``τ_tonic + Φβ``; ``None``: zero); ``sensitivities``: one of
    :data:`SENSITIVITIES` (see the module docstring). Returns the best iterate of each reach.
    """

    def actuation(b: NDArray[np.float64], rows: NDArray[np.intp]) -> NDArray[np.float64]:
        u = combine(b, phi)
        return u if tonic is None else u + tonic[rows]

    check_sensitivities(sensitivities)
    M, K = beta0.shape
    N = phi.shape[1] - 1
    gram = _gram(phi, duration)
    all_idx = np.arange(M)
    beta = beta0.copy()
    traj_q, traj_v, traj_a = forward0.q.copy(), forward0.v.copy(), forward0.a.copy()
    r = targets.residual_path(robot, traj_q, traj_v, all_idx)
    rn = np.linalg.norm(r, axis=1)
    r_open = rn.copy()
    iters = np.zeros(M, dtype=np.int64)
    lam = np.full(M, np.nan)
    S_cache: dict[int, tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]] = {}
    need_jac = np.ones(M, dtype=bool)
    fresh = np.zeros(M, dtype=bool)  # Jr of reach i is a finite-difference one at its current β
    # Whether reach i's next Jacobian may come from the linear model (the variational equations on knots),
    # and whether its current one did (unchanged since).
    model_ok = np.full(M, sensitivities == "variational" and integration_method(robot, q0, duration, N) == "rk4")
    from_model = np.zeros(M, dtype=bool)
    excess: dict[int, Any] = {}  # each reach's current path's excess over each limit (L,) (limits.path_excess)
    for _ in range(max_iter):
        active = np.flatnonzero(rn > tol)
        if active.size == 0:
            break
        jac_idx = active[need_jac[active]]
        mod_idx = jac_idx[model_ok[jac_idx]]
        if mod_idx.size:
            # The linear model along each reach's simulated path: no simulation.
            models = model_sensitivities(robot, phi, traj_q[mod_idx], traj_v[mod_idx],
                                         actuation(beta[mod_idx], mod_idx), duration, N)
            usable = [(int(a), mod) for a, mod in zip(mod_idx, models) if mod is not None]
            model_ok[[int(a) for a, mod in zip(mod_idx, models) if mod is None]] = False
            # The residual's Jacobian: from the conditions' own derivatives where they have them (all reaches at
            # once), else differenced along the sensitivities reach by reach.
            rows = np.array([a for a, _ in usable], dtype=np.intp)
            Jd = targets.jacobian_each(robot, traj_q[rows], traj_v[rows], [mod for _, mod in usable], rows) \
                if usable else None
            for k, (m, (Sq, Sv)) in enumerate(usable):
                Jr = Jd[k] if Jd is not None else _model_jacobian(robot, targets, m, traj_q[m], traj_v[m], r[m], Sq, Sv,
                                                                  duration)
                S_cache[m] = (Jr, Sq, Sv)
                need_jac[m], fresh[m], from_model[m] = False, False, True
        # One batched simulation: for every active reach whose Jacobian is stale (and not modelled),
        # the K perturbed mixes of its current β.
        jac_idx = active[need_jac[active]]
        if jac_idx.size:
            eps = _fd_steps(phi, beta[jac_idx])
            pert = beta[jac_idx][:, None, :] + eps[:, :, None] * np.eye(K)[None]
            sim = simulate(robot, actuation(pert.reshape(-1, K), np.repeat(jac_idx, K)), q0, duration)
            fq = sim.q.reshape(jac_idx.size, K, *sim.q.shape[1:])
            fv = sim.v.reshape(jac_idx.size, K, *sim.v.shape[1:])
            for row, i in enumerate(jac_idx):
                ri = targets.residual_path(robot, fq[row], fv[row], np.full(K, i))
                Jr = (ri - r[i][None, :]).T / eps[row][None, :]  # (R, K)
                Sq = (fq[row] - traj_q[i][None]) / eps[row][:, None, None]  # (K, N+1, nv)
                Sv = (fv[row] - traj_v[i][None]) / eps[row][:, None, None]
                S_cache[int(i)] = (Jr, np.ascontiguousarray(Sq.transpose(1, 2, 0)), np.ascontiguousarray(Sv.transpose(1, 2, 0)))
                need_jac[i], fresh[i], from_model[i] = False, True, False
        cand = np.empty((active.size, K))
        for row, i in enumerate(active):
            Jr, Sq, Sv = S_cache[int(i)]
            if np.isnan(lam[i]):
                lam[i] = 1e-6 * np.trace(Jr.T @ Jr) / max(np.trace(gram), 1e-300)
            offset = None if tonic is None else tonic[i]
            cand[row] = beta[i] + _lm_step(Jr, r[i], gram, lam[i], beta[i], limits, Sq, Sv, traj_q[i], traj_v[i],
                                           duration, offset, forward0.t)
        sim = simulate(robot, actuation(cand, active), q0, duration)
        rc = targets.residual_path(robot, sim.q, sim.v, active)
        rcn = np.linalg.norm(rc, axis=1)
        # How far each candidate's path, and each reach's current path when first needed, go beyond each limit.
        cand_excesses = None if limits is None else limits.path_excess_many(sim.q, sim.v)  # (A, L)
        first = [int(i) for i in active if int(i) not in excess] if limits is not None else []
        if first:
            assert limits is not None
            for i, e in zip(first, limits.path_excess_many(traj_q[first], traj_v[first])):
                excess[i] = e
        for row, i in enumerate(active):
            iters[i] += 1
            cand_excess = None if cand_excesses is None else cand_excesses[row]
            ok_limits = cand_excess is None or bool(np.all(cand_excess <= excess[int(i)] + 1e-12))
            if from_model[i] and not (rcn[row] <= MODEL_RATIO * rn[i]):
                model_ok[i] = False  # the linear model is too coarse for this reach: finite differences from now on
            if rcn[row] < rn[i] and ok_limits:
                # Accepted: update the residual Jacobian by Broyden's rank-one rule instead of K more
                # simulations (the step's own simulation measured the secant); the path sensitivities Sq
                # of the joint-limit rows stay those of the last measurement, and the acceptance
                # test above still checks the simulated path itself.
                # Only while the step cut the residual tenfold (the model is near linear there); a
                # slower step means the nonlinearity matters, and the Jacobian is measured afresh.
                if rcn[row] <= SECANT_RATIO * rn[i]:
                    Jr, Sq, Sv = S_cache[int(i)]
                    step, dr = cand[row] - beta[i], rc[row] - r[i]
                    S_cache[int(i)] = (Jr + np.outer(dr - Jr @ step, step) / max(float(step @ step), 1e-300), Sq, Sv)
                    fresh[i] = False
                else:
                    need_jac[i] = True
                from_model[i] = False
                beta[i], rn[i], r[i] = cand[row], rcn[row], rc[row]
                traj_q[i], traj_v[i], traj_a[i] = sim.q[row], sim.v[row], sim.a[row]
                if cand_excess is not None:
                    excess[int(i)] = cand_excess
                lam[i] /= 3.0
            elif not fresh[i]:
                need_jac[i] = True  # a secant or modelled Jacobian failed: measure it afresh at β before damping more
                from_model[i] = False
            else:
                lam[i] *= 10.0
    t = forward0.t
    return Refinement(beta, Trajectory(t, traj_q, traj_v, traj_a), iters, rn, r_open, rn <= tol)


def _model_jacobian(
    robot: Robot,
    targets: Landing,
    i: int,
    q: NDArray[np.float64],
    v: NDArray[np.float64],
    r: NDArray[np.float64],
    Sq: NDArray[np.float64],
    Sv: NDArray[np.float64],
    duration: float,
) -> NDArray[np.float64]:
    """Jr (R, K) of reach ``i``'s residual ``r`` at the path ``q``, ``v`` (N+1, nv) whose sensitivities are
    ``Sq``, ``Sv`` (N+1, nv, K): the residuals of the K paths ``x + ε_k S_k`` (each moving the joints by
    :data:`MODEL_EPS` at most, and their velocities by MODEL_EPS / T), differenced. The conditions' residuals are smooth, so this is exact to
    O(ε) and needs no derivative of theirs."""
    K = Sq.shape[2]
    size = np.maximum(np.max(np.abs(Sq), axis=(0, 1)), duration * np.max(np.abs(Sv), axis=(0, 1)))  # (K,)
    eps = MODEL_EPS / np.maximum(size, 1e-300)
    at = targets.samples(i, q.shape[0] - 1)
    if at is None:
        pq = q[None] + eps[:, None, None] * np.moveaxis(Sq, 2, 0)
        pv = v[None] + eps[:, None, None] * np.moveaxis(Sv, 2, 0)
    else:  # the same paths at the samples the residual reads (the others are never read)
        pq, pv = np.empty((K,) + q.shape), np.empty((K,) + v.shape)
        pq[:, at] = q[at][None] + eps[:, None, None] * np.moveaxis(Sq[at], 2, 0)
        pv[:, at] = v[at][None] + eps[:, None, None] * np.moveaxis(Sv[at], 2, 0)
    ri = targets.residual_path(robot, pq, pv, np.full(K, i))
    out: NDArray[np.float64] = (ri - r[None, :]).T / eps[None, :]
    return out


#: The last synergies' Gram matrix: (a weak reference to Φ, T, G). A set refines many reaches with one Φ.
_GRAM: list[tuple[Any, float, NDArray[np.float64]]] = []


def _gram(phi: NDArray[np.float64], duration: float) -> NDArray[np.float64]:
    """G (K, K) = ∫ Φ Φᵀ dt (trapezoid), computed once per Φ (identity) and T."""
    if _GRAM and _GRAM[0][0]() is phi and _GRAM[0][1] == duration:
        return _GRAM[0][2]
    G = _gram_of(phi, duration)
    G.setflags(write=False)
    _GRAM[:] = [(weakref.ref(phi), duration, G)]
    return G


def _gram_of(phi: NDArray[np.float64], duration: float) -> NDArray[np.float64]:
    K, n1, _ = phi.shape
    w = np.full(n1, duration / (n1 - 1))
    w[[0, -1]] *= 0.5
    A = (phi * np.sqrt(w)[None, :, None]).reshape(K, -1)
    return A @ A.T + 1e-12 * np.eye(K) * max(float(np.trace(A @ A.T)) / K, 1e-300)


def _lm_step(
    Jr: NDArray[np.float64],
    r: NDArray[np.float64],
    gram: NDArray[np.float64],
    lam: float,
    beta: NDArray[np.float64],
    limits: ActiveLimits | None,
    Sq: NDArray[np.float64],
    Sv: NDArray[np.float64],
    q_sim: NDArray[np.float64],
    v_sim: NDArray[np.float64],
    duration: float,
    tonic: NDArray[np.float64] | None = None,
    t: NDArray[np.float64] | None = None,
) -> NDArray[np.float64]:
    """δβ of one damped Gauss–Newton step, inside every limit's step rows (linearised about the simulated reach).

    ``Sq``, ``Sv`` (N+1, nv, K): the path's sensitivities to β; ``tonic`` (N+1, nv): the tonic
    torque added to Φβ (the limits on the actuation apply to the sum); ``t`` (N+1,) [s]: the samples' times
    (``None``: the uniform grid over ``duration``).
    """
    P = Jr.T @ Jr + lam * gram
    q = Jr.T @ r
    free = _damped_step(P, q)
    if limits is None:
        return free
    R = limits.mix_stage.phi
    n1 = q_sim.shape[0]
    u = np.einsum("snk,k->sn", R, beta) + (0.0 if tonic is None else tonic)
    t = np.linspace(0.0, duration, n1) if t is None else t
    rows = limits.step_rows_exceeded(StepStage(t, q_sim, v_sim, u, Sq, Sv, R), free)
    if rows is None:
        return free
    res = rows.bounds.solve(P, q, None, None, free)
    step = res.x if res.x is not None else free
    # The QP solver meets its rows to its own tolerance (~1e-6 of the bound, seen with torque limits that
    # bind): shorten the step along itself to the largest part that keeps every row the current β keeps.
    # The rows are linear in the step, so this is exact and needs no second solve.
    v0, v1 = rows.bounds.violations(np.zeros_like(step)), rows.bounds.violations(step)
    with np.errstate(invalid="ignore", divide="ignore"):
        cut = (v0 <= 0.0) & (v1 > 0.0)
        if np.any(cut):
            step = step * float(np.min(-v0[cut] / (v1[cut] - v0[cut])))
    return step


def _damped_step(P: NDArray[np.float64], q: NDArray[np.float64]) -> NDArray[np.float64]:
    """δβ = −P⁻¹q (K,), the minimum-norm least-squares step where P (K, K) is singular.

    P = JᵀJ + λG is singular when the synergies are linearly dependent (G, their Gram matrix, is then only
    semi-definite: 90 low-passed random signals on the paper's arm span 36 dimensions) in directions the
    residual does not see either, or when the residual's Jacobian J vanishes (then λ, scaled by ‖J‖, does too).
    Those directions change no torque and no residual, so the step has no part in them. A step that cannot
    be computed (non-finite J) is no step: refinement keeps its best iterate.
    """
    if not (np.all(np.isfinite(P)) and np.all(np.isfinite(q))):
        return np.zeros_like(q)
    try:
        return np.asarray(np.linalg.solve(P, -q), dtype=np.float64)
    except np.linalg.LinAlgError:
        return np.asarray(np.linalg.lstsq(P, -q, rcond=None)[0], dtype=np.float64)


def variational_sensitivities(
    robot: Robot, phi: NDArray[np.float64], beta: NDArray[np.float64], q0: NDArray[np.float64], duration: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """∂q(T)/∂β and ∂q̇(T)/∂β, each (nv, K), by forward-mode differentiation of the RK4 integrator.

    The K tangent directions ride along the nominal trajectory of ``Φβ``
    through the same RK4 stages, with the stage Jacobians of ABA from
    ``pin.computeABADerivatives`` (∂q̈/∂q, ∂q̈/∂q̇, M⁻¹) and the URDF damping.
    This is the variational-equation alternative to finite differences; one
    reach at a time.
    """
    model, data = robot.model, robot.model.createData()
    K, n1, nv = phi.shape
    h = duration / (n1 - 1)
    u = combine(beta[None], phi)[0]
    um = midpoint_samples(u)
    phim = midpoint_samples(phi, axis=1)
    B = robot.damping

    def f(q: NDArray[np.float64], v: NDArray[np.float64], tau: NDArray[np.float64], dq: NDArray[np.float64], dv: NDArray[np.float64], dtau: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        q_pin = robot.to_pinocchio(q)
        pin.computeABADerivatives(model, data, q_pin, v, tau - B * v)
        Aq, Av = np.array(data.ddq_dq), np.array(data.ddq_dv)
        Minv = np.array(data.Minv)
        Minv = np.triu(Minv) + np.triu(Minv, 1).T
        a = np.array(data.ddq)
        Av = Av - Minv * B[None, :]
        return a, Aq @ dq + Av @ dv + Minv @ dtau

    q, v = q0.copy(), np.zeros(nv)
    dq, dv = np.zeros((nv, K)), np.zeros((nv, K))
    for n in range(n1 - 1):
        p0, pm, p1 = phi[:, n].T, phim[:, n].T, phi[:, n + 1].T
        a1, da1 = f(q, v, u[n], dq, dv, p0)
        q2, v2, dq2, dv2 = q + h / 2 * v, v + h / 2 * a1, dq + h / 2 * dv, dv + h / 2 * da1
        a2, da2 = f(q2, v2, um[n], dq2, dv2, pm)
        q3, v3, dq3, dv3 = q + h / 2 * v2, v + h / 2 * a2, dq + h / 2 * dv2, dv + h / 2 * da2
        a3, da3 = f(q3, v3, um[n], dq3, dv3, pm)
        q4, v4, dq4, dv4 = q + h * v3, v + h * a3, dq + h * dv3, dv + h * da3
        a4, da4 = f(q4, v4, u[n + 1], dq4, dv4, p1)
        q = q + h / 6 * (v + 2 * v2 + 2 * v3 + v4)
        v = v + h / 6 * (a1 + 2 * a2 + 2 * a3 + a4)
        dq = dq + h / 6 * (dv + 2 * dv2 + 2 * dv3 + dv4)
        dv = dv + h / 6 * (da1 + 2 * da2 + 2 * da3 + da4)
    return dq, dv
