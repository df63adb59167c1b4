"""Register encoding, the EndoWrist coupling, servo limits and the servo client on the emulator."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
from pydantic import ValidationError

from suturecli.errors import HardwareError, InfeasibleError, TaskError
from suturecli.hardware.registers import (
    float32_to_registers,
    int32_to_registers,
    registers_to_float32,
    registers_to_int32,
)
from suturecli.hardware.servo import CountScale, Coupling, ServoClient, check_disc_path, parse_host_port
from suturecli.model.robot import CouplingSection, ServoSection


def test_float32_high_word_first():
    """1.0 encodes as 0x3F80, 0x0000 (IEEE-754, high word first) and decodes back."""
    assert float32_to_registers(1.0) == [0x3F80, 0x0000]
    assert registers_to_float32([0x3F80, 0x0000]) == 1.0


@pytest.mark.parametrize("value", [0.0, -123.456, 270.0, 1e-7, -3.4e38])
def test_float32_agrees_with_pymodbus(value):
    """Our float32 registers decode with pymodbus's own converter (big word order) to the same value."""
    from pymodbus.client import ModbusTcpClient

    regs = float32_to_registers(value)
    back = ModbusTcpClient.convert_from_registers(regs, ModbusTcpClient.DATATYPE.FLOAT32, word_order="big")
    assert back == pytest.approx(value, rel=1e-7, abs=1e-45)
    assert registers_to_float32(regs) == back


@pytest.mark.parametrize("value", [0, 1, -1, 65536, -(1 << 31), (1 << 31) - 1])
def test_int32_round_trip_and_pymodbus(value):
    """int32 registers (high word first) round-trip and match pymodbus's INT32 decoding."""
    from pymodbus.client import ModbusTcpClient

    regs = int32_to_registers(value)
    assert registers_to_int32(regs) == value
    assert ModbusTcpClient.convert_from_registers(regs, ModbusTcpClient.DATATYPE.INT32, word_order="big") == value


def test_int32_overflow_names_the_value():
    """A value beyond int32 raises HardwareError naming the value."""
    with pytest.raises(HardwareError, match="4294967296"):
        int32_to_registers(1 << 32)


def test_coupling_round_trip(robot):
    """Wrist angles -> discs -> joints returns pitch, yaw, the grip jaw and zero roll."""
    c = Coupling(robot.config.coupling)
    pitch, yaw = np.array([0.3, -1.2, 0.0]), np.array([-0.5, 0.9, 1.3])
    joints = c.discs_to_joints(c.wrist_to_discs(pitch, yaw, -0.35))
    assert np.allclose(joints[:, 0], 0.0, atol=1e-15)
    assert np.allclose(joints[:, 1], pitch, atol=1e-12) and np.allclose(joints[:, 2], yaw, atol=1e-12)
    assert np.allclose(joints[:, 3], -0.35, atol=1e-12)


def test_coupling_matches_published_disc_to_joint(robot):
    """The exact inverse used for feedback agrees with the published disc-to-joint matrix to 1e-4."""
    c = Coupling(robot.config.coupling)
    assert np.abs(c.M_inv - np.array(robot.config.coupling.disc_to_joint)).max() < 1e-4


def test_roll_disc_held_at_zero(robot):
    """Whatever the wrist does, the roll disc a4 is commanded to zero."""
    discs = Coupling(robot.config.coupling).wrist_to_discs(np.array([1.0, -1.0]), np.array([0.5, 0.2]), 0.3)
    assert np.all(discs[:, 0] == 0.0)


def test_coupling_rejects_a_wrong_inverse(robot):
    """A disc_to_joint that is not the inverse of joint_to_disc is refused, naming the field."""
    data = robot.config.coupling.model_dump()
    data["disc_to_joint"][1][1] = 1.2
    with pytest.raises(ValidationError, match="disc_to_joint"):
        CouplingSection.model_validate(data)


def test_coupling_rejects_non_square_and_unknown_keys(robot):
    """A 3-row matrix and an unknown key are both refused (extra='forbid')."""
    data = robot.config.coupling.model_dump()
    with pytest.raises(ValidationError, match="4 rows"):
        CouplingSection.model_validate({**data, "joint_to_disc": data["joint_to_disc"][:3]})
    with pytest.raises(ValidationError, match="extra"):
        CouplingSection.model_validate({**data, "gain": 1})


def test_servo_section_rejects_duplicate_units(robot):
    """Two discs on one unit id are refused."""
    data = robot.config.servo.model_dump()
    with pytest.raises(ValidationError, match="distinct"):
        ServoSection.model_validate({**data, "units": [1, 1, 2, 3]})


