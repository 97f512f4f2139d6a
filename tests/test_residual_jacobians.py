"""The conditions' own residual Jacobians (Condition.residual_jacobian_each) against finite differences.

Refinement needs ∂r/∂β = ∂r/∂q · Sq + ∂r/∂v · Sv at each condition's sample. The slow reference is the
generic route it takes for a condition without that form: the residual differenced along the paths
``x ± ε S_k``. Both must agree on every condition kind that declares one, and a condition that does not
must still be refined (by that generic route).
"""

from __future__ import annotations

import numpy as np
import pytest

import synergy_pin as sp
from synergy_pin.solver import SolveOptions
from synergy_pin.solver import refine as refine_module
from synergy_pin.solver.landing import Landing
from synergy_pin.tasks.conditions import HandAt, HandAtRest, PostureAt, VelocityAt


def _central(cond_kind, conds, robot, q, v, Sq, Sv, q_end, n, eps=1e-6):  # type: ignore[no-untyped-def]
    """(B, w, K) central differences of residual_each along x ± ε S_k (the reference)."""
    B, _, nv, K = Sq.shape
    out = []
    for k in range(K):
        up = cond_kind.residual_each(conds, robot, q + eps * Sq[..., k], v + eps * Sv[..., k], q_end)
        dn = cond_kind.residual_each(conds, robot, q - eps * Sq[..., k], v - eps * Sv[..., k], q_end)
        out.append((up - dn) / (2 * eps))
    return np.stack(out, axis=-1)


@pytest.mark.parametrize("arm", ["ur5", "double_pendulum_continuous"])
def test_each_kind_matches_central_differences(arm: str) -> None:
    robot = sp.Robot.load(arm)
    rng = np.random.default_rng(1)
    B, n1, nv, K = 4, 11, robot.nv, 5
    lo, hi = robot.finite_limits()
    q = lo + (hi - lo) * rng.random((B, n1, nv))
    v = rng.uniform(-1, 1, (B, n1, nv))
    Sq, Sv = rng.normal(size=(B, n1, nv, K)), rng.normal(size=(B, n1, nv, K))
    q_end = q[:, -1]
    targets = sp.kinematics.ee_positions(robot, q[:, -1]) + 0.01
    kinds = [
        (HandAt, [HandAt(-1, targets[b], q_end[b]) for b in range(B)], n1 - 1),
        (HandAtRest, [HandAtRest(-1, np.zeros(nv)) for _ in range(B)], n1 - 1),
        (PostureAt, [PostureAt(4, q[b, 4] + 0.3) for b in range(B)], 4),
        (VelocityAt, [VelocityAt(6, np.full(nv, 0.2)) for _ in range(B)], 6),
    ]
    for kind, conds, n in kinds:
        got = kind.residual_jacobian_each(conds, robot, q[:, n], v[:, n], Sq[:, n], Sv[:, n], q_end)
        ref = _central(kind, conds, robot, q, v, Sq, Sv, q_end, n)
        assert got is not None and got.shape == ref.shape
        np.testing.assert_allclose(got, ref, rtol=0, atol=1e-7 * (1.0 + float(np.max(np.abs(ref)))))


def test_a_reach_batch_gets_the_differenced_jacobian_from_the_conditions() -> None:
    """Landing.jacobian_each on hand reaches equals refinement's differenced Jacobian, reach by reach."""
    robot = sp.Robot.load("ur5")
    full = sp.SynergySet.explore(robot, sp.signals.minimum_jerk(robot, 12, n_steps=60, seed=0))
    targets, _ = sp.tasks.reach_targets(robot, 3, seed=4)
    sols = full.solve_many(ee_targets=targets, options=SolveOptions(best_fit=True))
    solver = full.solver
    batch = solver.batch(solver.goals([sp.HandReach(p) for p in targets]))
    landing = Landing.of(batch, np.stack([s.trajectory.q[0, -1] for s in sols]))  # each plan: (1, N+1, nv)
    q = np.concatenate([s.forward.q for s in sols])
    v = np.concatenate([s.forward.v for s in sols])
    rng = np.random.default_rng(0)
    models = [(rng.normal(size=(61, robot.nv, 12)), rng.normal(size=(61, robot.nv, 12))) for _ in sols]
    idx = np.arange(len(sols))
    r = landing.residual_path(robot, q, v, idx)
    got = landing.jacobian_each(robot, q, v, models, idx)
    assert got is not None
    for i, (Sq, Sv) in enumerate(models):
        ref = refine_module._model_jacobian(robot, landing, i, q[i], v[i], r[i], Sq, Sv, full.duration)
        np.testing.assert_allclose(got[i], ref, rtol=0, atol=1e-5 * float(np.max(np.abs(ref))))


def test_a_condition_without_its_own_form_is_differenced(monkeypatch: pytest.MonkeyPatch) -> None:
    """Without the conditions' own derivatives (here: taken away from the hand point), refinement differences
    the residuals along the sensitivities, reach by reach, and the reaches still land."""
    robot = sp.Robot.load("ur5")
    full = sp.SynergySet.explore(robot, sp.signals.minimum_jerk(robot, 8, n_steps=100, seed=0))
    targets, _ = sp.tasks.reach_targets(robot, 2, seed=5)
    monkeypatch.delattr(HandAt, "residual_jacobian_each")  # back to the base class's None
    calls: list[int] = []
    real = refine_module._model_jacobian

    def counting(*args: object, **kwargs: object) -> np.ndarray:
        calls.append(1)
        return real(*args, **kwargs)  # type: ignore[arg-type]

    monkeypatch.setattr(refine_module, "_model_jacobian", counting)
    sols = full.solve_many(ee_targets=targets, refine=True)
    assert calls and all(s.landed for s in sols)
