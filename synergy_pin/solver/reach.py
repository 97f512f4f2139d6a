"""The reach solver of one synergy set: the steps over batches of goals, with their factorisations cached.

Tasks resolve to goals (:mod:`synergy_pin.tasks`), goals of one signature form
a :class:`~.batch.ReachBatch`, and :meth:`ReachSolver.run` takes a batch through
the steps: the plan (:mod:`.planning`), the ideal torque and its projection
within the torque limits, the simulation and, when asked, refinement on the
conditions' residual (:mod:`.landing`, :mod:`.refine`).
"""

from __future__ import annotations

from dataclasses import replace
from functools import cached_property
from typing import Any, Sequence

import numpy as np
from numpy.typing import NDArray

from ..dynamics import inverse_dynamics, mass_matrix, simulate
from ..exceptions import InvalidInputError
from ..limits import LimitSpec, MixStage, PlanStage, resolve_limits
from ..robot import Robot
from ..tasks import Goal, Setting, Task
from ..tasks.conditions import Row
from ..tonic import check_tonic, tonic_torque
from ..trajectory import Trajectory, trapezoid_weights
from .batch import ReachBatch, group_goals
from .feedback import open_loop_of, track_reaches
from .hand import CRITERIA, hand_metric
from .constraints import ActiveLimits
from .kernels import Interpolator, Projector, combine, constraint_matrix
from .landing import Landing
from .options import PROJECTIONS, Actuation, SolveOptions, check_projection
from .planning import plan
from .projection import MixQP, mix_qp, within_mix_limits
from .refine import refine
from .span import SetMaking
from .tracking import ReferenceStart, refine_from_reference
from .result import ReachResult
from .solution import Evaluation, Solution
from .steps import Interpolation, Projection, forward_check, ideal_torques, project

__all__ = ["ReachSolver", "ReachResult", "SolveOptions", "Actuation", "PROJECTIONS", "check_projection"]


