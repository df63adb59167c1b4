"""The emulator's listen node against docs/hardware.md, checked with an independent client written here.

`ThirdPartyClient` frames and parses packets itself (its own LEN and checksum code, not framing.py) and
does what third-party TM libraries do: connect, TMSTA 00 and take the next packet as the answer, send
scripts, poll TMSTA 01 until a tag is done, and read the joints with a plain pymodbus client.
"""

from __future__ import annotations

import math
import socket
import struct
import time
from typing import TYPE_CHECKING

import numpy as np
import pytest

from suturecli.emulator.server import Emulator

if TYPE_CHECKING:
    from typing_extensions import Self

GOAL_DEG = [10.0, -15.0, 20.0, -5.0, 30.0, 45.0]


class ThirdPartyClient:
    """A minimal TM listen-node client built from the framing of docs/hardware.md alone."""

    def __init__(self, port: int, timeout_s: float = 2.0) -> None:
        self.sock = socket.create_connection(("127.0.0.1", port), timeout=timeout_s)
        self.buf = b""

    @staticmethod
    def frame(header: str, data: str) -> bytes:
        payload = data.encode("utf-8")
        body = header.encode("ascii") + b"," + str(len(payload)).encode("ascii") + b"," + payload + b","
        cs = 0
        for byte in body:
            cs ^= byte
        return b"$" + body + b"*" + format(cs, "02X").encode("ascii") + b"\r\n"

    def send(self, header: str, data: str) -> None:
        self.sock.sendall(self.frame(header, data))

    def ask(self, header: str, data: str) -> tuple[str, str] | None:
        """Send a packet and take the next one that comes back as its answer."""
        self.send(header, data)
        return self.next_packet()

    @staticmethod
    def ptp(sid: str, joints_deg, speed_pct: int, then: str = "") -> str:
        """TMSCT DATA of a PTP joint move (accel 200 ms, no blend, precise), optionally more lines after."""
        joints = ",".join(f"{v:.3f}" for v in joints_deg)
        return f'{sid},PTP("JPP",{joints},{speed_pct},200,0,false)' + (f"\r\n{then}" if then else "")

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def next_packet(self, timeout_s: float = 2.0) -> tuple[str, str] | None:
        """The next whole packet (header, data), cut by LEN with its checksum checked; None on timeout."""
        deadline = time.monotonic() + timeout_s
        while True:
            got = self._cut()
            if got is not None:
                return got
            left = deadline - time.monotonic()
            if left <= 0:
                return None
            self.sock.settimeout(left)
            try:
                chunk = self.sock.recv(4096)
            except TimeoutError:
                return None
            if not chunk:
                raise ConnectionError("closed by the robot")
            self.buf += chunk

    def _cut(self) -> tuple[str, str] | None:
        start = self.buf.find(b"$")
        if start < 0:
            return None
        head = self.buf[start + 1 :]
        c1 = head.find(b",")
        c2 = head.find(b",", c1 + 1)
        if c1 < 0 or c2 < 0:
            return None
        length = int(head[c1 + 1 : c2])
        end = c2 + 1 + length  # DATA ends here; then ",*CS\r\n"
        if len(head) < end + 6:
            return None
        assert head[end : end + 2] == b",*" and head[end + 4 : end + 6] == b"\r\n", head[: end + 6]
        cs = 0
        for byte in head[:end + 1]:
            cs ^= byte
        assert int(head[end + 2 : end + 4], 16) == cs, "checksum"
        self.buf = head[end + 6 :]
        return head[:c1].decode("ascii"), head[c2 + 1 : end].decode("utf-8")

    def close(self) -> None:
        self.sock.close()


def _modbus_joints_deg(client, unit: int) -> list[float]:
    """J1..J6 [deg] from input registers 7013.. as float32, high word first."""
    rr = client.read_input_registers(7013, count=12, device_id=unit)
    assert not rr.isError(), rr
    regs = rr.registers
    return [struct.unpack(">f", struct.pack(">HH", regs[2 * i], regs[2 * i + 1]))[0] for i in range(6)]


