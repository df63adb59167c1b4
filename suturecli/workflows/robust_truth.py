"""A drawn truth applied to a plan: the true trocar and tip offset (eq. R1, R2) and the wrist servo zeros (eq. R3)."""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import numpy as np

from ..spec.uncertainty import JOINTS, WRIST_JOINTS


def true_plan(plan: Any, truth: dict[str, float]) -> Any:
    """The plan as the truth sees it: the body wall through the true trocar (eq. R1) and the needle tip moved by
    the jaw-tip offset error (eq. R2); the planned joints, tip path and tissue points are unchanged."""
    task = plan.loaded.task
    d_trocar = np.array([truth["trocar_dx_m"], truth["trocar_dy_m"], truth["trocar_dz_m"]])
    trocar = tuple(float(v) for v in np.asarray(task.trocar, dtype=float) + d_trocar)
    loaded = plan.loaded.model_copy(update={"task": task.model_copy(update={"trocar": trocar})})
    d_tip = np.array([truth["tip_dx_m"], truth["tip_dy_m"], truth["tip_dz_m"]])
    return replace(plan, loaded=loaded, tip_in_jaw=np.asarray(plan.tip_in_jaw, dtype=float) + d_tip)


def servo_zero(truth: dict[str, float]) -> np.ndarray:
    """(8,) real minus commanded joint angle: the wrist servos' zero errors (eq. R3) [rad]."""
    dq = np.zeros(JOINTS)
    for j in WRIST_JOINTS:
        dq[j - 1] = truth[f"servo_zero_q{j}_rad"]
    return dq
