"""The span check's batched point reaches (solver.span._point_reaches_spanned) against its task-by-task check.

Point reaches in hand space are checked all together (one batched Jacobian and SVD); every other task, and
any point reach that misses, goes through the per-task stack of blocks (``_gap``), the slow reference. The
two must agree on which tasks are spanned, and a refused task must be described by the per-task check.
"""

from __future__ import annotations

import pytest

import synergy_pin as sp
from synergy_pin.solver import span


@pytest.fixture(scope="module")
def ur5() -> sp.Robot:
    return sp.Robot.load("ur5")


def _check(syn: sp.SynergySet, tasks: list, tol: sp.tasks.Tolerance = sp.tasks.DEFAULT_TOLERANCE) -> list:
    solver = syn.solver
    batch = solver.batch(solver.goals(tasks))
    fast = span._point_reaches_spanned(solver, batch, tol)
    slow = [span._gap(solver, batch, i, tol, solver.making) for i in range(batch.size)]
    got = span.span_gaps(solver, batch, tol, solver.making)
    assert all(not f or s is None for f, s in zip(fast, slow))  # spanned together: spanned alone
    assert got == slow  # and the check as a whole is the task-by-task one
    return got


def test_spanned_point_reaches_agree_with_the_per_task_check(ur5: sp.Robot) -> None:
    syn = sp.SynergySet.explore(ur5, sp.signals.minimum_jerk(ur5, 12, n_steps=60, seed=0))
    targets, _ = sp.tasks.reach_targets(ur5, 6, seed=2)
    tasks = [sp.HandReach(p) for p in targets]
    solver = syn.solver
    batch = solver.batch(solver.goals(tasks))
    assert span._point_reaches_spanned(solver, batch, sp.tasks.DEFAULT_TOLERANCE).all()
    assert _check(syn, tasks) == [None] * 6
    joint = solver.batch(solver.goals([sp.JointReach(ur5.q0 + 0.05)]))  # not a point reach in hand space
    assert not span._point_reaches_spanned(solver, joint, sp.tasks.DEFAULT_TOLERANCE).any()
    _check(syn, [sp.JointReach(ur5.q0 + 0.05)])  # checked task by task (here: not spanned, rank 5 of 6)


def test_point_reaches_the_responses_cannot_span_are_described_task_by_task(ur5: sp.Robot) -> None:
    """Two responses cannot put the hand anywhere and stop there: every reach is refused, with the per-task
    check's account of the condition it misses most."""
    syn = sp.SynergySet.explore(ur5, sp.signals.minimum_jerk(ur5, 2, n_steps=60, seed=0))
    targets, _ = sp.tasks.reach_targets(ur5, 3, seed=2)
    gaps = _check(syn, [sp.HandReach(p) for p in targets])
    assert all(g is not None for g in gaps)
    assert all(not f for f in span._point_reaches_spanned(syn.solver, syn.solver.batch(syn.solver.goals(
        [sp.HandReach(p) for p in targets])), sp.tasks.DEFAULT_TOLERANCE))


def test_a_tighter_tolerance_is_judged_alike(ur5: sp.Robot) -> None:
    """Near the line between spanned and not, both checks decide alike: tolerances from loose to far below
    what the responses meet."""
    syn = sp.SynergySet.explore(ur5, sp.signals.minimum_jerk(ur5, 12, n_steps=60, seed=0))
    targets, _ = sp.tasks.reach_targets(ur5, 4, seed=3)
    tasks = [sp.HandReach(p) for p in targets]
    for scale in (1.0, 1e-6, 1e-12):
        tol = sp.tasks.Tolerance(hand=1e-4 * scale, hand_speed=1e-3 * scale, joint_speed=1e-3 * scale)
        _check(syn, tasks, tol)
