"""Every Jacobian used equals finite differences of Pinocchio forward kinematics."""

from __future__ import annotations

import numpy as np

from suturecli.model.kinematics import ARM_DOF, needle_points, needle_points_in_jaw, needle_tip_offset, rcm_distance
from suturecli.planning.rcm import rcm_state
from suturecli.spec.task import Needle

H = 1e-6


def _random_q(rng):
    return rng.uniform(-1.4, 1.4, 8)


def test_point_jacobians_equal_finite_differences(kin):
    """J_P and J_tool (3x5, LOCAL_WORLD_ALIGNED) equal central differences of P and P_tool."""
    rng = np.random.default_rng(11)
    for _ in range(10):
        q = _random_q(rng)
        _, _, J_P, J_tool = kin.point_jacobians(q)
        for j in range(ARM_DOF):
            dq = np.zeros(8)
            dq[j] = H
            a, b = kin.pose(q + dq), kin.pose(q - dq)
            np.testing.assert_allclose((a.p_base_P - b.p_base_P) / (2 * H), J_P[:, j], atol=1e-8)
            np.testing.assert_allclose((a.p_base_tool - b.p_base_tool) / (2 * H), J_tool[:, j], atol=1e-8)


def test_shaft_points_do_not_depend_on_roll_or_wrist(kin):
    """P and P_tool are independent of q6..q8 (the shaft is on the roll axis), so J uses q1..q5 only."""
    rng = np.random.default_rng(12)
    q = _random_q(rng)
    base = kin.pose(q)
    q2 = q.copy()
    q2[5:] += rng.uniform(-1, 1, 3)
    moved = kin.pose(q2)
    np.testing.assert_allclose(moved.p_base_P, base.p_base_P, atol=1e-14)
    np.testing.assert_allclose(moved.p_base_tool, base.p_base_tool, atol=1e-14)


def test_rcm_jacobian_equals_finite_differences(kin):
    """The 6x6 [J_tool 0; J_RCM (P_tool - P)] equals the derivative of [P_tool; P + lambda (P_tool - P)]."""
    rng = np.random.default_rng(13)
    for _ in range(5):
        q = _random_q(rng)
        pose = kin.pose(q)
        trocar = pose.p_base_P + 0.7 * (pose.p_base_tool - pose.p_base_P) + rng.normal(0, 1e-3, 3)
        st = rcm_state(kin, q, pose.p_base_tool, trocar)

        def F(qq, lam):
            p = kin.pose(qq)
            return np.concatenate([p.p_base_tool, p.p_base_P + lam * (p.p_base_tool - p.p_base_P)])

        for j in range(ARM_DOF + 1):
            dq = np.zeros(8)
            dl = 0.0
            if j < ARM_DOF:
                dq[j] = H
            else:
                dl = H
            num = (F(q + dq, st.lam + dl) - F(q - dq, st.lam - dl)) / (2 * H)
            np.testing.assert_allclose(num, st.J[:, j], atol=1e-8)


def test_flange_jacobian_equals_finite_differences(kin):
    """The flange's linear and angular Jacobian columns equal differences of its placement."""
    import pinocchio as pin

    rng = np.random.default_rng(14)
    q = _random_q(rng)
    _, J = kin.flange_jacobian(q)
    for j in range(8):
        dq = np.zeros(8)
        dq[j] = H
        Ma, _ = kin.flange_jacobian(q + dq)
        Mb, _ = kin.flange_jacobian(q - dq)
        np.testing.assert_allclose((Ma.translation - Mb.translation) / (2 * H), J[:3, j], atol=1e-8)
        w = pin.log3(Ma.rotation @ Mb.rotation.T) / (2 * H)
        np.testing.assert_allclose(w, J[3:, j], atol=1e-7)


def test_needle_tip_offset_lies_on_the_needle_circle():
    """The tip offset is r from the circle centre (-r, 0, 0) and grasp_rad around it from the grasp."""
    r, beta = 0.0127, np.radians(140)
    tip = needle_tip_offset(r, beta)
    centre = np.array([-r, 0.0, 0.0])
    np.testing.assert_allclose(np.linalg.norm(tip - centre), r, rtol=1e-12)
    cos_angle = (tip - centre) @ (-centre) / r**2
    np.testing.assert_allclose(cos_angle, np.cos(beta), atol=1e-12)
    pts = needle_points_in_jaw(r, np.pi, beta)
    np.testing.assert_allclose(pts[0], tip, atol=1e-15)
    np.testing.assert_allclose(np.linalg.norm(pts - centre, axis=1), r, rtol=1e-12)


def test_needle_points_of_a_section_equal_the_call_they_replaced():
    """needle_points(task.needle, n, scale) is needle_points_in_jaw(r scale, radians(arc), radians(grasp), n), bit for
    bit, whether the angles went through math.radians (planning, sim) or np.radians (body, figures, evaluation)."""
    rng = np.random.default_rng(5)
    for _ in range(200):
        needle = Needle(radius=rng.uniform(0.005, 0.03), arc_deg=rng.uniform(90.0, 270.0),
                        grasp_deg=rng.uniform(60.0, 200.0))
        n, scale = int(rng.integers(2, 80)), float(rng.choice([1.0, rng.uniform(0.8, 1.2)]))
        old = needle_points_in_jaw(needle.radius * scale, np.radians(needle.arc_deg), np.radians(needle.grasp_deg), n)
        assert np.array_equal(needle_points(needle, n, scale), old)
    assert np.array_equal(needle_points(needle), needle_points_in_jaw(needle.radius, np.radians(needle.arc_deg),
                                                                      np.radians(needle.grasp_deg)))


def test_rcm_distance_is_point_to_segment_distance():
    """The RCM error is the distance to the shaft segment, clamped at its ends."""
    P, T = np.zeros(3), np.array([0.0, 0.0, 1.0])
    assert rcm_distance(P, T, np.array([0.3, 0.4, 0.5])) == np.float64(0.5)
    assert abs(rcm_distance(P, T, np.array([0.0, 0.0, 1.5])) - 0.5) < 1e-15
    assert abs(rcm_distance(P, T, np.array([0.0, 0.0, -2.0])) - 2.0) < 1e-15


def test_stacked_poses_equal_one_pose_at_a_time(kin):
    """poses(q) over many samples gives every point and frame of pose(q[i]) to machine precision."""
    rng = np.random.default_rng(7)
    lim = kin.robot.limits
    q = rng.uniform(lim.lower, lim.upper, (40, 8))
    stacked = kin.poses(q)
    for i in range(len(q)):
        one = kin.pose(q[i])
        for name in one._fields:
            assert np.allclose(getattr(stacked, name)[i], getattr(one, name), rtol=0, atol=1e-14), name
