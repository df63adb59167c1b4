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


class EmulatorProcess:
    """`suture emulate` in a process of its own on free 127.0.0.1 ports (a context manager).

    The controller it stands in for has its own CPU: in a process of its own the emulator shares no
    interpreter (and no GIL) with the test, as `suture run` against a real TM shares none with the robot.
    Use it where a test needs only the ports and the emulator's --record; `Emulator` where it reads the
    emulator's state.
    """

    def __init__(self, *args: str, folder) -> None:
        self.args, self.folder = args, folder
        self.tm_port = self.modbus_port = self.servo_port = 0

    def __enter__(self) -> EmulatorProcess:  # noqa: PYI034
        import os
        import subprocess
        import sys
        from pathlib import Path

        self.log = Path(self.folder) / "emulate.log"
        exe = str(Path(sys.executable).with_name("suture"))
        with self.log.open("w") as out:
            self.proc = subprocess.Popen(
                [exe, "emulate", "--host", "127.0.0.1", "--tm-port", "0", "--modbus-port", "0", "--servo-port", "0",
                 *self.args], stdout=out, stderr=subprocess.STDOUT, env={**os.environ, "PYTHONUNBUFFERED": "1"})
        deadline = time.monotonic() + 60.0
        while "listen node :" not in self.log.read_text():
            if self.proc.poll() is not None or time.monotonic() > deadline:
                self.proc.kill()
                raise AssertionError(f"suture emulate did not serve: {self.log.read_text()}")
            time.sleep(0.05)
        line = next(ln for ln in self.log.read_text().splitlines() if "listen node :" in ln)
        self.tm_port, self.modbus_port, self.servo_port = [int(w.strip(":,")) for w in line.split() if w.startswith(":")][:3]
        return self

    def __exit__(self, *exc) -> None:
        self.proc.terminate()
        try:
            self.proc.wait(30)
        except Exception:
            self.proc.kill()
            raise
