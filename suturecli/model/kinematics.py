"""Forward kinematics and point Jacobians of the tool, all through Pinocchio.

Points along the tool (docs/method.md "1. The instrument and its points"): P = instrument_base (start of the shaft on the flange
axis), P_tool = shaft_end (wrist-pitch axis), jaw tip. P and P_tool do not depend on q6..q8.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, NamedTuple

import numpy as np
import pinocchio as pin

from .robot import Robot

if TYPE_CHECKING:
    from ..spec.task import Needle

ARM_DOF = 5  # q1..q5 move P and P_tool; q6 rolls the shaft about its own axis
LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


POSE_CHUNK = 4096  # samples whose joint placements are held at once by `poses`


class ToolPose(NamedTuple):
    """Tool points and frames in the base frame for one configuration."""

    p_base_P: np.ndarray
    p_base_tool: np.ndarray
    p_base_jaw: np.ndarray
    R_base_jaw: np.ndarray
    R_base_flange: np.ndarray
    p_base_yaw: np.ndarray  # wrist-yaw axis (end of the pitch-to-yaw link)


class Kinematics:
    """Pinocchio model + data of one robot; the only holder of mutable kinematic state."""

    def __init__(self, robot: Robot) -> None:
        self.robot = robot
        self.model = robot.model
        self.data = robot.model.createData()
        ids = robot.frame_ids
        self._f_flange = ids["flange"]
        self._f_P = ids["instrument_base"]
        self._f_tool = ids["shaft_end"]
        self._f_jaw = ids["jaw_tip"]
        self._R_56 = robot.model.jointPlacements[6].rotation.copy()
        self._j_yaw = robot.model.getJointId("wrist_yaw")

    def pose(self, q: np.ndarray) -> ToolPose:
        """Forward kinematics of the tool points for joints q (8,) [rad]."""
        model, data = self.model, self.data
        pin.forwardKinematics(model, data, q)
        oMf = (
            pin.updateFramePlacement(model, data, self._f_P),
            pin.updateFramePlacement(model, data, self._f_tool),
            pin.updateFramePlacement(model, data, self._f_jaw),
            pin.updateFramePlacement(model, data, self._f_flange),
        )
        return ToolPose(
            oMf[0].translation.copy(),
            oMf[1].translation.copy(),
            oMf[2].translation.copy(),
            oMf[2].rotation.copy(),
            oMf[3].rotation.copy(),
            data.oMi[self._j_yaw].translation.copy(),
        )

    def poses(self, q: np.ndarray) -> ToolPose:
        """The tool points of every sample of q (N, 8), as a ToolPose of stacked arrays ((N, 3), R (N, 3, 3)).

        One forward kinematics per sample; each frame is then its parent joint's placement times the frame's
        fixed placement, in one product per POSE_CHUNK samples (the same numbers as `pose`, a third of its
        time). Only the returned points and rotations are kept: 120 B per sample for the six of them, not
        the 4x4 placements of every joint (a 20-throw plan has 224 000 samples).
        """
        model, data = self.model, self.data
        fids = (self._f_P, self._f_tool, self._f_jaw, self._f_flange)
        parents = sorted({model.frames[f].parentJoint for f in fids} | {self._j_yaw})
        placements = [model.frames[f].placement.homogeneous for f in fids]
        n = len(q)
        out = ToolPose(np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3, 3)),
                       np.empty((n, 3, 3)), np.empty((n, 3)))
        for a in range(0, n, POSE_CHUNK):
            b = min(n, a + POSE_CHUNK)
            H = {j: np.empty((b - a, 4, 4)) for j in parents}
            for i in range(a, b):
                pin.forwardKinematics(model, data, q[i])
                for j in parents:
                    H[j][i - a] = data.oMi[j].homogeneous
            oMf = [H[model.frames[f].parentJoint] @ placement for f, placement in zip(fids, placements)]
            out.p_base_P[a:b], out.p_base_tool[a:b], out.p_base_jaw[a:b] = (M[:, :3, 3] for M in oMf[:3])
            out.R_base_jaw[a:b], out.R_base_flange[a:b] = oMf[2][:, :3, :3], oMf[3][:, :3, :3]
            out.p_base_yaw[a:b] = H[self._j_yaw][:, :3, 3]
        return out

    def R_base_6prime(self) -> np.ndarray:
        """R_0^6' of eq. 34: the joint-6 frame at q6 = 0, from the last forward kinematics in data."""
        return self.data.oMi[5].rotation @ self._R_56

    def jaw_tip(self, q: np.ndarray) -> np.ndarray:
        """Jaw-tip position by forward kinematics."""
        pin.forwardKinematics(self.model, self.data, q)
        return pin.updateFramePlacement(self.model, self.data, self._f_jaw).translation.copy()

    def point_jacobians(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(p_P, p_tool, J_P, J_tool): positions and 3x5 linear Jacobians over q1..q5 (eq. 3).

        The one Pinocchio pass behind the RCM task (eq. 1-7), the line task and the waypoint solver; the online
        controller (`sim.online`) makes the same calls inline, on its own data, for its 1 kHz budget.
        """
        model, data = self.model, self.data
        pin.computeJointJacobians(model, data, q)
        p_P = pin.updateFramePlacement(model, data, self._f_P).translation.copy()
        p_tool = pin.updateFramePlacement(model, data, self._f_tool).translation.copy()
        J_P = pin.getFrameJacobian(model, data, self._f_P, LWA)[:3, :ARM_DOF]
        J_tool = pin.getFrameJacobian(model, data, self._f_tool, LWA)[:3, :ARM_DOF]
        return p_P, p_tool, J_P, J_tool

    def flange_jacobian(self, q: np.ndarray) -> tuple[pin.SE3, np.ndarray]:
        """Flange placement and its 6x8 Jacobian in LOCAL_WORLD_ALIGNED (linear; angular)."""
        model, data = self.model, self.data
        pin.computeJointJacobians(model, data, q)
        oMf = pin.updateFramePlacement(model, data, self._f_flange)
        return oMf.copy(), pin.getFrameJacobian(model, data, self._f_flange, LWA).copy()


def needle_tip_offset(radius: float, grasp_rad: float) -> np.ndarray:
    """Needle tip in the jaw frame: circle centre at -r x8 in the x8-y8 plane (docs/method.md "1. The instrument and its points").

    The tip leads the grasp by `grasp_rad` along the direction of travel, which is -y8 (the arc of
    eq. 28 with the paper's n of eq. 27 runs f -> g with decreasing theta, and y8 = z8 x x8 points
    along increasing theta).
    """
    return radius * np.array([math.cos(grasp_rad) - 1.0, -math.sin(grasp_rad), 0.0])


def needle_points_in_jaw(radius: float, arc_rad: float, grasp_rad: float, n: int = 60) -> np.ndarray:
    """Points along the whole needle (tip first) in the jaw frame, for drawing."""
    a = np.linspace(grasp_rad, grasp_rad - arc_rad, n)
    return radius * np.stack([np.cos(a) - 1.0, -np.sin(a), np.zeros_like(a)], axis=1)


def needle_points(needle: Needle, n: int = 60, radius_scale: float = 1.0) -> np.ndarray:
    """`needle_points_in_jaw` of a task's `needle` section (angles in degrees), its radius times radius_scale."""
    return needle_points_in_jaw(needle.radius * radius_scale, math.radians(needle.arc_deg),
                                math.radians(needle.grasp_deg), n)


def rcm_distance(p_P: np.ndarray, p_tool: np.ndarray, trocar: np.ndarray) -> float:
    """Distance from the trocar to the segment [p_P, p_tool] (the shaft: docs/method.md "5. Metrics")."""
    axis = p_tool - p_P
    lam = float(np.clip((trocar - p_P) @ axis / (axis @ axis), 0.0, 1.0))
    return float(np.linalg.norm(trocar - (p_P + lam * axis)))


def pose_rcm_error(pose: ToolPose, trocar: np.ndarray) -> float:
    """RCM error of one pose: distance from the trocar to the instrument's centre line.

    The centre line is the shaft [P, P_tool] continued by the wrist links [P_tool, yaw axis] and
    [yaw axis, jaw tip]. Whenever the wrist-pitch axis is past the trocar (all of suturing) this is
    the shaft distance of docs/method.md "5. Metrics"; while the straight wrist passes the port during
    insertion it is the distance to the part of the instrument that is in the port.
    """
    return min(rcm_distance(pose.p_base_P, pose.p_base_tool, trocar),
               rcm_distance(pose.p_base_tool, pose.p_base_yaw, trocar),
               rcm_distance(pose.p_base_yaw, pose.p_base_jaw, trocar))



