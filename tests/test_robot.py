from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import synergy_pin as sp
from synergy_pin.exceptions import RobotLoadError, UnsupportedJointError
from synergy_pin.kinematics import ee_positions
from synergy_pin.robot import MODELS_DIR

URDF = MODELS_DIR / "planar_arm_2dof.urdf"


def test_bundled_arm_parameters(arm: sp.Robot) -> None:
    assert arm.nv == 2 and arm.end_effector == "hand"
    np.testing.assert_allclose(arm.q0, [np.pi / 4, np.pi / 2])
    np.testing.assert_allclose(arm.lower, [-np.pi / 6, 0.0])
    np.testing.assert_allclose(arm.upper, [3 * np.pi / 4, 5 * np.pi / 6])
    # Li & Todorov: 0.025 and 0.045 kg m^2 about the joints, masses 1.4/1.0, l1 = 0.3.
    d = arm.model.createData()
    M = pin.crba(arm.model, d, np.array([0.3, np.pi / 2]))
    np.testing.assert_allclose(M, [[0.025 + 0.045 + 1.0 * 0.3**2, 0.045], [0.045, 0.045]], atol=1e-12)
    # Elbow at zero: the hand is at l1 + l2 along the upper arm.
    np.testing.assert_allclose(ee_positions(arm, np.zeros(2)), [0.63, 0.0, 0.0], atol=1e-12)
    assert arm.task_axes == (0, 1) and arm.is_planar
    assert arm.visual_model is not None and arm.visual_model.ngeoms > 0


def test_gravity_does_no_work(arm: sp.Robot) -> None:
    for q in ([0.0, 0.0], [1.0, 2.0], [-0.5, 0.3]):
        np.testing.assert_allclose(sp.gravity_torque(arm, np.array(q)), 0.0, atol=1e-12)


def test_load_by_path_and_fingerprint_stability(arm: sp.Robot, tmp_path: Path) -> None:
    by_path = sp.Robot.load(URDF)
    assert by_path.fingerprint == arm.fingerprint
    assert len(arm.fingerprint) == 16
    heavier = tmp_path / "heavier.urdf"
    heavier.write_text(URDF.read_text().replace('<mass value="1.0"/>', '<mass value="1.1"/>'))
    assert sp.Robot.load(heavier, end_effector="hand").fingerprint != arm.fingerprint
    damped = tmp_path / "damped.urdf"
    damped.write_text(_with_damping(URDF.read_text(), 0.1))
    rd = sp.Robot.load(damped, end_effector="hand")
    np.testing.assert_allclose(rd.damping, [0.1, 0.1])
    assert rd.fingerprint != arm.fingerprint


def _with_damping(text: str, c: float) -> str:
    return text.replace('<axis xyz="0 0 1"/>', f'<axis xyz="0 0 1"/>\n    <dynamics damping="{c}"/>')


def test_rejects_floating_base(tmp_path: Path) -> None:
    floating = tmp_path / "floating.urdf"
    floating.write_text(
        """<robot name="f"><link name="world"/><link name="body">
        <inertial><mass value="1"/><inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/></inertial></link>
        <joint name="root" type="floating"><parent link="world"/><child link="body"/></joint></robot>"""
    )
    with pytest.raises(UnsupportedJointError, match="floating base"):
        sp.Robot.load(floating)


def test_rejects_unknown_end_effector() -> None:
    with pytest.raises(RobotLoadError, match="'nope' is not in.*hand"):
        sp.Robot.load("planar_arm_2dof", end_effector="nope")


def test_rejects_missing_and_malformed_files(tmp_path: Path) -> None:
    with pytest.raises(RobotLoadError, match="does not exist"):
        sp.Robot.load(tmp_path / "missing.urdf")
    bad = tmp_path / "bad.urdf"
    bad.write_text("<robot name='x'><link name='a'></robot")
    with pytest.raises(RobotLoadError, match="could not parse"):
        sp.Robot.load(bad)


def test_rejects_unknown_name() -> None:
    with pytest.raises(RobotLoadError, match="unknown robot 'no_such_arm'"):
        sp.Robot.load("no_such_arm")


def test_q0_outside_limits_is_rejected() -> None:
    with pytest.raises(sp.InvalidInputError, match="outside the limits of joint 'elbow'"):
        sp.Robot.load("planar_arm_2dof", q0=[0.5, -0.2])


def test_example_robot_data_arm_loads() -> None:
    ur5 = sp.Robot.load("ur5")
    assert ur5.nv == 6 and ur5.end_effector == "tool0" and ur5.task_axes == (0, 1, 2)
    assert ur5.visual_model is not None


def test_locking_joints_and_unknown_lock() -> None:
    panda = sp.Robot.load("panda")  # fingers locked by default
    assert panda.nv == 7 and "panda_finger_joint1" in panda.locked_joints
    with pytest.raises(RobotLoadError, match="no such joint"):
        sp.Robot.load("panda", locked_joints=["panda_finger_joint9"])


def test_continuous_joint_chart_matches_pin_integrate() -> None:
    r = sp.Robot.load("double_pendulum_continuous")
    assert r.model.nq == 4 and r.nv == 2
    rng = np.random.default_rng(0)
    x = rng.uniform(-7, 7, (20, r.nv))
    q = r.to_pinocchio(x)
    neutral = pin.neutral(r.model)
    for xi, qi in zip(x, q):
        np.testing.assert_allclose(qi, pin.integrate(r.model, neutral, xi), atol=1e-14)
    back = r.from_pinocchio(q)
    np.testing.assert_allclose(np.cos(back), np.cos(x), atol=1e-12)
    np.testing.assert_allclose(r.difference(x + 2 * np.pi, x), 0.0, atol=1e-12)


def test_missing_meshes_warn_and_load_without_visuals(tmp_path: Path) -> None:
    text = URDF.read_text().replace(
        '<geometry><sphere radius="0.022"/></geometry>',
        '<geometry><mesh filename="package://nowhere/hand.stl"/></geometry>',
    )
    p = tmp_path / "meshless.urdf"
    p.write_text(text)
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        r = sp.Robot.load(p, end_effector="hand")
    assert r.visual_model is None
    assert any("without visuals" in str(x.message) for x in w)
