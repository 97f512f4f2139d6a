"""The dynamics operator ``D`` and its forward counterpart, batched over samples.

``D(q)(t) = RNEA(q, q̇, q̈) + damping ⊙ q̇`` maps a trajectory to the joint
torques that produce it. Forward dynamics is ABA with the same damping
term, ``q̈ = ABA(q, q̇, τ - damping ⊙ q̇)``, so ``simulate(D(θ)) ≈ θ``.
URDF ``<dynamics damping>`` is parsed by Pinocchio but applied by neither
algorithm; we add it here in both directions.

All batched calls go through ``pinocchio.rneaInParallel`` / ``abaInParallel``
on a ``ModelPool`` of ``robot.n_threads`` models (columns are samples). The
pools, the thread-count policies and the scratch data belong to this module:
each robot gets one :class:`_Engine`, kept while the robot lives.
"""

from __future__ import annotations

import time
import weakref

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from .exceptions import InvalidInputError, SimulationError
from .robot import Robot
from .threads import limit_blas_threads
from .trajectory import Trajectory, midpoint_samples, time_grid
from .validation import as_float_array, count, positive

__all__ = ["inverse_dynamics", "forward_dynamics", "simulate", "gravity_torque", "mass_matrix", "damping_rate"]

#: Below this many samples per call, one thread beats OpenMP's start-up cost.
MIN_PARALLEL_BATCH = 64


def threads_for(robot: Robot, batch: int) -> int:
    """Threads for one batched call of ``batch`` samples."""
    return robot.n_threads if batch >= MIN_PARALLEL_BATCH else 1


class _CallThreads:
    """Thread count for one-off batched calls (RNEA/ABA outside the integrator).

    Keeps a running per-sample cost for 1 and ``n`` threads and uses the
    cheaper; every 64th call tries the other count, so the choice follows the
    machine's load (with another process on a core, 2 OpenMP threads cost ~10x
    more than 1).
    """

    def __init__(self, n: int) -> None:
        self.n = n
        self.cost: dict[int, float] = {}
        self.calls = 0

    def pick(self, batch: int) -> int:
        if self.n == 1 or batch < MIN_PARALLEL_BATCH:
            return 1
        self.calls += 1
        for nt in (self.n, 1):
            if nt not in self.cost:
                return nt
        best = min(self.cost, key=self.cost.__getitem__)
        if self.calls % 64 == 0:
            return 1 if best == self.n else self.n
        return best

    def record(self, nt: int, batch: int, seconds: float) -> None:
        if self.n == 1 or batch < MIN_PARALLEL_BATCH:
            return
        per = seconds / batch
        old = self.cost.get(nt)
        self.cost[nt] = per if old is None else 0.7 * old + 0.3 * per


class _Engine:
    """Per-robot state of the batched dynamics: the model pool, thread policy and scratch data."""

    def __init__(self, robot: Robot) -> None:
        limit_blas_threads()
        self.pool = pin.ModelPool(robot.model, robot.n_threads)
        self.calls = _CallThreads(robot.n_threads)
        self.data = robot.model.createData()


_ENGINES: "weakref.WeakKeyDictionary[Robot, _Engine]" = weakref.WeakKeyDictionary()


def _engine(robot: Robot) -> _Engine:
    eng = _ENGINES.get(robot)
    if eng is None:
        eng = _ENGINES[robot] = _Engine(robot)
    return eng


class _ThreadChooser:
    """Picks 1 or ``n`` OpenMP threads for a long run of small parallel calls.

    A simulation makes 4 ``abaInParallel`` calls per step. On an idle machine
    ``n`` threads are ~1.8x faster, but when another process holds a core,
    every call waits for a descheduled thread and ``n`` threads become ~10x
    *slower* than one. So every ``period`` steps we time ``trial`` steps with
    each count and use the faster until the next check.
    """

    def __init__(self, n: int, period: int = 250, trial: int = 4) -> None:
        self.n, self.period, self.trial = n, period, trial
        self.current = n
        self._t: dict[int, float] = {}
        self._t0 = 0.0

    def threads(self, step: int) -> int:
        if self.n == 1:
            return 1
        phase = step % self.period
        if phase == 0:
            self._t0 = time.perf_counter()
            return self.n
        if phase == self.trial:
            now = time.perf_counter()
            self._t[self.n], self._t0 = now - self._t0, now
            return 1
        if phase == 2 * self.trial:
            self._t[1] = time.perf_counter() - self._t0
            self.current = self.n if self._t[self.n] <= self._t[1] else 1
        if phase < self.trial:
            return self.n
        if phase < 2 * self.trial:
            return 1
        return self.current


