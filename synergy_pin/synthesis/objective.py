"""What development lowers: the per-target error of a reduced set over the grid, and the record of one step.

:data:`OBJECTIVES` names the errors (the paper's projection error, the
relative one, or the simulated landing); :func:`torque_scale` is the unit of
the relative one; :class:`DevelopmentStep` is what each step of development
(greedy or optimised) leaves behind. :func:`map_stride` and :func:`coarse_view`
put the error map on a coarser quadrature than the set's own time grid."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from ..dynamics import inverse_dynamics
from ..exceptions import InvalidInputError
from ..robot import Robot
from ..solver import SolveOptions
from ..synergies import SynergySet
from ..tasks import HandReach
from ..trajectory import Trajectory
from ..validation import count
from .grid import WorkspaceGrid
from .reduction import reduce

__all__ = ["OBJECTIVES", "DevelopmentStep", "torque_scale", "map_stride", "coarse_view"]


#: What development lowers and stops on (see :func:`develop`), with the unit of ``target_error``.
OBJECTIVES = {
    "projection": "N·m·s^½ (err_P, the paper's)",
    "relative": "dimensionless (err_P over the ideal torque's norm, in the projection's metric)",
    "landing": "m (where the simulated hand ends, from the target)",
}


@dataclass(frozen=True)
class DevelopmentStep:
    """One stage of development: the proto-tasks so far and the error map they give."""

    proto_tasks: NDArray[np.float64]  # (P, nv) joint targets (hand mode: the postures the plans end in)
    error_map: NDArray[np.float64]  # (G,) err_projection over the grid
    added: int | None  # grid index of the proto-task added at this step (None at the start)
    proto_hand: NDArray[np.float64] | None = None  # (P, 3) hand targets [m] in hand mode
    measured: NDArray[np.bool_] | None = None  # (G,) which map values were measured (None: all; see .sparse)
    #: The class of each proto-task (:data:`~synergy_pin.synthesis.protos.PROTO_TASKS`); ``()``: all "point".
    classes: tuple[str, ...] = ()
    #: Per class other than "point": mean err_P [N·m·s^½] over its grid and how many of its tasks the set
    #: cannot plan (``{"via": {"mean_err_projection": ..., "unplannable": ...}}``); ``{}``: point only.
    class_errors: dict[str, dict[str, float]] = field(default_factory=dict)

    @property
    def n_synergies(self) -> int:
        return int(self.proto_tasks.shape[0])

    @property
    def mean_error(self) -> float:
        return float(np.mean(self.error_map))

    @property
    def max_error(self) -> float:
        return float(np.max(self.error_map))


def map_stride(n_steps: int, map_steps: int | None) -> int:
    """The stride of the error map's time grid: the coarsest uniform sub-grid of ``n_steps`` steps
    with at least ``map_steps`` steps (a divisor of ``n_steps``); 1 (every step) for ``None``."""
    if map_steps is None:
        return 1
    want = count("map steps", map_steps, 2)
    return max((s for s in range(1, n_steps + 1) if n_steps % s == 0 and n_steps // s >= want), default=1)


def coarse_view(syn: SynergySet, stride: int) -> SynergySet:
    """``syn`` sampled at every ``stride``-th time step (``stride`` divides N): the same Φ and Θ at fewer samples.

    Φ = D(Θ) − τ_tonic(Θ) holds sample by sample, so the view is exactly the set
    on the coarse grid; its solves integrate err_P by the trapezoid rule on N/stride
    steps instead of N. The boundary conditions (at t = 0 and T) are the same samples.
    """
    if stride == 1:
        return syn
    th = syn.theta
    if th.n_steps % stride:
        raise InvalidInputError(f"a stride of {stride} does not divide the set's {th.n_steps} time steps; "
                                "use map_stride() to choose one")

    def cut(x: NDArray[np.float64]) -> NDArray[np.float64]:
        return np.ascontiguousarray(x[:, ::stride])

    theta = Trajectory(th.t[::stride].copy(), cut(th.q), cut(th.v), cut(th.a))
    return SynergySet(syn.robot, cut(syn.phi), theta, syn.q0, syn.duration, syn.info, syn.tonic, syn.projection)


class _Grid:
    """The development grid as the objective sees it: per-target errors of a reduced set.

    ``map_steps``: measure projection errors on a uniform sub-grid of at least
    that many time steps (see :func:`map_stride`; ``None``: the set's own grid).
    The landing objective simulates, so it always uses the set's own grid.
    """

    def __init__(
        self, full: SynergySet, g: WorkspaceGrid, how: str, objective: str, idx: NDArray[np.intp] | None = None,
        criterion: str = "norm", map_steps: int | None = None,
    ) -> None:
        self.full, self.how, self.objective, self.criterion = full, how, objective, criterion
        self.stride = 1 if objective == "landing" else map_stride(full.n_steps, map_steps)
        self.idx = np.arange(g.size) if idx is None else idx
        self.targets = (g.p if how == "hand" else g.q)[self.idx]
        self.options = SolveOptions(verify=objective == "landing", best_fit=True, criterion=criterion)
        if how == "hand":
            self.batch = full.batch([HandReach(p, mode="hand") for p in self.targets])
        else:
            self.batch = full.batch(q_targets=self.targets)

    def reduced(self, protos: NDArray[np.float64]) -> SynergySet:
        if self.how == "hand":
            return reduce(self.full, hand_targets=protos, criterion=self.criterion)
        return reduce(self.full, protos)

    @property
    def map_steps(self) -> int:
        """The time steps the error map is integrated on."""
        return self.full.n_steps // self.stride

    def errors(self, syn: SynergySet, idx: NDArray[np.intp] | None = None) -> NDArray[np.float64]:
        """Per-target errors (G,) of ``syn`` over the grid, or (n,) over its targets ``idx``."""
        batch = self.batch if idx is None else self.batch.take(idx)
        ev = coarse_view(syn, self.stride).evaluate(batch=batch, options=self.options)
        if self.objective == "landing":
            assert ev.hand_error is not None
            return ev.hand_error
        if self.objective == "relative":
            assert ev.relative_error is not None
            return ev.relative_error
        return ev.err_projection


def torque_scale(
    robot: Robot, q_targets: NDArray[np.float64], duration: float, n_steps: int, *,
    q0: NDArray[np.float64] | None = None, max_targets: int = 100,
) -> float:
    """The arm's torque scale [N·m·s^½]: what a typical reach's torque weighs in err_P's norm.

    For each joint target (G, nv) [rad | m], the joint-space minimum-jerk path
    from ``q0`` to it in ``duration`` [s] on ``n_steps`` steps, its torque
    ``u = D(q)`` (holding torque and damping included) and that torque's L2 norm
    ``sqrt(∫ ‖u‖² dt)`` (trapezoidal weights, as err_P); the scale is the RMS of
    these norms. At most ``max_targets`` targets, evenly spaced in the list,
    are used. A relative error ``err_P / scale`` then means the same on a light
    arm and on a heavy one.
    """
    from ..signals import minimum_jerk_profile
    from ..trajectory import time_grid, trapezoid_weights

    start = robot.q0 if q0 is None else np.asarray(q0, dtype=float)
    q_t = np.asarray(q_targets, dtype=float).reshape(-1, robot.nv)
    if q_t.shape[0] > max_targets:
        q_t = q_t[np.linspace(0, q_t.shape[0] - 1, max_targets).round().astype(int)]
    t = time_grid(duration, n_steps)
    s, ds, dds = minimum_jerk_profile(t, duration)
    w = trapezoid_weights(duration, n_steps)
    total = 0.0
    for chunk in range(0, q_t.shape[0], 25):  # (25, N+1, nv) at a time
        dq = robot.difference(q_t[chunk:chunk + 25], start)[:, None, :]
        q = start + s[None, :, None] * dq
        u = inverse_dynamics(robot, q, ds[None, :, None] * dq, dds[None, :, None] * dq)
        total += float(np.sum(np.einsum("n,kn->k", w, np.sum(u**2, axis=2))))
    return float(np.sqrt(total / q_t.shape[0]))