def test_counts_round_trip(robot):
    """Disc angles -> counts -> angles is exact to half a count, with the zero offsets applied."""
    servo = robot.config.servo.model_copy(update={"zero_counts": (10, -20, 30, 40000)})
    scale = CountScale.of(servo)
    a = np.array([0.0, 1.0, -2.5, 2.9])
    counts = scale.to_counts(a)
    assert counts[0] == 10 and counts.dtype == np.int64
    assert np.abs(scale.to_rad(counts) - a).max() <= 0.5 / servo.counts_per_rad


def test_disc_path_beyond_travel_names_disc_and_value(robot):
    """A disc angle past servo.disc_limit_rad raises InfeasibleError naming the disc and degrees."""
    discs = np.zeros((3, 4))
    discs[2, 2] = 3.2
    with pytest.raises(InfeasibleError, match=r"blade disc a6 needs 183\.3 deg at t = 2\.000 s"):
        check_disc_path(discs, np.arange(3.0), robot.config.servo)


def test_disc_path_too_fast_names_speed(robot):
    """A disc moving faster than servo.max_speed_rad_s raises InfeasibleError naming the speed."""
    discs = np.zeros((2, 4))
    discs[1, 1] = 0.1
    with pytest.raises(InfeasibleError, match=r"pitch disc a5 needs 10\.00 rad/s"):
        check_disc_path(discs, np.array([0.0, 0.01]), robot.config.servo)


def test_parse_host_port():
    """HOST:PORT splits; a bare HOST takes the default port; a bad port is a TaskError naming the option."""
    assert parse_host_port("127.0.0.1:1503", 502, "--servo") == ("127.0.0.1", 1503)
    assert parse_host_port("127.0.0.1", 502, "--servo") == ("127.0.0.1", 502)
    with pytest.raises(TaskError, match="--servo"):
        parse_host_port("127.0.0.1:notaport", 502, "--servo")


def test_servo_client_on_emulator(emulator, robot):
    """Enable, target, actual position and fault status work over Modbus TCP against the emulator."""
    client = ServoClient.open(f"127.0.0.1:{emulator.servo_port}", robot.config.servo)
    try:
        target = np.array([0.0, 0.4, -0.3, 0.2])
        client.enable(True)
        client.write_targets(target)
        one_count = 1.0 / robot.config.servo.counts_per_rad
        deadline = time.monotonic() + 2.0
        while time.monotonic() < deadline:
            state = client.read_state()
            if np.abs(state.discs_rad - target).max() < one_count:
                break
            time.sleep(0.005)
        assert np.abs(state.discs_rad - target).max() < one_count
        assert state.faults == (False, False, False, False)
        c = Coupling(robot.config.coupling)
        assert emulator.joints_rad()[6] == pytest.approx(c.discs_to_joints(target)[0, 1], abs=1e-3)
    finally:
        client.close()


def test_servo_hold_stops_a_moving_disc(ideal_emulator, robot):
    """hold() (enable := 0) stops a disc part-way to a far target, and it stays there (ideal drives: at once)."""
    client = ServoClient.open(f"127.0.0.1:{ideal_emulator.servo_port}", robot.config.servo)
    try:
        client.enable(True)
        client.write_targets(np.zeros(4))
        time.sleep(0.05)
        client.write_targets(np.array([0.0, 2.5, 0.0, 0.0]))
        time.sleep(0.05)
        client.hold()
        held = client.read_state().discs_rad[1]
        time.sleep(0.1)
        assert 0.0 < held < 2.5
        assert client.read_state().discs_rad[1] == held
    finally:
        client.close()


def test_servo_refused_port_names_endpoint(robot, closed_port):
    """A servo port nobody listens on raises HardwareError naming host:port."""
    with pytest.raises(HardwareError, match=f"servo 127.0.0.1:{closed_port}: cannot connect"):
        ServoClient.open(f"127.0.0.1:{closed_port}", robot.config.servo)


def test_servo_rtu_without_pyserial_or_device_is_one_error(robot):
    """An RTU device that cannot be opened is a HardwareError naming the device."""
    with pytest.raises(HardwareError, match="/dev/ttySUTURE-NONE"):
        ServoClient.open("/dev/ttySUTURE-NONE", robot.config.servo)


def test_disc_limit_is_inside_the_published_travel(robot):
    """The configured disc limit stays inside the +-172 deg disc travel of docs/hardware.md "2. The EndoWrist"."""
    assert robot.config.servo.disc_limit_rad < math.radians(172.0)


