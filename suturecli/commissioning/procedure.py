"""The commissioning sequence: connect, check, the disc drives, then every measurement, in an order where
each one can use what the earlier ones found (the data timeout before anything that must beat it)."""

from __future__ import annotations

import contextlib
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from ..errors import HardwareError
from ..hardware.realtime import collector_paused, realtime_priority
from . import measure
from .probe import Probe
from .result import Commissioning

# The probes judge the controller on wall-clock time (a reply within S, silence of 0.1 s, a roll 0.3 s in):
# they run as `suture run`'s control loop does, under SCHED_FIFO where granted and with no collector pause.
PROBE_PRIORITY = 80
DISC_STEP_RAD = np.radians(3.0)  # the pitch disc goes this far and back
DISC_TOLERANCE_RAD = np.radians(0.5)


def check_discs(spec: str, servo_cfg: Any, say: Callable[[str], None]) -> None:
    """Move the pitch disc by DISC_STEP_RAD and back, checking the drives follow; raise HardwareError naming
    the drive if one does not. The drives hold (enable := 0) afterwards."""
    from ..hardware.servo import DISC_NAMES, ServoClient

    servo = ServoClient.open(spec, servo_cfg)
    try:
        start = servo.read_state().discs_rad
        if any(servo.read_state().faults):
            raise HardwareError(f"servo {servo.endpoint}: a disc drive reports a fault before any motion")
        servo.write_watchdog_s(servo_cfg.watchdog_s)
        servo.write_targets(start)
        servo.enable(True)
        for goal in (start + np.array([0.0, DISC_STEP_RAD, 0.0, 0.0]), start):
            deadline = time.monotonic() + 1.0
            while True:  # targets rewritten every 20 ms: inside the drives' command watchdog
                servo.write_targets(goal)
                state = servo.read_state()
                if any(state.watchdog_held):  # this PC stalled past the watchdog: the drives hold until enabled
                    servo.enable(True)
                err = np.abs(state.discs_rad - goal)
                if err.max() < DISC_TOLERANCE_RAD:
                    break
                if time.monotonic() > deadline:
                    j = int(np.argmax(err))
                    raise HardwareError(f"servo {servo.endpoint}: {DISC_NAMES[j]} (unit {servo_cfg.units[j]}) "
                                        f"{np.degrees(err[j]):.1f} deg off its target 1 s after it was set")
                time.sleep(0.02)
        say(f"disc drives: the pitch disc followed {np.degrees(DISC_STEP_RAD):.0f} deg and back")
    finally:
        with contextlib.suppress(HardwareError):
            servo.hold()
        servo.close()


def commission(host: str, tm_port: int, modbus_port: int, servo: str | None, robot: Any,
               say: Callable[[str], None] = lambda text: None) -> Commissioning:
    """Measure the controller at host (see measure.py); raises HardwareError naming the endpoint on a link
    or robot failure. `say` gets a line as each step starts."""
    cfg = robot.config
    lim = robot.limits
    probe = Probe(host, tm_port, modbus_port, cfg.tm.modbus_unit, (float(lim.lower[5]), float(lim.upper[5])),
                  cfg.tm.pvt_dt_unit)
    with realtime_priority(PROBE_PRIORITY, "probes", "PROBE_PRIORITY",
                           "stalls of this PC can be taken for the controller's") as scheduling, collector_paused():
        say(scheduling)
        return _measure(probe, servo, cfg, say)


def _measure(probe: Probe, servo: str | None, cfg: Any, say: Callable[[str], None]) -> Commissioning:
    """The measurements in order (see the module doc)."""
    try:
        probe.connect()
        if servo is not None:
            check_discs(servo, cfg.servo, say)
        say("Modbus: status block read")
        block = measure.status_block_read(probe)
        say("listen node: data timeout (silence until the node is left)")
        timeout = measure.data_timeout(probe)
        say("listen node: do status queries keep it alive")
        alive = measure.tmsta_keeps_alive(probe, timeout)
        probe.tmsta_alive = bool(alive) or timeout is None
        say("joint 6: queue tags pushed")
        push = measure.tag_push(probe)
        say("joint 6: fewest PVT points per packet the arm rolls through")
        points = measure.min_points_per_packet(probe)
        say("joint 6: StopAndClearBuffer options and reply time")
        option, reply_s = measure.stop_probe(probe)
        say("joint 6: stale tags after a stop")
        stale = measure.stale_tags(probe, option)
        say("joint 6: does leaving the node (silence) stop queued motion")
        stops, stop_s = measure.node_exit(probe, timeout)
        probe.check_status()
    finally:
        probe.close()
    return Commissioning(
        tmsta_keeps_node_alive=alive, data_timeout_s=timeout, node_exit_stops_motion=stops, node_exit_stop_s=stop_s,
        stop_clear_all_option=option, stop_reply_s=reply_s, tag_push=push, stale_tags_after_stop=stale,
        min_points_per_packet=points, status_block_read=block,
    )
