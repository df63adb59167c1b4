"""The emulator's realistic arm (`arm="servo"`): position loops, latency, limits, stops, and the stick fault."""

from __future__ import annotations

import math
import re
import time

import numpy as np
import pytest
from emulator_helpers import keep_talking, wait_tag

from suturecli.emulator.arm import ServoLoop, profile_reference
from suturecli.emulator.motion_queue import MotionQueue
from suturecli.emulator.script_parser import parse_script
from suturecli.emulator.server import Emulator, Fault
from suturecli.hardware.servo import ServoClient
from suturecli.hardware.tm_listen import TmListenClient
from suturecli.hardware.tm_script import pvt_lines, queue_tag_line
from suturecli.hardware.tm_state import TmStateClient


def _command_queue(lines: list[str]) -> MotionQueue:
    """The controller's interpolator fed the same script text the emulator got (deg on the wire)."""
    big = np.full(6, 10.0)
    ref = MotionQueue(np.zeros(6), -big, big, big)
    for cmd in parse_script("\r\n".join(lines)).commands:
        ref.push(cmd)
    return ref


def slow_pvt(duration_s: float = 2.0, h: float = 0.05) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """PVT points of a slow rest-to-rest cosine move of J1..J3 (0.2, -0.15, 0.1 rad)."""
    t = np.arange(1, round(duration_s / h) + 1) * h
    s = 0.5 * (1 - np.cos(np.pi * t / duration_s))
    sd = 0.5 * np.pi / duration_s * np.sin(np.pi * t / duration_s)
    amp = np.array([0.2, -0.15, 0.1, 0, 0, 0])
    return s[:, None] * amp, sd[:, None] * amp, np.full(len(t), h)


