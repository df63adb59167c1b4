"""What `suture run` sends: the plan as joint PVT points for the TM and disc paths for the servos.

Checked before any connection: arm positions and speeds against the TM's limits (the URDF's), disc
angles and speeds against the servo limits (robot file), segment times against `tm.min_segment_s`.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from ..errors import InfeasibleError, Where
from ..model.robot import JOINT_NAMES
from .servo import Coupling, check_disc_path

if TYPE_CHECKING:
    from ..planning.planner import Plan


class RunProgram(NamedTuple):
    """PVT points of the arm and the servo disc path, both on the plan's clock."""

    pvt_t: np.ndarray  # (M,) time of each PVT point after the stream starts [s]
    pvt_q: np.ndarray  # (M, 6) [rad]
    pvt_qd: np.ndarray  # (M, 6) [rad/s]
    pvt_dt: np.ndarray  # (M,) segment time from the previous point [s]
    discs: np.ndarray  # (N, 4) disc angles at the plan samples [rad]
    q_start: np.ndarray  # (8,) first plan sample
    duration_s: float


def pvt_grid(duration_s: float, min_segment_s: float) -> np.ndarray:
    """Times of PVT points: the fewest equal segments no shorter than min_segment_s (first point at dt)."""
    n = max(1, math.floor(duration_s / min_segment_s + 1e-9))
    return np.arange(1, n + 1) * (duration_s / n)


def check_arm_path(
    t: np.ndarray, q: np.ndarray, qd: np.ndarray, lower: np.ndarray, upper: np.ndarray, vmax: np.ndarray
) -> None:
    """Raise InfeasibleError naming joint, time and value if q1..q6 leave a TM position or speed limit."""
    for j in range(6):
        k = int(np.argmax(np.maximum(q[:, j] - upper[j], lower[j] - q[:, j])))
        if q[k, j] > upper[j] or q[k, j] < lower[j]:
            raise InfeasibleError(
                f"TM limit: {JOINT_NAMES[j]} needs {math.degrees(q[k, j]):.2f} deg at t = {t[k]:.3f} s, outside "
                f"{math.degrees(lower[j]):.0f}..{math.degrees(upper[j]):.0f} deg", "joint_limit",
                Where(time_s=float(t[k])))
        k = int(np.argmax(np.abs(qd[:, j])))
        if abs(qd[k, j]) > vmax[j]:
            raise InfeasibleError(
                f"TM limit: {JOINT_NAMES[j]} needs {math.degrees(abs(qd[k, j])):.1f} deg/s at t = {t[k]:.3f} s, "
                f"above its {math.degrees(vmax[j]):.0f} deg/s limit", "speed", Where(time_s=float(t[k])))


def build_program(plan: Plan) -> RunProgram:
    """Turn a Plan into the PVT stream and disc path, checking TM and servo limits first."""
    robot = plan.robot
    cfg = robot.config
    if cfg.servo is None or cfg.coupling is None:
        from ..errors import TaskError

        raise TaskError(f"{robot.yaml_path}: `suture run` needs the robot file's servo and coupling sections")
    t = plan.t - plan.t[0]
    lim = robot.limits
    check_arm_path(t, plan.q[:, :6], plan.qd[:, :6], lim.lower, lim.upper, lim.velocity)
    duration = float(t[-1])
    if duration < cfg.tm.min_segment_s:
        raise InfeasibleError(f"plan lasts {duration:.3f} s, shorter than one PVT segment (tm.min_segment_s)", "speed")
    tp = pvt_grid(duration, cfg.tm.min_segment_s)
    q = np.stack([np.interp(tp, t, plan.q[:, j]) for j in range(6)], axis=1)
    qd = np.stack([np.interp(tp, t, plan.qd[:, j]) for j in range(6)], axis=1)
    q[-1], qd[-1] = plan.q[-1, :6], plan.qd[-1, :6]
    check_arm_path(tp, q, qd, lim.lower, lim.upper, lim.velocity)
    discs = Coupling(cfg.coupling).wrist_to_discs(plan.q[:, 6], plan.q[:, 7], cfg.servo.grip_jaw_rad)
    check_disc_path(discs, t, cfg.servo)
    dt = np.diff(np.concatenate([[0.0], tp]))
    return RunProgram(tp, q, qd, dt, discs, plan.q[0].copy(), duration)
