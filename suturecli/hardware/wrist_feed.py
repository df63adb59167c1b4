"""The wrist's drives fed on a thread of their own, on a lease from the supervised loop (docs/hardware.md
"The wrist feed").

The disc drives take position targets only: each target is reached at the drive's own speed and acceleration
limits and then held, so between two targets a moving wrist stands still. Commanded from the supervised loop,
the discs got one target per cycle of that loop, whose length is set by its Modbus round trips to the robot
(arm joints, status bits, the drives): 9 ms median, 20-30 ms at times on a quiet PC and 60-120 ms on a loaded
one. At 0.3 rad/s of wrist speed a 23 ms step is 7 mrad of wrist, 0.2 mm at the needle tip. The feed sends
the discs the plan's angles for where the arm is *by now* every `FEED_PERIOD_S`, whatever the loop waits on:
the plan time the loop last measured, carried forward at the controller's pace (the arm plays its queued PVT
points on its own clock), plus the drives' measured lag and half the feed's own step.

Dead man: the feed writes only while the loop holds its lease (it renewed it within `LEASE_S`, in every
sample and between its round trips). A stalled loop stops the feed, and the drives' watchdog then holds the
wrist `servo.watchdog_s` later, as it did when the loop wrote the targets itself; a dead process feeds nothing.
No target lies more than `AHEAD_S` (0.2 s, the listen keeper's lease) ahead of the loop's last measurement, nor
beyond the arm's queued motion.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import NamedTuple

import numpy as np

from ..errors import HardwareError
from .helper_thread import HelperThread
from .node_keeper import LOOP_LEASE_S
from .plan_tracker import DiscLag
from .servo import ServoClient

FEED_PERIOD_S = 0.005  # a target this often: 1.5 mrad of wrist at 0.3 rad/s between two, 0.05 mm at the tip
# The loop must have renewed the lease this recently: half the drives' 0.1 s watchdog, so a stalled loop lets
# the wrist be held within 0.15 s, while a slow round trip (tens of ms on a loaded PC) does not stop the feed.
LEASE_S = 0.05
AHEAD_S = LOOP_LEASE_S  # a target is never further ahead of the last measured plan time than this [s]


class _Follow(NamedTuple):
    """Where the loop last measured the arm along the plan, and how far the discs may be sent."""

    t_read: float  # run time of the arm's sample [s]
    s: float  # plan time measured then [s]
    rate: float  # plan seconds per run second (the controller's pace)
    limit_s: float  # plan time of the last motion queued on the arm [s]


class WristFeed(HelperThread):
    """A thread that writes the disc targets every FEED_PERIOD_S while the loop holds its lease: a fixed target
    (`hold`, the approach and the waits) or the plan's discs where the arm is by now (`follow`, the path)."""

    def __init__(self, servo: ServoClient, clock: Callable[[], float], t_plan: np.ndarray, discs: np.ndarray,
                 period_s: float = FEED_PERIOD_S) -> None:
        super().__init__("wrist-feed")
        self.servo = servo
        self.clock = clock  # run time [s]
        self.t_plan = np.asarray(t_plan, dtype=float)
        self.discs = np.asarray(discs, dtype=float)  # (N, 4) plan disc angles [rad]
        self.period_s = period_s
        self.lag = DiscLag()
        self.error: HardwareError | None = None  # a failed write, raised in the loop's thread by `check`
        self.sent: np.ndarray | None = None  # the last target written [rad]
        self.writes = 0
        self.longest_interval_s = 0.0  # longest time between two writes under a held lease [s]
        self._hold: np.ndarray | None = None
        self._follow: _Follow | None = None
        self._renewed = -np.inf  # run time the loop last renewed the lease [s]
        self._interval_s = period_s  # mean time between two writes [s]
        self._write_s = 0.0  # mean time one write of the four drives takes [s]
        self._last_write = -np.inf
        self._lock = threading.Lock()

    def hold(self, target: np.ndarray) -> None:
        """Keep the discs at `target` (4,) [rad]; renews the lease."""
        with self._lock:
            self._hold, self._follow = np.array(target, dtype=float), None
            self._renewed = self.clock()

    def follow(self, t_read: float, s: float, rate: float, limit_s: float) -> None:
        """Send the plan's discs where the arm is by now: it was at plan time `s` at run time `t_read` and goes
        on at `rate`; never past `limit_s`. Renews the lease."""
        with self._lock:
            self._follow, self._hold = _Follow(t_read, s, rate, limit_s), None
            self._renewed = self.clock()

    def renew(self) -> None:
        """The loop is alive (between its round trips): the feed may go on."""
        self._renewed = self.clock()

    def measured(self, t: float, discs: np.ndarray) -> float:
        """The discs measured at run time t [s] (4,) [rad]: updates and returns the drives' lag estimate [s]."""
        with self._lock:
            return self.lag.measured(t, discs)

    def check(self) -> None:
        """Raise, in the loop's thread, the HardwareError a write of the feed met."""
        if self.error is not None:
            raise self.error

    def target(self, now: float) -> np.ndarray | None:
        """The target to write at run time `now` (None: no lease, or nothing to send)."""
        with self._lock:
            if now - self._renewed > LEASE_S:
                return None
            if self._hold is not None:
                return self._hold
            f = self._follow
            if f is None:
                return None
            ahead = min(now - f.t_read, AHEAD_S) + self.lag.lag_s + 0.5 * (self._interval_s + self._write_s)
            s_cmd = min(f.s + f.rate * ahead, f.limit_s)
        return np.array([np.interp(s_cmd, self.t_plan, self.discs[:, j]) for j in range(self.discs.shape[1])])

    def _run(self) -> None:
        due = self.clock()
        while not self._stop.is_set():
            now = self.clock()
            if now < due:
                self._stop.wait(due - now)
                continue
            due = max(due + self.period_s, now)  # a late write is not followed by a burst
            target = self.target(now)
            if target is None:
                self._last_write = -np.inf  # no lease: the interval to the next write is not the feed's
                continue
            try:
                self.servo.write_targets(target)
            except HardwareError as exc:
                self.error = exc
                return
            self._wrote(now, target)

    def _wrote(self, started: float, target: np.ndarray) -> None:
        done = self.clock()
        with self._lock:
            if np.isfinite(self._last_write):
                interval = started - self._last_write
                self._interval_s += 0.1 * (interval - self._interval_s)
                self.longest_interval_s = max(self.longest_interval_s, interval)
            self._write_s += 0.1 * (done - started - self._write_s)
            self._last_write = started
            self.lag.commanded(done, target)
            self.sent, self.writes = target, self.writes + 1
