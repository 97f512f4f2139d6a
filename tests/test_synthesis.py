"""Reduction, development, the subset/PCA study and saved synergy sets."""

from __future__ import annotations

import numpy as np
import pytest

import synergy_pin as sp
from synergy_pin.paper.comparison import evaluate_subsets, pca_set, random_subsets, rank_correlation, subset_study
from synergy_pin.kinematics import inverse_kinematics
from synergy_pin.synergies import SynergySet
from synergy_pin.synthesis import develop, reduce, workspace_grid
from synergy_pin.tasks import circle_targets
from synergy_pin.trajectory import trapezoid_weights


@pytest.fixture(scope="module")
def development(random_set: SynergySet):
    return develop(random_set, target_error=1e-3, max_synergies=12, seed=0)


@pytest.fixture(scope="module")
def table_targets(arm: sp.Robot) -> np.ndarray:
    return np.stack([inverse_kinematics(arm, p) for p in circle_targets(arm)])


def test_reduction_makes_one_synergy_per_proto_task(random_set: SynergySet, arm: sp.Robot) -> None:
    protos = np.array([[0.3, 1.0], [1.2, 1.4], [0.9, 2.2]])
    red = reduce(random_set, protos)
    assert red.n_synergies == 3
    # Θ_k = Θ0 a_k and Φ_k = D(Θ_k)
    plan = random_set.interpolate(protos).trajectory
    q, v, a = plan.q, plan.v, plan.a
    np.testing.assert_allclose(red.theta.q, q)
    np.testing.assert_allclose(red.phi, sp.inverse_dynamics(arm, q, v, a), atol=1e-12)
    # Each proto-task is solved exactly by its own synergy, and the synergy drives the arm there.
    for k, sol in enumerate(red.solve_many(q_targets=protos)):
        assert sol.err_interpolation < 1e-12
        assert sol.err_projection < 1e-9 * np.sqrt(np.sum(trapezoid_weights(1.0, 1000) * np.sum(red.phi[k] ** 2, -1)))
        assert sol.err_forward < 1e-6
    assert red.info["proto_tasks"] == protos.tolist()


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_development_meets_the_papers_reduction(seed: int, development, random_set: SynergySet) -> None:
    """Paper: "about 6" synergies bring the mean err_P to about 1e-3, a 15-fold reduction from 90.

    We read "about 6" as 6 ± 2 and check it for three development seeds (the
    seed draws the first two proto-tasks), so the bound is not a property of seed 0.
    8 synergies is an 11-fold reduction.
    """
    dev = development if seed == 0 else develop(random_set, target_error=1e-3, max_synergies=12, seed=seed)
    last = dev.steps[-1]
    assert dev.converged and last.mean_error < 1e-3
    assert last.n_synergies <= 6 + 2, [s.mean_error for s in dev.steps]
    if seed:
        return
    assert development.steps[0].n_synergies == 2
    # each step adds the worst grid target of the previous one
    for prev, step in zip(development.steps, development.steps[1:]):
        assert step.added == int(np.argmax(np.where(np.isin(np.arange(prev.error_map.size), _indices(development, prev)), -np.inf, prev.error_map)))
        np.testing.assert_array_equal(step.proto_tasks[:-1], prev.proto_tasks)
    hist = development.history()
    assert [h["n_synergies"] for h in hist] == list(range(2, last.n_synergies + 1))
    assert all(len(h["error_map"]) == development.grid.size for h in hist)


def _indices(dev, step) -> list[int]:
    return [int(np.flatnonzero(np.all(dev.grid.q == p, axis=1))[0]) for p in step.proto_tasks]


def test_development_stops_at_max_synergies_and_is_seeded(random_set: SynergySet) -> None:
    g = workspace_grid(random_set.robot, 100)
    a = develop(random_set, target_error=1e-9, max_synergies=4, grid=g, seed=3)
    assert a.steps[-1].n_synergies == 4 and not a.converged
    b = develop(random_set, target_error=1e-9, max_synergies=4, grid=g, seed=3)
    np.testing.assert_array_equal(a.steps[-1].proto_tasks, b.steps[-1].proto_tasks)
    c = develop(random_set, target_error=1e-9, max_synergies=2, grid=g, seed=4)
    assert not np.array_equal(c.steps[0].proto_tasks, a.steps[0].proto_tasks)
    one = develop(random_set, target_error=1e-9, max_synergies=1, grid=g)
    assert one.steps[-1].n_synergies == 1
    with pytest.raises(sp.InvalidInputError, match="target error"):
        develop(random_set, target_error=0.0)
    with pytest.raises(sp.InvalidInputError, match="max synergies"):
        develop(random_set, max_synergies=0)


