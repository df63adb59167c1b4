"""A small feasible task shared by the batch tests (20 waypoints at 50 Hz: a fraction of a second each)."""

from __future__ import annotations

import copy
from typing import Any

_BASE: dict[str, Any] = {
    "trocar": [0.67, 0.0, 0.15],
    "tissue": {"normal": [0.0, 0.0, 1.0], "point": [0.75, 0.0, 0.05]},
    "needle": {"radius": 0.0127},
    "stitches": [{"entry": [0.75, 0.009, 0.05], "exit": [0.75, -0.009, 0.05]}],
    "gains": {"k1": 40.0, "k2": 40.0},
    "damping": {"sigma0": 1.0e-4, "p_s": 5.0e-6},
    "motion": {"waypoints": 20, "transfer_waypoints": 10, "rate_hz": 50, "stitch_duration_s": 2.0},
    "acceptance": {"tip_error_m": 1.0e-4, "rcm_error_m": 1.0e-4},
    "docking": {"speed_m_s": 0.1},
}


def small_task(**top_level: Any) -> dict[str, Any]:
    """A fresh copy of the small task, with top-level keys added or replaced."""
    data = copy.deepcopy(_BASE)
    data.update(top_level)
    return data
