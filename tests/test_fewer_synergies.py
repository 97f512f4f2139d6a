"""Fewer synergies for the same accuracy: optimised proto-tasks, tonic torques, error measures (issue 11)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import synergy_pin as sp
from synergy_pin import signals
from synergy_pin.kinematics import ee_positions
from synergy_pin.robot import MODELS_DIR
from synergy_pin.synthesis import METHODS, DevelopmentSettings, Exploration, synthesize_with
from synergy_pin.tonic import progress, tonic_torque


@pytest.fixture(scope="module")
def small_full(arm: sp.Robot) -> sp.SynergySet:
    return sp.SynergySet.explore(arm, signals.lowpass_random(arm, 30, n_steps=300, seed=2))


def test_optimisation_never_ends_worse_than_its_start(small_full: sp.SynergySet) -> None:
    greedy = sp.develop(small_full, target_error=1e-9, max_synergies=5, grid_size=144, seed=0)
    opt = sp.develop(small_full, target_error=1e-9, max_synergies=5, grid_size=144, seed=0, optimize=True)
    assert opt.optimizations, "the optimisation ran"
    for o in opt.optimizations:
        assert o.mean_after <= o.mean_before
    assert opt.final_step.mean_error <= greedy.final_step.mean_error
    assert opt.synergies.n_synergies <= greedy.synergies.n_synergies
    rec = opt.synergies.info["development"]["optimizations"]
    assert rec and {"targets_before", "targets_after", "mean_before", "mean_after"} <= set(rec[0])


def test_tonic_none_reproduces_the_papers_numbers(arm: sp.Robot, random_set: sp.SynergySet) -> None:
    again = sp.SynergySet.explore(arm, random_set.phi, tonic="none")
    np.testing.assert_array_equal(again.phi, random_set.phi)
    a = sp.develop(random_set, target_error=1e-3, max_synergies=8, grid_size=100, seed=0)
    b = sp.develop(random_set.with_tonic("none"), target_error=1e-3, max_synergies=8, grid_size=100, seed=0)
    np.testing.assert_array_equal(a.synergies.phi, b.synergies.phi)
    np.testing.assert_array_equal(a.final_step.error_map, b.final_step.error_map)
    # and a planar arm in the horizontal plane feels no gravity: every tonic mode is the paper's
    g = random_set.with_tonic("gravity")
    np.testing.assert_allclose(g.phi, random_set.phi, atol=1e-12)


def test_the_ramp_is_the_holding_torque_at_both_ends(tmp_path: Path) -> None:
    ur5 = sp.Robot.load("ur5")
    full = sp.SynergySet.explore(ur5, signals.minimum_jerk(ur5, 8, n_steps=200, seed=0))
    q = full.theta.q
    ramp = tonic_torque(ur5, "ramp", q, full.q0)
    assert ramp is not None
    np.testing.assert_allclose(ramp[:, 0], np.broadcast_to(sp.gravity_torque(ur5, full.q0), ramp[:, 0].shape), atol=1e-12)
    np.testing.assert_allclose(ramp[:, -1], sp.gravity_torque(ur5, q[:, -1]), atol=1e-12)
    s = progress(q, full.q0)
    np.testing.assert_allclose(s[:, [0, -1]], [[0.0, 1.0]] * q.shape[0], atol=1e-12)
    # gravity mode: the tonic torque is g along the path, and a reach applies it plus the phasic mix
    syn = full.with_tonic("gravity")
    np.testing.assert_allclose(syn.phi + sp.gravity_torque(ur5, q), full.phi, atol=1e-9)
    target = ee_positions(ur5, ur5.q0) + np.array([0.05, -0.04, 0.03])
    sol = syn.solve(ee_target=target)
    plan = sol.trajectory.q[0]
    np.testing.assert_allclose(sol.torques, sp.gravity_torque(ur5, plan) + np.einsum("k,knj->nj", sol.beta, syn.phi),
                               atol=1e-9)
    # saved and loaded with its mode
    path = sp.save(syn, tmp_path / "tonic.npz")
    back = sp.load(path)
    assert back.tonic == "gravity" and sp.read_metadata(path)["tonic"] == "gravity"
    np.testing.assert_allclose(back.solve(ee_target=target).beta, sol.beta)


def _two_slides(tmp_path: Path, mass: float = 1.0) -> sp.Robot:
    """Two unit masses on independent prismatic joints from the base, no gravity: M = mass · I."""
    link = lambda name: (  # noqa: E731
        f'<link name="{name}"><inertial><mass value="{mass}"/>'
        f'<inertia ixx="{1e-3 * mass}" iyy="{1e-3 * mass}" izz="{1e-3 * mass}" ixy="0" ixz="0" iyz="0"/></inertial></link>'
    )
    text = (
        '<robot name="slides"><link name="base"/>' + link("a") + link("b")
        + '<joint name="x" type="prismatic"><parent link="base"/><child link="a"/><axis xyz="1 0 0"/>'
        '<limit lower="-1" upper="1" effort="100" velocity="10"/></joint>'
        '<joint name="y" type="prismatic"><parent link="base"/><child link="b"/><axis xyz="0 1 0"/>'
        '<limit lower="-1" upper="1" effort="100" velocity="10"/></joint></robot>'
    )
    p = tmp_path / f"slides_{mass:g}.urdf"
    p.write_text(text)
    import pinocchio as pin

    robot = sp.Robot.load(p, end_effector="b", q0=[0.0, 0.0], locked_joints=[])  # two prismatic siblings: not a gripper
    robot.model.gravity = pin.Motion.Zero()
    return robot


def test_weighted_projection_equals_the_unweighted_one_when_M_is_the_identity(tmp_path: Path) -> None:
    robot = _two_slides(tmp_path)
    np.testing.assert_allclose(sp.dynamics.mass_matrix(robot, robot.q0), np.eye(2), atol=1e-12)
    full = sp.SynergySet.explore(robot, signals.lowpass_random(robot, 12, n_steps=200, seed=0))
    weighted = full.with_projection("inertia")
    targets = np.array([[0.02, -0.01], [-0.015, 0.02]])
    for a, b in zip(full.solve_many(q_targets=targets, verify=False), weighted.solve_many(q_targets=targets, verify=False)):
        np.testing.assert_allclose(b.beta, a.beta, rtol=1e-9, atol=1e-12)
        assert b.err_projection == pytest.approx(a.err_projection, rel=1e-9)


def _scaled_arm(tmp_path: Path, c: float) -> sp.Robot:
    """The bundled planar arm with every mass and inertia multiplied by ``c``."""
    import re

    text = (MODELS_DIR / "planar_arm_2dof.urdf").read_text()
    text = re.sub(r'(mass value|ixx|iyy|izz)="([0-9.eE+-]+)"', lambda m: f'{m.group(1)}="{float(m.group(2)) * c!r}"', text)
    p = tmp_path / f"scaled_{c:g}.urdf"
    p.write_text(text)
    return sp.Robot.load(p, end_effector="hand", q0=[np.pi / 4, np.pi / 2])


def test_relative_error_is_invariant_to_scaling_all_masses(tmp_path: Path) -> None:
    light, heavy = _scaled_arm(tmp_path, 1.0), _scaled_arm(tmp_path, 7.0)
    u = signals.lowpass_random(light, 10, n_steps=200, seed=1).torques
    a = sp.SynergySet.explore(light, u)
    b = sp.SynergySet.explore(heavy, 7.0 * u)  # the same motions on a body 7 times heavier
    np.testing.assert_allclose(a.theta.q, b.theta.q, atol=1e-10)
    targets = np.array([[0.6, 1.2], [1.0, 1.9], [0.3, 0.9]])
    for metric in ("l2", "inertia"):
        ea = a.with_projection(metric).evaluate(targets)
        eb = b.with_projection(metric).evaluate(targets)
        assert np.all(ea.relative_error > 1e-6)  # a nonlinear body: the projection is not exact
        np.testing.assert_allclose(eb.relative_error, ea.relative_error, rtol=1e-6)
    np.testing.assert_allclose(b.evaluate(targets).err_projection, 7.0 * a.evaluate(targets).err_projection, rtol=1e-6)


def test_methods_are_recorded_and_the_paper_stays_one_flag_away(arm3: sp.Robot) -> None:
    assert set(METHODS) == {"paper", "best"}
    res = synthesize_with(arm3, "paper", Exploration("minimum-jerk", 15, 1.0, 200), DevelopmentSettings(1e-3, 6, 64),
                          held_out=4)
    assert res.synergies.info["method"]["name"] == "paper" and res.development.mode == "posture"
    assert res.synergies.tonic == "none" and res.synergies.projection == "l2"
    best = synthesize_with(arm3, "best", Exploration("minimum-jerk", 15, 1.0, 200), DevelopmentSettings(1e-3, 6, 64),
                           held_out=4)
    m = best.synergies.info["method"]
    assert m == METHODS["best"].record() and best.synergies.projection == METHODS["best"].projection
    with pytest.raises(sp.InvalidInputError, match="method"):
        synthesize_with(arm3, "fastest")
    with pytest.raises(sp.InvalidInputError, match="objective"):
        sp.develop(best.full, objective="speed")
    with pytest.raises(sp.InvalidInputError, match="tonic"):
        best.full.with_tonic("bias")
    with pytest.raises(sp.InvalidInputError, match="projection"):
        best.full.with_projection("l1")


def test_landing_objective_develops_on_the_simulated_hand(small_full: sp.SynergySet) -> None:
    dev = sp.develop(small_full, target_error=2e-3, max_synergies=6, grid_size=64, seed=0, objective="landing")
    assert dev.objective == "landing"
    ev = dev.synergies.evaluate(dev.grid.q, verify=True)
    np.testing.assert_allclose(dev.final_step.error_map, ev.hand_error, rtol=1e-9, atol=1e-15)
    assert MODELS_DIR.is_dir()