def test_workspace_grid_respects_limits(arm: sp.Robot) -> None:
    g = workspace_grid(arm, 400)
    assert g.shape == (20, 20) and g.size == 400
    assert np.all(g.q >= arm.lower) and np.all(g.q <= arm.upper)
    np.testing.assert_allclose(g.p, sp.kinematics.ee_positions(arm, g.q))


def test_batched_subset_evaluation_matches_one_by_one(random_set: SynergySet, table_targets: np.ndarray) -> None:
    idx = random_subsets(random_set.n_synergies, 6, 5, seed=1)
    batched = evaluate_subsets(random_set, idx, table_targets)
    for s, sub in enumerate(idx):
        ref = random_set.subset(sub).evaluate(table_targets).err_projection
        np.testing.assert_allclose(batched[s], ref, rtol=1e-9)


def test_reduced_set_beats_random_subsets_and_pca(development, random_set: SynergySet, table_targets: np.ndarray) -> None:
    study = subset_study(random_set, development.synergies, table_targets, n_subsets=100, seed=0)
    s = study.summary()
    assert study.subsets.shape == (100, 13)
    # Paper: the reduced set's worst case is no worse than the best subset's; mean ~2 orders lower.
    assert s["comparison"]["reduced_worst_no_worse_than_best_subset"]
    assert s["comparison"]["orders_of_magnitude_mean_vs_median_subset"] > 1.3
    assert s["comparison"]["orders_of_magnitude_mean_vs_pca"] > 1.0
    assert s["comparison"]["fraction_of_subsets_with_lower_mean"] == 0.0


def test_pca_set(random_set: SynergySet) -> None:
    pca = pca_set(random_set, 5)
    assert pca.n_synergies == 5 and 0 < pca.info["explained_fraction"] <= 1
    w = trapezoid_weights(random_set.duration, random_set.n_steps)[None, :, None]
    G = np.einsum("inj,knj->ik", pca.phi * w, pca.phi)
    np.testing.assert_allclose(G - np.diag(np.diag(G)), 0.0, atol=1e-10 * G.max())
    # responses are the forward dynamics of the components
    np.testing.assert_allclose(sp.simulate(random_set.robot, pca.phi).q, pca.theta.q)


def test_projection_error_predicts_forward_error(development) -> None:
    g = workspace_grid(development.synergies.robot, 225)
    e = development.synergies.evaluate(g.q, verify=True)
    assert rank_correlation(e.err_projection, e.err_forward_ee) > 0.8


def test_landing_report_under_binding_torque_limits_uses_the_limits_tolerance(development, tmp_path) -> None:
    """The landing test's "within effort" is TorqueLimits.inside's verdict: one tolerance for every limit check."""
    from synergy_pin.robot import MODELS_DIR
    from synergy_pin.solver import SolveOptions
    from synergy_pin.synthesis import landing_report

    syn0 = development.synergies
    probe = landing_report(syn0, 4, seed=5)
    peak = max(float(np.max(np.abs(s.torques))) for s in syn0.solve_many([sp.HandReach(p) for p in probe.targets],
                                                                          options=SolveOptions(verify=False)))
    path = tmp_path / "weak.urdf"  # the same body with motors that cannot give the free mixes' peak
    path.write_text((MODELS_DIR / "planar_arm_2dof.urdf").read_text().replace('effort="100"', f'effort="{0.7 * peak}"'))
    weak = sp.Robot.load(path, end_effector="hand")
    syn = SynergySet(weak, syn0.phi, syn0.theta, syn0.q0, syn0.duration)
    rep = landing_report(syn, 4, seed=5)
    assert rep.torque_limits_active > 0
    sols = syn.solve_many([sp.HandReach(p) for p in rep.targets], options=SolveOptions(refine=True))
    np.testing.assert_array_equal(rep.in_effort, [bool(weak.torque_limits.inside(s.torques, axis=0)) for s in sols])
    np.testing.assert_array_equal(rep.inside, [s.within_limits for s in sols])
    assert rep.record()["refined_within_effort"] == int(rep.in_effort.sum()) >= 3
    assert rep.record()["failures"] >= int((~rep.in_effort).sum())
