"""The loopback emulator: listen node, Modbus state table, motion, faults, API.

Conformance with docs/hardware.md, the data timeout, streamed PVT, the servo arm and the drive watchdog
have their own files (test_emulator_*.py).
"""

from __future__ import annotations

import contextlib
import socket
import time

import numpy as np
import pytest
from emulator_helpers import wait_until

from suturecli.emulator.motion_queue import ERR_JOINT_LIMIT, ERR_SPEED_LIMIT
from suturecli.emulator.server import Emulator, Fault, parse_fault
from suturecli.errors import HardwareError, TaskError
from suturecli.hardware.framing import Packet, PacketParser, encode_packet
from suturecli.hardware.tm_listen import TmListenClient
from suturecli.hardware.tm_script import ptp_joint_line, pvt_lines, queue_tag_line
from suturecli.hardware.tm_state import TmStateClient


def _raw(emu: Emulator, wire: bytes, expect: int = 1, timeout: float = 2.0) -> list:
    """Send raw bytes to the listen node as a third-party client would; return the first packets back."""
    with socket.create_connection(("127.0.0.1", emu.tm_port), timeout=timeout) as s:
        parser, got = PacketParser(), []
        s.sendall(wire)
        deadline = time.monotonic() + timeout
        while len(got) < expect and time.monotonic() < deadline:
            got += parser.feed(s.recv(65536))
    return got


