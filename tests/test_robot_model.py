"""The one URDF: known poses, the DH table, and Pinocchio against PyBullet."""

from __future__ import annotations

import math
import tempfile
from pathlib import Path

import numpy as np
import pytest

# docs/hardware.md "1. The TM5-700 arm": standard DH rows (off, d, a, alpha), T_i = Rz(q+off) Tz(d) Tx(a) Rx(alpha).
DH = [
    (0.0, 0.1452, 0.0, -math.pi / 2),
    (-math.pi / 2, 0.0, 0.329, 0.0),
    (0.0, 0.0, 0.3115, 0.0),
    (math.pi / 2, -0.1223, 0.0, math.pi / 2),
    (0.0, 0.106, 0.0, math.pi / 2),
    (0.0, 0.11315, 0.0, 0.0),
]


def _dh_flange(q: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    for qi, (off, d, a, alpha) in zip(q, DH):
        ct, st = math.cos(qi + off), math.sin(qi + off)
        ca, sa = math.cos(alpha), math.sin(alpha)
        T = T @ np.array([[ct, -st * ca, st * sa, a * ct], [st, ct * ca, -ct * sa, a * st], [0, sa, ca, d],
                          [0, 0, 0, 1.0]])
    return T


def test_flange_at_zero_is_the_reference_pose(kin):
    """At q = 0 the flange is at (0, -0.23545, 0.8917) m with x = (1,0,0), y = (0,0,1), z = (0,-1,0)."""
    import pinocchio as pin

    pin.framesForwardKinematics(kin.model, kin.data, np.zeros(8))
    M = kin.data.oMf[kin.robot.frame_ids["flange"]]
    np.testing.assert_allclose(M.translation, [0.0, -0.23545, 0.8917], atol=1e-9)
    np.testing.assert_allclose(M.rotation, np.column_stack([[1, 0, 0], [0, 0, 1], [0, -1, 0]]), atol=1e-12)


def test_tool_points_at_zero_lie_on_the_flange_axis(kin, robot):
    """At q = 0, P, P_tool and the jaw tip sit along the flange z axis at the adapter, shaft, wrist lengths."""
    pose = kin.pose(np.zeros(8))
    z = pose.R_base_flange[:, 2]
    flange = np.array([0.0, -0.23545, 0.8917])
    np.testing.assert_allclose(pose.p_base_P, flange + robot.adapter_length_m * z, atol=1e-12)
    np.testing.assert_allclose(pose.p_base_tool, flange + (robot.adapter_length_m + 0.4162) * z, atol=1e-12)
    np.testing.assert_allclose(pose.p_base_jaw, pose.p_base_tool + (0.0091 + 0.0102) * z, atol=1e-12)


def test_urdf_forward_kinematics_equals_the_dh_table(kin):
    """For random joints the URDF flange pose equals the TM standard DH product to 1e-9."""
    import pinocchio as pin

    rng = np.random.default_rng(3)
    for _ in range(50):
        q = np.zeros(8)
        q[:6] = rng.uniform(-math.pi, math.pi, 6)
        pin.framesForwardKinematics(kin.model, kin.data, q)
        M = kin.data.oMf[kin.robot.frame_ids["flange"]]
        T = _dh_flange(q[:6])
        np.testing.assert_allclose(M.translation, T[:3, 3], atol=1e-9)
        np.testing.assert_allclose(M.rotation, T[:3, :3], atol=1e-9)


def test_joint_limits_match_the_reference(robot):
    """Position, speed and effort limits are those of docs/hardware.md "1. The TM5-700 arm" and "2. The EndoWrist"."""
    lim = robot.limits
    deg = np.radians
    np.testing.assert_allclose(lim.upper, deg([270, 180, 155, 180, 180, 270, 80, 80]), atol=1e-9)
    np.testing.assert_allclose(lim.lower, -lim.upper)
    np.testing.assert_allclose(lim.velocity[:6], deg([180, 180, 180, 225, 225, 225]), atol=1e-9)
    np.testing.assert_allclose(lim.effort, [157, 157, 157, 43, 43, 43, 0.25, 0.20])


@pytest.fixture(scope="module")
def bullet(robot):
    import pybullet as p

    cid = p.connect(p.DIRECT)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "robot.urdf"
        path.write_text(robot.urdf_text)
        body = p.loadURDF(str(path), useFixedBase=True, flags=p.URDF_USE_INERTIA_FROM_FILE, physicsClientId=cid)
    links = {p.getJointInfo(body, j, physicsClientId=cid)[12].decode(): j
             for j in range(p.getNumJoints(body, physicsClientId=cid))}
    movable = [j for j in range(p.getNumJoints(body, physicsClientId=cid))
               if p.getJointInfo(body, j, physicsClientId=cid)[2] == p.JOINT_REVOLUTE]
    yield p, cid, body, links, movable
    p.disconnect(cid)


def _bullet_set(bullet, q):
    p, cid, body, _, movable = bullet
    for j, v in zip(movable, q):
        p.resetJointState(body, j, float(v), physicsClientId=cid)


def test_pinocchio_and_pybullet_agree_on_forward_kinematics(kin, bullet):
    """Flange, shaft end and jaw tip frames agree between Pinocchio and PyBullet (1e-9 m, 1e-6 rotation)."""
    import pinocchio as pin

    p, cid, body, links, movable = bullet
    assert len(movable) == 8
    rng = np.random.default_rng(5)
    for _ in range(20):
        q = rng.uniform(-1.3, 1.3, 8)
        _bullet_set(bullet, q)
        pin.framesForwardKinematics(kin.model, kin.data, q)
        for name in ("flange", "shaft_end", "jaw_tip"):
            st = p.getLinkState(body, links[name], computeForwardKinematics=True, physicsClientId=cid)
            M = kin.data.oMf[kin.robot.frame_ids[name]]
            np.testing.assert_allclose(st[4], M.translation, atol=1e-9)
            R = np.array(p.getMatrixFromQuaternion(st[5])).reshape(3, 3)
            # PyBullet's quaternion -> matrix path carries ~1e-7 rounding; positions agree to 1e-9.
            np.testing.assert_allclose(R, M.rotation, atol=1e-6)


def test_pinocchio_and_pybullet_agree_on_jacobians(kin, bullet):
    """Linear and angular Jacobians of the jaw tip and shaft end agree between the two libraries."""
    import pinocchio as pin

    p, cid, body, links, _ = bullet
    rng = np.random.default_rng(7)
    zeros = [0.0] * 8
    for _ in range(10):
        q = rng.uniform(-1.3, 1.3, 8)
        _bullet_set(bullet, q)
        pin.computeJointJacobians(kin.model, kin.data, q)
        pin.updateFramePlacements(kin.model, kin.data)
        for name in ("shaft_end", "jaw_tip"):
            com_local = p.getDynamicsInfo(body, links[name], physicsClientId=cid)[3]
            # calculateJacobian takes the point in the link's COM frame: the link origin is -COM there.
            lin, ang = p.calculateJacobian(body, links[name], [-c for c in com_local], list(q), zeros, zeros,
                                           physicsClientId=cid)
            J = pin.getFrameJacobian(kin.model, kin.data, kin.robot.frame_ids[name],
                                     pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
            np.testing.assert_allclose(np.array(lin), J[:3], atol=1e-9)
            np.testing.assert_allclose(np.array(ang), J[3:], atol=1e-9)


def test_robot_yaml_calibration_overrides_the_urdf(tmp_path, robot):
    """tool.adapter_length_m and tool.jaw_tip_offset_m in the robot YAML move the frames they name."""
    from suturecli.model.kinematics import Kinematics
    from suturecli.model.robot import load_robot
    from suturecli.spec.resources import robots_dir

    text = (robots_dir() / "tm5-700-lnd.yaml").read_text()
    text = text.replace("adapter_length_m: null", "adapter_length_m: 0.15").replace(
        "jaw_tip_offset_m: null", "jaw_tip_offset_m: [0.001, 0.0, 0.011]")
    text = text.replace("urdf: tm5_700_lnd.urdf", f"urdf: {robots_dir() / 'tm5_700_lnd.urdf'}")
    path = tmp_path / "custom.yaml"
    path.write_text(text)
    custom = load_robot(str(path))
    assert custom.adapter_length_m == pytest.approx(0.15)
    pose = Kinematics(custom).pose(np.zeros(8))
    z = pose.R_base_flange[:, 2]
    np.testing.assert_allclose(pose.p_base_jaw - pose.p_base_tool, 0.0091 * z + pose.R_base_jaw @ [0.001, 0, 0.011],
                               atol=1e-12)
