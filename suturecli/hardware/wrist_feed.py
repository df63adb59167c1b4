"""The wrist's drives fed on a thread of their own, on a lease from the supervised loop (docs/hardware.md
"The wrist feed").

Drives that take position targets only reach each target at their own speed and acceleration limits and then
hold it, so between two targets a moving wrist stands still. Commanded from the supervised loop,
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

Drives that take a profile speed with each target (`servo.registers.speed`) are sent the plan's discs
`PROFILE_S` ahead of where the arm is by now, with the speed that gets each disc there at that moment from
where it is: measured in the loop's last sample, and carried through the writes the drives took since. Such a
drive keeps moving with the plan through a late write shorter than `PROFILE_S` instead of standing still, and a
disc measured behind (or ahead) is sped up (or slowed) to meet the plan at the target; a stalled loop's wrist
moves at most `PROFILE_S` of plan further than without a speed, then stands until the watchdog holds it.
"""

from __future__ import annotations

import bisect
import contextlib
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
# With a profile speed, how far ahead (run time) a target lies and is reached: longer than the feed's late writes
# on a loaded PC (25-40 ms), no longer than the lease, so a stalled loop's wrist stops within 0.1 s of plan.
PROFILE_S = LEASE_S
REWORK_S = 0.001  # a command that waited longer than this for the bus is worked out again before it is written
WRITES_KEPT_S = 0.5  # writes kept to carry a measurement forward: older than any the loop acts on (AHEAD_S)


class _Follow(NamedTuple):
    """Where the loop last measured the arm along the plan, and how far the discs may be sent."""

    t_read: float  # run time of the arm's sample [s]
    s: float  # plan time measured then [s]
    rate: float  # plan seconds per run second (the controller's pace)
    limit_s: float  # plan time of the last motion queued on the arm [s]


class DiscCommand(NamedTuple):
    """One write to the four drives."""

    discs: np.ndarray  # targets (4,) [rad]
    speed: np.ndarray | None  # profile speeds (4,) [rad/s]; None: at the drives' speed limit


class _Write(NamedTuple):
    """A write the drives took: from run time `t` each disc moves to `target` at `speed`, then stands."""

    t: float  # mid-write [s]
    target: np.ndarray  # [rad]
    speed: np.ndarray  # [rad/s]


def _travel(x: np.ndarray, w: _Write | None, dt: float) -> np.ndarray:
    """Where discs at `x` are `dt` [s] later under write `w` (None: a write before the record, taken as still)."""
    if w is None or dt <= 0.0:
        return x
    step = w.speed * dt
    return x + np.clip(w.target - x, -step, step)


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
        self._measured: tuple[float, np.ndarray] | None = None  # the loop's last disc sample: (run time, discs)
        self._writes: list[_Write] = []  # with a profile speed: the writes of the last WRITES_KEPT_S, oldest first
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
            self._measured = (t, np.array(discs, dtype=float))
            if self.servo.has_profile_speed:  # the speed works from the measurement itself: no lag to lead by
                return self.lag.lag_s
            return self.lag.measured(t, discs)

    def check(self) -> None:
        """Raise, in the loop's thread, the HardwareError a write of the feed met."""
        if self.error is not None:
            raise self.error

    def command(self, now: float) -> DiscCommand | None:
        """What to write at run time `now` (None: no lease, or nothing to send)."""
        with self._lock:
            if now - self._renewed > LEASE_S:
                return None
            if self._hold is not None:
                return DiscCommand(self._hold, None)
            f = self._follow
            if f is None:
                return None
            if not self.servo.has_profile_speed:  # a target reached at once, then held until the next one
                ahead = min(now - f.t_read, AHEAD_S) + self.lag.lag_s + 0.5 * (self._interval_s + self._write_s)
                return DiscCommand(self._plan_discs(min(f.s + f.rate * ahead, f.limit_s)), None)
            # The drives move between writes: no half step; their lag behind the speed is caught by the
            # measured discs below, not led by an estimate.
            lead = 0.5 * self._write_s
            s_now = min(f.s + f.rate * (min(now - f.t_read, AHEAD_S) + lead), f.limit_s)
            s_to = min(s_now + f.rate * PROFILE_S, f.s + f.rate * (AHEAD_S + lead), f.limit_s)
            target = self._plan_discs(s_to)
            if f.rate <= 0.0 or s_to - s_now < f.rate * 1e-3:  # the queue's end: there at the drives' speed
                return DiscCommand(target, None)
            there = self._where_now(now + lead)  # the discs when the drives take the write (its middle)
            if there is None:
                there = self._plan_discs(s_now)
            speed = np.abs(target - there) * f.rate / (s_to - s_now)
            return DiscCommand(target, np.minimum(speed, float(self.servo.cfg.max_speed_rad_s)))

    def _where_now(self, now: float) -> np.ndarray | None:
        """Where the discs are at run time `now`: the loop's last measurement carried through the writes the
        drives took since (each a move to its target at its speed). Every estimate starts from the newest
        measurement, so a late one is not acted on twice however many writes go out meanwhile."""
        if self._measured is None:
            return None
        t, x = self._measured
        times = [w.t for w in self._writes]
        k = bisect.bisect_right(times, t)
        active = self._writes[k - 1] if k > 0 else None
        for w in self._writes[k:]:
            if w.t > now:
                break
            x, t, active = _travel(x, active, w.t - t), w.t, w
        return _travel(x, active, now - t)

    def target(self, now: float) -> np.ndarray | None:
        """The disc targets to write at run time `now` (None: nothing to write)."""
        cmd = self.command(now)
        return None if cmd is None else cmd.discs

    def _plan_discs(self, s: float) -> np.ndarray:
        return np.array([np.interp(s, self.t_plan, self.discs[:, j]) for j in range(self.discs.shape[1])])

    def _run(self) -> None:
        due = self.clock()
        while not self._stop.is_set():
            now = self.clock()
            if now < due:
                self._stop.wait(due - now)
                continue
            due = max(due + self.period_s, now)  # a late write is not followed by a burst
            cmd = self.command(now)
            with self.servo.exclusive if cmd is not None else contextlib.nullcontext():
                if cmd is not None and self.clock() - now > REWORK_S:  # the loop had the bus: worked out again
                    now = self.clock()
                    cmd = self.command(now)
                if cmd is None:
                    self._last_write = -np.inf  # no lease: the interval to the next write is not the feed's
                    continue
                try:
                    self.servo.write_targets(cmd.discs, cmd.speed)
                except HardwareError as exc:
                    self.error = exc
                    return
                self._wrote(now, cmd)

    def _wrote(self, started: float, cmd: DiscCommand) -> None:
        done = self.clock()
        target = cmd.discs
        with self._lock:
            if self.servo.has_profile_speed:
                top = float(self.servo.cfg.max_speed_rad_s)
                speed = np.full(target.shape, top) if cmd.speed is None else cmd.speed
                self._writes.append(_Write(0.5 * (started + done), target, speed))
                if self._writes[0].t < done - 2 * WRITES_KEPT_S:
                    self._writes = [w for w in self._writes if w.t >= done - WRITES_KEPT_S]
            if np.isfinite(self._last_write):
                interval = started - self._last_write
                self._interval_s += 0.1 * (interval - self._interval_s)
                self.longest_interval_s = max(self.longest_interval_s, interval)
            self._write_s += 0.1 * (done - started - self._write_s)
            self._last_write = started
            self.lag.commanded(done, target)
            self.sent, self.writes = target, self.writes + 1