def _batch(robot: Robot, name: str, arr: ArrayLike) -> NDArray[np.float64]:
    a = np.asarray(arr, dtype=float)
    if a.ndim == 0 or a.shape[-1] != robot.nv:
        raise InvalidInputError(
            f"{name} has shape {a.shape}; its last axis must be the robot's {robot.nv} joints"
        )
    return a


def inverse_dynamics(
    robot: Robot, q: ArrayLike, v: ArrayLike, a: ArrayLike, *, check: bool = True
) -> NDArray[np.float64]:
    """The operator D: joint torques that realise a motion.

    ``q``, ``v``, ``a``: (..., nv) joint coordinates [rad | m], velocities and
    accelerations, all with the same shape. Returns ``tau``: (..., nv) [N·m | N].
    ``check=False`` skips the argument checks (for callers that built the
    arrays themselves, on the solver's hot path).
    """
    if check:
        q, v, a = (_batch(robot, n, x) for n, x in (("q", q), ("v", v), ("a", a)))
        if not (q.shape == v.shape == a.shape):
            raise InvalidInputError(f"q, v and a must have the same shape, got {q.shape}, {v.shape}, {a.shape}")
    q, v, a = np.asarray(q), np.asarray(v), np.asarray(a)
    shape = q.shape
    Q = np.ascontiguousarray(robot.to_pinocchio(q.reshape(-1, robot.nv)))
    V = np.ascontiguousarray(v.reshape(-1, robot.nv))
    A = np.ascontiguousarray(a.reshape(-1, robot.nv))
    tau = np.empty_like(V)
    eng = _engine(robot)
    nt = eng.calls.pick(Q.shape[0])
    t0 = time.perf_counter()
    # (B, n) C-contiguous arrays transposed are (n, B) column-major: no copies.
    pin.rneaInParallel(nt, eng.pool, Q.T, V.T, A.T, tau.T)
    eng.calls.record(nt, Q.shape[0], time.perf_counter() - t0)
    if robot.has_damping:
        tau += robot.damping * V
    return tau.reshape(shape)


def forward_dynamics(robot: Robot, q: ArrayLike, v: ArrayLike, tau: ArrayLike) -> NDArray[np.float64]:
    """Joint accelerations (..., nv) from ABA with damping; inputs as :func:`inverse_dynamics`."""
    q, v, tau = (_batch(robot, n, x) for n, x in (("q", q), ("v", v), ("tau", tau)))
    shape = q.shape
    Q = np.ascontiguousarray(robot.to_pinocchio(q.reshape(-1, robot.nv)))
    V = np.ascontiguousarray(v.reshape(-1, robot.nv))
    T = np.ascontiguousarray(tau.reshape(-1, robot.nv))
    if robot.has_damping:
        T = T - robot.damping * V
    acc = np.empty_like(V)
    nt = threads_for(robot, Q.shape[0])
    pin.abaInParallel(nt, _engine(robot).pool, Q.T, V.T, T.T, acc.T)
    return acc.reshape(shape)


def gravity_torque(robot: Robot, q: ArrayLike) -> NDArray[np.float64]:
    """Torque that holds the arm still at ``q``: (..., nv) -> (..., nv) [N·m | N]."""
    q = _batch(robot, "q", q)
    z = np.zeros_like(q)
    return inverse_dynamics(robot, q, z, z)


def mass_matrix(robot: Robot, q: ArrayLike) -> NDArray[np.float64]:
    """Joint-space inertia M(q) (nv, nv) [kg·m² | kg] at one posture ``q`` (nv,), from ``pin.crba``."""
    M = pin.crba(robot.model, _engine(robot).data, robot.to_pinocchio(np.asarray(q, dtype=float)))
    return np.triu(M) + np.triu(M, 1).T  # crba fills the upper triangle only


#: RK4's stability limit on the real axis is h·λ ≈ 2.785; keep a margin.
RK4_STABLE_H_LAMBDA = 2.5