def _settled_at(state: TmStateClient, q: np.ndarray, timeout: float = 2.0) -> bool:
    """Whether the Modbus joints come to q (within float32 resolution) before the timeout."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if np.allclose(state.read_joints_rad(), q, atol=1e-6):
            return True
        time.sleep(0.005)
    return False


@pytest.fixture()
def state(emulator):
    client = TmStateClient("127.0.0.1", emulator.modbus_port)
    client.connect()
    yield client
    client.close()


@pytest.fixture()
def listen(emulator):
    client = TmListenClient("127.0.0.1", emulator.tm_port)
    client.connect()
    yield client
    client.close()


@pytest.fixture()
def ideal(ideal_emulator):
    """(emulator, listen client, state client) with the ideal arm."""
    listen = TmListenClient("127.0.0.1", ideal_emulator.tm_port)
    listen.connect()
    state = TmStateClient("127.0.0.1", ideal_emulator.modbus_port)
    state.connect()
    yield ideal_emulator, listen, state
    listen.close()
    state.close()


def test_ports_are_picked_and_reported(emulator):
    """Port 0 picks free ports; after start() the attributes hold the real, distinct ports."""
    ports = {emulator.tm_port, emulator.modbus_port, emulator.servo_port}
    assert len(ports) == 3 and all(p > 0 for p in ports)


def test_flange_pose_at_zero_is_the_reference_pose(state):
    """At q = 0 Modbus 7037.. (flange in the robot base) reports (0, -0.23545, 0.8917) m, Rx = 90 deg (the
    URDF's zero pose, robots/README.md), and 7001.. (current base, no tool) the same: the emulated project
    keeps the robot base."""
    pose = state.read_flange_pose()
    assert np.allclose(pose[:3], [0.0, -0.23545, 0.8917], atol=1e-6)
    assert np.allclose(pose[3:], [np.pi / 2, 0.0, 0.0], atol=1e-6)
    assert np.allclose(state.read_base_pose(), pose, atol=1e-9)


def test_flange_pose_at_a_pose_is_its_rpy_rotation(emulator, state):
    """Away from zero the flange pose (7037..: x, y, z, Rx, Ry, Rz, R = Rz Ry Rx) rebuilds the flange's rotation
    as Pinocchio computes it (scipy's extrinsic xyz Euler angles of it agree)."""
    import pinocchio as pin
    from scipy.spatial.transform import Rotation

    from suturecli.model.kinematics import Kinematics

    q = np.array([0.4, -0.7, 1.1, -0.3, 0.9, -1.2, 0.0, 0.0])
    emulator.set_joints_rad(q)
    pose = state.read_flange_pose()
    kin = Kinematics(emulator.robot)
    kin.pose(q)
    oMf = kin.data.oMf[emulator.robot.frame_ids["flange"]]
    assert np.allclose(pose[:3], oMf.translation, atol=1e-6)
    assert np.allclose(pin.rpy.rpyToMatrix(*pose[3:]), oMf.rotation, atol=1e-6)
    assert np.allclose(pose[3:], Rotation.from_matrix(oMf.rotation).as_euler("xyz"), atol=1e-6)


def test_set_joints_is_read_back_over_modbus_and_api(emulator, state):
    """set_joints_rad (8 values) shows in Modbus 7013.. (float32) and in joints_rad() through the coupling."""
    q = np.array([0.1, -0.2, 0.3, -0.4, 0.5, -0.6, 0.25, -0.4])
    emulator.set_joints_rad(q)
    assert np.allclose(state.read_joints_rad(), q[:6], atol=1e-6)
    cpr = emulator.robot.config.servo.counts_per_rad
    assert np.allclose(emulator.joints_rad(), q, atol=2.0 / cpr)


def test_set_joints_with_six_values_keeps_the_wrist(emulator):
    """set_joints_rad with 6 values moves only the arm."""
    emulator.set_joints_rad(np.array([0, 0, 0, 0, 0, 0, 0.3, 0.2]))
    emulator.set_joints_rad(np.full(6, 0.1))
    q = emulator.joints_rad()
    assert np.allclose(q[:6], 0.1) and q[6] == pytest.approx(0.3, abs=1e-3)


def test_set_joints_rejects_wrong_length(emulator):
    """Anything but 6 or 8 joint values is a TaskError naming the count."""
    with pytest.raises(TaskError, match="got 7"):
        emulator.set_joints_rad(np.zeros(7))


def test_status_flags_and_last_error(emulator, state):
    """The status reads error/project/E-stop flags and the last error code set by the controller."""
    assert tuple(state.read_status()) == (False, True, False, 0)
    emulator.inject_error(0x1234)
    st = state.read_status()
    assert st.error and st.last_error_code == 0x1234 and not st.estop


def test_listen_query_and_entry_on_re_entering(emulator, listen):
    """No greeting on connect; TMSTA 00 answers true, false outside the node; re-entering sends the entry message."""
    listen.poll(0.1)
    assert listen.node_message is None and listen.in_listen_mode()
    emulator.set_listen(False)
    assert not listen.in_listen_mode()
    emulator.set_listen(True)
    wait_until(lambda: (listen.poll(0.01), listen.node_message == "Listen1")[1])
    assert listen.node_entries == 1 and listen.in_listen_mode()


def test_not_in_listen_node_answers_cperr_f1(emulator):
    """A TMSCT script sent while the project is outside its listen node is answered CPERR F1."""
    emulator.set_listen(False)
    with socket.create_connection(("127.0.0.1", emulator.tm_port), timeout=2) as s:
        s.sendall(encode_packet("TMSCT", "1,QueueTag(1)"))
        assert PacketParser().feed(s.recv(4096)) == [Packet("CPERR", "F1")]


def test_client_raises_on_f1(emulator):
    """TmListenClient turns CPERR F1 into a HardwareError naming host:port."""
    client = TmListenClient("127.0.0.1", emulator.tm_port)
    client.connect()
    emulator.set_listen(False)
    with pytest.raises(HardwareError, match=f"127.0.0.1:{emulator.tm_port}: CPERR F1"):
        client.send_script(["QueueTag(1)"])
    client.close()


@pytest.mark.parametrize(
    ("wire", "code"),
    [
        (b"$TMSCT,4,1,OK,*00\r\n", "02"),  # checksum
        (encode_packet("TMSVR", "1,2,x")[:0] + b"$FOO,2,00,*" + b"%02X\r\n" % (0x46 ^ 0x4F ^ 0x4F ^ 0x2C ^ 0x32 ^ 0x2C ^ 0x30 ^ 0x30 ^ 0x2C), "03"),
        (encode_packet("TMSCT", "no id here"), "04"),
        (b"$TMSCT,3,1,OK,*5C\r\n", "01"),  # length
    ],
)
def test_bad_packets_get_their_cperr(emulator, wire, code):
    """Bad checksum, header, data and length are answered CPERR 02, 03, 04 and 01 as the robot does."""
    assert _raw(emulator, wire) == [Packet("CPERR", code)]


def test_third_party_client_with_lower_case_checksum(emulator):
    """A hand-built TMSCT packet with a lower-case checksum is accepted and answered ID,OK."""
    wire = encode_packet("TMSCT", "abc1,QueueTag(3)")
    wire = wire[:-4] + wire[-4:-2].lower() + b"\r\n"
    assert _raw(emulator, wire)[0] == Packet("TMSCT", "abc1,OK")


def test_script_error_names_the_line(listen):
    """A script with a bad second line is refused with ERROR;2 and nothing runs."""
    with pytest.raises(HardwareError, match="line 2: 'Bogus"):
        listen.send_script(["QueueTag(1)", "Bogus(1)"])
    assert listen.query_tag(1) == "none"


def test_short_segment_warning_is_ok_with_lines(listen):
    """A PVT segment under tm.min_segment_s is accepted with a warning: OK;2."""
    reply = listen.send_script(pvt_lines(np.zeros((1, 6)), np.zeros((1, 6)), np.array([0.01])))
    assert reply.ok and reply.lines == (2,)


def test_ptp_and_queue_tag(emulator, listen, state):
    """PTP reaches its target; the tag is pushed unasked and TMSTA 01 then answers true."""
    q = np.radians([5, -10, 15, -20, 25, -30])
    listen.send_script([ptp_joint_line(q, 1.0), queue_tag_line(4)])
    assert listen.query_tag(4) == "false"
    wait_until(lambda: (listen.poll(0.01), 4 in listen.tags_reached)[1])
    assert _settled_at(state, q)
    assert listen.query_tag(4) == "true"


def test_ideal_arm_is_at_the_target_when_the_tag_comes(ideal):
    """With the ideal arm the joints are exactly at the PTP target when its tag is pushed."""
    _, listen, state = ideal
    q = np.radians([5, -10, 15, -20, 25, -30])
    listen.send_script([ptp_joint_line(q, 1.0), queue_tag_line(4)])
    wait_until(lambda: (listen.poll(0.01), 4 in listen.tags_reached)[1])
    assert np.allclose(state.read_joints_rad(), q, atol=1e-6)


def test_only_the_last_four_tags_are_known(listen):
    """After tags 1..6 are reached TMSTA 01 knows 3..6 (true) and has forgotten 1 (none)."""
    listen.send_script([queue_tag_line(n) for n in range(1, 7)])
    wait_until(lambda: (listen.poll(0.01), 6 in listen.tags_reached)[1])
    assert [listen.query_tag(n) for n in (1, 2, 3, 6)] == ["none", "none", "true", "true"]


def test_pvt_passes_through_its_points(emulator, listen, state):
    """A PVT trajectory sent over the listen node ends exactly at its last point and is logged as started."""
    q1 = np.radians([[2, 0, 0, 0, 0, 0], [4, 0, 0, 0, 0, 0]])
    v1 = np.radians([[4, 0, 0, 0, 0, 0], [0, 0, 0, 0, 0, 0]])
    listen.send_script(pvt_lines(q1, v1, np.array([0.5, 0.5])) + [queue_tag_line(2)])
    wait_until(lambda: (listen.poll(0.01), 2 in listen.tags_reached)[1])
    assert _settled_at(state, q1[-1])
    assert [k for _, k in emulator.motion.started] == ["pvt"]


def test_priority_stop_halts_at_once_with_the_ideal_arm(ideal):
    """StopAndClearBuffer(0) stops the ideal arm mid-motion at once; it stays put and queued tags never come."""
    _, listen, state = ideal
    listen.send_script([ptp_joint_line(np.radians([90, 0, 0, 0, 0, 0]), 0.1), queue_tag_line(5)])
    time.sleep(0.2)
    assert listen.send_stop(0.5) == "ok"
    q_stop = state.read_joints_rad()
    time.sleep(0.1)
    assert np.array_equal(state.read_joints_rad(), q_stop) and 0 < q_stop[0] < np.radians(90)
    assert listen.query_tag(5) == "false"


def test_plain_stop_aborts_a_running_pvt_trajectory(ideal):
    """StopAndClearBuffer() (the form the vendor's driver cancels a trajectory with) acts at once: the PVT motion
    sent before it stops short of its end and its end tag is never reached."""
    _, listen, state = ideal
    t = np.arange(1, 21) * 0.05  # J1 at 6 deg/s for 1 s, then at rest
    q = np.zeros((20, 6))
    q[:, 0] = np.radians(6.0) * t
    qd = np.zeros((20, 6))
    qd[:-1, 0] = np.radians(6.0)
    listen.send_script([*pvt_lines(q, qd, np.full(20, 0.05)), queue_tag_line(6)])
    time.sleep(0.3)
    listen.send_script(["StopAndClearBuffer()"])
    q_stop = state.read_joints_rad()
    time.sleep(0.3)
    assert np.array_equal(state.read_joints_rad(), q_stop)
    assert 0.0 < q_stop[0] < np.radians(6.0) * 0.8
    assert listen.query_tag(6) == "false"


def test_target_beyond_limit_is_a_robot_error(emulator, listen, state):
    """A PTP beyond joint_3's URDF limit does not move; the robot reports error ERR_JOINT_LIMIT."""
    listen.send_script([ptp_joint_line(np.radians([0, 0, 160, 0, 0, 0]), 0.5)])
    wait_until(lambda: state.read_status().error)
    assert state.read_status().last_error_code == ERR_JOINT_LIMIT
    assert np.allclose(state.read_joints_rad(), 0.0)


def test_pvt_beyond_speed_limit_is_a_robot_error(listen, state):
    """A PVT point faster than the joint's URDF speed limit is a robot error ERR_SPEED_LIMIT."""
    listen.send_script(pvt_lines(np.radians([[1, 0, 0, 0, 0, 0]]), np.radians([[400, 0, 0, 0, 0, 0]]), np.array([0.5])))
    wait_until(lambda: state.read_status().error)
    assert state.read_status().last_error_code == ERR_SPEED_LIMIT


def test_stop_coil_stops_the_project(emulator, listen, state):
    """Writing Modbus coil 7105 stops motion and the project; the node then answers TMSTA 00 false."""
    listen.send_script([ptp_joint_line(np.radians([60, 0, 0, 0, 0, 0]), 0.1)])
    time.sleep(0.1)
    state.stop_project()
    assert not state.read_status().project_running
    assert not listen.in_listen_mode()


def test_record_holds_executed_joints(robot, tmp_path):
    """--record writes t_s,q1..q8 rows whose last row is where the arm was put."""
    rec = tmp_path / "rec.csv"
    with Emulator(robot, record=rec) as emu:
        emu.set_joints_rad(np.array([0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.2, -0.1]))
        time.sleep(0.05)
    lines = rec.read_text().splitlines()
    assert lines[0] == "t_s,q1,q2,q3,q4,q5,q6,q7,q8"
    last = np.array([float(x) for x in lines[-1].split(",")])
    assert len(lines) > 5 and np.allclose(last[1:7], [0.1, 0.2, 0.3, 0.4, 0.5, 0.6])
    assert last[7] == pytest.approx(0.2, abs=1e-3) and last[8] == pytest.approx(-0.1, abs=1e-3)


@contextlib.contextmanager
def _moving(robot, kind: str, **kw):
    """An emulator moving the arm, with fault `kind` due 0.05 s into the motion; closed afterwards.

    Yields the emulator, the listen client and a state client connected before the motion starts, so
    that a fault due within milliseconds of wall time cannot race the state client's first read.
    """
    emu = Emulator(robot, speed=4.0, faults=[Fault(kind, 0.05)], listen_data_timeout_s=0.0, **kw)
    emu.start()
    listen = TmListenClient("127.0.0.1", emu.tm_port)
    state = TmStateClient("127.0.0.1", emu.modbus_port, timeout_s=0.3)
    try:
        listen.connect()
        state.connect()
        listen.send_script([ptp_joint_line(np.radians([30, 0, 0, 0, 0, 0]), 0.2)])
        yield emu, listen, state
    finally:
        state.close()
        listen.close()
        emu.stop()


def test_fault_estop(robot):
    """estop@T sets E-stop and error, stops the arm (decelerating, then still) and leaves the listen node."""
    with _moving(robot, "estop") as (_emu, listen, state):
        wait_until(lambda: state.read_status().estop)
        time.sleep(0.1)  # 0.4 s of emulator time: the stop ramp and the servo have settled
        q = state.read_joints_rad()
        time.sleep(0.05)
        assert np.array_equal(q, state.read_joints_rad()) and state.read_status().error
        assert not listen.in_listen_mode()
        state.close()


def test_fault_drop_closes_every_connection(robot):
    """drop@T closes the listen and Modbus connections; new connections are accepted."""
    with _moving(robot, "drop") as (emu, listen, state):
        with pytest.raises(HardwareError, match="127.0.0.1"):
            deadline = time.monotonic() + 2
            while time.monotonic() < deadline:
                listen.poll(0.01)
                state.read_joints_rad()
        fresh = TmListenClient("127.0.0.1", emu.tm_port)
        fresh.connect()
        fresh.close()
        fresh_state = TmStateClient("127.0.0.1", emu.modbus_port, timeout_s=0.3)
        fresh_state.connect()
        fresh_state.close()


def test_fault_stall_freezes_feedback_but_not_motion(robot):
    """stall@T freezes the Modbus joint feedback while the arm keeps moving."""
    with _moving(robot, "stall") as (emu, _, state):
        wait_until(lambda: any(e.endswith("stall") for _, e in emu.events))
        shown = state.read_joints_rad()
        time.sleep(0.05)
        assert np.array_equal(shown, state.read_joints_rad())
        assert emu.joints_rad()[0] > shown[0]


def test_fault_servo_sets_fault_status(robot):
    """servo@T makes the drives report a fault in their status register."""
    from suturecli.hardware.servo import ServoClient

    with _moving(robot, "servo") as (emu, _, _state):
        client = ServoClient.open(f"127.0.0.1:{emu.servo_port}", robot.config.servo)
        wait_until(lambda: all(client.read_state().faults))
        client.close()


def test_fault_garble_corrupts_checksums(robot):
    """garble@T makes every packet the robot sends fail its checksum."""
    with _moving(robot, "garble") as (emu, listen, _state):
        wait_until(lambda: emu.garble)
        with pytest.raises(HardwareError, match="checksum"):
            listen.query_status("00")


def test_parse_fault():
    """KIND@SECONDS and stick:J@SECONDS parse; an unknown kind, a bad joint or time is a TaskError naming it."""
    assert parse_fault("stall@1.5") == Fault("stall", 1.5)
    assert parse_fault("stick:2@3") == Fault("stick", 3.0, 2)
    with pytest.raises(TaskError, match="'melt@1'"):
        parse_fault("melt@1")
    with pytest.raises(TaskError, match="'x'"):
        parse_fault("drop@x")
    for bad in ("stick:9@1", "stick:0@1", "stick:x@1", "stick@1"):
        with pytest.raises(TaskError, match=r"must be a joint number 1\.\.8"):
            parse_fault(bad)
    with pytest.raises(TaskError, match="'stall:2@1'"):
        parse_fault("stall:2@1")


def test_state_client_refused_port_names_host_port(closed_port):
    """TmStateClient on a closed port raises HardwareError naming 127.0.0.1:port."""
    client = TmStateClient("127.0.0.1", closed_port, timeout_s=0.3)
    with pytest.raises(HardwareError, match=f"127.0.0.1:{closed_port}"):
        client.connect()


def test_state_client_on_the_listen_port_fails_cleanly(emulator):
    """Modbus spoken to the listen-node port (wrong protocol) is one HardwareError naming the port."""
    client = TmStateClient("127.0.0.1", emulator.tm_port, timeout_s=0.3)
    with pytest.raises(HardwareError, match=f"127.0.0.1:{emulator.tm_port}"):
        client.connect()
    client.close()


def test_listen_client_on_a_modbus_port_fails_cleanly(emulator):
    """The listen-node client pointed at a Modbus port gets no TM answer: one HardwareError naming it."""
    client = TmListenClient("127.0.0.1", emulator.modbus_port, timeout_s=0.3)
    with pytest.raises(HardwareError, match=f"127.0.0.1:{emulator.modbus_port}"):
        client.connect()
    client.close()


def test_stop_ends_the_thread_and_frees_the_ports(robot):
    """stop() ends the server thread and closes the ports (connecting is then refused)."""
    emu = Emulator(robot)
    emu.start()
    port = emu.tm_port
    emu.stop()
    assert emu._thread is None
    with pytest.raises(OSError):
        socket.create_connection(("127.0.0.1", port), timeout=0.5).close()


def test_busy_port_is_one_usage_error(robot, emulator):
    """Starting on a port already taken raises TaskError (exit 2) naming the option, host and port."""
    emu = Emulator(robot, tm_port=emulator.tm_port)
    with pytest.raises(TaskError, match=f"--tm-port: cannot listen on 127.0.0.1:{emulator.tm_port} \\(in use\\)"):
        emu.start()


def test_pvt_segments_are_cubic_hermite():
    """MotionQueue interpolates a PVT segment as the cubic Hermite of its end positions and velocities."""
    from suturecli.emulator.motion_queue import MotionQueue, PvtBlock

    big = np.full(6, 10.0)
    mq = MotionQueue(np.zeros(6), -big, big, big)
    q1, v1, dt = np.full(6, 0.2), np.full(6, 0.1), 0.5
    mq.push(PvtBlock(q1[None], v1[None], np.array([dt])))
    mq.advance(1.0)  # starts at t = 1.0 from rest
    mq.advance(1.0 + dt / 2)
    # Hermite at s = 1/2: h01 = 1/2, h11 = -1/8 (times dt), h00, h10 terms vanish (p0 = v0 = 0).
    assert np.allclose(mq.q, 0.5 * q1 - 0.125 * dt * v1, atol=1e-15)
    assert np.allclose(mq.velocity(1.0 + dt - 1e-9), v1, atol=1e-6)
    mq.advance(2.0)
    assert np.array_equal(mq.q, q1)


def test_busy_modbus_port_is_one_usage_error(robot, emulator):
    """A Modbus port already taken raises TaskError naming the option, and the listen port opened is released."""
    emu = Emulator(robot, modbus_port=emulator.modbus_port)
    with pytest.raises(TaskError, match=f"--modbus-port: cannot listen on 127.0.0.1:{emulator.modbus_port}"):
        emu.start()
    with pytest.raises(OSError):
        socket.create_connection(("127.0.0.1", emu.tm_port), timeout=0.5).close()


def test_project_client_tolerates_entry_messages_at_any_time(ideal_emulator):
    """TmListenClient needs no greeting and takes an entry message arriving between replies in its stride."""
    client = TmListenClient("127.0.0.1", ideal_emulator.tm_port)
    client.connect()  # asks TMSTA 00 rather than waiting for a greeting that never comes
    try:
        assert client.send_script(["ScriptExit()"]).ok  # the node leaves and loops back in: an entry message
        assert client.send_script([queue_tag_line(3)]).ok
        wait_until(lambda: (client.poll(0.01), 3 in client.tags_reached)[1])
        assert client.node_entries == 1 and client.node_message == "Listen1" and client.in_listen_mode()
    finally:
        client.close()


def test_entry_message_with_id_0_is_never_taken_for_a_reply():
    """A TMSCT with ID 0 is the node's entry message even if its text reads like a reply."""
    client = TmListenClient("127.0.0.1", 9)
    client._dispatch(Packet("TMSCT", "0,OK"))
    assert client.node_entries == 1 and client.node_message == "OK" and "0" not in client._replies


def test_nothing_queued_behind_script_exit_runs(ideal_emulator):
    """A queued ScriptExit() leaves the node when reached; the tag queued after it is never reached."""
    client = TmListenClient("127.0.0.1", ideal_emulator.tm_port)
    client.connect()
    try:
        assert client.send_script([queue_tag_line(1), "ScriptExit()", queue_tag_line(2)]).ok
        wait_until(lambda: (client.poll(0.01), client.node_entries == 1)[1])
        assert client.tags_reached == {1} and client.query_tag(2) == "false"
    finally:
        client.close()
