"""Forward kinematics of recorded joint sets into what the fits need: shaft lines and yaw-link frames."""

from __future__ import annotations

import numpy as np

from ..model.kinematics import Kinematics
from .trocar import ShaftLines, shaft_lines


def shaft_lines_from_joints(kin: Kinematics, q: np.ndarray) -> ShaftLines:
    """Shaft line P -> P_tool of each joint set q (n, 8) [rad]."""
    poses = [kin.pose(row) for row in np.asarray(q, dtype=float)]
    return shaft_lines(np.array([p.p_base_P for p in poses]), np.array([p.p_base_tool for p in poses]))


def jaw_tip_placement(kin: Kinematics) -> tuple[np.ndarray, np.ndarray]:
    """(R, t): the jaw-tip frame in the yaw (jaw_link) frame, i.e. the model's current jaw_tip_offset_m."""
    placement = kin.model.frames[kin.robot.frame_ids["jaw_tip"]].placement
    return placement.rotation.copy(), placement.translation.copy()


def yaw_frames_from_joints(kin: Kinematics, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(R (n, 3, 3), p (n, 3)): the yaw-link frame in the base frame for each joint set q (n, 8).

    The model only names the jaw-tip frame; the yaw-link frame is the tip frame with the model's tip
    placement (R0, t0) taken off: R_link = R_tip R0^T, p_link = p_tip - R_link t0. The result does not
    depend on the tip offset in the robot file, which is what pivot calibration estimates.
    """
    R0, t0 = jaw_tip_placement(kin)
    Rs, ps = [], []
    for row in np.asarray(q, dtype=float):
        pose = kin.pose(row)
        R = pose.R_base_jaw @ R0.T
        Rs.append(R)
        ps.append(pose.p_base_jaw - R @ t0)
    return np.array(Rs), np.array(ps)
