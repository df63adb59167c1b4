"""What produced a record: the software, the exact task and robot files, the calibration, when and how.

Every command's summary.json (plan, sim, run, batch, ports) carries `provenance_fields`. They vary from
run to run (time, paths, command line), so the batch's deterministic summary.csv leaves them out
(`PROVENANCE_KEYS`, batch/reports.py).
"""

from __future__ import annotations

import datetime
import hashlib
import shlex
import sys
from pathlib import Path
from typing import Any

PROVENANCE_KEYS = ("suturecli_version", "task_file", "task_sha256", "robot_file", "robot_sha256", "calibration",
                   "started_utc", "command_line")


def utc_now() -> str:
    """The time now as ISO 8601 UTC to the second, e.g. 2026-12-20T15:04:05Z."""
    return datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")


def file_sha256(path: Path | str | None) -> str | None:
    """SHA-256 of a file's bytes (None if there is no such file)."""
    if path is None:
        return None
    try:
        return hashlib.sha256(Path(path).read_bytes()).hexdigest()
    except OSError:
        return None


def calibration_applied(robot: Any) -> dict[str, Any]:
    """The calibration a loaded robot carries: its file, when `suture calibrate` last wrote it (None: never)
    and the calibrated values (None: the URDF's nominal value)."""
    cfg = robot.config
    return {
        "file": str(robot.yaml_path),
        "date_utc": cfg.calibrated_utc,
        "adapter_length_m": cfg.tool.adapter_length_m,
        "jaw_tip_offset_m": list(cfg.tool.jaw_tip_offset_m) if cfg.tool.jaw_tip_offset_m is not None else None,
        "servo_zero_counts": list(cfg.servo.zero_counts) if cfg.servo is not None else None,
    }


def provenance_fields(task_path: Path | str | None, robot: Any | None, started_utc: str,
                      argv: list[str] | None = None) -> dict[str, Any]:
    """The provenance keys of a summary.json (`robot`: a loaded model.robot.Robot, or None if none loaded)."""
    from .. import __version__

    args = list(sys.argv if argv is None else argv)
    if args:
        args[0] = Path(args[0]).name  # `suture`, not the venv's path to it
    return {
        "suturecli_version": __version__,
        "task_file": str(task_path) if task_path is not None else None,
        "task_sha256": file_sha256(task_path),
        "robot_file": str(robot.yaml_path) if robot is not None else None,
        "robot_sha256": file_sha256(robot.yaml_path) if robot is not None else None,
        "calibration": calibration_applied(robot) if robot is not None else None,
        "started_utc": started_utc,
        "command_line": shlex.join(args),
    }


def loaded_robot(loaded: Any) -> Any | None:
    """The robot a loaded task names, or None when it cannot be loaded (the summary still gets written)."""
    from ..errors import SutureError
    from ..model.robot import load_robot

    try:
        return load_robot(loaded.task.robot, loaded.source.parent if loaded.source is not None else None)
    except SutureError:
        return None
