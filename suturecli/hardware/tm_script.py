"""TMscript text for the listen node: the commands the client builds (the emulator parses them).

Joint values cross this edge in deg and deg/s (docs/hardware.md "Script commands"); everything else in rad.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

STOP_PRIORITY = "StopAndClearBuffer(0)"
STOP_QUEUED = "StopAndClearBuffer()"
# A declaration runs at once and queues nothing (TMflow manual: variable assignments are executed in
# instance, motion is queued), so it feeds the listen node's data timeout without touching the motion.
KEEPALIVE = "int var_suture_alive = 1"
PVT_ENTER = "PVTEnter(0)"  # joint PVT mode
PVT_EXIT = "PVTExit()"


def _fmt(values: Sequence[float]) -> str:
    return ",".join(f"{v:.6f}" for v in values)


def pvt_point_lines(q_rad: np.ndarray, qd_rad_s: np.ndarray, dt_s: np.ndarray, dt_unit: str = "s") -> list[str]:
    """One PVTPoint per row (deg, deg/s, segment time): a piece of a streamed trajectory."""
    scale = 1000.0 if dt_unit == "ms" else 1.0
    return [
        f"PVTPoint({_fmt(q)},{_fmt(v)},{dt * scale:.6f})"
        for q, v, dt in zip(np.degrees(q_rad), np.degrees(qd_rad_s), dt_s)
    ]


def pvt_lines(q_rad: np.ndarray, qd_rad_s: np.ndarray, dt_s: np.ndarray, dt_unit: str = "s") -> list[str]:
    """A whole trajectory in one script: PVTEnter(0), one PVTPoint per row, PVTExit()."""
    return [PVT_ENTER, *pvt_point_lines(q_rad, qd_rad_s, dt_s, dt_unit), PVT_EXIT]


def ptp_joint_line(q_rad: np.ndarray, speed_fraction: float, accel_ms: int = 200) -> str:
    """PTP("JPP", j1..j6 [deg], speed %, acceleration time [ms], blend 0 %, precise)."""
    pct = max(1, min(100, round(speed_fraction * 100)))
    return f'PTP("JPP",{_fmt(np.degrees(q_rad))},{pct},{accel_ms},0,false)'


def stop_clear_line(option: int | None) -> str:
    """`StopAndClearBuffer(option)`, or the plain form the vendor's driver aborts a trajectory with (None)."""
    return STOP_QUEUED if option is None else f"StopAndClearBuffer({int(option)})"


def queue_tag_line(n: int) -> str:
    """QueueTag(n): the robot reports tag n when every motion before it is done."""
    return f"QueueTag({n})"
