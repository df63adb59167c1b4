"""Each emulator quirk (`suture emulate --quirk NAME`) seen by an independent client: raw sockets speaking the
TM framing and Modbus TCP by hand (not the project's client), so the emulator is checked against the protocol
itself. What the arm did is read from the emulator's record of its own state."""

from __future__ import annotations

import math
import socket
import struct
import subprocess
import sys
import time

import numpy as np
import pytest

from suturecli.emulator.server import Emulator, parse_quirks
from suturecli.errors import TaskError


# ---------------------------------------------------------------------- an independent TM client
def frame(header: str, data: str) -> bytes:
    """`$HEADER,LEN,DATA,*CS\\r\\n`: LEN in bytes, CS the XOR of the bytes between `$` and `*`."""
    body = f"{header},{len(data.encode())},{data},".encode()
    cs = 0
    for b in body:
        cs ^= b
    return b"$" + body + b"*%02X\r\n" % cs


class RawNode:
    """A listen-node client on a bare socket: sends frames, splits what comes back by LEN."""

    def __init__(self, port: int) -> None:
        self.sock = socket.create_connection(("127.0.0.1", port), timeout=2.0)
        self.buf = b""
        self.seen: list[tuple[float, str, str]] = []  # (monotonic time, header, data)
        self.sid = 0

    def send(self, header: str, data: str) -> float:
        self.sock.sendall(frame(header, data))
        return time.monotonic()

    def script(self, *lines: str) -> str:
        self.sid += 1
        self.send("TMSCT", f"{self.sid}," + "\r\n".join(lines))
        return str(self.sid)

    def read(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while (left := end - time.monotonic()) > 0:
            self.sock.settimeout(left)
            try:
                chunk = self.sock.recv(65536)
            except TimeoutError:
                break
            if not chunk:
                break
            self.buf += chunk
            while self.buf.startswith(b"$"):
                head, n, rest = self.buf[1:].split(b",", 2)[0], *self.buf[1:].split(b",", 2)[1:]
                size = int(n)
                if len(rest) < size + 6:
                    break
                self.seen.append((time.monotonic(), head.decode(), rest[:size].decode()))
                self.buf = rest[size + 6:]

    def wait_for(self, header: str, start: str, seconds: float = 2.0) -> float | None:
        """Time the first packet `header` whose data starts with `start` arrived (reading up to `seconds`)."""
        end = time.monotonic() + seconds
        while True:
            hit = next((t for t, h, d in self.seen if h == header and d.startswith(start)), None)
            if hit is not None or time.monotonic() > end:
                return hit
            self.read(0.01)

    def close(self) -> None:
        self.sock.close()


def pvt(points: list[tuple[float, float]], enter: bool, exit_: bool, tag: int | None = None) -> list[str]:
    """PVTPoint lines moving J1 only: (deg, deg/s) per point, 0.1 s segments."""
    lines = ["PVTEnter(0)"] if enter else []
    lines += [f"PVTPoint({q:.4f},0,0,0,0,0,{v:.4f},0,0,0,0,0,0.1)" for q, v in points]
    lines += (["PVTExit()"] if exit_ else []) + ([f"QueueTag({tag})"] if tag else [])
    return lines


def cruise(n: int, q0: float = 0.0, v: float = 10.0) -> list[tuple[float, float]]:
    """n points of J1 at v deg/s from q0 (the first segment accelerating from rest), the last at rest."""
    pts = [(q0 + v * (0.1 * k - 0.05), v) for k in range(1, n)]
    return pts + [(pts[-1][0] + 0.05 * v if pts else q0 + 0.05 * v, 0.0)]


def j1_deg(emu: Emulator) -> float:
    return math.degrees(emu.joints_rad()[0])


def _recv_exactly(s: socket.socket, n: int) -> bytes:
    out = b""
    while len(out) < n:
        chunk = s.recv(n - len(out))
        assert chunk, "Modbus server closed the connection"
        out += chunk
    return out


def modbus_read_di(port: int, address: int, count: int) -> tuple[int, bytes]:
    """One raw Modbus TCP function-02 request (unit 1); (function code answered, the rest of the PDU)."""
    with socket.create_connection(("127.0.0.1", port), timeout=2.0) as s:
        s.sendall(struct.pack(">HHHBBHH", 7, 0, 6, 1, 2, address, count))
        _tid, _proto, length, _unit, fc = struct.unpack(">HHHBB", _recv_exactly(s, 8))
        return fc, _recv_exactly(s, length - 2)


def serve(robot, quirks=(), **kw) -> Emulator:
    emu = Emulator(robot, quirks=list(quirks), **kw)
    emu.start()
    return emu


# ---------------------------------------------------------------------- parsing
@pytest.mark.parametrize("spec, needle", [
    ("nonsense", "is not a quirk"), ("no-tag-push:2", "no value"), ("packet-join", "packet-join:N"),
    ("packet-join:0", "1..1000"), ("slow-stop-reply:x", "not a number"), ("data-timeout:-1", "0..60"),
    ("slow-stop-reply:", "needs a value"),
])
def test_bad_quirk_is_a_task_error_naming_it(spec, needle):
    with pytest.raises(TaskError, match=needle):
        parse_quirks([spec])


def test_bad_quirk_or_speed_on_the_command_line_is_one_line_exit_2():
    for args in (["--quirk", "bogus"], ["--quirk", "packet-join:x"], ["--speed", "12"], ["--speed", "0.2"]):
        p = subprocess.run([sys.executable, "-m", "suturecli", "emulate", "--tm-port", "0", *args],
                           check=False, capture_output=True, text=True, timeout=60)
        assert p.returncode == 2 and len(p.stderr.strip().splitlines()) == 1 and "Traceback" not in p.stderr
        assert args[0] in p.stderr


def test_emulate_help_says_the_timeouts_stay_in_wall_clock_time():
    p = subprocess.run([sys.executable, "-m", "suturecli", "emulate", "--help"], check=False, capture_output=True, text=True,
                       timeout=60, env={**__import__("os").environ, "COLUMNS": "200"})
    text = " ".join(p.stdout.split())
    assert p.returncode == 0 and "wall-clock time" in text and "0.25..10" in text and "--quirk" in text


def test_quirks_combine():
    q = parse_quirks(["no-tag-push", "packet-join:6", "data-timeout:0.3", "slow-stop-reply:0.2"])
    assert (q.no_tag_push, q.packet_join_points, q.data_timeout_s, q.slow_stop_reply_s) == (True, 6, 0.3, 0.2)
    assert q.names == ["no-tag-push", "slow-stop-reply:0.2", "packet-join:6", "data-timeout:0.3"]


# ---------------------------------------------------------------------- the node's data timeout
@pytest.mark.parametrize("quirk, left", [((), False), (("status-no-keepalive",), True)])
def test_status_queries_keep_the_node_alive_unless_status_no_keepalive(robot, quirk, left):
    """TMSTA 00 every 20 ms for 0.5 s after one TMSCT: the node stays (default) or leaves after 0.1 s (quirk)."""
    emu = serve(robot, quirk)
    node = RawNode(emu.tm_port)
    try:
        node.script("QueueTag(15)")
        end = time.monotonic() + 0.5
        while time.monotonic() < end:
            node.send("TMSTA", "00")
            node.read(0.02)
        left_events = [e for _, e in emu.events if e.startswith("listen node left: data timeout")]
        assert bool(left_events) is left
        assert (node.wait_for("TMSCT", "0,", 0.0) is not None) is left  # the entry message on re-entering
    finally:
        node.close()
        emu.stop()


def test_data_timeout_quirk_overrides_the_robot_file_and_counts_wall_clock(robot):
    """data-timeout:0.3 on an emulator at 4x: 0.2 s of silence keeps the node, the node leaves 0.3 s (wall) after
    the last packet, which is 1.2 s of emulator time."""
    emu = serve(robot, ["data-timeout:0.3"], speed=4.0)
    node = RawNode(emu.tm_port)
    try:
        t_last = node.send("TMSTA", "00")
        node.read(0.2)
        assert not any(e.startswith("listen node left") for _, e in emu.events)
        t_entry = node.wait_for("TMSCT", "0,", 1.0)
        assert t_entry is not None and 0.29 <= t_entry - t_last <= 0.4
        t_left = next(t for t, e in emu.events if e.startswith("listen node left: data timeout"))
        assert t_left == pytest.approx(4.0 * 0.3 + emu.now() - 4.0 * (time.monotonic() - t_last), abs=4 * 0.1)
    finally:
        node.close()
        emu.stop()


def test_packets_every_50ms_keep_an_emulator_at_4x_in_its_node(robot):
    """The robot file's 0.1 s data timeout is wall-clock silence at any --speed: a packet every 50 ms keeps the
    node of a 4x emulator (0.2 s of emulator time between packets), 0.15 s of silence leaves it."""
    emu = serve(robot, speed=4.0)
    node = RawNode(emu.tm_port)
    try:
        for _ in range(20):
            node.send("TMSTA", "00")
            node.read(0.05)
        t_last = emu.now()
        node.send("TMSTA", "00")
        assert not any(e.startswith("listen node left") for _, e in emu.events)
        assert node.wait_for("TMSCT", "0,", 2.0) is not None  # left after silence, and entered again
        t_left = next(t for t, e in emu.events if e.startswith("listen node left: data timeout"))
        assert t_left - t_last >= 4.0 * 0.1 - 0.01  # 0.1 s of wall-clock silence = 0.4 s of emulator time
    finally:
        node.close()
        emu.stop()


# ---------------------------------------------------------------------- stops
def _stop_mid_roll(robot, quirks, option: str) -> tuple[float, float]:
    """Two packets of a 2 s J1 roll; StopAndClearBuffer(option) 0.3 s in; (J1 as the stop goes out, 1.5 s later)."""
    emu = serve(robot, quirks, listen_data_timeout_s=0.0, arm="ideal")
    node = RawNode(emu.tm_port)
    try:
        pts = cruise(20)
        node.script(*pvt(pts[:10], True, False))
        node.script(*pvt(pts[10:], False, True, tag=4))
        node.read(0.3)
        q_stop = j1_deg(emu)
        node.script(f"StopAndClearBuffer({option})")
        node.read(1.5)
        return q_stop, j1_deg(emu)
    finally:
        node.close()
        emu.stop()


@pytest.mark.parametrize("quirks, option, runs_on", [
    ((), "0", False), ((), "", False), ((), "2", False),
    (("stop0-current-packet",), "0", True), (("stop0-current-packet",), "1", True),
    (("stop0-current-packet",), "2", False), (("stop0-current-packet",), "", False),
])
def test_stop_clears_every_packet_unless_stop0_current_packet(robot, quirks, option, runs_on):
    """By default every form of StopAndClearBuffer clears every queued packet (the plain form too, as the vendor's
    driver relies on); with stop0-current-packet, options 0 and 1 clear only the running packet and the arm
    goes on through the second packet's points to the roll's end."""
    q_stop, q_after = _stop_mid_roll(robot, quirks, option)
    assert 2.0 < q_stop < 4.5  # 0.3 s into the roll at 10 deg/s
    if runs_on:
        assert q_after == pytest.approx(cruise(20)[-1][0], abs=1e-3)
    else:
        assert q_stop <= q_after < q_stop + 1.0  # stopped within the 0.1 s the stop took to arrive


def test_slow_stop_reply_answers_late_but_stops_at_once(robot):
    emu = serve(robot, ["slow-stop-reply:0.3"], listen_data_timeout_s=0.0, arm="ideal")
    node = RawNode(emu.tm_port)
    try:
        node.script(*pvt(cruise(20), True, True))
        node.read(0.3)
        sid = node.script("StopAndClearBuffer(0)")
        t_stop = time.monotonic()
        node.read(0.05)
        q_stop = j1_deg(emu)
        assert node.wait_for("TMSCT", f"{sid},OK", 0.15) is None  # no reply yet
        t_reply = node.wait_for("TMSCT", f"{sid},OK", 1.0)
        assert t_reply is not None and 0.3 <= t_reply - t_stop <= 0.45
        assert j1_deg(emu) == pytest.approx(q_stop, abs=1e-9)  # stopped before its reply came
        sid2 = node.script("QueueTag(2)")  # other scripts are answered at once
        t2 = time.monotonic()
        assert node.wait_for("TMSCT", f"{sid2},OK", 0.5) - t2 < 0.1
    finally:
        node.close()
        emu.stop()


# ---------------------------------------------------------------------- tags
@pytest.mark.parametrize("quirk, pushed", [((), True), (("no-tag-push",), False)])
def test_reached_tags_are_pushed_unless_no_tag_push(robot, quirk, pushed):
    emu = serve(robot, quirk, listen_data_timeout_s=0.0, arm="ideal")
    node = RawNode(emu.tm_port)
    try:
        node.script(*pvt(cruise(3), True, True, tag=3))
        node.read(0.6)
        assert (node.wait_for("TMSTA", "01,03,true", 0.0) is not None) is pushed
        node.send("TMSTA", "01,03")
        assert node.wait_for("TMSTA", "01,03,true", 1.0) is not None  # the query answers either way
    finally:
        node.close()
        emu.stop()


@pytest.mark.parametrize("quirk, stale", [((), False), (("stale-tags",), True)])
def test_a_stopped_motions_tag_comes_back_done_only_with_stale_tags(robot, quirk, stale):
    emu = serve(robot, quirk, listen_data_timeout_s=0.0, arm="ideal")
    node = RawNode(emu.tm_port)
    try:
        node.script(*pvt(cruise(10), True, True, tag=5))
        node.read(0.3)
        node.script("StopAndClearBuffer(0)")
        node.read(0.2)
        assert node.wait_for("TMSTA", "01,05,true", 0.0) is None
        node.script(*pvt(cruise(5, q0=j1_deg(emu)), True, True, tag=6))
        node.read(0.1)  # the new motion has just arrived, far from its end
        assert (node.wait_for("TMSTA", "01,05,true", 0.0) is not None) is stale
        node.send("TMSTA", "01,05")
        assert node.wait_for("TMSTA", f"01,05,{'true' if stale else 'false'}", 1.0) is not None
    finally:
        node.close()
        emu.stop()


# ---------------------------------------------------------------------- packets
@pytest.mark.parametrize("quirk, size, joined", [
    ((), 2, True), (("packet-join:4",), 2, False), (("packet-join:4",), 4, True),
])
def test_short_packets_end_at_rest_with_packet_join(robot, quirk, size, joined, tmp_path):
    """Two packets of `size` points: one chain rolling through (joined), or the arm at rest at the end of the
    first (its command speed zero there) and a second chain starting from rest."""
    rec = tmp_path / "rec.csv"
    emu = serve(robot, quirk, listen_data_timeout_s=0.0, arm="ideal", record=rec)
    node = RawNode(emu.tm_port)
    try:
        pts = cruise(2 * size)
        node.script(*pvt(pts[:size], True, False))
        node.script(*pvt(pts[size:], False, True, tag=7))
        assert node.wait_for("TMSTA", "01,07,true", 2 * size * 0.1 + 1.0) is not None
    finally:
        node.close()
        emu.stop()
    assert len(emu.motion.started) == (1 if joined else 2)
    data = np.loadtxt(rec, delimiter=",", skiprows=1)
    tb = emu.motion.started[0][0] + 0.1 * size  # the packets' boundary
    q = np.degrees(np.interp([tb - 0.01, tb + 0.01], data[:, 0], data[:, 1]))
    speed = (q[1] - q[0]) / 0.02  # J1's mean speed over +-10 ms around it [deg/s]
    if joined:
        assert speed == pytest.approx(10.0, abs=1.5)  # rolling through at 10 deg/s
    else:
        assert speed < 5.0  # at rest at the first packet's end (about 2 deg/s on average around it)


# ---------------------------------------------------------------------- Modbus and the node's exit
@pytest.mark.parametrize("quirk, refused", [((), False), (("status-block-refused",), True)])
def test_status_block_read_refused_with_exception_2(robot, quirk, refused):
    emu = serve(robot, quirk)
    try:
        fc, payload = modbus_read_di(emu.modbus_port, 7201, 8)
        assert (fc == 0x82 and payload[:1] == b"\x02") is refused
        assert fc == (0x82 if refused else 0x02)
        fc1, _ = modbus_read_di(emu.modbus_port, 7202, 1)  # one address at a time is always answered
        assert fc1 == 0x02
    finally:
        emu.stop()


@pytest.mark.parametrize("quirk, stops", [((), True), (("exit-keeps-motion",), False)])
def test_leaving_the_node_stops_queued_motion_unless_exit_keeps_motion(robot, quirk, stops):
    """One packet of a 1.5 s roll at 10 deg/s, then silence: the data timeout (0.1 s) leaves the node; by default
    the arm stops there, with exit-keeps-motion it rolls to the end (about 15 deg)."""
    emu = serve(robot, quirk, arm="ideal")
    node = RawNode(emu.tm_port)
    try:
        node.script(*pvt(cruise(15), True, True))
        time.sleep(2.0)
        assert any(e.startswith("listen node left: data timeout") for _, e in emu.events)
        q = j1_deg(emu)
        if stops:
            assert q < 3.0
        else:
            assert q == pytest.approx(cruise(15)[-1][0], abs=1e-3)
    finally:
        node.close()
        emu.stop()
