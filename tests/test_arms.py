"""End to end on every supported arm: the 3-DOF planar arm and the example-robot-data arms.

For each arm: load it with its model card, check the start posture, explore with
a few minimum-jerk signals, develop a small synergy set and solve held-out hand
targets with the forward check. Then gravity: on a vertical arm (UR5) the
random exploration torques and the synthesized synergies are offsets around
the torque that holds the arm at q0.
"""

from __future__ import annotations

import numpy as np
import pytest

import synergy_pin as sp
from synergy_pin import signals
from synergy_pin.kinematics import ee_jacobians, ee_positions, sample_workspace
from synergy_pin.robot import CARDS_DIR, read_card
from synergy_pin.synergies import SynergySet
from synergy_pin.synthesis import Development, develop, workspace_grid

ERD_ARMS = ["ur5", "panda", "kinova", "z1"]
ARMS = ["planar_arm_3dof", *ERD_ARMS]

# z1's joint damping (1-2 N·m·s/rad) on light links makes M⁻¹B reach ~1300 1/s at
# q0: explicit RK4 would need N > ~470 steps for T = 1 s; on 300 steps simulate
# integrates the damping exponentially, so z1 runs on the same grid as the others.
N_STEPS = 300


@pytest.fixture(scope="module", params=ARMS)
def pipeline(request: pytest.FixtureRequest) -> tuple[sp.Robot, SynergySet, Development]:
    name = request.param
    robot = sp.Robot.load(name)
    sig = signals.minimum_jerk(robot, 20, n_steps=N_STEPS, seed=0)
    full = SynergySet.explore(robot, sig)
    # A solve interpolates exactly once the responses' end postures span the joint space: >= nv synergies.
    dev = develop(full, target_error=1e-3, max_synergies=max(6, robot.nv + 2),
                  grid=workspace_grid(robot, 50, seed=0), seed=0)
    return robot, full, dev


def _task_conditioning(robot: sp.Robot, x: np.ndarray) -> tuple[float, float]:
    J = ee_jacobians(robot, x)[list(robot.task_axes)]
    s = np.linalg.svd(J, compute_uv=False)
    return float(s[-1]), float(s[-1] / s[0])


