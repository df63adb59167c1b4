"""Where calibration samples come from: a CSV file, or the robot's Modbus state and the disc servos.

Every live source only reads (the arm is in free drive); the servo jog used by the wrist calibration
lives in `jog.py`.
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np

from ..errors import HardwareError, TaskError
from ..model.robot import Robot
from .poses import check_joint_limits, read_pose_csv
from .wrist import DISC_COLUMNS, WRIST_DISCS

COUNT_UNITS = {"_counts": 1.0}
DISC_ANGLE_UNITS = {"": 1.0, "_deg": math.pi / 180.0}
DISC_NAMES = ("disc a4", "disc a5", "disc a6", "disc a7")


def joints_from_csv(path: Path, robot: Robot) -> np.ndarray:
    """Joint sets (n, 8) [rad] from a poses CSV, checked against the URDF joint limits."""
    table = read_pose_csv(path)
    check_joint_limits(table, robot.limits.lower, robot.limits.upper)
    return table.values


def counts_from_csv(path: Path, counts_per_rad: float, zero_counts: np.ndarray) -> np.ndarray:
    """Raw counts (n, 3) of discs a5..a7: columns a5_counts.., or disc angles a5.. [rad] / a5_deg..

    Angles are relative to the robot file's current zero, as the servo client reports them.
    """
    try:
        return read_pose_csv(path, DISC_COLUMNS, (), COUNT_UNITS).values
    except TaskError as exc:
        if "missing column" not in str(exc):
            raise
    table = read_pose_csv(path, DISC_COLUMNS, (), DISC_ANGLE_UNITS)
    zero = np.asarray(zero_counts, dtype=float)[list(WRIST_DISCS)]
    return zero + table.values * counts_per_rad


@contextlib.contextmanager
def tm_joint_reader(host: str, port: int, unit: int) -> Iterator[Callable[[], np.ndarray]]:
    """A function returning q1..q6 [rad] from the TM Modbus state table (connection closed after)."""
    from ..hardware.tm_state import TmStateClient

    client = TmStateClient(host, port=port, unit=unit)
    client.connect()
    try:
        yield client.read_joints_rad
    finally:
        client.close()


@contextlib.contextmanager
def servo_reader(spec: str, robot: Robot) -> Iterator[object]:
    """A connected ServoClient for `HOST:PORT` or a serial device (closed after)."""
    from ..hardware.servo import ServoClient
    from .procedures import servo_settings

    servo, _ = servo_settings(robot)
    client = ServoClient.open(spec, servo)
    try:
        yield client
    finally:
        client.close()


def read_disc_state(client: object) -> np.ndarray:
    """Disc angles (4,) [rad] of a ServoClient, or HardwareError if a drive reports a fault."""
    state = client.read_state()  # type: ignore[attr-defined]
    bad = [DISC_NAMES[i] for i, f in enumerate(state.faults) if f]
    if bad:
        raise HardwareError(f"servo {client.endpoint}: {', '.join(bad)} reports a fault")  # type: ignore[attr-defined]
    return np.asarray(state.discs_rad, dtype=float)


def wrist_joints(discs_rad: np.ndarray, M: np.ndarray) -> np.ndarray:
    """(q7, q8) = (pitch, yaw) [rad] of disc angles through the coupling inverse."""
    return np.linalg.solve(np.asarray(M, dtype=float), np.asarray(discs_rad, dtype=float))[1:3]
