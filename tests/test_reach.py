"""The robot's reach: the farthest flange from the shoulder, against brute-force sampling of the arm."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from suturecli.model.kinematics import Kinematics
from suturecli.planning.reach import SHOULDER_JOINT, robot_reach


def test_arm_reach_bounds_every_sampled_configuration_and_is_attained(robot):
    """No random arm configuration puts the flange beyond arm_m from joint_2; the best of 12000 comes within 1 mm."""
    kin = Kinematics(robot)
    rch = robot_reach(kin)
    rng = np.random.default_rng(1)
    lim = robot.limits
    best = 0.0
    for k in range(12000):
        q = np.zeros(8)
        q[:6] = rng.uniform(lim.lower[:6], lim.upper[:6])
        if k % 3:  # two in three vary only q3..q5, on which the distance depends, for a denser search there
            q[[0, 1, 5]] = 0.0
        pin.forwardKinematics(kin.model, kin.data, q)
        shoulder = kin.data.oMi[SHOULDER_JOINT].translation
        flange = pin.updateFramePlacement(kin.model, kin.data, robot.frame_ids["flange"]).translation
        best = max(best, float(np.linalg.norm(flange - shoulder)))
    assert best <= rch.arm_m + 1e-9
    assert rch.arm_m - best < 1e-3
    assert np.allclose(rch.shoulder, kin.data.oMi[SHOULDER_JOINT].translation)  # the shoulder does not move with q
