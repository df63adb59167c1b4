"""The wrist feed (hardware/wrist_feed.py): the discs' targets on a thread of their own, on the loop's lease.

What it sends is checked on an explicit clock (`target(now)`, `command(now)` with drives that take a profile speed); the thread itself against a recording stand-in for
the four drives: it writes while the lease is held, stops once it lapses (the drives' watchdog then holds a
stalled PC's wrist), writes nothing after `close`, and hands a failed write to the loop's thread.
"""

from __future__ import annotations

import threading
import time
from types import SimpleNamespace

import numpy as np
import pytest

from suturecli.errors import HardwareError
from suturecli.hardware.wrist_feed import AHEAD_S, FEED_PERIOD_S, LEASE_S, PROFILE_S, DiscCommand, WristFeed

T_PLAN = np.linspace(0.0, 10.0, 10001)
DISCS = np.stack([0.1 * T_PLAN, -0.2 * T_PLAN, 0.05 * T_PLAN, 0.3 * np.ones_like(T_PLAN)], axis=1)  # rad
RATES = np.array([0.1, -0.2, 0.05, 0.0])  # the plan's disc speeds [rad/s]
MAX_SPEED = 6.0  # servo.max_speed_rad_s


class Clock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


class Drives:
    """Stands in for ServoClient: records (monotonic time, target, speed) of every write; can be made to fail.
    With `profile_speed` the drives take a profile speed with each target (`servo.registers.speed`)."""

    def __init__(self, profile_speed: bool = False) -> None:
        self.exclusive = threading.RLock()
        self.writes: list[tuple[float, np.ndarray, np.ndarray | None]] = []
        self.fail: str | None = None
        self.has_profile_speed = profile_speed
        self.cfg = SimpleNamespace(max_speed_rad_s=MAX_SPEED)

    def write_targets(self, discs_rad: np.ndarray, speed_rad_s: np.ndarray | None = None) -> None:
        with self.exclusive:
            if self.fail:
                raise HardwareError(self.fail)
            self.writes.append((time.monotonic(), np.array(discs_rad), speed_rad_s))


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


def test_with_a_profile_speed_the_target_lies_ahead_and_is_reached_in_step_with_the_arm():
    """Drives that take a profile speed get the plan's discs PROFILE_S ahead of where the arm is by now, with
    the plan's own disc speeds while the drives' profile stands where the arm is."""
    clock = Clock()
    feed = WristFeed(Drives(profile_speed=True), clock, T_PLAN, DISCS)
    clock.t = 5.0
    feed.follow(t_read=5.0, s=2.0, rate=1.0, limit_s=9.0)
    cmd = feed.command(5.0)
    assert np.allclose(cmd.discs, _discs_at(2.0 + PROFILE_S), atol=1e-12)
    assert np.allclose(cmd.speed, np.abs(RATES), atol=1e-9)  # no profile yet: it starts where the arm is
    # at 4x the targets lie four times as far along the plan, reached in the same run time
    feed.follow(t_read=5.0, s=2.0, rate=4.0, limit_s=9.0)
    cmd = feed.command(5.0)
    assert np.allclose(cmd.discs, _discs_at(2.0 + 4.0 * PROFILE_S), atol=1e-12)
    assert np.allclose(cmd.speed, 4.0 * np.abs(RATES), atol=1e-9)


def test_with_a_profile_speed_a_disc_measured_off_the_plan_is_brought_back_onto_it():
    """The speed is worked out from where the discs are by now: the loop's last measurement carried through the
    writes since. A disc measured 2 mrad behind is sped up to meet the plan at the target; while no new
    measurement comes, the writes that follow act on what is left of the gap by the estimate, not on the old
    measurement again."""
    clock = Clock()
    feed = WristFeed(Drives(profile_speed=True), clock, T_PLAN, DISCS)
    clock.t = 5.0
    off = 0.002 * np.array([1.0, -1.0, 1.0, 1.0])  # behind on the moving discs; the standing one 2 mrad off
    feed.measured(5.0, _discs_at(2.0) - off)
    feed.follow(t_read=5.0, s=2.0, rate=1.0, limit_s=9.0)
    first = feed.command(5.0)
    assert np.allclose(first.discs, _discs_at(2.0 + PROFILE_S), atol=1e-12)
    assert np.allclose(first.speed, np.abs(RATES + off / PROFILE_S), atol=1e-9)
    feed._wrote(5.0, first)  # the drives take it (mid-write 5.0 s), then no new measurement for 30 ms
    for k in range(1, 7):
        clock.t = 5.0 + 0.005 * k
        feed.renew()
        cmd = feed.command(clock.t)
        feed._wrote(clock.t, cmd)
    # Each write takes off what is left of the gap over PROFILE_S, so 5 ms of a write leaves (1 - 0.005 / PROFILE_S)
    # of it: a stale measurement applied again at every write would leave none (and then overshoot).
    left = off * (1.0 - 0.005 / PROFILE_S) ** 6
    assert np.allclose(feed._where_now(5.03), _discs_at(2.03) - left, atol=1e-9)
    assert np.allclose(cmd.speed, np.abs(RATES + left / PROFILE_S), atol=1e-9)
    assert np.all(cmd.speed <= MAX_SPEED)


def test_a_disc_standing_still_off_its_target_is_sent_there_within_profile_s():
    """A drive that fell behind (it took a write late) is measured there and sent on; nothing crawls."""
    clock = Clock()
    feed = WristFeed(Drives(profile_speed=True), clock, T_PLAN, DISCS)
    clock.t = 5.0
    feed.follow(t_read=5.0, s=2.0, rate=1.0, limit_s=9.0)
    feed._wrote(5.0, feed.command(5.0))
    clock.t = 5.1
    feed.measured(5.1, _discs_at(2.0))  # still where it was: the writes did not reach it
    feed.follow(t_read=5.1, s=2.1, rate=1.0, limit_s=9.0)
    cmd = feed.command(5.1)
    assert np.allclose(cmd.speed, np.abs(_discs_at(2.1 + PROFILE_S) - _discs_at(2.0)) / PROFILE_S, atol=1e-9)


def test_with_a_profile_speed_the_targets_keep_the_queue_and_lease_bounds():
    clock = Clock()
    feed = WristFeed(Drives(profile_speed=True), clock, T_PLAN, DISCS)
    clock.t = 5.0
    feed.follow(t_read=5.0, s=2.0, rate=1.0, limit_s=2.03)
    cmd = feed.command(5.0)
    assert np.allclose(cmd.discs, _discs_at(2.03))  # the queue ends at 2.03 s: there in 30 ms, not 50
    assert np.allclose(cmd.speed, np.abs(RATES), atol=1e-9)  # the plan's pace, still
    end = feed.command(5.03)  # the arm is at the queue's end: the target at the drives' own speed
    assert end.speed is None and np.allclose(end.discs, _discs_at(2.03))
    feed.follow(t_read=4.8, s=2.0, rate=1.0, limit_s=9.0)  # last measured 0.2 s ago
    clock.t = 5.0
    feed.renew()
    assert np.allclose(feed.command(5.0).discs, _discs_at(2.0 + AHEAD_S), atol=1e-9)  # not AHEAD_S + PROFILE_S
    assert feed.command(5.0 + LEASE_S + 1e-3) is None
    feed.hold(np.ones(4))
    assert feed.command(5.0) == DiscCommand(feed.command(5.0).discs, None)  # a held target: at the drives' speed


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