def test_loop_error_is_bounded_by_acceleration_over_bandwidth_squared():
    """Critically damped, with velocity feed-forward: |x_ref - x| <= max|x_ref''| / w^2, and it is not ideal."""
    w_hz, dt = 10.0, 1e-3
    A, W = 0.2, 2 * np.pi * 1.0  # 1 Hz, 0.2 rad
    loop = ServoLoop(np.zeros(1), w_hz, 1.0, 100.0, 100.0, 1e-9)
    loop.xd[:] = A * W  # start on the reference's own state
    t = np.arange(0, 3.0, dt)
    err = []
    for tk in t[1:]:
        loop.step(np.array([A * np.sin(W * (tk - dt))]), np.array([A * W * np.cos(W * (tk - dt))]), dt)
        err.append(A * np.sin(W * tk) - loop.x[0])
    bound = A * W**2 / (2 * np.pi * w_hz) ** 2
    lag = A * W * dt  # the reference is one step old (the emulator's one cycle of latency)
    err = np.abs(np.array(err))
    assert err.max() <= (bound + lag) * 1.05
    assert err[len(err) // 2 :].max() >= 0.5 * bound  # a real lag, not an ideal arm


def test_loop_respects_acceleration_and_speed_limits():
    """A far step target: the axis never accelerates beyond a_max nor moves faster than v_max, and settles on it."""
    loop = ServoLoop(np.zeros(1), 10.0, 1.0, 5.0, 1.0, 1e-9)
    v, dt = [], 1e-3
    for _ in range(6000):
        loop.step(np.array([2.0]), np.zeros(1), dt)
        v.append(loop.xd[0])
    a = np.diff(np.array(v)) / dt
    assert np.abs(a).max() <= 5.0 + 1e-9 and max(np.abs(v)) <= 1.0 + 1e-12
    assert loop.x[0] == 2.0 and loop.xd[0] == 0.0  # settled exactly


def test_profile_reference_lands_on_target_within_limits():
    """The disc drive's profile generator reaches its target at up to v_max and a_max and stops on it."""
    x, v = np.zeros(1), np.zeros(1)
    vs = []
    for _ in range(2000):
        x, v = profile_reference(x, v, np.array([1.0]), 4.0, 50.0, 1e-3)
        vs.append(v[0])
    assert x[0] == 1.0 and v[0] == 0.0
    # Speed steps are a_max dt, except the landing: from at most 2 a_max dt (after one more step) to 0.
    assert max(vs) <= 4.0 + 1e-9 and np.abs(np.diff(vs)).max() <= 3 * 50.0 * 1e-3 + 1e-9


def test_servo_arm_tracks_a_slow_pvt_within_its_bandwidth_bound(robot, tmp_path):
    """The recorded joints follow the interpolated command within max|q''| / w^2 + max|q'| * cycle (one cycle late)."""
    q, qd, dt = slow_pvt()
    rec = tmp_path / "rec.csv"
    lines = pvt_lines(q, qd, dt)
    with Emulator(robot, record=rec) as emu:
        client = TmListenClient("127.0.0.1", emu.tm_port)
        client.connect()
        client.send_script(lines + [queue_tag_line(1)])
        wait_tag(client, 1)
        keep_talking(client, 0.3)
        client.close()
    t0 = emu.motion.started[0][0]
    data = np.loadtxt(rec, delimiter=",", skiprows=1)
    ref = _command_queue(lines)  # the command, from the controller's own interpolator on the same points
    ref.advance(t0)
    grid = np.arange(t0, t0 + dt.sum() + 0.2, 1e-3)
    cmd_q, cmd_v = [], []
    for tk in grid:
        ref.advance(tk)
        cmd_q.append(ref.q.copy())
        cmd_v.append(ref.v.copy())
    cmd_q, cmd_v = np.array(cmd_q), np.array(cmd_v)
    cmd_a = np.gradient(cmd_v, grid, axis=0)
    resp = robot.config.response
    w = 2 * math.pi * resp.arm.bandwidth_hz
    bound = np.abs(cmd_a).max(axis=0)[:3] / w**2 + np.abs(cmd_v).max(axis=0)[:3] * resp.cycle_s
    rows = (data[:, 0] >= t0) & (data[:, 0] <= grid[-1])
    cmd_at = np.stack([np.interp(data[rows, 0], grid, cmd_q[:, j]) for j in range(3)], axis=1)
    err = np.abs(data[rows, 1:4] - cmd_at).max(axis=0)
    assert np.all(err <= bound * 1.1 + 1e-7), (err, bound)
    assert np.all(err >= 0.3 * bound)  # the arm is not ideal
    assert np.allclose(data[-1, 1:7], q[-1], atol=1e-7)


def test_ideal_arm_records_exactly_the_command(robot, tmp_path):
    """arm='ideal' keeps the old behaviour: the record is the interpolated command itself."""
    q, qd, dt = slow_pvt(1.0)
    rec = tmp_path / "rec.csv"
    lines = pvt_lines(q, qd, dt)
    with Emulator(robot, record=rec, arm="ideal") as emu:
        client = TmListenClient("127.0.0.1", emu.tm_port)
        client.connect()
        client.send_script(lines + [queue_tag_line(1)])
        wait_tag(client, 1)
        client.close()
    t0 = emu.motion.started[0][0]
    data = np.loadtxt(rec, delimiter=",", skiprows=1)
    ref = _command_queue(lines)
    ref.advance(t0)
    for row in data[(data[:, 0] > t0) & (data[:, 0] < t0 + 0.9)][::20]:
        ref.advance(row[0])
        assert np.allclose(row[1:7], ref.q, rtol=0, atol=1e-10)  # the CSV keeps 10 significant digits


@pytest.mark.parametrize("how", ["priority", "coil"])
def test_servo_arm_stops_within_its_deceleration_distance(robot, tmp_path, how):
    """StopAndClearBuffer(0) or the stop coil at cruise: the arm travels v T / 2 (T = v / a_stop) plus its
    one-cycle lag, then stays."""
    v, h = 0.4, 0.05
    t = np.arange(1, 41) * h
    q, qd = np.zeros((40, 6)), np.zeros((40, 6))
    q[:, 0], qd[:, 0] = v * (t - h / 2), v
    rec = tmp_path / "rec.csv"
    with Emulator(robot, record=rec) as emu:
        client = TmListenClient("127.0.0.1", emu.tm_port)
        client.connect()
        client.send_script(pvt_lines(q, qd, np.full(40, h)))
        keep_talking(client, 0.4)
        if how == "priority":
            assert client.send_stop(0.5) == "ok"
        else:
            state = TmStateClient("127.0.0.1", emu.modbus_port)
            state.connect()
            state.stop_project()
            state.close()
        time.sleep(0.4)
        client.close()
    data = np.loadtxt(rec, delimiter=",", skiprows=1)
    t_stop = next(tt for tt, e in emu.events if e.startswith("stop"))
    resp = robot.config.response
    T = v / resp.arm.stop_decel_rad_s2[0]
    travel = data[-1, 1] - np.interp(t_stop, data[:, 0], data[:, 1])
    assert 0.5 * v * T - v * 2e-3 <= travel <= 0.5 * v * T + v * (resp.cycle_s + 2e-3)
    w = 2 * math.pi * resp.arm.bandwidth_hz
    still = data[:, 0] >= t_stop + T + 10 / w
    assert np.abs(data[still, 1] - data[-1, 1]).max() < 1e-5


def _stick_run(robot, joint: int, pvt, wrist_moves: bool = False, duration_s: float | None = None):
    """Run a PVT on an emulator with stick:joint@0.3[:duration]; return (emulator, Modbus samples (t, q6), servo
    samples)."""
    q, qd, dt = pvt
    emu = Emulator(robot, faults=[Fault("stick", 0.3, joint, duration_s)])
    emu.start()
    samples, discs = [], []
    try:
        client = TmListenClient("127.0.0.1", emu.tm_port)
        client.connect()
        state = TmStateClient("127.0.0.1", emu.modbus_port)
        state.connect()
        servo = ServoClient.open(f"127.0.0.1:{emu.servo_port}", robot.config.servo)
        servo.enable(True)
        client.send_script(pvt_lines(q, qd, dt) + [queue_tag_line(1)])
        start = time.monotonic()
        while 1 not in client.tags_reached and time.monotonic() - start < 5:
            s = (time.monotonic() - start) / (dt.sum() + 0.2)
            if wrist_moves:  # pitch and yaw both ramp by 0.3 rad over the motion
                ang = min(s, 1.0) * 0.3
                servo.write_targets(emu.coupling.wrist_to_discs(ang, ang, robot.config.servo.grip_jaw_rad)[0])
            samples.append((emu.now(), state.read_joints_rad()))
            discs.append((emu.now(), emu.joints_rad()[6:8]))
            client.send_heartbeat()
            client.poll(0.01)
        client.close()
        state.close()
        servo.close()
    finally:
        emu.stop()
    return emu, samples, discs


def test_stick_freezes_an_arm_joint_while_modbus_stays_live(robot):
    """stick:2@0.3: from 0.3 s into the motion J2 stays put on Modbus while J1 keeps moving and updating."""
    emu, samples, _ = _stick_run(robot, 2, slow_pvt(1.5))
    t_fault = next(t for t, e in emu.events if e == "fault stick joint 2")
    assert t_fault == pytest.approx(emu.motion.started[0][0] + 0.3, abs=0.01)
    after = [q for t, q in samples if t > t_fault + 0.01]
    j1 = [q[0] for q in after]
    assert len(after) > 20 and len({q[1] for q in after}) == 1  # J2 frozen
    assert len(set(j1)) > 10 and j1[-1] > j1[0]  # J1 (and the feedback) live
    before = [q for t, q in samples if t < t_fault - 0.05]
    assert before[-1][1] < before[0][1]  # J2 had been moving (toward -0.15 rad)


def test_stick_freezes_a_wrist_joint_through_the_discs(robot):
    """stick:7@0.3: the wrist pitch stays put while the yaw keeps following its disc commands."""
    emu, _, wrist = _stick_run(robot, 7, slow_pvt(1.5), wrist_moves=True)
    t_fault = next(t for t, e in emu.events if e == "fault stick joint 7")
    after = np.array([w for t, w in wrist if t > t_fault + 0.01])
    assert len(after) > 20
    assert np.ptp(after[:, 0]) == 0.0 and np.ptp(after[:, 1]) > 0.05


def test_stick_for_a_duration_lets_the_joint_go_again(robot):
    """stick:2@0.3:0.4 (parsed from its text): J2 stays put for 0.4 s, then follows its command again."""
    from suturecli.emulator.faults import parse_fault

    assert parse_fault("stick:2@0.3:0.4") == Fault("stick", 0.3, 2, 0.4)
    emu, samples, _ = _stick_run(robot, 2, slow_pvt(1.5), duration_s=0.4)
    t_fault = next(t for t, e in emu.events if e == "fault stick joint 2")
    t_free = next(t for t, e in emu.events if e == "release stick joint 2")
    assert t_free == pytest.approx(t_fault + 0.4, abs=0.02)
    held = [q[1] for t, q in samples if t_fault + 0.02 < t < t_free - 0.02]
    freed = [q[1] for t, q in samples if t > t_free + 0.05]
    assert len(held) > 5 and len(set(held)) == 1  # stuck
    assert len(freed) > 5 and min(freed) < held[0] - 1e-4  # moving again (toward -0.15 rad)


@pytest.mark.parametrize(("text", "needle"), [
    ("estop@1:2", "only stick:J@SECONDS:DURATION takes a duration"),
    ("stick:2@1:x", "'x' in 'stick:2@1:x' is not a number of seconds"),
    ("stick:2@1:-1", "duration '-1' must be >= 0 s"),
])
def test_bad_stick_durations_are_one_line_task_errors(text, needle):
    from suturecli.emulator.faults import parse_fault
    from suturecli.errors import TaskError

    with pytest.raises(TaskError, match=re.escape(needle)):
        parse_fault(text)
