"""The fast kernels against the slow twins of ``tests/reference.py``, on every bundled and example-robot-data arm."""

from __future__ import annotations

import numpy as np
import pytest

import synergy_pin as sp
from synergy_pin import signals
from synergy_pin.kinematics import ee_jacobians, ee_jdot_qdot, straight_line_paths

import reference

ARMS = ["planar_arm_2dof", "planar_arm_3dof", "ur5", "panda", "kinova", "z1", "double_pendulum_continuous"]
# Short reaches keep the naive loops fast. On z1 (h · damping rate = 2) simulate integrates the
# damping exponentially, so there the twin is naive_exponential.
T, N = 0.3, 200


@pytest.fixture(scope="module", params=ARMS)
def small(request: pytest.FixtureRequest) -> tuple[sp.Robot, sp.SynergySet]:
    robot = sp.Robot.load(request.param)
    sig = signals.lowpass_random(robot, max(8, 2 * robot.nv), duration=T, n_steps=N, seed=1, within_limits=False)
    return robot, sp.SynergySet.explore(robot, sig)


def _target(syn: sp.SynergySet) -> np.ndarray:
    """A posture the responses can reach: a third of the way to the mean response end."""
    end = syn.theta.q[:, -1].mean(axis=0)
    return syn.q0 + (end - syn.q0) / 3.0


def test_simulate_matches_naive_twin(small) -> None:
    robot, syn = small
    ref = reference.naive_simulate(robot, syn.phi[:3], syn.q0, T)
    scale = max(1.0, float(np.max(np.abs(ref))))
    np.testing.assert_allclose(syn.theta.q[:3], ref, rtol=0, atol=1e-10 * scale)


def test_inverse_dynamics_matches_naive_rnea(small) -> None:
    robot, syn = small
    th = syn.theta
    sl = (slice(0, 2), slice(0, None, 15))
    fast = sp.inverse_dynamics(robot, th.q[sl], th.v[sl], th.a[sl])
    slow = reference.naive_rnea(robot, th.q[sl], th.v[sl], th.a[sl])
    np.testing.assert_allclose(fast, slow, rtol=1e-10, atol=1e-10 * np.abs(slow).max())
    # and D of a simulated response gives back its torque (the accelerations are exact)
    np.testing.assert_allclose(fast, syn.phi[sl], rtol=1e-9, atol=1e-9 * np.abs(syn.phi[sl]).max())


def test_reach_kernel_matches_plain_lstsq(small) -> None:
    robot, syn = small
    qt = _target(syn)
    fast = syn.solve(q_target=qt, verify=False)
    slow = reference.naive_reach(syn, qt)
    # Interpolation: the same minimum-norm combinators and plan.
    np.testing.assert_allclose(fast.alpha, slow.alpha, rtol=1e-7, atol=1e-9 * np.abs(slow.alpha).max())
    np.testing.assert_allclose(fast.trajectory.q[0], slow.q, rtol=0, atol=1e-9)
    assert fast.err_interpolation < 1e-9 and slow.err_interpolation < 1e-9
    # Ideal torques and projection.
    u_scale = np.abs(slow.torques_ideal).max()
    np.testing.assert_allclose(fast.torques_ideal, slow.torques_ideal, rtol=0, atol=1e-8 * u_scale)
    np.testing.assert_allclose(fast.torques, np.einsum("k,knj->nj", slow.beta, syn.phi), rtol=0, atol=1e-6 * u_scale)
    assert fast.err_projection == pytest.approx(slow.err_projection, rel=1e-6, abs=1e-12 * u_scale)
    # A solution recomputes its own errors from its arrays.
    res = fast.residuals()
    assert res["err_projection"] == pytest.approx(fast.err_projection, rel=1e-6, abs=1e-12 * u_scale)
    assert res["err_interpolation"] < 1e-9


def test_forward_check_matches_naive_simulation(small) -> None:
    robot, syn = small
    qt = _target(syn)
    fast = syn.solve(q_target=qt, verify=True)
    slow = reference.naive_reach(syn, qt, simulate=True)
    assert fast.forward is not None and slow.forward_q is not None
    scale = max(1.0, float(np.max(np.abs(slow.forward_q))))
    np.testing.assert_allclose(fast.forward.q[0], slow.forward_q, rtol=0, atol=1e-8 * scale)
    res = fast.residuals()
    assert res["err_forward"] == pytest.approx(fast.err_forward, rel=1e-9)
    assert res["err_forward_ee"] == pytest.approx(fast.err_forward_ee, rel=1e-9)


def test_jacobians_and_jdot_qdot_match_finite_differences(small) -> None:
    robot, syn = small
    rng = np.random.default_rng(7)
    lo, hi = robot.workspace_box(0.1)
    for _ in range(3):
        q = lo + (hi - lo) * rng.random(robot.nv)
        v = rng.uniform(-1, 1, robot.nv)
        np.testing.assert_allclose(ee_jacobians(robot, q), reference.fd_jacobian(robot, q), rtol=0, atol=1e-8)
        np.testing.assert_allclose(ee_jdot_qdot(robot, q, v), reference.fd_jdot_qdot(robot, q, v), rtol=0, atol=2e-4)


@pytest.mark.parametrize("name", ["planar_arm_2dof", "planar_arm_3dof", "ur5"])
def test_straight_line_path_derivatives_match_finite_differences(name: str) -> None:
    robot = sp.Robot.load(name)
    p0 = sp.kinematics.ee_positions(robot, robot.q0)
    axes = list(robot.task_axes)
    step = np.zeros(3)
    step[axes[0]] = 0.05
    step[axes[1]] = -0.04
    knots = straight_line_paths(robot, robot.q0, (p0 + step)[None], n_knots=400)
    assert knots.ok[0]
    dq, ddq = reference.fd_path_derivatives(knots.s, knots.q[0])
    np.testing.assert_allclose(knots.dq[0], dq, rtol=0, atol=1e-6 * max(1.0, np.abs(dq).max()))
    np.testing.assert_allclose(knots.ddq[0], ddq, rtol=0, atol=1e-3 * max(1.0, np.abs(ddq).max()))
