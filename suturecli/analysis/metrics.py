"""The metrics every command reports the same way (docs/method.md "5. Metrics")."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ..model.kinematics import POSE_CHUNK, Kinematics
from ..planning.arc import Arc
from ..planning.body import centreline_distance

TRACE_CHUNK = 4 * POSE_CHUNK  # samples traced at a time


class ShaftTrace(NamedTuple):
    """The needle tip, the shaft and the RCM error per sample: what plan.csv and the plan's figures show."""

    tip: np.ndarray  # (N, 3) needle tip [m]
    p_P: np.ndarray  # (N, 3) shaft start
    p_tool: np.ndarray  # (N, 3) shaft end (wrist-pitch axis)
    rcm_error: np.ndarray  # (N,) distance from the trocar to the instrument's centre line [m]


class ToolTrace(NamedTuple):
    """Forward kinematics of a joint trajectory: needle tip, instrument points and RCM error per sample."""

    tip: np.ndarray  # (N, 3) needle tip [m]
    p_P: np.ndarray  # (N, 3) shaft start
    p_tool: np.ndarray  # (N, 3) shaft end (wrist-pitch axis)
    rcm_error: np.ndarray  # (N,) distance from the trocar to the instrument's centre line [m]
    p_yaw: np.ndarray  # (N, 3) wrist-yaw axis
    p_jaw: np.ndarray  # (N, 3) jaw tip
    R_jaw: np.ndarray  # (N, 3, 3) jaw frame

    def shaft(self) -> ShaftTrace:
        """The tip, shaft and RCM error alone (10 of the 25 numbers a sample: the wrist and jaw frames are
        needed only to evaluate the motion)."""
        return ShaftTrace(self.tip, self.p_P, self.p_tool, self.rcm_error)


def trace_tool(kin: Kinematics, q: np.ndarray, tip_in_jaw: np.ndarray, trocar: np.ndarray) -> ToolTrace:
    """Instrument points, needle tip and RCM error of every sample of q (N, 8) by full forward kinematics.

    TRACE_CHUNK samples at a time into the arrays returned: the whole-motion temporaries (the flange frames
    `poses` also gives, the RCM error's segment arithmetic) of a 20-throw plan would be over 60 MB.
    """
    q = np.atleast_2d(q)
    n = len(q)
    out = ToolTrace(np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3)), np.empty(n), np.empty((n, 3)),
                    np.empty((n, 3)), np.empty((n, 3, 3)))
    for a in range(0, n, TRACE_CHUNK):
        b = min(n, a + TRACE_CHUNK)
        poses = kin.poses(q[a:b])
        out.p_P[a:b], out.p_tool[a:b], out.p_yaw[a:b] = poses.p_base_P, poses.p_base_tool, poses.p_base_yaw
        out.p_jaw[a:b], out.R_jaw[a:b] = poses.p_base_jaw, poses.R_base_jaw
        out.tip[a:b] = poses.p_base_jaw + poses.R_base_jaw @ tip_in_jaw
        out.rcm_error[a:b] = centreline_distance(trocar, poses.p_base_P, poses.p_base_tool, poses.p_base_yaw,
                                                 poses.p_base_jaw)
    return out


class ThrowMetrics(NamedTuple):
    entry_error_m: float
    exit_error_m: float
    bite_depth_m: float
    bite_depth_planned_m: float


def _crossing(points: np.ndarray, height: np.ndarray, i: int) -> np.ndarray:
    """Linear interpolation of the surface crossing between samples i-1 and i."""
    h0, h1 = height[i - 1], height[i]
    s = h0 / (h0 - h1) if h0 != h1 else 0.0
    return points[i - 1] + s * (points[i] - points[i - 1])


def throw_metrics(tip: np.ndarray, height: np.ndarray, arc: Arc, f: np.ndarray, g: np.ndarray) -> ThrowMetrics:
    """Entry/exit where the tip path crosses the surface, against f and g; bite depth (deepest point)."""
    below = np.flatnonzero(height < 0.0)
    if len(below) == 0:
        return ThrowMetrics(float("inf"), float("inf"), 0.0, arc.bite_depth)
    first, last = int(below[0]), int(below[-1])
    entry = tip[first] if first == 0 else _crossing(tip, height, first)
    exit_ = tip[last] if last == len(tip) - 1 else _crossing(tip, height, last + 1)
    k = int(np.argmin(height))
    depth = -float(height[k])
    if 0 < k < len(height) - 1:  # parabola through the three deepest samples
        h0, h1, h2 = height[k - 1], height[k], height[k + 1]
        den = h0 - 2.0 * h1 + h2
        if den > 0.0:
            depth = -float(h1 - 0.125 * (h0 - h2) ** 2 / den)
    return ThrowMetrics(
        float(np.linalg.norm(entry - f)), float(np.linalg.norm(exit_ - g)), depth, arc.bite_depth
    )


def error_stats(values: np.ndarray) -> tuple[float, float]:
    """(max, rms) of a non-negative error series."""
    v = np.asarray(values, dtype=float)
    return float(v.max()), float(np.sqrt(np.mean(v * v)))


def worst_throw(throws: list[ThrowMetrics]) -> dict[str, float]:
    """Entry/exit errors and bite depth of the worst throw (largest error of each kind)."""
    depth = max(throws, key=lambda m: abs(m.bite_depth_m - m.bite_depth_planned_m))
    return {
        "entry_error_m": max(m.entry_error_m for m in throws),
        "exit_error_m": max(m.exit_error_m for m in throws),
        "bite_depth_m": depth.bite_depth_m,
        "bite_depth_planned_m": depth.bite_depth_planned_m,
    }


def joint_margins(q: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per joint: the smallest distance to a position limit over the motion [rad], and the sample where.

    One joint at a time: (N, 8) differences of a long motion would cost three times its joints' memory.
    """
    q = np.asarray(q)
    m, k = np.empty(q.shape[1]), np.empty(q.shape[1], dtype=int)
    for j in range(q.shape[1]):
        col = np.minimum(q[:, j] - lower[j], upper[j] - q[:, j])
        k[j] = int(np.argmin(col))
        m[j] = col[k[j]]
    return m, k


def joint_limit_margin(q: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> tuple[float, int]:
    """Smallest distance to a position limit over the motion [rad], and the joint index."""
    per_joint = joint_margins(q, lower, upper)[0]
    j = int(np.argmin(per_joint))
    return float(per_joint[j]), j
