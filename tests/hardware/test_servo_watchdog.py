"""The disc drives' command watchdog (robot file `servo.watchdog_s`, register `servo.registers.watchdog`)."""

from __future__ import annotations

import time

import numpy as np
import pytest
from pydantic import ValidationError

from suturecli.errors import HardwareError, TaskError
from suturecli.hardware.servo import ServoClient
from suturecli.model.robot import ServoRegisters, ServoSection


@pytest.fixture()
def servo(emulator, robot):
    client = ServoClient.open(f"127.0.0.1:{emulator.servo_port}", robot.config.servo)
    yield client
    client.close()


def _stream(client: ServoClient, seconds: float, speed: float = 1.0, start: float = 0.0, clock=None) -> float:
    """Write a pitch-disc target moving at `speed` [rad/s] every 10 ms for `seconds`; return the last target.

    clock (e.g. the emulator's `now`): read right after each write, the last reading in `_stream.written_at`
    (when the drive took its last target, not when the caller got round to reading the clock afterwards)."""
    t0 = time.monotonic()
    while (t := time.monotonic() - t0) < seconds:
        a = start + speed * t
        client.write_targets(np.array([0.0, a, 0.0, 0.0]))
        if clock is not None:
            _stream.written_at = clock()
        time.sleep(0.01)
    return a


def test_watchdog_setting_is_written_and_read_back(servo, robot):
    """The drives power up with the watchdog off (0); write_watchdog_s sets every drive and reads it back."""
    assert servo.read_watchdog_s() == (0.0, 0.0, 0.0, 0.0)
    servo.write_watchdog_s(robot.config.servo.watchdog_s)
    assert servo.read_watchdog_s() == (0.1, 0.1, 0.1, 0.1)
    with pytest.raises(TaskError, match="whole number of ms"):
        servo.write_watchdog_s(0.0005)


@pytest.mark.realtime  # 10 ms writes against a 0.1 s watchdog: wall-clock timing
def test_silence_holds_the_disc_with_the_status_bit_until_re_enabled(servo, emulator, robot):
    """No target for watchdog_s: the drive holds (decelerating), says so, ignores targets until enabled again."""
    servo.write_watchdog_s(0.1)
    servo.enable(True)
    last = _stream(servo, 0.3, clock=emulator.now)
    t_last = _stream.written_at
    time.sleep(0.3)
    held = servo.read_state()
    assert held.watchdog_held == (True,) * 4 and held.faults == (False,) * 4
    trips = [t for t, e in emulator.events if e.startswith("servo watchdog: disc drive 2")]
    assert len(trips) == 1 and -0.012 <= trips[0] - t_last - 0.1 <= 0.005  # 0.1 s after the drive's last target
    # Braking from 1 rad/s at the drive's acceleration limit: at most v^2 / (2 a) past the last target,
    # plus its tracking lag (the profile lags a moving target by v^2 / (2 a) too).
    a = robot.config.response.discs.accel_limit_rad_s2
    assert held.discs_rad[1] <= last + 2 * 1.0**2 / (2 * a) + 0.01
    servo.write_targets(np.array([0.0, last + 0.5, 0.0, 0.0]))
    time.sleep(0.2)
    assert servo.read_state().discs_rad[1] == pytest.approx(held.discs_rad[1], abs=1e-9)  # held: target ignored
    servo.enable(True)
    time.sleep(0.05)  # within the watchdog: the new target is followed
    state = servo.read_state()
    assert state.watchdog_held == (False,) * 4 and state.discs_rad[1] > held.discs_rad[1] + 0.05


@pytest.mark.realtime  # 10 ms writes against a 0.1 s watchdog: wall-clock timing
def test_commands_within_the_watchdog_keep_the_drive_following(servo, emulator):
    """Targets every 10 ms (well within 0.1 s) never trip the watchdog; the disc follows the moving target."""
    servo.write_watchdog_s(0.1)
    servo.enable(True)
    last = _stream(servo, 0.6, speed=0.5)
    time.sleep(0.05)
    state = servo.read_state()
    assert state.watchdog_held == (False,) * 4
    assert not any(e.startswith("servo watchdog") for _, e in emulator.events)
    assert abs(state.discs_rad[1] - last) < 0.01


def test_zero_watchdog_never_holds(servo):
    """watchdog 0 = off: a drive enabled and left alone keeps following its last target."""
    servo.write_watchdog_s(0.0)
    servo.enable(True)
    servo.write_targets(np.array([0.0, 0.3, 0.0, 0.0]))
    time.sleep(0.4)
    state = servo.read_state()
    assert state.watchdog_held == (False,) * 4 and state.discs_rad[1] == pytest.approx(0.3, abs=1e-3)


def test_a_drive_that_keeps_another_value_is_one_hardware_error(robot):
    """write_watchdog_s reads back; a drive keeping another value is a HardwareError naming drive and register."""

    class Link:
        endpoint = "127.0.0.1:9"

        def write_registers(self, address, values, unit):
            pass

        def read_holding(self, address, count, unit):
            return [100 if unit != 3 else 50]

    client = ServoClient(Link(), robot.config.servo)
    with pytest.raises(HardwareError, match=r"blade disc a6 \(unit 3\) keeps watchdog 50 ms in register 3"):
        client.write_watchdog_s(0.1)


def test_register_map_and_watchdog_are_validated(robot):
    """Overlapping registers, shared status bits or a watchdog that is not whole ms are refused."""
    with pytest.raises(ValidationError, match="must not overlap"):
        ServoRegisters(watchdog=2)  # target is 1-2
    with pytest.raises(ValidationError, match="share a bit"):
        ServoRegisters(watchdog_mask=1)
    base = robot.config.servo.model_dump()
    with pytest.raises(ValidationError, match="whole number of ms"):
        ServoSection.model_validate({**base, "watchdog_s": 0.1005})
    assert robot.config.servo.watchdog_s == 0.1 and robot.config.servo.registers.watchdog == 3


@pytest.mark.realtime  # 10 ms writes against a 0.1 s watchdog: wall-clock timing
def test_a_client_hold_is_logged_when_it_arrives(servo, emulator):
    """enable := 0 from a client shows in the emulator's events at the time the write arrived."""
    servo.enable(True)
    t_before = emulator.now()
    servo.hold()
    t_after = emulator.now()
    emulator._update()
    holds = [t for t, e in emulator.events if e.startswith("servo hold: disc drive")]
    assert len(holds) == 4 and all(t_before <= t <= t_after for t in holds)
