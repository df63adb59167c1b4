"""The wrist feed (hardware/wrist_feed.py): the discs' targets on a thread of their own, on the loop's lease.

What it sends is checked on an explicit clock (`target(now)`); the thread itself against a recording stand-in for
the four drives: it writes while the lease is held, stops once it lapses (the drives' watchdog then holds a
stalled PC's wrist), writes nothing after `close`, and hands a failed write to the loop's thread.
"""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest

from suturecli.errors import HardwareError
from suturecli.hardware.wrist_feed import AHEAD_S, FEED_PERIOD_S, LEASE_S, WristFeed

T_PLAN = np.linspace(0.0, 10.0, 10001)
DISCS = np.stack([0.1 * T_PLAN, -0.2 * T_PLAN, 0.05 * T_PLAN, 0.3 * np.ones_like(T_PLAN)], axis=1)  # rad


class Clock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


class Drives:
    """Stands in for ServoClient: records (monotonic time, target) of every write; can be made to fail."""

    def __init__(self) -> None:
        self.exclusive = threading.RLock()
        self.writes: list[tuple[float, np.ndarray]] = []
        self.fail: str | None = None

    def write_targets(self, discs_rad: np.ndarray) -> None:
        with self.exclusive:
            if self.fail:
                raise HardwareError(self.fail)
            self.writes.append((time.monotonic(), np.array(discs_rad)))


def _discs_at(s: float) -> np.ndarray:
    return np.array([np.interp(s, T_PLAN, DISCS[:, j]) for j in range(4)])


def test_a_held_target_is_sent_while_the_lease_holds_and_nothing_after():
    clock = Clock()
    feed = WristFeed(Drives(), clock, T_PLAN, DISCS)
    assert feed.target(0.0) is None  # no lease yet
    clock.t = 1.0
    feed.hold(np.array([0.1, 0.2, 0.3, 0.4]))
    assert np.array_equal(feed.target(1.0 + LEASE_S - 1e-9), [0.1, 0.2, 0.3, 0.4])
    assert feed.target(1.0 + LEASE_S + 1e-3) is None  # the loop stalled: the drives' watchdog holds them
    clock.t = 1.04
    feed.renew()  # the loop, between two round trips
    assert feed.target(1.04 + LEASE_S - 1e-9) is not None


def test_on_the_path_the_target_is_where_the_arm_is_by_now_plus_the_drives_lag():
    """Measured at plan time 2.0 s at run time 5.0 s, pace 1: 30 ms later the target is the plan's discs 30 ms on,
    plus the drives' lag and half a step of the feed (its mean write interval and write time)."""
    clock = Clock()
    feed = WristFeed(Drives(), clock, T_PLAN, DISCS)
    feed.lag.lag_s = 0.008
    clock.t = 5.0
    feed.follow(t_read=5.0, s=2.0, rate=1.0, limit_s=9.0)
    lead = 0.008 + 0.5 * FEED_PERIOD_S  # no write yet: the feed's step is its period, the write time 0
    assert np.allclose(feed.target(5.03), _discs_at(2.0 + 0.03 + lead), atol=1e-12)
    # at the emulator's 4x pace the arm goes four times as far
    feed.follow(t_read=5.0, s=2.0, rate=4.0, limit_s=9.0)
    assert np.allclose(feed.target(5.03), _discs_at(2.0 + 4.0 * (0.03 + lead)), atol=1e-12)


def test_the_target_never_passes_the_arms_queue_nor_the_lease():
    clock = Clock()
    feed = WristFeed(Drives(), clock, T_PLAN, DISCS)
    clock.t = 5.0
    feed.follow(t_read=5.0, s=2.0, rate=1.0, limit_s=2.03)
    assert np.allclose(feed.target(5.04), _discs_at(2.03))  # the queue ends at 2.03 s
    feed.follow(t_read=4.9, s=2.0, rate=1.0, limit_s=9.0)  # last measured at 4.9 s
    clock.t = 5.3
    feed.renew()  # the loop alive, in its round trips, with no new measurement for 0.4 s
    lead = 0.5 * FEED_PERIOD_S
    assert np.allclose(feed.target(5.3), _discs_at(2.0 + AHEAD_S + lead), atol=1e-9)  # not 0.4 s on


def test_the_thread_writes_while_the_lease_holds_and_stops_when_it_lapses():
    drives = Drives()
    feed = WristFeed(drives, time.monotonic, T_PLAN, DISCS)
    feed.start()
    try:
        feed.hold(np.zeros(4))
        started = time.monotonic()
        while time.monotonic() - started < 0.2:  # the loop renews the lease as it goes
            feed.renew()
            time.sleep(0.005)
        assert len(drives.writes) >= 2, "the feed wrote no target under a held lease"
        time.sleep(LEASE_S + 0.3)
        count = len(drives.writes)
        time.sleep(0.2)
        assert len(drives.writes) == count, "the feed went on writing with no lease"
    finally:
        feed.close()


def test_nothing_is_written_after_close():
    drives = Drives()
    feed = WristFeed(drives, time.monotonic, T_PLAN, DISCS)
    feed.start()
    feed.hold(np.ones(4))
    time.sleep(0.05)
    feed.close()
    count = len(drives.writes)
    feed.hold(np.ones(4))
    time.sleep(0.05)
    assert len(drives.writes) == count


def test_a_failed_write_stops_the_feed_and_reaches_the_loop():
    drives = Drives()
    drives.fail = "servo 127.0.0.1:1502: write registers at register 1 (unit 2) failed (Connection reset by peer)"
    feed = WristFeed(drives, time.monotonic, T_PLAN, DISCS)
    feed.start()
    try:
        feed.hold(np.ones(4))
        deadline = time.monotonic() + 5.0
        while feed.error is None and time.monotonic() < deadline:
            time.sleep(0.005)
        with pytest.raises(HardwareError, match="unit 2"):
            feed.check()
    finally:
        feed.close()
