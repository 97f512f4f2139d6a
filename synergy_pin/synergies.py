"""Synergy sets and the four-step reach solver of Alessandro, Carbajal & d'Avella (2012).

A :class:`SynergySet` holds K synergies Φ (torque profiles) and their dynamic
responses Θ (forward dynamics of each synergy from rest at ``q0``, with exact
velocities and accelerations). Solving a reach q0 → qT in time T:

1. ``a = C⁺ d``: minimum-norm combinators so that Θa meets the boundary
   constraints (positions and velocities at 0 and T);
2. ``ũ = D(Θa)`` from the exact derivatives Θ̇a, Θ̈a;
3. ``b = Φ⁺ ũ`` in the L2([0, T]) norm;
4. (optional) forward-simulate Φb and measure where it ends.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .dynamics import _rnea, inverse_dynamics, simulate
from .exceptions import InvalidInputError, UnreachableTargetError
from .kinematics import ee_positions, ee_velocities, inverse_kinematics
from .reach import Interpolator, Projector, combine, combine_about
from .robot import Robot
from .signals import Signals
from .trajectory import Trajectory, trapezoid_weights
from .validation import as_float_array, positive

__all__ = ["SynergySet", "Solution"]


@dataclass(frozen=True)
class Solution:
    """One solved reach.

    - ``q_target``: (nv,) [rad | m]; ``ee_target``: (3,) hand target [m];
    - ``a``: (K,) kinematic combinators; ``b``: (K,) synergy combinators;
    - ``torques``: (N+1, nv) [N·m] the synergy controller output Φb;
    - ``torques_ideal``: (N+1, nv) [N·m] ũ = D(Θa), the torque it approximates;
    - ``trajectory``: the planned interpolant Θa (1 signal) with exact derivatives;
    - ``forward``: the simulated response to Φb (1 signal), ``None`` if not verified;
    - ``err_interpolation`` [rad, rad/s], ``err_projection`` [N·m·s^½],
      ``err_forward`` [rad, rad/s] and ``err_forward_ee`` [m, m/s], the errors
      of the paper (the last two ``None`` when ``verify=False``);
    - ``within_limits``: whether the interpolant stays inside the joint limits.
    """

    q_target: NDArray[np.float64]
    ee_target: NDArray[np.float64]
    a: NDArray[np.float64]
    b: NDArray[np.float64]
    torques: NDArray[np.float64]
    torques_ideal: NDArray[np.float64]
    trajectory: Trajectory
    forward: Trajectory | None
    err_interpolation: float
    err_projection: float
    err_forward: float | None
    err_forward_ee: float | None
    within_limits: bool

    def errors(self) -> dict[str, float | None]:
        return {
            "err_interpolation": self.err_interpolation,
            "err_projection": self.err_projection,
            "err_forward": self.err_forward,
            "err_forward_ee": self.err_forward_ee,
        }

    def to_dict(self) -> dict[str, Any]:
        """JSON-friendly summary (errors, targets, combinators)."""
        return {
            "q_target": self.q_target.tolist(),
            "ee_target": self.ee_target.tolist(),
            **self.errors(),
            "within_limits": self.within_limits,
            "n_synergies": int(self.b.shape[0]),
            "a": self.a.tolist(),
            "b": self.b.tolist(),
        }


@dataclass
class SynergySet:
    """K synergies and their dynamic responses for one robot, start posture and duration.

    - ``phi``: (K, N+1, nv) synergies [N·m | N];
    - ``theta``: :class:`Trajectory` of K responses, ``q``/``v``/``a`` (K, N+1, nv);
    - ``q0``: (nv,) start posture [rad | m]; ``duration``: T [s];
    - ``info``: JSON-friendly provenance (exploration parameters, seed, proto-tasks).

    Build with :meth:`explore` (forward dynamics of given torques) or
    :meth:`from_responses` (inverse dynamics of given trajectories).
    """

    robot: Robot
    phi: NDArray[np.float64]
    theta: Trajectory
    q0: NDArray[np.float64]
    duration: float
    info: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self._interp: Interpolator | None = None
        self._proj: Projector | None = None

    # ------------------------------------------------------------ construction
    @classmethod
    def explore(
        cls,
        robot: Robot,
        torques: Signals | ArrayLike,
        q0: ArrayLike | None = None,
        duration: float | None = None,
        *,
        info: dict[str, Any] | None = None,
    ) -> "SynergySet":
        """Full exploration set: Φ0 = ``torques``, Θ0 = their forward dynamics from rest at q0.

        ``torques``: a :class:`~synergy_pin.signals.Signals` or an array
        (K, N+1, nv) [N·m]; ``duration`` T [s] (default: the signals', else 1 s).
        """
        meta: dict[str, Any] = dict(info or {})
        x0: ArrayLike | None
        u: ArrayLike
        if isinstance(torques, Signals):
            T = torques.duration if duration is None else duration
            meta.setdefault("exploration", {"kind": torques.kind, **torques.params})
            x0 = q0 if q0 is not None else torques.params.get("q0")
            u = torques.torques
        else:
            T = 1.0 if duration is None else duration
            x0 = q0
            u = torques
        u = as_float_array("torques", u, (None, None, robot.nv), hint="expected (K, N+1, nv)")
        if u.shape[0] == 0:
            raise InvalidInputError("the signal set is empty; give at least one exploration signal")
        T = positive("duration", T)
        x0_arr = robot.q0 if x0 is None else robot.check_configuration("q0", x0)
        theta = simulate(robot, u, x0_arr, T)
        return cls(robot, u, theta, x0_arr.copy(), T, meta)

    @classmethod
    def from_responses(
        cls, robot: Robot, theta: Trajectory, q0: ArrayLike, *, info: dict[str, Any] | None = None
    ) -> "SynergySet":
        """Synergies from responses: Φ = D(Θ) (exact when Θ̇, Θ̈ are exact derivatives)."""
        phi = inverse_dynamics(robot, theta.q, theta.v, theta.a)
        return cls(robot, phi, theta, robot.check_configuration("q0", q0).copy(), theta.duration, dict(info or {}))

    def adapt(self, robot: Robot, *, previous_fingerprint: str | None = None) -> "SynergySet":
        """The same responses Θ on a new body: Φ = D_new(Θ).

        The paper's point: synergies and their responses evolve together with
        the body. Θ keeps solving the same reaches; the torques that produce it
        are recomputed with the new dynamics.
        """
        info = dict(self.info)
        info["adapted_from_fingerprint"] = previous_fingerprint or self.robot.fingerprint
        return SynergySet.from_responses(robot, self.theta, self.q0, info=info)

    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write the set to ``path`` (.npz with JSON metadata), atomically."""
        from .storage import save

        return save(self, path)

    @classmethod
    def load(cls, path: str | os.PathLike[str], robot: Robot | None = None, *, adapt: bool = False) -> "SynergySet":
        """Read a saved set; see :func:`synergy_pin.storage.load`."""
        from .storage import load

        return load(path, robot, adapt=adapt)

    # -------------------------------------------------------------- properties
    @property
    def n_synergies(self) -> int:
        return int(self.phi.shape[0])

    @property
    def n_steps(self) -> int:
        return self.theta.n_steps

    @property
    def t(self) -> NDArray[np.float64]:
        return self.theta.t

    def subset(self, idx: Sequence[int] | NDArray[np.intp]) -> "SynergySet":
        """The synergies ``idx`` and their responses, as a new set."""
        idx = np.asarray(idx, dtype=np.intp)
        info = dict(self.info)
        info["subset_of"] = self.n_synergies
        return SynergySet(self.robot, self.phi[idx], self.theta[idx], self.q0, self.duration, info)

    def _solver(self) -> tuple[Interpolator, Projector]:
        """Factorisations reused by every solve, built on first use."""
        if self._interp is None or self._proj is None:
            self._interp = Interpolator.build(self.theta.q, self.theta.v, self.q0)
            self._proj = Projector.build(self.phi, trapezoid_weights(self.duration, self.n_steps))
        return self._interp, self._proj

    # ------------------------------------------------------------------ targets
    def targets_from(
        self, q_targets: ArrayLike | None, ee_targets: ArrayLike | None
    ) -> NDArray[np.float64]:
        """Joint targets (M, nv) from joint or end-effector targets (exactly one given).

        End-effector targets (M, 3) or (M, 2) for planar arms [m] are solved by
        :func:`~synergy_pin.kinematics.inverse_kinematics` from q0.
        """
        if (q_targets is None) == (ee_targets is None):
            raise InvalidInputError("give exactly one of q_target / ee_target")
        robot = self.robot
        if q_targets is not None:
            qt = as_float_array("q_target", np.atleast_2d(q_targets), (None, robot.nv), hint=f"{robot.nv} joint values per target")
            for i, q in enumerate(qt):
                bad = np.flatnonzero((q < robot.lower - 1e-9) | (q > robot.upper + 1e-9))
                if bad.size:
                    j = int(bad[0])
                    raise UnreachableTargetError(
                        f"joint target {i} puts joint '{robot.joint_names[j]}' at {q[j]:.6g}, outside "
                        f"its limits [{robot.lower[j]:.6g}, {robot.upper[j]:.6g}]"
                    )
            return qt
        ee = np.atleast_2d(np.asarray(ee_targets, dtype=float))
        if ee.ndim != 2:
            raise InvalidInputError(f"ee_target has shape {ee.shape}; give (3,) or (M, 3)")
        return np.stack([inverse_kinematics(robot, p, x_init=self.q0) for p in ee])

    # ------------------------------------------------------------------ solving
    def solve(
        self,
        q_target: ArrayLike | None = None,
        ee_target: ArrayLike | None = None,
        *,
        verify: bool = True,
    ) -> Solution:
        """Solve one reach from ``q0`` to a joint target (nv,) or a hand target (3,) [m].

        ``verify=False`` skips the forward simulation (``err_forward*`` are then ``None``).
        """
        if q_target is not None and np.ndim(q_target) != 1:
            raise InvalidInputError(f"q_target must be one posture ({self.robot.nv},); use solve_many for several")
        if ee_target is not None and np.ndim(ee_target) != 1:
            raise InvalidInputError("ee_target must be one point; use solve_many for several")
        return self.solve_many(q_target, ee_target, verify=verify)[0]

    def solve_many(
        self,
        q_targets: ArrayLike | None = None,
        ee_targets: ArrayLike | None = None,
        *,
        verify: bool = True,
    ) -> list[Solution]:
        """Solve M reaches in one batch: joint targets (M, nv) or hand targets (M, 3) [m]."""
        qt = self.targets_from(q_targets, ee_targets)
        out = self._solve_arrays(qt, verify=verify, keep=True)
        sols = []
        t = self.t
        for i in range(qt.shape[0]):
            fwd = None
            if verify:
                fwd = Trajectory(t, out["fq"][i : i + 1], out["fv"][i : i + 1], out["fa"][i : i + 1])
            sols.append(
                Solution(
                    q_target=qt[i].copy(),
                    ee_target=out["ee_target"][i],
                    a=out["a"][i],
                    b=out["b"][i],
                    torques=out["u"][i],
                    torques_ideal=out["u_tilde"][i],
                    trajectory=Trajectory(t, out["q"][i : i + 1], out["v"][i : i + 1], out["acc"][i : i + 1]),
                    forward=fwd,
                    err_interpolation=float(out["err_interpolation"][i]),
                    err_projection=float(out["err_projection"][i]),
                    err_forward=float(out["err_forward"][i]) if verify else None,
                    err_forward_ee=float(out["err_forward_ee"][i]) if verify else None,
                    within_limits=bool(out["within_limits"][i]),
                )
            )
        return sols

    def evaluate(
        self, q_targets: ArrayLike, *, verify: bool = False, chunk: int = 512
    ) -> dict[str, NDArray[np.float64]]:
        """Errors only, for many joint targets (M, nv), in batches of ``chunk``.

        Returns arrays (M,) keyed ``err_interpolation``, ``err_projection`` and,
        with ``verify``, ``err_forward`` and ``err_forward_ee``.
        """
        qt = self.targets_from(q_targets, None)
        keys = ["err_interpolation", "err_projection"] + (["err_forward", "err_forward_ee"] if verify else [])
        parts: dict[str, list[NDArray[np.float64]]] = {k: [] for k in keys}
        for s in range(0, qt.shape[0], chunk):
            res = self._solve_arrays(qt[s : s + chunk], verify=verify, keep=False)
            for k in keys:
                parts[k].append(res[k])
        return {k: np.concatenate(v) for k, v in parts.items()}

    def interpolate(self, q_targets: NDArray[np.float64]) -> tuple[NDArray[np.float64], ...]:
        """Step 1: combinators ``a`` (M, K) and the interpolant with exact derivatives.

        Returns ``a`` and ``q``, ``v``, ``acc`` (M, N+1, nv) for joint targets (M, nv).
        Continuous joints move the short way round to their target angle.
        """
        interp, _ = self._solver()
        disp = np.asarray(q_targets, dtype=float) - self.q0
        cont = self.robot.continuous
        if self.robot._chart.cont_v.size:
            disp[:, cont] = self.robot.difference(q_targets, self.q0)[:, cont]
        A = interp.solve(disp)
        return A, combine_about(A, self.theta.q, self.q0), combine(A, self.theta.v), combine(A, self.theta.a)

    def _solve_arrays(self, qt: NDArray[np.float64], *, verify: bool, keep: bool) -> dict[str, NDArray[np.float64]]:
        """The four steps for M joint targets (M, nv), batched."""
        robot = self.robot
        _, proj = self._solver()
        A, q, v, acc = self.interpolate(qt)
        u_tilde = _rnea(robot, q, v, acc)
        B, err_p = proj.project(u_tilde)
        # Boundary residuals at T (angles wrapped) and at 0: positions, then velocities.
        res = np.concatenate([robot.difference(qt, q[:, -1]), v[:, -1], q[:, 0] - self.q0, v[:, 0]], axis=1)
        err_i = np.sqrt(np.einsum("ij,ij->i", res, res))
        out: dict[str, NDArray[np.float64]] = {"err_interpolation": err_i, "err_projection": err_p}
        if verify:
            u = combine(B, self.phi)
            fwd = simulate(robot, u, self.q0, self.duration)
            qT, vT = fwd.q[:, -1], fwd.v[:, -1]
            out["err_forward"] = np.sqrt(np.sum(robot.difference(qT, qt) ** 2, 1) + np.sum(vT**2, 1))
            p_goal = ee_positions(robot, qt)
            p_end = ee_positions(robot, qT)
            pd_end = ee_velocities(robot, qT, vT)
            out["err_forward_ee"] = np.sqrt(np.sum((p_end - p_goal) ** 2, 1) + np.sum(pd_end**2, 1))
            if keep:
                out.update(fq=fwd.q, fv=fwd.v, fa=fwd.a, u=u)
        if keep:
            inside = np.all((q >= robot.lower - 1e-9) & (q <= robot.upper + 1e-9), axis=(1, 2))
            out.update(
                a=A, b=B, q=q, v=v, acc=acc, u_tilde=u_tilde, within_limits=inside,
                ee_target=ee_positions(robot, qt),
            )
            if not verify:
                out["u"] = combine(B, self.phi)
        return out
