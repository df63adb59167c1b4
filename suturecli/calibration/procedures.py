"""The three calibrations end to end: recorded samples -> checked fit -> summary -> file write-back.

Each `calibrate_*` refuses degenerate input (TaskError, exit 2) and returns a summary whose `problems`
list the sanity checks that failed (the caller shows the result and does not write it: exit 1). The
`write_*` functions edit one key of the user's file and validate the result with the project's own
loader before replacing it.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import LimitsExceeded, SutureError, TaskError
from ..files.yaml_edit import set_number_list, set_top_string, write_validated
from ..files.yaml_reader import read_text
from ..model.kinematics import Kinematics
from ..model.robot import Robot
from . import pivot, trocar, wrist
from .frames import jaw_tip_placement, shaft_lines_from_joints, yaw_frames_from_joints
from .summary import pivot_summary, trocar_summary, wrist_summary

# Sanity bounds (defaults of the CLI options). A shaft in a cannula wobbles by well under a millimetre;
# the da Vinci's own localisation accuracy is about 1 mm RMS (docs/method.md "8. Accuracy anchors").
TROCAR_MAX_RMS_M = 1.0e-3
TROCAR_MAX_SIGMA_M = 0.5e-3
TIP_MAX_RMS_M = 0.5e-3
TIP_MAX_SIGMA_M = 0.2e-3
TIP_MAX_CHANGE_M = 5.0e-3  # the jaw is 10.2 mm long: a bigger change is not this instrument's tip


def calibrate_trocar(
    kin: Kinematics, q: np.ndarray, max_rms_m: float = TROCAR_MAX_RMS_M, max_sigma_m: float = TROCAR_MAX_SIGMA_M
) -> dict[str, Any]:
    """Trocar from joint sets q (n, 8) [rad]: the least-squares point of the shaft lines."""
    lines = shaft_lines_from_joints(kin, q)
    trocar.check_trocar_poses(lines)
    fit = trocar.fit_trocar(lines)
    return trocar_summary(fit, trocar.trocar_sanity(fit, max_rms_m, max_sigma_m))


def calibrate_tip(
    kin: Kinematics,
    q: np.ndarray,
    max_rms_m: float = TIP_MAX_RMS_M,
    max_sigma_m: float = TIP_MAX_SIGMA_M,
    max_change_m: float = TIP_MAX_CHANGE_M,
) -> dict[str, Any]:
    """Jaw-tip offset and pivot point from joint sets q (n, 8) [rad] with the tip held on one point."""
    R, p = yaw_frames_from_joints(kin, q)
    pivot.check_pivot_poses(R, p)
    fit = pivot.fit_pivot(R, p)
    _, current = jaw_tip_placement(kin)
    summary = pivot_summary(fit, pivot.pivot_sanity(fit, current, max_rms_m, max_sigma_m, max_change_m))
    summary["previous_jaw_tip_offset_m"] = np.round(current, 9).tolist()
    return summary


def servo_settings(robot: Robot) -> tuple[Any, np.ndarray]:
    """(servo section, joint-to-disc matrix M) of a robot file, or TaskError naming what is missing."""
    cfg = robot.config
    if cfg.servo is None or cfg.coupling is None:
        raise TaskError(f"{robot.yaml_path}: the robot file has no servo and coupling sections (needed for the wrist)")
    return cfg.servo, np.array(cfg.coupling.joint_to_disc, dtype=float)


def calibrate_wrist(
    robot: Robot,
    counts: np.ndarray,
    jaw_rad: float,
    source: str,
    max_spread_rad: float = wrist.MAX_SPREAD_RAD,
    max_shift_rad: float = wrist.MAX_SHIFT_RAD,
) -> dict[str, Any]:
    """Servo zero counts from raw counts (n, 3) of discs a5..a7 recorded with the instrument straight."""
    servo, M = servo_settings(robot)
    fit = wrist.fit_wrist_zero(counts, np.array(servo.zero_counts), servo.counts_per_rad, M, jaw_rad, source)
    problems = wrist.wrist_sanity(fit, servo.counts_per_rad, max_spread_rad, max_shift_rad)
    summary = wrist_summary(fit, servo.counts_per_rad, problems)
    summary["jaw_reference_deg"] = round(math.degrees(jaw_rad), 4)
    return summary


def refuse_if_problems(summary: dict[str, Any], written: Path | None) -> None:
    """LimitsExceeded (exit 1) naming the failed sanity checks; nothing was written."""
    if summary["problems"]:
        what = f"{written} not updated" if written is not None else "result outside the sanity bounds"
        raise LimitsExceeded(f"{what}: " + "; ".join(summary["problems"]))


def _edit(path: Path, key_path: tuple[str, ...], values: list[float], validate: Callable[[Path], None],
          stamp: bool = False) -> Any:
    """Write `values` at key_path (and, with `stamp`, the time as `calibrated_utc`, which every run's
    summary.json records); returns what the file held there before (None if the key was absent)."""
    import datetime

    import yaml

    text = read_text(path, "YAML")
    old: Any = yaml.safe_load(text)
    for key in key_path:
        old = old.get(key) if isinstance(old, dict) else None
    new = set_number_list(text, str(path), key_path, values)
    if stamp:
        now = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")
        new = set_top_string(new, str(path), "calibrated_utc", now)
    write_validated(path, new, validate)
    return old


def write_trocar(task_path: Path, trocar_m: list[float]) -> Any:
    """Set the task's `trocar`, keeping the rest of the file (the result must pass load_task); returns the old."""
    from ..spec.task_file import load_task

    def validate(tmp: Path) -> None:
        try:
            loaded = load_task(tmp)
        except SutureError as exc:  # a valid calibration that does not fit this task: a result problem
            raise LimitsExceeded(f"{task_path} not updated: the calibrated trocar makes it invalid: {exc}") from None
        if np.abs(np.array(loaded.task.trocar) - np.array(trocar_m)).max() > 1e-6:
            raise TaskError(f"{task_path}: the edited trocar does not read back as {trocar_m}; not updated")

    return _edit(task_path, ("trocar",), trocar_m, validate)


def _validate_robot(key_path: tuple[str, ...], values: list[float]) -> Callable[[Path], None]:
    from ..model.robot import load_robot, load_robot_config

    def validate(tmp: Path) -> None:
        data: Any = load_robot_config(tmp).model_dump()
        for key in key_path:
            data = data[key]
        if np.abs(np.array(data, dtype=float) - np.array(values, dtype=float)).max() > 1e-6:
            raise TaskError(f"{tmp}: {'.'.join(key_path)} does not read back as {values}")
        load_robot(str(tmp))  # the URDF it points to must still build

    return validate


def write_robot_values(robot_path: Path, key_path: tuple[str, ...], values: list[float]) -> Any:
    """Set one list in a robot YAML (e.g. tool.jaw_tip_offset_m), keeping the rest; returns the old value."""
    if Path(robot_path).suffix not in (".yaml", ".yml"):
        raise TaskError(f"--write-robot: {robot_path} is not a robot .yaml file")
    return _edit(Path(robot_path), key_path, values, _validate_robot(key_path, values), stamp=True)
