"""D and forward dynamics: the batched fast path against slow, obvious references."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import synergy_pin as sp
from synergy_pin.robot import MODELS_DIR
from synergy_pin.trajectory import midpoint_samples

from helpers import smooth_trajectory
from reference import cubic_midpoint, naive_rk4


def test_midpoint_samples_match_the_lagrange_reference() -> None:
    u = np.random.default_rng(0).normal(size=(12, 3))
    fast = midpoint_samples(u)
    slow = np.stack([cubic_midpoint(u, n) for n in range(11)])
    np.testing.assert_allclose(fast, slow, atol=1e-13)


def test_midpoint_samples_are_exact_for_cubics() -> None:
    t = np.linspace(0.0, 2.0, 41)
    f = lambda x: 1.0 - 2.0 * x + 0.5 * x**2 - 0.3 * x**3  # noqa: E731
    mids = midpoint_samples(np.stack([f(t), 2 * f(t)], axis=1))
    tm = 0.5 * (t[1:] + t[:-1])
    np.testing.assert_allclose(mids[:, 0], f(tm), atol=1e-13)
    np.testing.assert_allclose(mids[:, 1], 2 * f(tm), atol=1e-13)


@pytest.fixture(scope="module")
def damped_arm(tmp_path_factory: pytest.TempPathFactory) -> sp.Robot:
    text = (MODELS_DIR / "planar_arm_2dof.urdf").read_text()
    text = text.replace('<axis xyz="0 0 1"/>', '<axis xyz="0 0 1"/>\n    <dynamics damping="0.2"/>')
    p = Path(tmp_path_factory.mktemp("damped")) / "damped.urdf"
    p.write_text(text)
    return sp.Robot.load(p, end_effector="hand")


@pytest.mark.parametrize("which", ["plain", "damped", "continuous"])
def test_batched_simulation_matches_reference(which: str, arm: sp.Robot, damped_arm: sp.Robot) -> None:
    robot = {"plain": arm, "damped": damped_arm}.get(which) or sp.Robot.load("double_pendulum_continuous")
    rng = np.random.default_rng(1)
    u = rng.uniform(-0.3, 0.3, (5, 201, robot.nv))
    traj = sp.simulate(robot, u, robot.q0, 0.5)
    ref = naive_rk4(robot, u, robot.q0, 0.5)
    np.testing.assert_allclose(traj.q, ref, atol=1e-11)
    assert traj.q.shape == traj.v.shape == traj.a.shape == (5, 201, robot.nv)
    np.testing.assert_allclose(traj.t, np.linspace(0, 0.5, 201))


def test_inverse_dynamics_matches_rnea_plus_damping(damped_arm: sp.Robot) -> None:
    rng = np.random.default_rng(2)
    q, v, a = (rng.normal(size=(3, 7, 2)) for _ in range(3))
    tau = sp.inverse_dynamics(damped_arm, q, v, a)
    d = damped_arm.model.createData()
    for idx in np.ndindex(3, 7):
        expect = pin.rnea(damped_arm.model, d, q[idx], v[idx], a[idx]) + 0.2 * v[idx]
        np.testing.assert_allclose(tau[idx], expect, atol=1e-12)
    np.testing.assert_allclose(sp.forward_dynamics(damped_arm, q, v, tau), a, atol=1e-10)


@pytest.mark.parametrize("damped", [False, True])
def test_simulating_D_of_a_trajectory_gives_it_back(damped: bool, arm: sp.Robot, damped_arm: sp.Robot) -> None:
    robot = damped_arm if damped else arm
    t, q, v, a = smooth_trajectory(robot, K=8, N=1000, T=1.0, seed=3)
    u = sp.inverse_dynamics(robot, q, v, a)
    traj = sp.simulate(robot, u, robot.q0, 1.0, v0=v[:, 0])
    # Cubic torque interpolation keeps RK4 fourth order: ~1e-9 rad here
    # (linear interpolation would leave ~1e-4 on these 3 Hz motions).
    err = np.max(np.abs(traj.q - q))
    assert err < 1e-8
    assert np.max(np.abs(traj.v - v)) < 1e-7


def test_recorded_accelerations_are_exact(arm: sp.Robot) -> None:
    u = np.random.default_rng(4).uniform(-0.2, 0.2, (3, 101, 2))
    traj = sp.simulate(arm, u)
    np.testing.assert_allclose(sp.inverse_dynamics(arm, traj.q, traj.v, traj.a), u, atol=1e-12)


def test_simulate_rejects_bad_input(arm: sp.Robot) -> None:
    ok = np.zeros((2, 11, 2))
    with pytest.raises(sp.InvalidInputError, match=r"shape \(2, 11, 3\)"):
        sp.simulate(arm, np.zeros((2, 11, 3)))
    with pytest.raises(sp.InvalidInputError, match="NaN or inf"):
        bad = ok.copy()
        bad[1, 3, 0] = np.nan
        sp.simulate(arm, bad)
    with pytest.raises(sp.InvalidInputError, match="duration"):
        sp.simulate(arm, ok, duration=0.0)
    with pytest.raises(sp.InvalidInputError, match="duration"):
        sp.simulate(arm, ok, duration=-1.0)
    with pytest.raises(sp.InvalidInputError, match="time steps"):
        sp.simulate(arm, np.zeros((2, 2, 2)))
    with pytest.raises(sp.InvalidInputError, match="no signals"):
        sp.simulate(arm, np.zeros((0, 11, 2)))
    with pytest.raises(sp.InvalidInputError, match="outside the limits"):
        sp.simulate(arm, ok, q0=[3.0, 1.0])
    with pytest.raises(sp.InvalidInputError, match="last axis"):
        sp.inverse_dynamics(arm, np.zeros(3), np.zeros(3), np.zeros(3))


def test_too_coarse_steps_for_stiff_damping_are_refused(damped_arm: sp.Robot, tmp_path: Path) -> None:
    text = (MODELS_DIR / "planar_arm_2dof.urdf").read_text()
    text = text.replace('<axis xyz="0 0 1"/>', '<axis xyz="0 0 1"/>\n    <dynamics damping="20"/>')
    p = tmp_path / "stiff.urdf"
    p.write_text(text)
    stiff = sp.Robot.load(p, end_effector="hand")
    rate = sp.dynamics.damping_rate(stiff, stiff.q0)
    assert rate > 400  # 20 N·m·s/rad on a 0.045 kg·m² forearm
    with pytest.raises(sp.InvalidInputError, match="use at least"):
        sp.simulate(stiff, np.zeros((1, 101, 2)))
    traj = sp.simulate(stiff, np.full((1, 1001, 2), 0.1))  # fine with 1000 steps
    assert np.all(np.isfinite(traj.q))
    assert sp.dynamics.damping_rate(damped_arm, damped_arm.q0) < rate


def test_divergence_is_a_clear_error(arm: sp.Robot) -> None:
    with pytest.raises(sp.SimulationError, match="diverged"):
        sp.simulate(arm, np.full((2, 11, 2), 1e300))