# ----------------------------------------------------------------- the 3-DOF arm
def test_planar_arm_3dof_model() -> None:
    arm = sp.Robot.load("planar_arm_3dof")
    assert "planar_arm_3dof" in sp.bundled_models()
    assert arm.nv == 3 and arm.end_effector == "hand" and arm.task_axes == (0, 1)
    assert arm.joint_names == ["shoulder", "elbow", "wrist"]
    np.testing.assert_allclose(arm.q0, [np.pi / 4, np.pi / 2, 0.0])
    np.testing.assert_allclose(arm.lower, [-np.pi / 6, 0.0, -np.pi / 3])
    np.testing.assert_allclose(arm.upper, [3 * np.pi / 4, 5 * np.pi / 6, np.pi / 3])
    assert arm.workspace_span is None  # the whole joint range, like the 2-DOF arm
    masses = [arm.model.inertias[j].mass for j in range(1, 4)]
    np.testing.assert_allclose(masses, [1.4, 0.9, 0.4])
    np.testing.assert_allclose([arm.model.inertias[j].lever[0] for j in range(1, 4)], [0.11, 0.11, 0.04])
    izz = [arm.model.inertias[j].inertia[2, 2] for j in range(1, 4)]
    np.testing.assert_allclose(izz, [0.00806, 0.0124, 0.00043])
    # segment lengths 0.30, 0.25, 0.08: the hand frame is at the tip
    np.testing.assert_allclose(ee_positions(arm, np.zeros(3)), [0.63, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(ee_positions(arm, np.array([0.0, np.pi / 2, 0.0])), [0.30, 0.33, 0.0], atol=1e-12)
    # gravity along -z does no work in the horizontal plane
    x = sample_workspace(arm, 16, seed=2)
    np.testing.assert_allclose(sp.gravity_torque(arm, x), 0.0, atol=1e-12)
    assert arm.visual_model is not None and arm.visual_model.ngeoms >= 6


# --------------------------------------------------------------- start postures
@pytest.mark.parametrize("name", ARMS)
def test_start_posture_is_inside_limits_and_well_conditioned(name: str) -> None:
    robot = sp.Robot.load(name)
    card = read_card(CARDS_DIR / f"{name}.json")
    if card is not None and card.workspace_span is not None:
        # the card's q0 and span are used as given (not clipped onto a limit)
        np.testing.assert_array_equal(robot.q0, card.q0)
        assert robot.workspace_span == card.workspace_span
    lo, hi = robot.finite_limits()
    assert np.all(robot.q0 > lo + 0.3) and np.all(robot.q0 < hi - 0.3), (robot.q0, lo, hi)
    if robot.workspace_span is not None:
        # the whole box q0 ± span lies inside the joint limits
        blo, bhi = robot.workspace_box()
        np.testing.assert_allclose(blo, robot.q0 - robot.workspace_span)
        np.testing.assert_allclose(bhi, robot.q0 + robot.workspace_span)
    smallest, ratio = _task_conditioning(robot, robot.q0)
    assert smallest > 0.1 and ratio > 0.3, (smallest, ratio)


def test_kinova_needs_its_card_posture() -> None:
    # example-robot-data's own kinova posture lies outside the joint limits (it would be clipped)
    import warnings

    from example_robot_data import robots_loader

    robot = sp.Robot.load("kinova")
    assert robot.continuous.tolist() == [True, False, False, True, False, True]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        erd_q0 = robot.from_pinocchio(np.asarray(robots_loader.loader("kinova").robot.q0))
    assert np.any((erd_q0 < robot.lower) | (erd_q0 > robot.upper))
    card = np.asarray(read_card(CARDS_DIR / "kinova.json").q0)
    assert np.all((card > robot.lower) & (card < robot.upper))


# ------------------------------------------------------------------- end to end
def test_explore_develop_and_solve_held_out_hand_targets(pipeline) -> None:
    robot, full, dev = pipeline
    syn = dev.synergies
    assert full.n_synergies == 20 and np.all(np.isfinite(full.theta.q))
    assert syn.n_synergies == dev.max_synergies >= robot.nv
    assert np.isfinite(dev.steps[-1].mean_error)
    # development lowers the grid error
    assert dev.steps[-1].mean_error < dev.steps[0].mean_error
    # held-out hand targets: images of postures off the grid (other seed, inner box)
    targets = ee_positions(robot, sample_workspace(robot, 2, seed=123, margin=0.2))
    sols = syn.solve_many(ee_targets=targets, verify=True)
    assert len(sols) == 2
    for sol, p in zip(sols, targets):
        np.testing.assert_allclose(sol.ee_target, p, atol=1e-9)
        np.testing.assert_allclose(ee_positions(robot, sol.q_target), p, atol=1e-9)
        assert sol.err_interpolation < 1e-9
        assert np.all(np.isfinite(sol.torques)) and np.all(np.isfinite(sol.forward.q))
        # The synergies capture most of the ideal torque (relative projection error below 1) ...
        w = np.full(syn.n_steps + 1, syn.duration / syn.n_steps)
        u_norm = np.sqrt(np.sum(w * np.sum(sol.torques_ideal**2, axis=1)))
        assert sol.err_projection < u_norm, (sol.err_projection, u_norm)
        # ... and every reported error is what the arrays say (the forward check simulated this reach).
        for key, value in sol.residuals().items():
            assert value == pytest.approx(sol.errors()[key], rel=1e-9, abs=1e-12), key


def test_hand_target_out_of_reach_raises(pipeline) -> None:
    robot, _, dev = pipeline
    syn = dev.synergies
    far = ee_positions(robot, robot.q0) + np.array([3.0, 0.0, 0.0])  # every arm here reaches < 1 m
    with pytest.raises(sp.UnreachableTargetError, match="out of reach"):
        syn.solve(ee_target=far)
    with pytest.raises(sp.UnreachableTargetError):
        syn.solve_many(ee_targets=np.stack([ee_positions(robot, robot.q0), far]))
    if robot.is_planar:
        with pytest.raises(sp.UnreachableTargetError, match="off the plane"):
            syn.solve(ee_target=ee_positions(robot, robot.q0) + np.array([0.0, 0.0, 0.1]))


# -------------------------------------------------------------------- gravity
@pytest.fixture(scope="module")
def ur5() -> sp.Robot:
    return sp.Robot.load("ur5")


def test_random_exploration_is_offset_around_the_holding_torque(ur5: sp.Robot) -> None:
    g = sp.gravity_torque(ur5, ur5.q0)
    assert np.abs(g[1]) > 10 and np.abs(g[2]) > 10  # shoulder and elbow hold the arm up
    sig = signals.lowpass_random(ur5, 20, n_steps=300, seed=0)
    amp = np.asarray(sig.params["amplitude"])
    u = sig.torques
    # every signal is g(q0) + amp ⊙ w(t) with |w| <= 1
    assert np.all(np.abs(u - g) <= amp + 1e-12)
    # the time-mean over the batch is close to the holding torque, far from zero
    mean = u.mean(axis=(0, 1))
    assert np.all(np.abs(mean - g) <= 0.2 * amp), (mean - g) / amp
    np.testing.assert_allclose(mean[1:3], g[1:3], rtol=0.01)
    # and the responses stay in the workspace rather than falling under gravity
    tr = sp.simulate(ur5, u, ur5.q0, sig.duration)
    assert np.median(np.max(np.abs(tr.q - ur5.q0), axis=1)) < 0.5 * ur5.workspace_span
    assert np.all((tr.q >= ur5.lower) & (tr.q <= ur5.upper))


def test_synergies_carry_gravity_compensation(ur5: sp.Robot) -> None:
    g = sp.gravity_torque(ur5, ur5.q0)
    full = SynergySet.explore(ur5, signals.minimum_jerk(ur5, 20, n_steps=300, seed=0))
    syn = develop(full, max_synergies=8, grid=workspace_grid(ur5, 50, seed=0), seed=0).synergies
    # D of a rest trajectory at q0 is the holding torque
    rest = np.broadcast_to(ur5.q0, (1, syn.n_steps + 1, ur5.nv))
    np.testing.assert_allclose(sp.inverse_dynamics(ur5, rest, 0 * rest, 0 * rest)[0], np.broadcast_to(g, rest.shape[1:]))
    # every synergy starts from rest at q0 with zero acceleration (minimum-jerk responses),
    # so Φ_k(0) = D(q0, 0, 0) = g(q0): each synergy holds the arm up
    np.testing.assert_allclose(syn.theta.a[:, 0], 0.0, atol=1e-9)
    np.testing.assert_allclose(syn.phi[:, 0], np.broadcast_to(g, syn.phi[:, 0].shape), atol=1e-9)
    # the "reach" to q0 itself: the plan is rest, its ideal torque is g(q0) throughout,
    # and the synergy mix reproduces that holding torque to within 1 %
    sol = syn.solve(q_target=ur5.q0, verify=True)
    np.testing.assert_allclose(sol.alpha, 0.0, atol=1e-12)
    np.testing.assert_allclose(sol.torques_ideal, np.broadcast_to(g, sol.torques_ideal.shape), atol=1e-9)
    assert sol.err_projection < 0.01 * np.linalg.norm(g) * np.sqrt(syn.duration)
    np.testing.assert_allclose(sol.torques.mean(axis=0), g, atol=0.01 * np.linalg.norm(g))
