"""Helpers of the emulator tests: waiting on a condition, keeping the listen node alive, waiting for a tag."""

from __future__ import annotations

import time
from collections.abc import Callable

from suturecli.hardware.tm_listen import TmListenClient


def wait_until(cond: Callable[[], bool], timeout: float = 3.0) -> None:
    """Poll cond every 5 ms; AssertionError if it is not true within timeout [s]."""
    deadline = time.monotonic() + timeout
    while not cond():
        if time.monotonic() > deadline:
            raise AssertionError("condition not reached")
        time.sleep(0.005)


def keep_talking(client: TmListenClient, seconds: float) -> None:
    """Keep the listen node alive (TMSTA 00 every 20 ms, well inside its data timeout) for `seconds`."""
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        client.send_heartbeat()
        client.poll(0.02)


def wait_tag(client: TmListenClient, n: int, timeout: float = 8.0) -> None:
    """Wait for queue tag n while keeping the listen node alive."""
    deadline = time.monotonic() + timeout
    while n not in client.tags_reached:
        assert time.monotonic() < deadline, f"tag {n} not reached"
        client.send_heartbeat()
        client.poll(0.02)


# Tests that run a whole sequence do it on an emulator running FAST x real time. The motion runs FAST x,
# while the client's own loop runs in wall time: the task's look-ahead is scaled by FAST so it keeps its
# wall-time meaning (0.4 s of queued motion), as at speed 1. The emulator's timeouts on link silence (the
# listen node's data timeout, the drives' watchdog) are wall-clock time at any speed.
FAST = 2.0


def fast_emulator(robot, **kw):
    """An Emulator at FAST x with the robot file's data timeout (wall-clock time; not started)."""
    from suturecli.emulator.server import Emulator

    return Emulator(robot, speed=FAST, **kw)
