"""How comfortably a plan does its task: the margins of one candidate port, and the score that ranks them.

- joint-limit margin: the plan's `joint_limit_margin_min_rad` (all eight joints, docs/method.md "5. Metrics");
- manipulability p = sqrt(det(J J^T)) (eq. 22) of the full-rank RCM Jacobian (eq. 6), its minimum over the
  solved waypoints of the segments driven by the RCM task (eq. 1-7). Along the port's line (insertion,
  retraction) the line task applies instead and p is not defined there, as in `suture sim`;
- wrist-limit margin: the smallest distance of q7, q8 to their position limits over the plan [rad].

Score (`port_score`, higher is better): the smallest of three normalised margins,

    score = min(m_arm, m_wrist, 1 - p_s / p_min),

m_arm the least margin of q1..q6 as a fraction of each joint's half range, m_wrist the same for q7, q8, and
p_s the task's `damping.p_s` (damping starts below it, eq. 23). Each term is 1 at the best (mid-range,
far from singular) and 0 at a limit or at the damping threshold.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..model.kinematics import Kinematics
from ..planning.planner import Plan
from ..planning.rcm import damping_factor, rcm_state
from .metrics import joint_limit_margin

SCORE_FORMULA = ("min(m_arm, m_wrist, 1 - damping.p_s / manipulability_min), m_arm and m_wrist the least "
                 "joint-limit margin of q1..q6 and of q7..q8 over the plan as a fraction of each joint's half range")
ARM = slice(0, 6)
WRIST = slice(6, 8)


def manipulability_min(plan: Plan, kin: Kinematics) -> float:
    """Smallest p = |det J| (eq. 22) over the waypoints the RCM task of eq. 1-7 solved."""
    task = plan.loaded.task
    trocar = plan.trocar
    p_min = float("inf")
    for seg in plan.segments:
        if seg.line is not None or seg.jaw_path is None:
            continue
        for q in seg.q:
            J = rcm_state(kin, q, trocar, trocar).J  # J depends on q and the trocar only
            p_min = min(p_min, damping_factor(J, task.damping.sigma0, task.damping.p_s)[0])
    return p_min


def normalised_margin(q: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> float:
    """Least distance to a limit over the motion as a fraction of each joint's half range (1 mid-range, 0 at it)."""
    mid, half = (upper + lower) / 2.0, (upper - lower) / 2.0
    return joint_limit_margin((q - mid) / half, -np.ones_like(mid), np.ones_like(mid))[0]


def port_margins(plan: Plan, kin: Kinematics, summary: dict[str, Any]) -> dict[str, Any]:
    """The margins of a planned candidate (see the module docstring) and its score."""
    lim = plan.robot.limits
    p_min = manipulability_min(plan, kin)
    wrist = joint_limit_margin(plan.q[:, WRIST], lim.lower[WRIST], lim.upper[WRIST])[0]
    m_arm = normalised_margin(plan.q[:, ARM], lim.lower[ARM], lim.upper[ARM])
    m_wrist = normalised_margin(plan.q[:, WRIST], lim.lower[WRIST], lim.upper[WRIST])
    return {
        "joint_limit_margin_min_rad": summary["joint_limit_margin_min_rad"],
        "joint_limit_margin_joint": summary["joint_limit_margin_joint"],
        "manipulability_min": p_min,
        "wrist_margin_min_rad": wrist,
        "insertion_depth_max_m": summary["insertion_depth_max_m"],
        "score": port_score(m_arm, m_wrist, p_min, plan.loaded.task.damping.p_s),
    }


def port_score(m_arm: float, m_wrist: float, p_min: float, p_s: float) -> float:
    """min(m_arm, m_wrist, 1 - p_s/p_min): the combined margin that ranks feasible ports (higher is better)."""
    return min(m_arm, m_wrist, 1.0 - p_s / p_min if p_min > 0.0 else -np.inf)