def test_third_party_client_moves_the_arm_and_reads_it_over_modbus(robot):
    """Independent client, default emulator: TMSTA 00, a PTP with a tag polled to true, Modbus joints at the goal."""
    from pymodbus.client import ModbusTcpClient

    with Emulator(robot) as emu, ThirdPartyClient(emu.tm_port) as tp:  # as `suture emulate` runs
        mb = ModbusTcpClient("127.0.0.1", port=emu.modbus_port, timeout=2)
        try:
            assert tp.ask("TMSTA", "00") == ("TMSTA", "00,true,Listen1")
            assert tp.ask("TMSCT", tp.ptp("move1", GOAL_DEG, 50, "QueueTag(7)")) == ("TMSCT", "move1,OK")
            answers = []
            deadline = time.monotonic() + 10.0
            while time.monotonic() < deadline:
                answers.append(tp.ask("TMSTA", "01,07"))
                if answers[-1] == ("TMSTA", "01,07,true"):
                    break
                time.sleep(0.02)
            assert answers[0] == ("TMSTA", "01,07,false") and answers[-1] == ("TMSTA", "01,07,true")
            assert mb.connect()
            deadline = time.monotonic() + 2.0
            while time.monotonic() < deadline:
                got = _modbus_joints_deg(mb, robot.config.tm.modbus_unit)
                if np.allclose(got, GOAL_DEG, atol=1e-4):
                    break
                time.sleep(0.01)
            assert np.allclose(got, GOAL_DEG, atol=1e-4), got
        finally:
            mb.close()


def test_nobody_is_greeted_at_start_or_on_connecting(emulator):
    """At start the node sends nothing; a client connecting while the node is active gets nothing until it asks."""
    with ThirdPartyClient(emulator.tm_port) as tp:
        assert tp.next_packet(0.3) is None
        assert tp.ask("TMSTA", "00") == ("TMSTA", "00,true,Listen1")


def test_entry_message_goes_to_the_clients_connected_at_re_entry(ideal_emulator):
    """After ScriptExit() the project loops back into the node: the clients connected then get the entry message."""
    with ThirdPartyClient(ideal_emulator.tm_port) as a, ThirdPartyClient(ideal_emulator.tm_port) as b:
        assert a.ask("TMSTA", "00") == ("TMSTA", "00,true,Listen1")  # b is connected too (its connection is open)
        assert a.ask("TMSCT", "x1,ScriptExit()") == ("TMSCT", "x1,OK")
        assert a.next_packet() == ("TMSCT", "0,Listen1")
        assert b.next_packet() == ("TMSCT", "0,Listen1")
        with ThirdPartyClient(ideal_emulator.tm_port) as late:
            assert late.next_packet(0.3) is None  # connected after the entry: nothing until it asks
    assert [e for _, e in ideal_emulator.events] == ["listen node left: ScriptExit()", "listen node entered"]


def test_priority_script_exit_stops_then_re_enters(emulator):
    """ScriptExit(0) mid-motion: the arm stops (decelerating), the node answers F1 meanwhile, then is entered again."""
    with ThirdPartyClient(emulator.tm_port) as tp:
        assert tp.ask("TMSCT", tp.ptp("m", (60, 0, 0, 0, 0, 0), 50)) == ("TMSCT", "m,OK")
        time.sleep(0.6)  # mid-move: J1 near its 90 deg/s peak, so the stop takes about 0.15 s
        assert tp.ask("TMSCT", "e,ScriptExit(0)") == ("TMSCT", "e,OK")
        assert tp.ask("TMSCT", "q,QueueTag(1)") == ("CPERR", "F1")  # out of the node while the arm decelerates
        assert tp.next_packet() == ("TMSCT", "0,Listen1")
        assert tp.ask("TMSTA", "00") == ("TMSTA", "00,true,Listen1")
    left = next(t for t, e in emulator.events if e == "listen node left: ScriptExit(0)")
    entered = next(t for t, e in emulator.events if e == "listen node entered")
    assert 0.05 < entered - left <= np.radians(90) / 10.5 + 0.002  # at most top speed / stop deceleration
    assert emulator.joints_rad()[0] < math.radians(60)


