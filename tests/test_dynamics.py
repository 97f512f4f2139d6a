"""D and forward dynamics: the batched fast path against slow, obvious references."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import synergy_pin as sp
from synergy_pin.robot import MODELS_DIR
from synergy_pin.trajectory import midpoint_samples

from helpers import smooth_trajectory
from reference import cubic_midpoint, naive_exponential, naive_rk4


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


def _planar_with_damping(tmp_path_factory: pytest.TempPathFactory, damping: float) -> sp.Robot:
    """The bundled planar arm with ``damping`` [N·m·s/rad] on both joints."""
    text = (MODELS_DIR / "planar_arm_2dof.urdf").read_text()
    text = text.replace('<axis xyz="0 0 1"/>', f'<axis xyz="0 0 1"/>\n    <dynamics damping="{damping:g}"/>')
    p = Path(tmp_path_factory.mktemp("damped")) / f"damped_{damping:g}.urdf"
    p.write_text(text)
    return sp.Robot.load(p, end_effector="hand")


@pytest.fixture(scope="module")
def damped_arm(tmp_path_factory: pytest.TempPathFactory) -> sp.Robot:
    return _planar_with_damping(tmp_path_factory, 0.2)


@pytest.fixture(scope="module")
def stiff_arm(tmp_path_factory: pytest.TempPathFactory) -> sp.Robot:
    """Damping 20 N·m·s/rad: rate 2028 1/s at q0, RK4 needs N ≥ 812 for T = 1 s."""
    return _planar_with_damping(tmp_path_factory, 20.0)


@pytest.fixture(scope="module")
def very_stiff_arm(tmp_path_factory: pytest.TempPathFactory) -> sp.Robot:
    """Damping 1000 N·m·s/rad: rate ~1e5 1/s, RK4 would need N ≥ 40 000."""
    return _planar_with_damping(tmp_path_factory, 1000.0)


@pytest.fixture(scope="module")
def z1() -> sp.Robot:
    return sp.Robot.load("z1")


@pytest.mark.parametrize("which", ["plain", "damped", "continuous"])
def test_batched_simulation_matches_reference(which: str, arm: sp.Robot, damped_arm: sp.Robot) -> None:
    robot = {"plain": arm, "damped": damped_arm}.get(which) or sp.Robot.load("double_pendulum_continuous")
    rng = np.random.default_rng(1)
    u = rng.uniform(-0.3, 0.3, (5, 201, robot.nv))
    assert sp.dynamics.integration_method(robot, robot.q0, 0.5, 200) == "rk4"
    traj = sp.simulate(robot, u, robot.q0, 0.5)
    ref = naive_rk4(robot, u, robot.q0, 0.5)
    np.testing.assert_allclose(traj.q, ref, atol=1e-11)
    assert traj.q.shape == traj.v.shape == traj.a.shape == (5, 201, robot.nv)
    np.testing.assert_allclose(traj.t, np.linspace(0, 0.5, 201))


# ----------------------------------------------------------- stiff damping
def test_method_choice(arm: sp.Robot, damped_arm: sp.Robot, stiff_arm: sp.Robot, z1: sp.Robot) -> None:
    choose = sp.dynamics.integration_method
    assert choose(arm, arm.q0, 1.0, 10) == "rk4"  # undamped: always RK4
    assert choose(damped_arm, damped_arm.q0, 1.0, 100) == "rk4"  # rate 20 1/s
    assert choose(stiff_arm, stiff_arm.q0, 1.0, 2000) == "rk4"  # h·rate = 1.01
    assert choose(stiff_arm, stiff_arm.q0, 1.0, 900) == "exponential"  # 2.25
    assert choose(z1, z1.q0, 1.0, 1000) == "rk4"  # 1.3 at q0, 1.6 over the box: z1's default grid is unchanged
    assert choose(z1, z1.q0, 1.0, 300) == "exponential"
    assert choose(arm, arm.q0, 1.0, 10, "exponential") == "exponential"
    with pytest.raises(sp.InvalidInputError, match="choose one of auto, rk4, exponential"):
        choose(arm, arm.q0, 1.0, 10, "euler")
    with pytest.raises(sp.InvalidInputError, match=r"method='auto'.*at least 812 steps"):
        sp.simulate(stiff_arm, np.zeros((1, 101, 2)), method="rk4")


def test_the_choice_looks_beyond_the_start_posture(tmp_path_factory: pytest.TempPathFactory) -> None:
    """Damping 40 from a folded elbow: 0.9 at q0 but 4 at the extended elbow (h = 1 ms).

    Explicit RK4 is stable at q0 and would diverge once the elbow opens; the
    sampled joint box makes "auto" integrate exponentially from the start.
    """
    robot = _planar_with_damping(tmp_path_factory, 40.0).with_q0([-0.5, 2.6])
    assert sp.dynamics.damping_rate(robot, robot.q0) * 1e-3 < 1.0
    assert sp.dynamics.damping_rate_bound(robot) * 1e-3 > 4.0
    assert sp.dynamics.integration_method(robot, robot.q0, 1.0, 1000) == "exponential"
    s = np.linspace(0.0, 1.0, 1001)[:, None]
    d = np.array([0.0, 0.1 - 2.6])  # open the elbow to 0.1 rad along a quintic
    q = robot.q0 + d * (10 * s**3 - 15 * s**4 + 6 * s**5)
    v = d * (30 * s**2 - 60 * s**3 + 30 * s**4)
    a = d * (60 * s - 180 * s**2 + 120 * s**3)
    u = sp.inverse_dynamics(robot, q, v, a)[None]
    assert np.max(np.abs(sp.simulate(robot, u, robot.q0, 1.0).q[0] - q)) < 1e-8  # measured 4e-10
    # RK4 on the same grid goes unstable as the elbow opens: finite, but radians off.
    assert np.max(np.abs(sp.simulate(robot, u, robot.q0, 1.0, method="rk4").q[0] - q)) > 1.0


@pytest.mark.parametrize("which", ["stiff", "continuous"])
def test_batched_exponential_scheme_matches_reference(which: str, stiff_arm: sp.Robot) -> None:
    robot = stiff_arm if which == "stiff" else sp.Robot.load("double_pendulum_continuous")
    rng = np.random.default_rng(6)
    u = rng.uniform(-0.3, 0.3, (3, 101, robot.nv))
    v0 = rng.uniform(-1.0, 1.0, (3, robot.nv))
    traj = sp.simulate(robot, u, robot.q0, 0.5, v0=v0, method="exponential")
    ref = naive_exponential(robot, u, robot.q0, 0.5, v0=v0)
    np.testing.assert_allclose(traj.q, ref, rtol=0, atol=1e-12)
    np.testing.assert_allclose(sp.inverse_dynamics(robot, traj.q, traj.v, traj.a), u, rtol=0, atol=1e-12)


@pytest.mark.parametrize("damping", [20.0, 1000.0])
def test_stiff_damping_is_stable_at_1000_steps(damping: float, stiff_arm: sp.Robot, very_stiff_arm: sp.Robot) -> None:
    """T = 1 s, N = 1000 (h·rate = 2 and 100): finite, accurate, and D(simulate(u)) = u to round-off."""
    robot = stiff_arm if damping == 20.0 else very_stiff_arm
    assert sp.dynamics.damping_rate(robot, robot.q0) * 1e-3 > 2.0
    t, q, v, a = smooth_trajectory(robot, K=6, N=1000, T=1.0, seed=3)
    u = sp.inverse_dynamics(robot, q, v, a)
    traj = sp.simulate(robot, u, robot.q0, 1.0, v0=v[:, 0])
    # The round trip simulate(D(θ)) ≈ θ: documented tolerance 3e-8 rad (measured 2e-9 at damping 20,
    # 8e-9 at damping 1000).
    assert np.max(np.abs(traj.q - q)) < 3e-8
    assert np.max(np.abs(traj.v - v)) < 1e-6
    # Consistency: the recorded accelerations are ABA's, so D returns the torques to round-off.
    back = sp.inverse_dynamics(robot, traj.q, traj.v, traj.a)
    np.testing.assert_allclose(back, u, rtol=0, atol=1e-13 * np.abs(u).max())
    # A constant torque on only 100 steps (h·rate = 20 and 1000): the arm reaches the terminal
    # velocity τ / damping, where the damping balances the torque (the regime D produces).
    hold = sp.simulate(robot, np.full((2, 101, 2), 0.5), robot.q0, 1.0)
    np.testing.assert_allclose(hold.v[:, -1], 0.5 / damping, rtol=1e-2)


def test_z1_at_300_steps(z1: sp.Robot) -> None:
    """z1 at N = 300 (h·rate = 4.4; RK4 needs N ≥ 527): round trip to 1e-5 rad (measured ~1e-6)."""
    t, q, v, a = smooth_trajectory(z1, K=3, N=300, T=1.0, seed=4, amp=0.2)
    u = sp.inverse_dynamics(z1, q, v, a)
    traj = sp.simulate(z1, u, z1.q0, 1.0, v0=v[:, 0])
    assert np.max(np.abs(traj.q - q)) < 1e-5
    np.testing.assert_allclose(sp.inverse_dynamics(z1, traj.q, traj.v, traj.a), u, rtol=0,
                               atol=1e-13 * np.abs(u).max())


def _observed_orders(robot: sp.Robot, steps: list[int], method: str, n_ref: int) -> list[float]:
    """log2 of the error ratio between consecutive halvings of h, against a fine RK4 reference."""
    def run(N: int, meth: str) -> np.ndarray:
        t, q, v, a = smooth_trajectory(robot, K=2, N=N, T=1.0, seed=7, amp=0.2)
        u = sp.inverse_dynamics(robot, q, v, a)  # the same continuous torque D(θ)(t), sampled on each grid
        traj = sp.simulate(robot, u, robot.q0, 1.0, v0=v[:, 0], method=meth)
        return traj.q[:, :: N // steps[0]]  # on the coarsest grid's samples

    ref = run(n_ref, "rk4")
    err = [np.max(np.abs(run(N, method) - ref)) for N in steps]
    return [math.log2(e0 / e1) for e0, e1 in zip(err, err[1:])]


def test_exponential_scheme_is_fourth_order(arm: sp.Robot, stiff_arm: sp.Robot) -> None:
    """Error against a fine-step RK4 reference while h halves: observed order ≥ 3.5 (documented: 4).

    Stiff arm: N = 200, 400, 800 gives h·rate = 10, 5, 2.5 (measured orders 3.6 and 3.75), the
    regime where the damping is stiff. Undamped arm: the scheme is then a classical
    five-stage RK method, fourth order too.
    """
    orders = _observed_orders(stiff_arm, [200, 400, 800], "exponential", n_ref=12800)
    assert min(orders) > 3.5, orders
    orders = _observed_orders(arm, [25, 50, 100], "exponential", n_ref=3200)
    assert min(orders) > 3.5, orders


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


def test_coarse_steps_on_stiff_damping_are_integrated_exponentially(damped_arm: sp.Robot, stiff_arm: sp.Robot) -> None:
    rate = sp.dynamics.damping_rate(stiff_arm, stiff_arm.q0)
    assert rate > 400  # 20 N·m·s/rad on a 0.045 kg·m² forearm
    assert sp.dynamics.damping_rate(damped_arm, damped_arm.q0) < rate
    # 100 steps (h·rate = 20): RK4 diverged here and was refused; the exponential scheme is stable
    # and agrees with RK4 on 4000 steps to 1e-4 rad.
    u = np.full((1, 101, 2), 0.1)
    coarse = sp.simulate(stiff_arm, u)
    fine = sp.simulate(stiff_arm, np.full((1, 4001, 2), 0.1))
    assert np.all(np.isfinite(coarse.q))
    np.testing.assert_allclose(coarse.q, fine.q[:, ::40], atol=1e-4)


def test_the_exponential_scheme_agrees_with_rk4_where_both_work(damped_arm: sp.Robot) -> None:
    t, q, v, a = smooth_trajectory(damped_arm, K=4, N=500, T=1.0, seed=8)
    u = sp.inverse_dynamics(damped_arm, q, v, a)
    rk4 = sp.simulate(damped_arm, u, damped_arm.q0, v0=v[:, 0])
    exp = sp.simulate(damped_arm, u, damped_arm.q0, v0=v[:, 0], method="exponential")
    # Both return θ to their integration error, so they agree to it.
    assert np.max(np.abs(rk4.q - q)) < 1e-7 and np.max(np.abs(exp.q - q)) < 1e-7
    np.testing.assert_allclose(exp.q, rk4.q, atol=1e-7)


def test_a_singular_mass_matrix_is_a_clear_error(stiff_arm: sp.Robot) -> None:
    model = stiff_arm.model.copy()
    model.inertias[2] = pin.Inertia.Zero()  # a massless forearm: M(q) is singular
    broken = dataclasses.replace(stiff_arm, model=model)
    with pytest.raises(sp.SimulationError, match="not positive definite"):
        sp.simulate(broken, np.zeros((1, 11, 2)), method="exponential")


def test_divergence_is_a_clear_error(arm: sp.Robot) -> None:
    with pytest.raises(sp.SimulationError, match="diverged"):
        sp.simulate(arm, np.full((2, 11, 2), 1e300))


def test_divergence_on_the_exponential_path_is_a_clear_error(stiff_arm: sp.Robot) -> None:
    with pytest.raises(sp.SimulationError, match="diverged"):
        sp.simulate(stiff_arm, np.full((2, 11, 2), 1e300), method="exponential")
