"""What the controllers track, sampled on the simulation grid: a lead-in hold, the plan, a settle hold.

Step k of the run is at t_k = (k - n_lead) dt: negative times are the lead-in (the robot holding its
start pose under control before the motion begins), t in [0, T] the plan, then the settle hold.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..model.kinematics import ARM_DOF, LWA, Kinematics
from ..planning.planner import Plan


@dataclass(frozen=True)
class Timeline:
    """Sample times of a run and the plan sample each step tracks."""

    rate_hz: float
    t: np.ndarray  # (N,) [s], t = 0 where the planned motion starts
    plan_index: np.ndarray  # (N,) index into the plan's samples (held at both ends)
    n_lead: int

    @property
    def dt(self) -> float:
        return 1.0 / self.rate_hz

    @property
    def steps(self) -> int:
        return len(self.t)


def build_timeline(plan: Plan, rate_hz: float, lead_in_s: float, settle_s: float) -> Timeline:
    """Lead-in, the plan's samples (which must be on the rate_hz grid), settle."""
    n_plan = len(plan.t)
    if n_plan > 1 and abs((plan.t[1] - plan.t[0]) * rate_hz - 1.0) > 1e-9:
        raise ValueError("the plan must be sampled at the simulation rate")
    n_lead = round(lead_in_s * rate_hz)
    n_settle = round(settle_s * rate_hz)
    k = np.arange(n_lead + n_plan + n_settle)
    t = plan.t[0] + (k - n_lead) / rate_hz
    idx = np.clip(k - n_lead, 0, n_plan - 1)
    return Timeline(rate_hz, t, idx, n_lead)


@dataclass(frozen=True)
class JointReference:
    """Planned q, qd, qdd [rad, rad/s, rad/s^2] at every step; speeds zero while holding."""

    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray


def joint_reference(plan: Plan, timeline: Timeline) -> JointReference:
    """The planned trajectory on the run's steps (the joint-space outer loop, `--control joint`)."""
    idx = timeline.plan_index
    hold = (timeline.t < plan.t[0]) | (timeline.t > plan.t[-1])
    qd = plan.qd[idx].copy()
    qdd = plan.qdd[idx].copy()
    qd[hold] = 0.0
    qdd[hold] = 0.0
    return JointReference(plan.q[idx].copy(), qd, qdd)


@dataclass(frozen=True)
class ToolReference:
    """Targets of the online RCM controller (eq. 7) and wrist solver (eq. 34) at every step."""

    p_tool: np.ndarray  # (N, 3) shaft end P_tool_d: the plan's compensated command (eq. 37-38) [m]
    v_tool: np.ndarray  # (N, 3) its planned velocity, the feedforward of eq. 20 [m/s]
    R_jaw: np.ndarray  # (N, 3, 3) planned jaw orientation R_d (eq. 33)
    on_line: np.ndarray  # (N,) bool: the shaft holds a fixed line through the trocar (docking phases)
    line_normals: np.ndarray  # (N, 2, 3) that line's two unit normals (zero elsewhere)


def tool_reference(plan: Plan, kin: Kinematics, timeline: Timeline) -> ToolReference:
    """P_tool_d, its velocity and R_d from the planned joints by forward kinematics (one pass per sample).

    The plan's joints place P_tool at the compensated command and the jaw at R_d of its waypoints, so
    their forward kinematics is the target the paper's online loop (Fig. 4, 10) tracks.
    """
    n = len(plan.t)
    p_tool = np.empty((n, 3))
    v_tool = np.empty((n, 3))
    R = np.empty((n, 3, 3))
    model, data = kin.model, kin.model.createData()
    f_tool, f_jaw = kin.robot.frame_ids["shaft_end"], kin.robot.frame_ids["jaw_tip"]
    # One forward pass with the arm's rates: P_tool's velocity is J_tool(q) qd over q1..q5 (eq. 3), as
    # Pinocchio propagates it; q6..q8 (zeroed here) do not move P_tool.
    qd_arm = np.zeros_like(plan.qd)
    qd_arm[:, :ARM_DOF] = plan.qd[:, :ARM_DOF]
    forward, place, velocity = pin.forwardKinematics, pin.updateFramePlacement, pin.getFrameVelocity
    for i in range(n):
        forward(model, data, plan.q[i], qd_arm[i])
        p_tool[i] = place(model, data, f_tool).translation
        v_tool[i] = velocity(model, data, f_tool, LWA).linear
        R[i] = place(model, data, f_jaw).rotation
    idx = timeline.plan_index
    v = v_tool[idx]
    v[(timeline.t < plan.t[0]) | (timeline.t > plan.t[-1])] = 0.0
    on_line = np.array([plan.segments[i].line is not None for i in plan.segment_of[idx]])
    normals = np.zeros((len(idx), 2, 3))
    for si, seg in enumerate(plan.segments):
        if seg.line is not None:
            normals[plan.segment_of[idx] == si] = seg.line.normals
    return ToolReference(p_tool[idx], v, R[idx], on_line, normals)