class ReachSolver:
    """The steps for one set of synergies Φ and responses Θ from rest at ``q0``.

    The constraint factorisations (one per distinct set of interpolation rows),
    the projection's SVD and the limits' rows are built on first use and reused
    by every solve.
    """

    def __init__(
        self,
        robot: Robot,
        phi: NDArray[np.float64],
        theta: Trajectory,
        q0: NDArray[np.float64],
        duration: float,
        hand_mode: str = "auto",
        tonic: str = "none",
        projection: str = "l2",
        criterion: str = "norm",
        making: SetMaking | None = None,
    ) -> None:
        self.robot, self.phi, self.theta, self.q0, self.duration = robot, phi, theta, q0, duration
        #: How the set was made (its proto-task classes, exploration): what the span check's advice names.
        self.making = making or SetMaking()
        #: How ``HandReach(mode="auto")`` tasks are solved with this set: as it was developed.
        self.hand_mode = hand_mode
        #: The tonic torque outside the synergies (:mod:`synergy_pin.tonic`); Φ is the phasic part.
        self.tonic = check_tonic(tonic)
        #: The projection's metric: "l2" (the paper) or "inertia" (M(q0)⁻¹, see :data:`PROJECTIONS`).
        self.projection = check_projection(projection)
        #: The hand-space criterion the set was developed with: what ``SolveOptions(criterion="auto")`` uses.
        self.criterion = criterion if criterion in CRITERIA else "norm"
        self._interpolators: dict[tuple[Row, ...], Interpolator] = {}
        self._metrics: dict[str, NDArray[np.float64] | None] = {}
        self._rest: dict[tuple[Row, ...], NDArray[np.float64]] = {}
        self._limits: dict[LimitSpec, ActiveLimits] = {}

    def interpolator(self, rows: tuple[Row, ...]) -> Interpolator:
        """The factorised conditions ``rows`` on Θ."""
        interp = self._interpolators.get(rows)
        if interp is None:
            interp = self._interpolators[rows] = Interpolator.build(self.theta.q, self.theta.v, self.q0, rows)
        return interp

    @cached_property
    def weights(self) -> NDArray[np.float64]:
        return trapezoid_weights(self.duration, self.theta.n_steps)

    @cached_property
    def metric_matrix(self) -> NDArray[np.float64] | None:
        """W (nv, nv) of the projection's metric, ``None`` for the paper's L2."""
        if self.projection == "l2":
            return None
        return np.asarray(np.linalg.inv(mass_matrix(self.robot, self.q0)), dtype=np.float64)

    @cached_property
    def projector(self) -> Projector:
        return Projector.build(self.phi, self.weights, metric=self.metric_matrix)

    @cached_property
    def plan_stage(self) -> PlanStage:
        """The plan's rows for limits: Θ − q0 and Θ̇ at every sample, (N+1, nv, K) each."""
        dq = np.ascontiguousarray((self.theta.q - self.q0).transpose(1, 2, 0))
        dv = np.ascontiguousarray(self.theta.v.transpose(1, 2, 0))
        return PlanStage(self.theta.t, self.q0, dq, dv)

    @cached_property
    def mix_stage(self) -> MixStage:
        """The actuation's rows for limits: Φ at every sample, (N+1, nv, K)."""
        return MixStage(self.theta.t, np.ascontiguousarray(self.phi.transpose(1, 2, 0)))

    @cached_property
    def mix_qp(self) -> MixQP:
        """The projection's objective as a QP (for mixes that must keep limits)."""
        return mix_qp(self.phi, self.weights, self.metric_matrix)

    def limits(self, options: SolveOptions = SolveOptions()) -> ActiveLimits:
        """The limits ``options.limits`` asks for, on this set (resolved once per spec)."""
        spec = options.limits
        act = self._limits.get(spec)
        if act is None:
            act = self._limits[spec] = ActiveLimits(resolve_limits(self.robot, spec), self.plan_stage, lambda: self.mix_stage)
        return act

    def metric(self, criterion: str) -> NDArray[np.float64] | None:
        """W of a hand-space criterion (``"auto"``: the set's own, see ``self.criterion``)."""
        if criterion == "auto":
            criterion = self.criterion
        if criterion not in self._metrics:
            self._metrics[criterion] = hand_metric(criterion, self.theta.q, self.q0, self.phi, self.weights)
        return self._metrics[criterion]

    # ------------------------------------------------------------------ batches
    def batch(self, goals: Sequence[Goal]) -> ReachBatch:
        return ReachBatch.from_goals(self.robot, self.q0, goals)

    def joint_batch(self, q_targets: NDArray[np.float64]) -> ReachBatch:
        return ReachBatch.from_joint_targets(self.robot, self.q0, q_targets)

    @property
    def setting(self) -> Setting:
        """Where this set's tasks resolve: its robot, q0, time grid and hand mode."""
        return Setting(self.robot, self.q0, self.theta.t, self.hand_mode)

    def goals(self, tasks: Sequence[Task]) -> list[Goal]:
        """Each task resolved in this set's :attr:`setting`.

        A hand task left on ``mode="auto"`` takes the set's own ``hand_mode``
        (the way its proto-tasks were posed in development), when known.
        """
        at = self.setting
        kind = type(tasks[0]) if tasks else None
        if len(tasks) > 1 and all(type(t) is kind for t in tasks):  # one kind: it may batch their work
            return kind.goals(tasks, at)  # type: ignore[union-attr]
        return [t.goal(at) for t in tasks]

    # ------------------------------------------------------------------- steps
    def interpolate(self, batch: ReachBatch, options: SolveOptions = SolveOptions()) -> Interpolation:
        """Step 1, within the joint limits (when asked) and in hand space for hand-space tasks (:mod:`.planning`)."""
        return plan(self, batch, options)

    def rest_matrix(self, rows: tuple[Row, ...]) -> NDArray[np.float64]:
        """The linear conditions ``rows`` on α (R nv, K) (the hand-space solves' non-hand conditions)."""
        if rows not in self._rest:
            self._rest[rows] = constraint_matrix(self.theta.q, self.theta.v, self.q0, rows)
        return self._rest[rows]

    def project(
        self, u_tilde: NDArray[np.float64], options: SolveOptions = SolveOptions(), tonic: NDArray[np.float64] | None = None
    ) -> Projection:
        """Step 3, within the limits on the actuation (see :mod:`.projection`).

        ``u_tilde`` (M, N+1, nv): the ideal torques ũ; ``tonic`` (M, N+1, nv): their tonic
        part, which the synergies do not carry (they project ``ũ − τ_tonic``, and
        the limits bound ``τ_tonic + Φβ``).
        """
        phasic = u_tilde if tonic is None else u_tilde - tonic
        proj = project(self.projector, phasic, self.phi)
        effort = self.robot.torque_limits  # saturation is reported against the URDF, kept or not
        saturated = ~effort.inside(u_tilde, axis=1) if not effort.is_empty else np.zeros(u_tilde.shape[0], dtype=bool)
        limits = self.limits(options)
        if not limits.on_mix:
            return replace(proj, torques_ideal=u_tilde, saturated=saturated)
        u = combine(proj.beta, self.phi)
        over = np.flatnonzero(limits.mix_exceeds(u if tonic is None else u + tonic))
        if over.size == 0:
            return replace(proj, torques_ideal=u_tilde, saturated=saturated)
        beta, err = proj.beta.copy(), proj.err_projection.copy()
        assert proj.err_metric is not None
        err_m = proj.err_metric.copy()
        limited = np.zeros(u_tilde.shape[0], dtype=bool)
        for i in over:
            rows = limits.mix_rows(None if tonic is None else tonic[i])
            assert rows is not None
            b_i, e_i, act = within_mix_limits(self.mix_qp, rows.bounds, phasic[i], beta[i])
            if act:
                beta[i], err_m[i], limited[i] = b_i, e_i, True
                r = (phasic[i] - combine(b_i[None], self.phi)[0]) * self.projector.sqrt_w
                err[i] = float(np.sqrt(np.sum(r * r)))
        return Projection(beta, u_tilde, err, limited, saturated, err_m, proj.norm_metric)

    def mix_within_limits(self, beta: NDArray[np.float64], options: SolveOptions = SolveOptions(),
                          tonic: NDArray[np.float64] | None = None) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
        """Mixes β (M, K) moved inside the limits on the actuation, each to the mix inside them
        closest to Φβ in the projection's metric; and (M,) which ones moved. ``tonic`` (M, N+1, nv):
        a torque added to each mix (the limits bound the sum).

        For actuations that choose β without the inverse dynamics (a learned map)."""
        beta = np.array(beta, dtype=float, copy=True)
        moved = np.zeros(beta.shape[0], dtype=bool)
        limits = self.limits(options)
        if limits.mix_rows() is None:
            return beta, moved
        u = combine(beta, self.phi)
        for i in np.flatnonzero(limits.mix_exceeds(u if tonic is None else u + tonic)):
            rows = limits.mix_rows(None if tonic is None else tonic[i])
            assert rows is not None
            b_i, _, on = within_mix_limits(self.mix_qp, rows.bounds, u[i], beta[i])
            if on:
                beta[i], moved[i] = b_i, True
        return beta, moved

    def actuation(self, beta: NDArray[np.float64], tonic: NDArray[np.float64] | None) -> NDArray[np.float64]:
        """The torques applied: ``τ_tonic + Φβ`` (M, N+1, nv) [N·m]."""
        u = combine(beta, self.phi)
        return u if tonic is None else u + tonic

    def run(
        self,
        batch: ReachBatch,
        options: SolveOptions = SolveOptions(),
        *,
        actuation: Actuation | None = None,
    ) -> ReachResult:
        """All steps for one batch, as ``options`` ask.

        ``actuation``: how a plan becomes a synergy mix instead of the paper's
        steps 2-3 (``β = Φ⁺(D(Θα) − τ_tonic)``), e.g. a map learned from observed
        data (:mod:`synergy_pin.learning`), which never calls D.
        """
        if options.feedback and actuation is not None:
            raise InvalidInputError(
                "feedback designs its gains on the arm's dynamics model (linearised along the plan), which a learned "
                "map's path never uses (it never calls the inverse dynamics); for feedback solve with model='dynamics' "
                "(without --learned-map), or drop feedback"
            )
        interp = self.interpolate(batch, options)
        if actuation is None:
            u_ideal, tonic = self._ideal_and_tonic(interp)
            proj = self.project(u_ideal, options, tonic)
        else:  # the actuation supplies its own tonic torque, if any (a learned map's measured one)
            proj = actuation(interp, options)
            tonic = proj.tonic
        fwd = None
        open_loop = None
        refinement = None
        assert batch.hand is not None and interp.q_final is not None
        if options.verify or options.refine or options.feedback:
            u = self.actuation(proj.beta, tonic)
            sim = (open_loop_of if options.feedback else simulate)(self.robot, u, self.q0, self.duration)
            # Open loop, each reach is measured at the hand position of its goal (for a hand target
            # solved through a posture: that posture's hand, as in the paper).
            fwd = forward_check(self.robot, sim, u, interp.q_final, batch.ee_target)
        if options.refine:
            assert fwd is not None
            landing = Landing.of(batch, interp.q_final)
            refinement = refine(
                self.robot, self.phi, self.q0, self.duration, proj.beta, fwd.trajectory, landing,
                limits=self.limits(options), tol=options.refine_tol, max_iter=options.refine_max_iter, tonic=tonic,
                sensitivities=options.refine_sensitivities,
            )
            # Reaches refined outside the limits, or not landed, are practised again from a path inside them
            # (:mod:`.tracking`); the others are kept as they are. Not with another actuation (a learned map
            # never calls D, and the practice starts from D of the reference path).
            if actuation is None:
                refinement, tonic = refine_from_reference(
                    self.robot, self.phi, self.q0, self.duration, refinement, landing, interp.trajectory,
                    interp.err_interpolation, batch.q_target, self._reference_start(options),
                    limits=self.limits(options), tol=options.refine_tol, max_iter=options.refine_max_iter, tonic=tonic,
                )
            open_loop = fwd
            # Refined, every hand task is measured at its hand target (refinement lands the hand).
            fwd = forward_check(self.robot, refinement.forward, self.actuation(refinement.beta, tonic), interp.q_final, batch.hand)
        tracking = None
        if options.feedback:
            assert fwd is not None
            tracking = track_reaches(self.robot, self.duration, interp.trajectory, u, refinement, fwd.torques,
                                     options.feedback_weights)
            open_loop = open_loop or fwd
            # With feedback, every hand task is measured at its hand target (the loop lands the plan's end).
            fwd = forward_check(self.robot, tracking.closed.trajectory, tracking.plan.u_ff, interp.q_final, batch.hand)
        lim = self.robot.joint_limits
        inside = lim.inside(interp.trajectory.q, axis=1)
        if fwd is not None:
            inside = inside & lim.inside(fwd.trajectory.q, axis=1)
        return ReachResult(batch, interp, proj, fwd, inside, open_loop, refinement, tonic,
                           self.limits(options).limits, options.tolerance, tracking)

    def _ideal_and_tonic(self, interp: Interpolation) -> tuple[NDArray[np.float64], NDArray[np.float64] | None]:
        """Step 2, ũ = D(Θα) (M, N+1, nv), and the plans' tonic torque (``None`` without one) [N·m].

        With the gravity tonic, g(q) = D(q, 0, 0) rides in the same batched RNEA call as D(Θα) (each
        sample is computed on its own, so both are what two calls give)."""
        tr = interp.trajectory
        if self.tonic != "gravity":
            return ideal_torques(self.robot, interp), tonic_torque(self.robot, self.tonic, tr.q, self.q0, check=False)
        M = tr.q.shape[0]
        z = np.zeros_like(tr.v)
        tau = inverse_dynamics(self.robot, np.concatenate([tr.q, tr.q]), np.concatenate([tr.v, z]),
                               np.concatenate([tr.a, z]), check=False)
        return tau[:M], tau[M:]

    def _reference_start(self, options: SolveOptions) -> ReferenceStart:
        """Steps 2-3 for reference paths (see :mod:`.tracking`): their tonic torque, β and err_P."""

        def start(refs: Trajectory, u_ref: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64] | None]:
            tonic = tonic_torque(self.robot, self.tonic, refs.q, self.q0, check=False)
            proj = self.project(u_ref, options, tonic)
            return proj.beta, proj.err_projection, tonic

        return start

    def solve(
        self,
        tasks: Sequence[Task],
        options: SolveOptions = SolveOptions(),
        *,
        actuation: Actuation | None = None,
        controller: str = "dynamics",
    ) -> list[Solution]:
        """Solutions in the order of ``tasks``, of any kind; tasks with different conditions run as separate batches.

        ``actuation``/``controller``: see :meth:`run` (``controller`` names it in the solutions).
        """
        goals = self.goals(tasks)
        out: list[Solution | None] = [None] * len(goals)
        for idx, group in group_goals(goals):
            res = self.run(self.batch(group), options, actuation=actuation)
            for i, sol in zip(idx, res.solutions(self.phi)):
                out[i] = sol if controller == "dynamics" else replace(sol, controller=controller)
        return [s for s in out if s is not None]

    def evaluate(self, q_targets: NDArray[np.float64], options: SolveOptions = SolveOptions(verify=False, best_fit=True), *, chunk: int = 512) -> Evaluation:
        """Errors only, for many joint targets (M, nv), in batches of ``chunk``."""
        return self._evaluate(self.joint_batch(q_targets), options, chunk)

    def evaluate_tasks(self, tasks: Sequence[Task], options: SolveOptions = SolveOptions(verify=False, best_fit=True), *, chunk: int = 512) -> Evaluation:
        """Errors only, for many tasks (hand targets in hand space, ...), in batches of ``chunk``."""
        goals = self.goals(tasks)
        groups = group_goals(goals)
        if len(groups) != 1:
            raise InvalidInputError("evaluate_tasks needs tasks of one kind (the same conditions)")
        return self._evaluate(self.batch(goals), options, chunk)

    def evaluate_batch(self, batch: ReachBatch, options: SolveOptions = SolveOptions(verify=False, best_fit=True), *, chunk: int = 512) -> Evaluation:
        """Errors only, for a batch resolved before (it must share this solver's robot and q0)."""
        if batch.robot is not self.robot and batch.robot.fingerprint != self.robot.fingerprint:
            raise InvalidInputError("the batch was resolved for another robot")
        if not np.array_equal(batch.q0, self.q0):
            raise InvalidInputError("the batch was resolved for another start posture")
        return self._evaluate(batch, options, chunk)

    def _evaluate(self, batch: ReachBatch, options: SolveOptions, chunk: int) -> Evaluation:
        parts: dict[str, list[NDArray[Any]]] = {"i": [], "p": [], "f": [], "e": [], "h": [], "s": [], "r": [], "w": []}
        for s in range(0, batch.size, chunk):
            res = self.run(batch.take(slice(s, s + chunk)), options)
            parts["i"].append(res.interpolation.err_interpolation)
            parts["p"].append(res.projection.err_projection)
            parts["r"].append(res.projection.relative_error)
            parts["w"].append(res.within_limits)
            if res.forward is not None:
                parts["f"].append(res.forward.err_forward)
                parts["e"].append(res.forward.err_forward_ee)
                parts["h"].append(res.forward.hand_error)
                parts["s"].append(res.forward.hand_speed)
        cat = {k: np.concatenate(v) if v else None for k, v in parts.items()}
        assert cat["i"] is not None and cat["p"] is not None
        return Evaluation(cat["i"], cat["p"], cat["f"], cat["e"], cat["h"], cat["s"], cat["r"], cat["w"])