class _RecordingLink:
    """Stands in for a ModbusLink: records every register write (address, values, unit)."""

    endpoint = "127.0.0.1:0"

    def __init__(self) -> None:
        self.writes: list[tuple[int, list[int], int]] = []

    def write_registers(self, address: int, values: list[int], unit: int) -> None:
        self.writes.append((address, list(values), unit))


def test_target_and_profile_speed_go_in_one_write_per_drive(robot):
    """With the bundled map (target 1-2, watchdog 3, speed 4) a target and its speed are one write of registers
    1-4 per drive, the watchdog register holding what the client set; before the client set a watchdog, or with
    a map that puts other registers between them, the speed is written first, then the target."""
    servo = robot.config.servo
    assert servo.registers.speed == 4
    link = _RecordingLink()
    client = ServoClient(link, servo)
    client.write_targets(np.array([0.0, 0.5, -0.5, 0.25]), np.array([0.0, 1.0, 2.0, 100.0]))
    speeds = [1, math.ceil(servo.counts_per_rad), math.ceil(2.0 * servo.counts_per_rad),
              math.ceil(servo.max_speed_rad_s * servo.counts_per_rad)]  # at least 1 count/s, at most the limit
    assert [w[0] for w in link.writes] == [4, 1] * 4  # no watchdog written yet: not rewritten by a target
    assert [w[1][0] for w in link.writes[0::2]] == speeds
    link.writes.clear()
    client._watchdog_ms = 100  # as write_watchdog_s(0.1) leaves it
    counts = client.scale.to_counts(np.array([0.0, 0.5, -0.5, 0.25]))
    client.write_targets(np.array([0.0, 0.5, -0.5, 0.25]), np.array([0.0, 1.0, 2.0, 100.0]))
    assert [(a, v, u) for a, v, u in link.writes] == [
        (1, [*int32_to_registers(int(c)), 100, sp], unit) for c, sp, unit in zip(counts, speeds, servo.units)]
    link.writes.clear()
    client.write_targets(np.zeros(4))  # no speed given: the drives' limit
    assert {w[1][3] for w in link.writes} == {speeds[3]}
    far = servo.model_copy(update={"registers": servo.registers.model_copy(update={"speed": 9})})
    link.writes.clear()
    ServoClient(link, far).write_targets(np.zeros(4), np.ones(4))
    assert [w[0] for w in link.writes] == [9, 1] * 4


def test_drives_without_a_speed_register_get_targets_only(robot):
    servo = robot.config.servo
    plain = servo.model_copy(update={"registers": servo.registers.model_copy(update={"speed": None})})
    link = _RecordingLink()
    client = ServoClient(link, plain)
    assert not client.has_profile_speed and client.speed_counts(np.ones(4)) is None
    client.write_targets(np.zeros(4), np.ones(4))
    assert [(w[0], len(w[1])) for w in link.writes] == [(1, 2)] * 4


def test_a_speed_register_overlapping_another_is_refused(robot):
    from suturecli.model.robot import ServoRegisters

    with pytest.raises(ValidationError, match="speed"):
        ServoRegisters(speed=2)  # the target's low word


def test_a_written_profile_speed_moves_the_disc_at_that_speed(ideal_emulator, robot):
    """The emulated drive moves to its target at the speed written with it: 0.5 rad at 1 rad/s takes 0.5 s.
    Bounds from the client's clock around each read (the emulator advances on the wall clock)."""
    client = ServoClient.open(f"127.0.0.1:{ideal_emulator.servo_port}", robot.config.servo)
    one_count = 1.0 / robot.config.servo.counts_per_rad
    try:
        client.enable(True)
        client.write_targets(np.zeros(4))
        time.sleep(0.05)
        before = time.monotonic()
        client.write_targets(np.array([0.0, 0.5, 0.0, 0.0]), np.full(4, 1.0))
        after = time.monotonic()
        time.sleep(0.2)
        for _ in range(3):
            t0 = time.monotonic()
            pitch = client.read_state().discs_rad[1]
            t1 = time.monotonic()
            assert (t0 - after) * 1.0 - 2 * one_count <= pitch <= (t1 - before) * 1.0 * 1.001 + 2 * one_count
            time.sleep(0.05)
        deadline = time.monotonic() + 5.0
        while abs(client.read_state().discs_rad[1] - 0.5) > one_count and time.monotonic() < deadline:
            time.sleep(0.02)
        assert abs(client.read_state().discs_rad[1] - 0.5) <= one_count
    finally:
        client.close()
