"""The client against the protocol as written (docs/hardware.md), checked on the wire: raw Modbus frames captured
by a socket server on 127.0.0.1, TM packets built byte by byte; queue tags, packet sizes, stop scripts and the
commissioned settings as rules."""

from __future__ import annotations

import socket
import struct
import threading
from types import SimpleNamespace

import numpy as np
import pytest

from suturecli.errors import TaskError
from suturecli.hardware.commissioning import CommissionedSettings, commissioned_settings
from suturecli.hardware.framing import PacketParser, checksum
from suturecli.hardware.program import RunProgram
from suturecli.hardware.stopping import stop_scripts
from suturecli.hardware.streamer import PvtStreamer
from suturecli.hardware.tm_listen import ListenNodeLeft, TmListenClient
from suturecli.hardware.tm_state import DI_ERROR, DI_ESTOP, DI_PROJECT_RUNNING, REG_JOINT_ANGLES, TmStateClient


class ModbusRecorder:
    """A Modbus TCP server on 127.0.0.1 that records every request's MBAP header and PDU as received (raw bytes,
    not a Modbus library's view) and answers reads with zeros."""

    def __init__(self) -> None:
        self.sock = socket.socket()
        self.sock.bind(("127.0.0.1", 0))
        self.sock.listen(4)
        self.port = self.sock.getsockname()[1]
        self.requests: list[tuple[int, int, bytes]] = []  # (unit id, function code, PDU after the code)
        threading.Thread(target=self._serve, daemon=True).start()

    def _serve(self) -> None:
        while True:
            try:
                conn, _ = self.sock.accept()
            except OSError:
                return
            threading.Thread(target=self._client, args=(conn,), daemon=True).start()

    def _client(self, conn: socket.socket) -> None:
        buf = b""
        with conn:
            while True:
                while len(buf) < 7 or len(buf) < 6 + struct.unpack(">H", buf[4:6])[0]:
                    chunk = conn.recv(4096)
                    if not chunk:
                        return
                    buf += chunk
                tid, pid, length, unit = struct.unpack(">HHHB", buf[:7])
                pdu, buf = buf[7 : 6 + length], buf[6 + length :]
                fc, body = pdu[0], pdu[1:]
                self.requests.append((unit, fc, body))
                count = struct.unpack(">H", body[2:4])[0]
                if fc in (3, 4):
                    reply = bytes([fc, 2 * count]) + b"\0" * (2 * count)
                elif fc in (1, 2):
                    reply = bytes([fc, (count + 7) // 8]) + b"\0" * ((count + 7) // 8)
                else:
                    reply = pdu[:5]
                conn.sendall(struct.pack(">HHHB", tid, pid, len(reply) + 1, unit) + reply)

    def close(self) -> None:
        self.sock.close()


@pytest.fixture()
def recorder():
    rec = ModbusRecorder()
    yield rec
    rec.close()


def test_the_unit_id_on_the_wire_is_the_configured_one(recorder):
    """Every MBAP header the TM state client sends carries the robot file's unit id (7 here), not 0 (broadcast)."""
    state = TmStateClient("127.0.0.1", recorder.port, unit=7, timeout_s=1.0)
    state.connect()
    try:
        state.read_joints_rad()
        state.read_status()
    finally:
        state.close()
    assert len(recorder.requests) >= 5
    assert {unit for unit, _, _ in recorder.requests} == {7}
    assert (4, struct.pack(">HH", REG_JOINT_ANGLES, 12)) in {(fc, body) for _, fc, body in recorder.requests}


def test_the_servo_units_on_the_wire_are_the_robot_files(recorder, robot):
    """Each disc drive is addressed with its own unit id from servo.units."""
    from suturecli.hardware.servo import ServoClient

    cfg = robot.config.servo.model_copy(update={"units": [11, 12, 13, 14]})
    servo = ServoClient.open(f"127.0.0.1:{recorder.port}", cfg)
    try:
        servo.read_state()
    finally:
        servo.close()
    assert {unit for unit, _, _ in recorder.requests} == {11, 12, 13, 14}


@pytest.mark.parametrize("block", [False, True])
def test_discrete_inputs_are_read_one_address_at_a_time_unless_commissioned(recorder, block):
    """Without `status_block_read` each status bit is its own FC02 request of one input (7201, 7202, 7208), never
    a block over 7206 (a coil in the vendor's map); with it, one block 7201..7208."""
    state = TmStateClient("127.0.0.1", recorder.port, unit=1, timeout_s=1.0, status_block_read=block)
    state.connect()
    try:
        status = state.read_status()
    finally:
        state.close()
    reads = [struct.unpack(">HH", body[:4]) for _, fc, body in recorder.requests if fc == 2]
    if block:
        assert reads == [(DI_ERROR, DI_ESTOP - DI_ERROR + 1)]
    else:
        assert reads == [(DI_ERROR, 1), (DI_PROJECT_RUNNING, 1), (DI_ESTOP, 1)]
    assert not status.error and status.last_error_code == 0


class FakeNode:
    """A listen-node server on 127.0.0.1 that sends the raw bytes it is given."""

    def __init__(self) -> None:
        self.sock = socket.socket()
        self.sock.bind(("127.0.0.1", 0))
        self.sock.listen(1)
        self.port = self.sock.getsockname()[1]
        self.conn: socket.socket | None = None
        threading.Thread(target=self._accept, daemon=True).start()

    def _accept(self) -> None:
        try:
            self.conn, _ = self.sock.accept()
        except OSError:  # closed by a test that ended before a client connected
            pass

    def send(self, raw: bytes) -> None:
        while self.conn is None:
            threading.Event().wait(0.005)
        self.conn.sendall(raw)

    def close(self) -> None:
        if self.conn is not None:
            self.conn.close()
        self.sock.close()


def _packet(header: str, data: str, length: int | None = None) -> bytes:
    payload = data.encode("utf-8")
    body = f"{header},{len(payload) if length is None else length},".encode() + payload + b","
    return b"$" + body + f"*{checksum(body):02X}\r\n".encode()


@pytest.fixture()
def node():
    fake = FakeNode()
    client = TmListenClient("127.0.0.1", fake.port, timeout_s=1.0)
    client.connect(check_listen=False)
    yield fake, client
    client.close()
    fake.close()


@pytest.mark.parametrize("code", ["F1", "f1"])
def test_cperr_codes_are_read_in_either_case(node, code):
    """CPERR f1 is the same 'not in the listen node' as F1."""
    fake, client = node
    fake.send(_packet("CPERR", code))
    with pytest.raises(ListenNodeLeft, match="not in its listen node"):
        client.poll(1.0)


def test_a_received_packets_len_counts_bytes():
    """An entry message with a non-ASCII name parses when LEN counts its UTF-8 bytes; counted in characters it is
    malformed (cut by LEN, the checksum and the terminator no longer line up)."""
    data = "0,Nœud d'écoute"
    assert len(data.encode()) != len(data)
    assert PacketParser().feed(_packet("TMSCT", data)) == [("TMSCT", data)]
    bad = PacketParser().feed(_packet("TMSCT", data, length=len(data)))
    assert len(bad) == 1 and bad[0].code == "01"


def test_a_tag_reported_before_its_motion_was_sent_is_ignored(node):
    """A report of a tag nobody awaits (a cleared motion's, or an earlier run's) does not count; after expect_tag the
    same number's report does, once."""
    fake, client = node
    tag = client.new_tag()
    fake.send(_packet("TMSTA", f"01,{tag:02d},true"))
    client.poll(1.0)
    assert tag not in client.tags_done and client.stale_tags == [tag]
    client.expect_tag(tag)
    fake.send(_packet("TMSTA", f"01,{tag:02d},true"))
    client.poll(1.0)
    assert tag in client.tags_done


def test_a_tag_query_is_answered_by_its_own_tag_not_by_another_tags_push(node):
    """TMSTA 01,05 while tag 15 is reached: the push "01,15,true" that comes first is not the answer about tag 5
    (it once made `suture commission` report a stopped motion's tag as done, with the keep-alive's tag 15)."""
    fake, client = node
    answer: list[str] = []
    asking = threading.Thread(target=lambda: answer.append(client.query_tag(5)))
    asking.start()
    fake.send(_packet("TMSTA", "01,15,true"))  # the keep-alive's tag reached, pushed
    fake.send(_packet("TMSTA", "01,05,false"))  # the answer
    asking.join(2.0)
    assert answer == ["false"]
    assert 15 in client.tags_reached


def test_queue_tags_are_fresh_for_fifteen_motions(node):
    """Successive motions get different tags (1..15), none still awaited is handed out again."""
    _, client = node
    tags = []
    for _ in range(15):
        tags.append(client.new_tag())
        client.expect_tag(tags[-1])
    assert sorted(tags) == list(range(1, 16))
    other = TmListenClient("127.0.0.1", 1)
    assert all(1 <= other.new_tag() <= 15 for _ in range(3))


def _program(n: int, dt: float = 0.025) -> RunProgram:
    t = dt * np.arange(1, n + 1)
    q = np.zeros((n, 6))
    q[:, 0] = np.linspace(0.0, 0.1, n)
    return RunProgram(t, q, np.zeros((n, 6)), np.full(n, dt), np.zeros((n, 4)), np.zeros(8), float(t[-1]))


@pytest.mark.parametrize("min_points", [1, 4, 6])
def test_packets_hold_at_least_min_points_and_never_exceed_the_lookahead(min_points):
    """Topped up as the arm advances 5 ms a cycle, every packet but the last holds >= min_points points, the queue
    never holds more than the look-ahead, and every point goes out once."""
    prog = _program(400)
    st = PvtStreamer(prog, 0.3, 0.025, "s", 9, min_points)
    st.first()
    s = 0.0
    while not st.closed:
        s += 0.005
        st.next(s)
        assert st.queued_ahead_s(s) <= 0.3 + 1e-9
        assert not st.running_dry(s)
    assert sum(st.packet_points) == 400
    assert all(n >= min_points for n in st.packet_points[:-1])
    assert st.packet_points[0] == 12  # the first packet: the whole look-ahead


def test_a_packet_size_that_cannot_fit_the_lookahead_is_refused():
    """run.min_points_per_packet larger than the look-ahead (less the dry margin) allows is a one-line TaskError."""
    with pytest.raises(TaskError, match="run.min_points_per_packet: 10 points"):
        PvtStreamer(_program(100), 0.3, 0.025, "s", 1, 10)


def test_stop_scripts_without_and_with_commissioning():
    """Uncommissioned: the priority form (acts at once) then the plain form (the vendor's driver's abort); with a
    commissioned option that clears every packet, that option alone."""
    assert stop_scripts(CommissionedSettings()) == ["StopAndClearBuffer(0)", "StopAndClearBuffer()"]
    assert stop_scripts(CommissionedSettings(commissioned=True, stop_clear_all_option=2)) == ["StopAndClearBuffer(2)"]


def test_commissioned_settings_default_and_from_the_block():
    """No `tm.commissioned`: the safe defaults; a block (mapping or model) is read key by key, a null keeps the
    default, and summary.json gets `commissioned` and the date."""
    none = commissioned_settings(SimpleNamespace())
    assert not none.commissioned and not none.tmsta_keeps_node_alive and not none.tag_push
    assert not none.status_block_read and none.stop_clear_all_option is None
    assert none.summary() == {"commissioned": False}
    block = {"date": "2026-12-20", "tmsta_keeps_node_alive": True, "data_timeout_s": 0.1, "node_exit_stops_motion": True,
             "node_exit_stop_s": 0.05, "stop_clear_all_option": None, "stop_reply_s": 0.02, "tag_push": True,
             "stale_tags_after_stop": False, "min_points_per_packet": 6, "status_block_read": True, "ok": True}
    got = commissioned_settings(SimpleNamespace(commissioned=block))
    assert got.commissioned and got.tmsta_keeps_node_alive and got.min_points_per_packet == 6 and got.status_block_read
    assert got.stop_clear_all_option is None
    assert got.summary() == {"commissioned": True, "commissioned_date": "2026-12-20"}
    model = commissioned_settings(SimpleNamespace(commissioned=SimpleNamespace(**block)))
    assert model == got
