"""Jogging the EndoWrist discs by hand, slowly and inside their limits, to record the straight pose.

A jog changes one wrist joint (pitch, yaw or jaw) by a step: the disc targets follow through the
coupling a = M q (docs/hardware.md "2. The EndoWrist"), are checked against `servo.disc_limit_rad`, and are sent as
a ramp at `speed_fraction * servo.max_speed_rad_s`, so a drive never gets a large step to chase at its
full speed. The drives are enabled only after their targets are set to their measured positions, and
are held (ServoClient.hold) when the session ends, whatever the reason.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from ..errors import HardwareError, TaskError
from ..model.robot import Robot
from .live import record_samples
from .sources import read_disc_state, servo_reader
from .wrist import WRIST_DISCS

RAMP_PERIOD_S = 0.02  # target updates at 50 Hz
MAX_STEP_DEG = 5.0
MAX_SPEED_FRACTION = 0.25
SETTLE_COUNTS = 1.5  # a jog ends when every disc is within this many encoder counts of its target ...
SETTLE_STILL_READS = 2  # ... and moves at most one count between reads this many times in a row
JOINTS = {"p": (1, "pitch"), "y": (2, "yaw"), "j": (3, "jaw")}  # index in (roll, pitch, yaw, jaw)


def check_jog_settings(step_deg: float, speed_fraction: float) -> None:
    """Refuse jog settings beyond the reduced-speed, small-step envelope (exit 2)."""
    if not 0.0 < step_deg <= MAX_STEP_DEG:
        raise TaskError(f"--step-deg: {step_deg:g} must be in (0, {MAX_STEP_DEG:g}] deg")
    if not 0.0 < speed_fraction <= MAX_SPEED_FRACTION:
        raise TaskError(f"--speed-fraction: {speed_fraction:g} must be in (0, {MAX_SPEED_FRACTION:g}]")


def jog_target(discs: np.ndarray, M: np.ndarray, joint: int, step_rad: float, limit_rad: float) -> np.ndarray:
    """Disc targets (4,) [rad] after moving one joint by step_rad, or TaskError if a disc would pass its limit."""
    q = np.linalg.solve(M, discs)
    q[joint] += step_rad
    target = M @ q
    k = int(np.argmax(np.abs(target)))
    if abs(target[k]) > limit_rad:
        raise TaskError(
            f"disc a{k + 4} would reach {math.degrees(target[k]):.1f} deg, beyond servo.disc_limit_rad "
            f"+-{math.degrees(limit_rad):.1f} deg; jog the other way"
        )
    return target


def ramp(start: np.ndarray, target: np.ndarray, speed_rad_s: float, period_s: float = RAMP_PERIOD_S) -> np.ndarray:
    """Intermediate targets (k, 4) from start to target with no disc faster than speed_rad_s."""
    duration = float(np.abs(target - start).max()) / speed_rad_s
    steps = max(1, math.ceil(duration / period_s))
    s = np.arange(1, steps + 1)[:, None] / steps
    return start + s * (target - start)


def _move(client: Any, target: np.ndarray, speed_rad_s: float, sleep: Callable[[float], None],
          counts_per_rad: float) -> np.ndarray:
    """Ramp the discs to target at speed_rad_s, then wait until they have settled on it (to the encoder count).

    A record taken right after a jog must see where the wrist stops, not where it passes: returning early
    recorded a disc still a few counts short of its target.
    """
    start = read_disc_state(client)
    for point in ramp(start, target, speed_rad_s):
        client.write_targets(point)
        sleep(RAMP_PERIOD_S)
    tol = SETTLE_COUNTS / counts_per_rad
    deadline = time.monotonic() + 1.0 + float(np.abs(target - start).max()) / speed_rad_s
    still, last = 0, None
    while True:
        now = read_disc_state(client)
        # a held drive may dither by one count: that is still
        still = still + 1 if last is not None and np.abs(now - last).max() <= 1.0 / counts_per_rad + 1e-12 else 0
        last = now
        if np.abs(now - target).max() <= tol and still >= SETTLE_STILL_READS:
            return now
        if time.monotonic() > deadline:
            raise HardwareError(
                f"servo {client.endpoint}: discs did not settle on the jog target (off by "
                f"{math.degrees(float(np.abs(now - target).max())):.2f} deg)"
            )
        client.write_targets(target)  # keeps the drives' command watchdog fed while they settle
        sleep(RAMP_PERIOD_S)


def jog_and_record(
    spec: str,
    robot: Robot,
    jaw_rad: float,
    step_deg: float,
    speed_fraction: float,
    ask: Callable[[str], str | None],
    say: Callable[[str], None],
    sleep: Callable[[float], None] = time.sleep,
) -> np.ndarray:
    """Raw counts (n, 3) of discs a5..a7 recorded live; p+/p-/y+/y-/j+/j- jog the wrist between records."""
    from .procedures import servo_settings

    check_jog_settings(step_deg, speed_fraction)
    servo, M = servo_settings(robot)
    speed = speed_fraction * servo.max_speed_rad_s
    step = math.radians(step_deg)
    with servo_reader(spec, robot) as client:
        # Targets := where the discs are before enabling: a drive enabled with a stale target would run
        # to it at full speed. A faulted drive is refused here, before anything moves.
        client.write_targets(read_disc_state(client))
        client.enable(True)
        try:

            # Each jog moves from the last commanded target, not from the last reading: a step and its
            # opposite then return the wrist exactly where it was, whatever the drives' residual.
            commanded = [read_disc_state(client)]

            def jog(joint: int, name: str, sign: float) -> Callable[[], str]:
                def action() -> str:
                    try:
                        target = jog_target(commanded[0], M, joint, sign * step, servo.disc_limit_rad)
                    except TaskError as exc:
                        return f"refused: {exc}"
                    reached = _move(client, target, speed, sleep, servo.counts_per_rad)
                    commanded[0] = target
                    q = np.linalg.solve(M, reached)
                    return f"{name} {'+' if sign > 0 else '-'}{step_deg:g} deg: pitch {math.degrees(q[1]):.2f}, " + (
                        f"yaw {math.degrees(q[2]):.2f}, jaw {math.degrees(q[3]):.2f} deg (current zeros)"
                    )

                return action

            commands = {f"{k}{s}": jog(i, n, 1.0 if s == "+" else -1.0) for k, (i, n) in JOINTS.items() for s in "+-"}
            scale = servo.counts_per_rad
            zero = np.array(servo.zero_counts, dtype=float)

            def read() -> np.ndarray:
                counts = np.rint(zero + read_disc_state(client) * scale)
                return counts[list(WRIST_DISCS)]

            def estimate(samples: np.ndarray) -> str:
                return f"counts a5..a7 {samples[-1].astype(int).tolist()}"

            say(f"connected to servo {client.endpoint}; jog until the instrument is straight, then Enter")
            return record_samples(read, estimate, ask, say, what="record", commands=commands)
        finally:
            client.hold()