def test_tag_states_and_unasked_push(ideal_emulator):
    """TMSTA 01: false while queued, true once reached (also pushed unasked), none for unknown or forgotten tags."""
    with ThirdPartyClient(ideal_emulator.tm_port) as tp:
        assert tp.ask("TMSCT", tp.ptp("m", (5, 0, 0, 0, 0, 0), 10, "QueueTag(2)")) == ("TMSCT", "m,OK")
        assert tp.ask("TMSTA", "01,02") == ("TMSTA", "01,02,false")
        assert tp.ask("TMSTA", "01,09") == ("TMSTA", "01,09,none")
        assert tp.next_packet(3.0) == ("TMSTA", "01,02,true")  # the unasked push
        assert tp.ask("TMSCT", "t,QueueTag(3)\r\nQueueTag(4)\r\nQueueTag(5)\r\nQueueTag(6)") == ("TMSCT", "t,OK")
        assert [tp.next_packet()[1] for _ in range(4)] == [f"01,0{n},true" for n in (3, 4, 5, 6)]
        assert tp.ask("TMSTA", "01,02") == ("TMSTA", "01,02,none")  # only the last four tags are known


@pytest.mark.parametrize(
    ("data", "reply"),
    [
        ("a1,QueueTag(1)", "a1,OK"),
        ("a2,PVTEnter(0)\r\nPVTPoint(0,0,0,0,0,0,0,0,0,0,0,0,0.01)\r\nPVTExit()", "a2,OK;2"),
        ("a3,QueueTag(1)\r\nBogus()\r\nQueueTag(99)", "a3,ERROR;2;3"),
    ],
    ids=["ok", "ok-with-warning-line", "error-lines"],
)
def test_tmsct_replies(ideal_emulator, data, reply):
    """TMSCT is answered ID,OK / ID,OK;L (warning lines) / ID,ERROR;L;L (the lines in error)."""
    with ThirdPartyClient(ideal_emulator.tm_port) as tp:
        assert tp.ask("TMSCT", data) == ("TMSCT", reply)


@pytest.mark.parametrize(
    ("wire", "code"),
    [
        (b"$TMSCT,3,1,OK,*5C\r\n", "01"),  # LEN does not match the data
        (b"$TMSTA,2,00,*00\r\n", "02"),  # checksum
        (ThirdPartyClient.frame("TMXYZ", "00"), "03"),  # header
        (ThirdPartyClient.frame("TMSCT", "no id"), "04"),  # data
        (ThirdPartyClient.frame("TMSTA", "07"), "04"),
    ],
    ids=["packet", "checksum", "header", "data", "tmsta-data"],
)
def test_cperr_codes(ideal_emulator, wire, code):
    """Bad packets are answered CPERR 01 packet, 02 checksum, 03 header, 04 data (docs/hardware.md)."""
    with ThirdPartyClient(ideal_emulator.tm_port) as tp:
        tp.sock.sendall(wire)
        assert tp.next_packet() == ("CPERR", code)


def test_outside_the_node_tmsct_is_f1_and_tmsta_00_false(ideal_emulator):
    """Outside its listen node the robot answers TMSCT with CPERR F1 and TMSTA 00 with 00,false,."""
    ideal_emulator.set_listen(False)
    with ThirdPartyClient(ideal_emulator.tm_port) as tp:
        assert tp.ask("TMSCT", "z,QueueTag(1)") == ("CPERR", "F1")
        assert tp.ask("TMSTA", "00") == ("TMSTA", "00,false,")


def test_reference_vectors_frame_identically():
    """The test client's own framing reproduces the verified vectors of docs/hardware.md "3. Framing" (so it is a fair judge)."""
    assert ThirdPartyClient.frame("TMSCT", '1,ChangeBase("RobotBase")') == b'$TMSCT,25,1,ChangeBase("RobotBase"),*08\r\n'
    assert ThirdPartyClient.frame("TMSCT", "1,PVTEnter(0)") == b"$TMSCT,13,1,PVTEnter(0),*45\r\n"
    assert ThirdPartyClient.frame("TMSTA", "01,15") == b"$TMSTA,5,01,15,*6F\r\n"
    assert ThirdPartyClient.frame("CPERR", "02") == b"$CPERR,2,02,*4A\r\n"