def damping_rate(robot: Robot, q: NDArray[np.float64]) -> float:
    """Fastest decay rate [1/s] of the joint damping at posture ``q``: max eig of M(q)⁻¹ diag(damping).

    Explicit RK4 with step h diverges once h times this rate exceeds ~2.8.
    """
    if not robot.has_damping:
        return 0.0
    import scipy.linalg

    M = mass_matrix(robot, q)
    return float(np.max(scipy.linalg.eigh(np.diag(robot.damping), M, eigvals_only=True)))


def _check_stable(robot: Robot, x0: NDArray[np.float64], T: float, N: int) -> None:
    rate = damping_rate(robot, x0)
    h = T / N
    if h * rate > RK4_STABLE_H_LAMBDA:
        need = int(np.ceil(T * rate / RK4_STABLE_H_LAMBDA))
        raise InvalidInputError(
            f"{N} steps over {T:g} s are too coarse for this arm: its joint damping decays at "
            f"{rate:.0f} 1/s, so the fixed-step RK4 would diverge; use at least {need} steps"
        )


def simulate(
    robot: Robot,
    torques: ArrayLike,
    q0: ArrayLike | None = None,
    duration: float = 1.0,
    *,
    v0: ArrayLike | None = None,
) -> Trajectory:
    """Forward dynamics of K torque signals, integrated in lockstep with fixed-step RK4.

    Parameters
    ----------
    torques:
        (K, N+1, nv) [N·m | N], sampled on the uniform grid ``t_n = n T / N``.
        Between samples the torque follows the **cubic** through the four
        nearest samples: RK4's midpoint stages use
        ``(-u[n-1] + 9 u[n] + 9 u[n+1] - u[n+2]) / 16`` (one-sided cubics in the
        first and last step; see :func:`~synergy_pin.trajectory.midpoint_samples`).
        This keeps RK4 fourth-order for smooth torques, so simulating ``D(θ)``
        gives back ``θ`` to O(h⁴); linear interpolation would cost two orders.
    q0:
        (nv,) start posture [rad | m]; default ``robot.q0``. The arm starts at rest
        unless ``v0`` (nv,) or (K, nv) is given.
    duration:
        T [s] > 0; the step is ``h = T / N``.

    Returns a :class:`Trajectory` whose ``a`` is ABA evaluated at each sample
    (so ``D(q, v, a) = torques`` holds to round-off at every sample).
    Each RK4 stage is one ``abaInParallel`` call over all K signals; the
    thread count adapts to the machine's load (see :class:`_ThreadChooser`).
    """
    u = as_float_array("torques", torques, (None, None, robot.nv), hint="expected (K, N+1, nv)")
    K, n1, nv = u.shape
    if K == 0:
        raise InvalidInputError("torques holds no signals (K = 0); pass at least one signal")
    count("number of time steps N", n1 - 1, 2)
    T = positive("duration", duration)
    x0 = robot.q0 if q0 is None else robot.check_configuration("q0", q0)
    N = n1 - 1
    _check_stable(robot, x0, T, N)
    h = T / N
    v_init = np.zeros((K, nv))
    if v0 is not None:
        v_arr = as_float_array("v0", np.atleast_2d(v0), (None, nv))
        if v_arr.shape[0] not in (1, K):
            raise InvalidInputError(f"v0 has {v_arr.shape[0]} rows; give one (nv,) velocity or one per signal ({K})")
        v_init[:] = v_arr

    # RK4 as linear algebra: every stage state is a fixed linear combination of
    # Z = [x, v, a1, a2, a3, a4] (each (K, nv)), computed with one small matmul,
    # and every stage derivative is one abaInParallel call writing into Z.
    # With v_s the stage velocities, x2 = x + h/2 v, x3 = x + h/2 v2,
    # x4 = x + h v3 expand to the rows below. All buffers are C-contiguous
    # (K, nv) slabs whose transposes are the (nv, K) column-major batches
    # Pinocchio takes without copying.
    h2 = h * h
    c_stage = (
        np.array([[1.0, 0.5 * h, 0.0], [0.0, 1.0, 0.5 * h]]),  # -> x2, v2
        np.array([[1.0, 0.5 * h, 0.25 * h2, 0.0], [0.0, 1.0, 0.0, 0.5 * h]]),  # -> x3, v3
        np.array([[1.0, h, 0.0, 0.5 * h2, 0.0], [0.0, 1.0, 0.0, 0.0, h]]),  # -> x4, v4
    )
    c_step = np.array(
        [[1.0, h, h2 / 6, h2 / 6, h2 / 6, 0.0], [0.0, 1.0, h / 6, h / 3, h / 3, h / 6]]
    )
    ut = np.ascontiguousarray(u.transpose(1, 0, 2))  # (N+1, K, nv) torque samples
    ut_mid = midpoint_samples(ut)  # (N, K, nv) cubic interpolation at midpoints
    hist = np.empty((n1, 3, K, nv))  # x, v, a at each sample
    Z = np.empty((6, K, nv))
    Znext = np.empty((6, K, nv))
    Y = np.empty((2, K, nv))  # stage state x_s, v_s
    tau = np.empty((K, nv))
    Z[0] = x0
    Z[1] = v_init
    pool = _engine(robot).pool
    chooser = _ThreadChooser(threads_for(robot, K))
    damp = robot.damping if robot.has_damping else None
    chart_identity = robot.chart.identity
    aba = pin.abaInParallel

    def config(x: NDArray[np.float64]) -> NDArray[np.float64]:
        return (x if chart_identity else robot.to_pinocchio(x)).T

    def torque(u_s: NDArray[np.float64], vs: NDArray[np.float64]) -> NDArray[np.float64]:
        if damp is None:
            return u_s.T
        np.multiply(vs, damp, out=tau)
        np.subtract(u_s, tau, out=tau)
        return tau.T

    # Views are built once: the loop body is 4 ABA calls, 4 matmuls and a copy.
    views = []
    for buf, other in ((Z, Znext), (Znext, Z)):
        views.append((buf, buf.reshape(6, -1), other.reshape(6, -1)[:2],
                      [buf[i].T for i in range(6)]))
    Yflat = Y.reshape(2, -1)
    YxT, YvT = Y[0].T, Y[1].T
    fast = chart_identity and damp is None
    cur = 0
    nt = chooser.n
    for n in range(N):
        buf, flat, nxt, zT = views[cur]
        nt = chooser.threads(n)
        if fast:
            aba(nt, pool, zT[0], zT[1], ut[n].T, zT[2])  # a1 at the sample (recorded)
            hist[n] = buf[:3]
            np.dot(c_stage[0], flat[:3], out=Yflat)
            aba(nt, pool, YxT, YvT, ut_mid[n].T, zT[3])  # a2
            np.dot(c_stage[1], flat[:4], out=Yflat)
            aba(nt, pool, YxT, YvT, ut_mid[n].T, zT[4])  # a3
            np.dot(c_stage[2], flat[:5], out=Yflat)
            aba(nt, pool, YxT, YvT, ut[n + 1].T, zT[5])  # a4
        else:
            aba(nt, pool, config(buf[0]), zT[1], torque(ut[n], buf[1]), zT[2])
            hist[n] = buf[:3]
            np.dot(c_stage[0], flat[:3], out=Yflat)
            aba(nt, pool, config(Y[0]), YvT, torque(ut_mid[n], Y[1]), zT[3])
            np.dot(c_stage[1], flat[:4], out=Yflat)
            aba(nt, pool, config(Y[0]), YvT, torque(ut_mid[n], Y[1]), zT[4])
            np.dot(c_stage[2], flat[:5], out=Yflat)
            aba(nt, pool, config(Y[0]), YvT, torque(ut[n + 1], Y[1]), zT[5])
        np.dot(c_step, flat, out=nxt)
        cur = 1 - cur
    buf, flat, nxt, zT = views[cur]
    aba(nt, pool, config(buf[0]), zT[1], torque(ut[N], buf[1]), zT[2])
    hist[N] = buf[:3]
    if not np.all(np.isfinite(hist[N])):
        bad = int(np.flatnonzero(~np.all(np.isfinite(hist[N]), axis=(0, 2)))[0])
        raise SimulationError(
            f"the simulation of signal {bad} diverged (non-finite state); the torques may be too large "
            f"or the step T/N = {h:.3g} s too long for this arm: use more steps"
        )
    out_q = np.ascontiguousarray(hist[:, 0].transpose(1, 0, 2))
    out_v = np.ascontiguousarray(hist[:, 1].transpose(1, 0, 2))
    out_a = np.ascontiguousarray(hist[:, 2].transpose(1, 0, 2))
    return Trajectory(time_grid(T, N), out_q, out_v, out_a)
