"""Dynamics: Pinocchio's model equals PyBullet's plant, and computed torque obeys eq. 18."""

from __future__ import annotations

import math
import tempfile
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from suturecli.errors import TaskError
from suturecli.model.kinematics import needle_points_in_jaw
from suturecli.sim.computed_torque import check_gains, computed_torque, error_matrix, spectral_radius
from suturecli.sim.plant import import_pybullet, quiet_stdout
from suturecli.sim.scene import plant_urdf


def _pybullet_body(text: str):
    p = import_pybullet()
    cid = p.connect(p.DIRECT)
    p.setGravity(0.0, 0.0, -9.81, physicsClientId=cid)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "robot.urdf"
        path.write_text(text)
        with quiet_stdout():
            body = p.loadURDF(str(path), useFixedBase=True, flags=p.URDF_USE_INERTIA_FROM_FILE,
                              physicsClientId=cid)
    names = [p.getJointInfo(body, j, physicsClientId=cid)[1].decode() for j in range(p.getNumJoints(body, physicsClientId=cid))]
    return p, cid, body, names


def _random_states(n: int, seed: int = 7):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        yield rng.uniform(-1.3, 1.3, 8), rng.uniform(-2.0, 2.0, 8), rng.uniform(-5.0, 5.0, 8)


def _compare_inverse_dynamics(robot, text: str, scale: float) -> float:
    p, cid, body, _ = _pybullet_body(text)
    data = robot.model.createData()
    worst = 0.0
    try:
        for q, v, a in _random_states(25):
            tau_pb = np.array(p.calculateInverseDynamics(body, q.tolist(), v.tolist(), a.tolist(), physicsClientId=cid))
            tau_pin = scale * pin.rnea(robot.model, data, q, v, a)
            worst = max(worst, float(np.abs(tau_pb - tau_pin).max() / np.abs(tau_pin).max()))
    finally:
        p.disconnect(physicsClientId=cid)
    return worst


def test_pinocchio_inverse_dynamics_equals_pybullet_on_the_urdf(robot):
    """rnea (Pinocchio) and calculateInverseDynamics (PyBullet) on Robot.urdf_text agree to 1e-6 relative."""
    assert robot.model.gravity.linear.tolist() == [0.0, 0.0, -9.81]
    assert _compare_inverse_dynamics(robot, robot.urdf_text, 1.0) < 1e-6


def test_simulated_plant_is_the_model_times_mass_scale(robot):
    """The plant's URDF (limitless joints, needle link) has the model's dynamics, times mass_scale (1e-6)."""
    needle = needle_points_in_jaw(0.0127, math.pi, math.radians(140.0), 24)
    for scale in (1.0, 1.2):
        text = plant_urdf(robot.urdf_text, scale, 0.0, needle)
        assert _compare_inverse_dynamics(robot, text, scale) < 1e-6


def test_plant_urdf_lists_the_joints_in_model_order(robot):
    """PyBullet sees the eight joints of the model (plus fixed ones) under the same names."""
    text = plant_urdf(robot.urdf_text, 1.0, 0.0, needle_points_in_jaw(0.0127, math.pi, 2.4, 8))
    p, cid, _, names = _pybullet_body(text)
    p.disconnect(physicsClientId=cid)
    assert [n for n in names if n in robot.model.names] == list(robot.model.names[1:])


def test_computed_torque_equals_inverse_dynamics_of_the_commanded_acceleration(robot):
    """eq. 14-17: tau = rnea(q, qd, qdd_d + Kd e_dot + Kp e), so tau = M(q) a_q + h(q, qd)."""
    model, data = robot.model, robot.model.createData()
    q, qd, qdd_d = next(_random_states(1, seed=3))
    q_d, qd_d = q + 0.01, qd - 0.02
    kp, kd = np.full(8, 900.0), np.full(8, 60.0)
    tau = computed_torque(model, data, q, qd, q_d, qd_d, qdd_d, kp, kd)
    a_q = qdd_d + kd * (qd_d - qd) + kp * (q_d - q)
    M = pin.crba(model, data, q)
    M = np.triu(M) + np.triu(M, 1).T
    h = pin.rnea(model, data, q, qd, np.zeros(8))
    np.testing.assert_allclose(tau, M @ a_q + h, rtol=1e-10, atol=1e-12)


def test_discrete_loop_stability_follows_jury():
    """The error matrix is stable iff Kd dt < 2 and Kp dt^2 + 2 Kd dt < 4 (at 1 kHz)."""
    dt = 1e-3
    assert spectral_radius(900.0, 60.0, dt) < 1.0
    assert spectral_radius(900.0, 2100.0, dt) > 1.0  # Kd dt = 2.1
    assert spectral_radius(3.0e6, 600.0, dt) > 1.0  # Kp dt^2 + 2 Kd dt = 4.2
    assert spectral_radius(2.5e6, 600.0, dt) < 1.0  # 3.7
    A = error_matrix(900.0, 60.0, dt)
    assert math.isclose(np.linalg.det(A), 1.0 - 60.0 * dt)


def test_unstable_gains_and_rates_are_refused_naming_the_value():
    """check_gains names sim.kd / sim.kp for unstable gains, sim.rate_hz when plant damping is too stiff."""
    ones = np.ones(8)
    check_gains(900.0 * ones, 60.0 * ones, 1000.0)
    with pytest.raises(TaskError, match=r"sim\.kd: 2500 on joint_1"):
        check_gains(900.0 * ones, 2500.0 * ones, 1000.0)
    with pytest.raises(TaskError, match=r"sim\.kp: 5e\+06"):
        check_gains(5e6 * ones, 60.0 * ones, 1000.0)
    extra = np.zeros(8)
    extra[7] = 1e4  # 5 N m s/rad on a 5e-4 kg m^2 wrist
    with pytest.raises(TaskError, match=r"sim\.rate_hz: 1000 Hz cannot support sim\.plant\.joint_damping on wrist_yaw"):
        check_gains(900.0 * ones, 60.0 * ones, 1000.0, extra)
    check_gains(900.0 * ones, 60.0 * ones, 20000.0, extra)
