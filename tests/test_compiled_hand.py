"""The compiled hand kinematics (synergy_pin.compiled.hand) against Pinocchio, one posture at a time.

Pinocchio's ``computeFrameJacobian``, ``updateFramePlacement`` and classical frame acceleration
(``kinematics.ee_positions`` / ``ee_jacobians`` / ``ee_jdot_qdot`` under the pinocchio engine, plain loops over
postures) are the slow reference; the compiled library must agree to round-off on every joint kind it accepts, and the solvers
that use it (straight-line exploration paths, inverse kinematics, the hand-space solve) must give the
same answers with it as without it.
"""

from __future__ import annotations

import warnings
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import synergy_pin as sp
from synergy_pin import compiled, kinematics
from synergy_pin.exceptions import SynergyPinWarning

from helpers import odd_model, own_compiled_cache
from urdf_factory import serial_arm

pytest.importorskip("casadi", reason="the compiled kinematics needs CasADi: pip install -e '.[fast]'")

from synergy_pin.compiled import hand as chand  # noqa: E402  (needs casadi)
from synergy_pin.compiled import model  # noqa: E402


@pytest.fixture(scope="module", autouse=True)
def own_cache(tmp_path_factory: pytest.TempPathFactory) -> Iterator[None]:
    yield from own_compiled_cache(tmp_path_factory, "hand-cache")


def _load(source: str | Path, **kw: object) -> sp.Robot:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SynergyPinWarning)
        return sp.Robot.load(str(source), **kw)  # type: ignore[arg-type]


