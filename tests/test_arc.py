"""The needle arc (eq. 24-31) and jaw frames (eq. 32-33) for random valid inputs."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from suturecli.model.kinematics import needle_tip_offset
from suturecli.planning.arc import arc_theta, jaw_frames, plan_arc

finite = st.floats(-1.0, 1.0, allow_nan=False)


@st.composite
def arc_inputs(draw):
    t = np.array([draw(finite), draw(finite), draw(finite)])
    if np.linalg.norm(t) < 0.1:
        t = np.array([0.0, 0.0, 1.0])
    t /= np.linalg.norm(t)
    a = np.cross(t, [1.0, 0.0, 0.0] if abs(t[0]) < 0.9 else [0.0, 1.0, 0.0])
    a /= np.linalg.norm(a)
    b = np.cross(t, a)
    phi = draw(st.floats(0.0, 2 * math.pi))
    u = math.cos(phi) * a + math.sin(phi) * b  # stitch direction in the tissue plane
    r = draw(st.floats(0.003, 0.03))
    p = draw(st.floats(0.05, 0.98)) * 2 * r
    mid = np.array([draw(finite), draw(finite), draw(finite)])
    return mid - 0.5 * p * u, mid + 0.5 * p * u, r, t


@settings(max_examples=200, deadline=None)
@given(arc_inputs(), st.floats(0.0, 0.5))
def test_arc_passes_through_entry_and_exit_at_depth_r_minus_h(inputs, overshoot):
    """The circle has radius r, passes through f and g, and its deepest point is r - h below the surface."""
    f, g, r, t = inputs
    arc = plan_arc(f, g, r, t, overshoot)
    np.testing.assert_allclose(arc.point(arc.theta_entry), f, atol=1e-12)
    np.testing.assert_allclose(arc.point(arc.theta_exit), g, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(arc.point(np.linspace(0, 6, 7)) - arc.center, axis=1), r, rtol=1e-12)
    th = np.linspace(arc.theta_entry, arc.theta_exit, 2001)
    height = (arc.point(th) - f) @ t
    assert height.max() <= 1e-12  # the whole bite lies below the surface
    h = math.sqrt(r * r - 0.25 * np.linalg.norm(f - g) ** 2)
    np.testing.assert_allclose(arc.bite_depth, r - h, rtol=1e-12)
    np.testing.assert_allclose(-height.min(), r - h, atol=r * 2e-6)
    assert abs(arc.normal @ t) < 1e-12  # the needle plane contains the tissue normal
    assert arc.direction == -1.0  # with eq. 27's n the tip runs toward decreasing theta


@settings(max_examples=100, deadline=None)
@given(arc_inputs(), st.floats(0.5, 3.0))
def test_jaw_frames_are_rotations_and_carry_the_tip_on_the_arc(inputs, grasp):
    """R_d = [x8 y8 z8] is a rotation with z8 = n, and G + R_d tip_offset is the tip on the arc (eq. 32-33)."""
    f, g, r, t = inputs
    arc = plan_arc(f, g, r, t)
    theta = arc_theta(arc, np.arange(21) / 20)
    G, R = jaw_frames(arc, theta, grasp)
    for k in range(len(theta)):
        np.testing.assert_allclose(R[k].T @ R[k], np.eye(3), atol=1e-12)
        assert np.linalg.det(R[k]) > 0.999999
        np.testing.assert_allclose(R[k][:, 2], arc.normal, atol=1e-15)
        np.testing.assert_allclose(G[k] + R[k] @ needle_tip_offset(r, grasp), arc.point(theta[k]), atol=1e-12)


def test_waypoints_are_uniform_in_angle():
    """s waypoints split theta_i..theta_f into equal steps (eq. 29-30)."""
    arc = plan_arc(np.array([0.0, 0.009, 0.0]), np.array([0.0, -0.009, 0.0]), 0.0127, np.array([0, 0, 1.0]), 0.2)
    th = arc_theta(arc, np.arange(401) / 400)
    assert len(th) == 401
    np.testing.assert_allclose(np.diff(th), (arc.theta_end - arc.theta_entry) / 400, rtol=1e-12)