def _states(robot: sp.Robot, n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    lo, hi = robot.finite_limits()
    return lo + (hi - lo) * rng.random((n, robot.nv)), rng.uniform(-2.0, 2.0, (n, robot.nv))


def _assert_matches(robot: sp.Robot, lib: chand.HandLibrary, n: int = 40, seed: int = 0) -> None:
    q, v = _states(robot, n, seed)
    p, J, jdv = lib.batch(q, v)
    with compiled.pinned("pinocchio"):  # the kinematics functions through Pinocchio, one posture at a time
        p_ref, J_ref = kinematics.ee_positions(robot, q), kinematics.ee_jacobians(robot, q)
        a_ref = kinematics.ee_jdot_qdot(robot, q, v)
    np.testing.assert_allclose(p, p_ref, rtol=0, atol=1e-13)
    np.testing.assert_allclose(J, J_ref, rtol=0, atol=1e-13)
    np.testing.assert_allclose(jdv, a_ref, rtol=0, atol=1e-12)
    # and the same functions on the compiled route: its numbers, in the shapes asked for
    np.testing.assert_array_equal(kinematics.ee_positions(robot, q.reshape(4, -1, robot.nv)), p.reshape(4, -1, 3))
    np.testing.assert_array_equal(kinematics.ee_jacobians(robot, q[0]), J[0])
    np.testing.assert_array_equal(kinematics.ee_jdot_qdot(robot, q, v), jdv)
    p2, J2, none = lib.batch(q)  # without velocities: the same p and J, no J̇v
    assert none is None and np.array_equal(p2, p) and np.array_equal(J2, J)


# the bundled planar arms (continuous joints, task axes x, y), a 3-D industrial arm, a 7-joint arm, and
# an arm with a parallel-jaw gripper (mimic finger joints, locked away) and its hand point off the flange
@pytest.mark.parametrize("name", ["planar_arm_2dof", "planar_arm_3dof", "double_pendulum_continuous", "ur5", "panda"])
def test_matches_pinocchio_on_arms(name: str) -> None:
    robot = _load(name)
    lib = compiled.hand_runner(robot)
    assert lib is not None
    _assert_matches(robot, lib)


def test_matches_pinocchio_with_gripper_and_hand_offset(tmp_path: Path) -> None:
    robot = _load(serial_arm(tmp_path, "gripped", gripper=True), end_effector_offset=(0.01, -0.02, 0.05))
    lib = compiled.hand_runner(robot)
    assert lib is not None
    _assert_matches(robot, lib, seed=1)


def test_odd_joints_and_placements() -> None:
    """Prismatic and unaligned joints under general rotated placements, hand frame with its own placement."""
    m = odd_model()
    rng = np.random.default_rng(3)
    parent = m.njoints - 1
    fid = m.addFrame(pin.Frame("tip", parent, pin.SE3(pin.rpy.rpyToMatrix(0.3, -0.2, 0.1), np.array([0.1, 0.05, -0.2])),
                               pin.FrameType.OP_FRAME))
    specs = model.joint_specs(m)
    pj, pjd = chand.hand_functions(specs, chand.hand_spec(m, fid))
    chart = sp.robot.JointChart.of(m)
    data = m.createData()
    for _ in range(5):
        q, v = rng.uniform(-2, 2, m.nv), rng.uniform(-2, 2, m.nv)
        qp = chart.to_pinocchio(q)
        J_ref = pin.computeFrameJacobian(m, data, qp, fid, pin.LOCAL_WORLD_ALIGNED)[:3]
        pin.forwardKinematics(m, data, qp, v, np.zeros(m.nv))
        p_ref = pin.updateFramePlacement(m, data, fid).translation
        a_ref = pin.getFrameClassicalAcceleration(m, data, fid, pin.LOCAL_WORLD_ALIGNED).linear
        p, J, jdv = (np.array(x).ravel() for x in pjd(q, v))
        np.testing.assert_allclose(p, p_ref, rtol=0, atol=1e-13)
        np.testing.assert_allclose(J.reshape(3, m.nv), J_ref, rtol=0, atol=1e-13)
        np.testing.assert_allclose(jdv, a_ref, rtol=0, atol=1e-12)
        np.testing.assert_array_equal(np.array(pj(q)[1]).ravel(), J)


def test_hand_fixed_to_the_base_is_refused() -> None:
    m = pin.Model()
    m.addJoint(0, pin.JointModelRZ(), pin.SE3.Identity(), "j0")
    fid = m.addFrame(pin.Frame("fixed", 0, pin.SE3.Identity(), pin.FrameType.OP_FRAME))
    with pytest.raises(model.UnsupportedModel, match="'fixed' is fixed to the base"):
        chand.hand_spec(m, fid)


def test_pinocchio_engine_keeps_pinocchio_kinematics() -> None:
    """The paper's reproduction pins Pinocchio: then nothing compiled is used, bit for bit."""
    robot = _load("planar_arm_2dof")
    assert compiled.hand_runner(robot) is not None
    assert compiled.hand_runner(robot, "pinocchio") is None
    with compiled.pinned("pinocchio"):
        assert compiled.hand_runner(robot) is None
    assert compiled.hand_runner(_load("planar_arm_2dof", engine="pinocchio")) is None


def test_shapes_are_checked() -> None:
    lib = compiled.hand_runner(_load("ur5"))
    assert lib is not None
    with pytest.raises(ValueError, match=r"shape \(M, 6\)"):
        lib.batch(np.zeros((3, 5)))
    with pytest.raises(ValueError, match=r"shape \(M, 6\)"):
        lib.batch(np.zeros((3, 6)), np.zeros((2, 6)))


def test_buffers_grow_and_results_are_fresh_arrays() -> None:
    robot = _load("ur5")
    lib = compiled.hand_runner(robot)
    assert lib is not None
    q_small, _ = _states(robot, 2, 5)
    p_small, J_small, _ = lib.batch(q_small)
    keep = p_small.copy()
    q_big, v_big = _states(robot, 200, 6)  # past the first buffers: they are replaced
    _assert_matches(robot, lib, n=200, seed=6)
    lib.batch(q_big, v_big)
    assert np.array_equal(p_small, keep)  # an earlier result is not overwritten by later calls
    np.testing.assert_allclose(lib.batch(q_small)[0], keep, rtol=0, atol=0)


def test_solvers_agree_with_and_without_the_compiled_kinematics() -> None:
    """Straight-line paths, inverse kinematics and the hand-space plan: the same answers to round-off."""
    fast, slow = _load("ur5"), _load("ur5", engine="pinocchio")
    targets, _ = sp.tasks.reach_targets(fast, 6, seed=3)
    a = kinematics.straight_line_paths(fast, fast.q0, targets, n_knots=40)
    b = kinematics.straight_line_paths(slow, slow.q0, targets, n_knots=40)
    assert np.array_equal(a.ok, b.ok) and a.reasons == b.reasons
    np.testing.assert_allclose(a.q, b.q, rtol=0, atol=1e-11)
    np.testing.assert_allclose(a.ddq, b.ddq, rtol=0, atol=1e-8 * float(np.max(np.abs(b.ddq))))
    for p in targets:
        qa = kinematics.inverse_kinematics(fast, p, q_init=fast.q0)
        qb = kinematics.inverse_kinematics(slow, p, q_init=slow.q0)
        np.testing.assert_allclose(qa, qb, rtol=0, atol=1e-9)
    full = sp.SynergySet.explore(fast, sp.signals.minimum_jerk(fast, 24, n_steps=100, seed=0))
    plans_f = [full.solve(sp.HandReach(p, mode="hand"), verify=False) for p in targets]
    with compiled.pinned("pinocchio"):  # the same set, every kinematics call through Pinocchio
        plans_s = [full.solve(sp.HandReach(p, mode="hand"), verify=False) for p in targets]
    for x, y in zip(plans_f, plans_s):
        np.testing.assert_allclose(x.alpha, y.alpha, rtol=0, atol=1e-8 * (1.0 + float(np.max(np.abs(y.alpha)))))
        np.testing.assert_allclose(x.trajectory.q[0, -1], y.trajectory.q[0, -1], rtol=0, atol=1e-10)


def test_a_library_that_disagrees_is_not_used(monkeypatch: pytest.MonkeyPatch) -> None:
    """The self-check at load refuses a library whose numbers differ from Pinocchio's: the solvers then use
    Pinocchio's kinematics and still work."""
    monkeypatch.setattr(compiled, "_HAND_LIBS", {})
    monkeypatch.setattr(chand, "SELF_CHECK_RTOL", -1.0)  # nothing can pass
    robot = _load("planar_arm_2dof")
    assert compiled.hand_runner(robot) is None
    lib, why = compiled._build_hand(_load("planar_arm_2dof"))
    assert lib is None and "differs from Pinocchio's" in why
    q = kinematics.inverse_kinematics(robot, kinematics.ee_positions(robot, robot.q0 + 0.2), q_init=robot.q0)
    np.testing.assert_allclose(kinematics.ee_positions(robot, q), kinematics.ee_positions(robot, robot.q0 + 0.2),
                               atol=1e-9)


def test_unsupported_arm_falls_back_to_pinocchio(monkeypatch: pytest.MonkeyPatch) -> None:
    """An arm the compiled route does not take (a joint kind it refuses): no library, the reason kept, and
    the exploration paths are Pinocchio's, bit for bit."""
    def refuse(m: pin.Model) -> list[model.JointSpec]:
        raise model.UnsupportedModel("joint 'ball' is a JointModelSpherical")

    monkeypatch.setattr(model, "joint_specs", refuse)
    robot = _load("planar_arm_3dof")
    assert compiled.hand_runner(robot) is None
    assert "JointModelSpherical" in compiled._HAND_STATES[robot][1]
    targets = kinematics.ee_positions(robot, robot.q0 + np.array([[0.3, -0.2, 0.1], [-0.2, 0.3, 0.2]]))
    a = kinematics.straight_line_paths(robot, robot.q0, targets, n_knots=20)
    with compiled.pinned("pinocchio"):
        b = kinematics.straight_line_paths(robot, robot.q0, targets, n_knots=20)
    assert np.array_equal(a.q, b.q) and np.array_equal(a.ddq, b.ddq)


def test_batched_inverse_kinematics_matches_one_at_a_time() -> None:
    """inverse_kinematics_closest: M targets in lockstep, each the one-target solve's posture to round-off,
    including targets out of reach (the closest posture) and a planar arm's task axes."""
    for name in ("ur5", "planar_arm_3dof"):
        robot = _load(name)
        targets, _ = sp.tasks.reach_targets(robot, 8, seed=2)
        far = kinematics.ee_positions(robot, robot.q0) + 5.0 * np.eye(3)[0]  # out of reach: stops at max_iter
        pts = np.vstack([targets, far[None]])
        many = kinematics.inverse_kinematics_closest(robot, pts, q_init=robot.q0, max_iter=60)
        one = np.array([kinematics.inverse_kinematics(robot, p, q_init=robot.q0, closest=True, max_iter=60) for p in pts])
        np.testing.assert_allclose(many, one, rtol=0, atol=1e-9)


def test_hand_reach_goals_batched_as_the_loop() -> None:
    """A set's goals for many hand reaches come from one batched inverse kinematics: the same goals as
    task by task, and the same first error for a bad target."""
    robot = _load("ur5")
    full = sp.SynergySet.explore(robot, sp.signals.minimum_jerk(robot, 12, n_steps=60, seed=0))
    targets, _ = sp.tasks.reach_targets(robot, 5, seed=4)
    tasks = [sp.HandReach(p, mode="hand") for p in targets] + [sp.HandReach(targets[0], mode="posture")]
    at = sp.tasks.Setting(robot, full.q0, full.theta.t, "auto")
    batched = sp.HandReach.goals(tasks, at)
    loop = [t.goal(at) for t in tasks]
    for a, b in zip(batched, loop):
        assert a.hand_space == b.hand_space and a.task is b.task
        np.testing.assert_allclose(a.q_target, b.q_target, rtol=0, atol=1e-9)
        np.testing.assert_allclose(a.ee_target, b.ee_target, rtol=0, atol=1e-12)
        assert [type(c) for c in a.conditions] == [type(c) for c in b.conditions]
    bad = tasks[:2] + [sp.HandReach([0.1, 0.2], mode="hand")] + tasks[2:]
    with pytest.raises(sp.InvalidInputError) as looped:
        [t.goal(at) for t in bad]
    with pytest.raises(sp.InvalidInputError) as together:
        sp.HandReach.goals(bad, at)
    assert str(together.value) == str(looped.value)
    # errors of different kinds, in an order the loop decides: a posture task out of reach before a bad target
    mixed = tasks[:2] + [sp.HandReach([5.0, 0.0, 0.0], mode="posture"), sp.HandReach([0.1, 0.2], mode="hand"),
                         sp.HandReach(targets[1], mode="sideways")]
    for order in (mixed, mixed[:2] + mixed[3:], mixed[:2] + mixed[4:] + mixed[2:4]):
        with pytest.raises(sp.SynergyPinError) as looped:
            [t.goal(at) for t in order]
        with pytest.raises(sp.SynergyPinError) as together:
            sp.HandReach.goals(order, at)
        assert type(together.value) is type(looped.value) and str(together.value) == str(looped.value)
