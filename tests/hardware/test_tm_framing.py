"""TM packet framing: the verified vectors of docs/hardware.md "3. Framing", split and merged reads, bad packets."""

from __future__ import annotations

import pytest

from suturecli.emulator.script_parser import parse_script
from suturecli.hardware.framing import (
    CPERR_CHECKSUM,
    CPERR_HEADER,
    CPERR_PACKET,
    BadPacket,
    Packet,
    PacketParser,
    checksum,
    encode_packet,
)
from suturecli.hardware.tm_listen import ScriptReply, parse_tmsct_reply
from suturecli.hardware.tm_script import ptp_joint_line, pvt_lines

VECTORS = [
    ("TMSCT", '1,ChangeBase("RobotBase")', b'$TMSCT,25,1,ChangeBase("RobotBase"),*08\r\n'),
    ("TMSCT", "1,OK", b"$TMSCT,4,1,OK,*5C\r\n"),
    ("TMSCT", "4,ERROR;1", b"$TMSCT,9,4,ERROR;1,*02\r\n"),
    ("TMSTA", "00", b"$TMSTA,2,00,*41\r\n"),
    ("TMSTA", "01,15", b"$TMSTA,5,01,15,*6F\r\n"),
    ("CPERR", "02", b"$CPERR,2,02,*4A\r\n"),
    ("TMSCT", "1,PVTEnter(0)", b"$TMSCT,13,1,PVTEnter(0),*45\r\n"),
]


@pytest.mark.parametrize(("header", "data", "wire"), VECTORS)
def test_encode_matches_verified_vector(header, data, wire):
    """Encoding header and data gives the verified packet of docs/hardware.md "3. Framing" byte for byte."""
    assert encode_packet(header, data) == wire


@pytest.mark.parametrize(("header", "data", "wire"), VECTORS)
def test_parse_verified_vector(header, data, wire):
    """Parsing a verified packet gives back its header and data and leaves nothing pending."""
    p = PacketParser()
    assert p.feed(wire) == [Packet(header, data)]
    assert p.pending == 0


def test_split_reads_byte_by_byte():
    """A packet arriving one byte per read is returned exactly once, when its last byte arrives."""
    wire = VECTORS[0][2]
    p = PacketParser()
    out = []
    for i in range(len(wire)):
        got = p.feed(wire[i : i + 1])
        if i < len(wire) - 1:
            assert got == []
        out += got
    assert out == [Packet("TMSCT", '1,ChangeBase("RobotBase")')]


def test_merged_reads_give_every_packet_in_order():
    """Several packets in one read, the last one split across two reads, come out in order."""
    wire = b"".join(v[2] for v in VECTORS)
    p = PacketParser()
    first = p.feed(wire[:-7])
    rest = p.feed(wire[-7:])
    assert first + rest == [Packet(h, d) for h, d, _ in VECTORS]
    assert len(rest) == 1


def test_data_with_commas_and_crlf_is_cut_by_length():
    """DATA holding commas, CR LF and a fake trailer is delimited by LEN, not by splitting."""
    data = "7,PVTEnter(0)\r\nPVTPoint(1,2,3,4,5,6,0,0,0,0,0,0,0.025),*00\r\nPVTExit()"
    wire = encode_packet("TMSCT", data) + encode_packet("TMSTA", "00")
    assert PacketParser().feed(wire) == [Packet("TMSCT", data), Packet("TMSTA", "00")]


def test_length_is_utf8_bytes():
    """LEN counts UTF-8 bytes, so non-ASCII data round-trips."""
    wire = encode_packet("TMSCT", "1,Display(\"µm\")")
    assert b",16," in wire
    assert PacketParser().feed(wire) == [Packet("TMSCT", '1,Display("µm")')]


def test_lower_case_checksum_is_accepted():
    """A checksum sent in lower-case hex is accepted (robots accept either case)."""
    assert PacketParser().feed(b"$TMSTA,5,01,15,*6f\r\n") == [Packet("TMSTA", "01,15")]


def test_sent_checksum_is_upper_case():
    """Our packets carry an upper-case checksum."""
    wire = encode_packet("TMSCT", '1,ChangeBase("RobotBase")')
    assert wire.endswith(b"*08\r\n") and encode_packet("TMSTA", "01,15").endswith(b"*6F\r\n")


def test_bad_checksum_is_cperr_02_and_parsing_goes_on():
    """A wrong checksum yields CPERR 02 for that packet; the next packet still parses."""
    items = PacketParser().feed(b"$TMSCT,4,1,OK,*5D\r\n$TMSTA,2,00,*41\r\n")
    assert isinstance(items[0], BadPacket) and items[0].code == CPERR_CHECKSUM
    assert items[1] == Packet("TMSTA", "00")


def test_length_too_short_is_a_packet_error():
    """A LEN shorter than DATA makes the trailer miss its place: CPERR 01, then resynchronise."""
    items = PacketParser().feed(b"$TMSCT,3,1,OK,*5C\r\n$TMSTA,2,00,*41\r\n")
    assert isinstance(items[0], BadPacket) and items[0].code == CPERR_PACKET
    assert items[-1] == Packet("TMSTA", "00")


def test_length_too_long_is_a_packet_error_once_more_bytes_arrive():
    """A LEN longer than DATA waits for bytes, then fails on the misplaced trailer."""
    p = PacketParser()
    assert p.feed(b"$TMSCT,5,1,OK,*5C\r\n") == []
    items = p.feed(b"$TMSTA,2,00,*41\r\n")
    assert isinstance(items[0], BadPacket) and items[0].code == CPERR_PACKET
    assert items[-1] == Packet("TMSTA", "00")


def test_unknown_header_is_cperr_03():
    """A well-framed packet with an unknown header yields CPERR 03."""
    body = b"FOO,2,00,"
    wire = b"$" + body + f"*{checksum(body):02X}\r\n".encode()
    (item,) = PacketParser().feed(wire)
    assert isinstance(item, BadPacket) and item.code == CPERR_HEADER


def test_non_numeric_length_is_a_packet_error():
    """A length field that is not a number is a packet error, not a hang."""
    (item, good) = PacketParser().feed(b"$TMSCT,x4,1,OK,*5C\r\n$TMSTA,2,00,*41\r\n")
    assert isinstance(item, BadPacket) and item.code == CPERR_PACKET
    assert good == Packet("TMSTA", "00")


def test_garbage_before_a_packet_is_reported_then_skipped():
    """Bytes that are not a packet (another protocol) are reported, and a following packet parses."""
    items = PacketParser().feed(b"\x00\x01\x00\x00\x00\x06\x01\x04$TMSTA,2,00,*41\r\n")
    assert isinstance(items[0], BadPacket) and items[-1] == Packet("TMSTA", "00")


def test_corrupt_flag_breaks_the_checksum():
    """encode_packet(corrupt=True), the emulator's garble fault, fails the checksum check."""
    (item,) = PacketParser().feed(encode_packet("TMSTA", "00", corrupt=True))
    assert isinstance(item, BadPacket) and item.code == CPERR_CHECKSUM


@pytest.mark.parametrize(
    ("data", "expected"),
    [("1,OK", ScriptReply(True, ())), ("7,OK;2;5", ScriptReply(True, (2, 5))), ("4,ERROR;1", ScriptReply(False, (1,)))],
)
def test_tmsct_replies(data, expected):
    """TMSCT replies OK, OK;lines and ERROR;lines parse into ok flag and line numbers."""
    assert parse_tmsct_reply(data)[1] == expected


def test_entry_message_is_not_a_reply():
    """The node's entry message (ID 0, free text) is told apart from a script reply."""
    sid, reply, text = parse_tmsct_reply("0,Listen1")
    assert (sid, reply, text) == ("0", None, "Listen1")


def test_pvt_lines_round_trip_through_the_parser():
    """PVT lines built in rad convert to deg on the wire and parse back to the same rad values."""
    import numpy as np

    q = np.radians([[10, 20, 30, 40, 50, 60], [11, 21, 31, 41, 51, 61]])
    v = np.radians([[1, 2, 3, 4, 5, 6], [0, 0, 0, 0, 0, 0]])
    dt = np.array([0.025, 0.05])
    parsed = parse_script("\r\n".join(pvt_lines(q, v, dt)))
    (block,) = parsed.commands
    assert parsed.errors == [] and np.allclose(block.q, q, atol=1e-8) and np.allclose(block.v, v, atol=1e-8)
    assert np.allclose(block.dt, dt)


def test_pvt_dt_in_milliseconds():
    """With pvt_dt_unit 'ms' segment times go out in ms and are read back in s."""
    import numpy as np

    lines = pvt_lines(np.zeros((1, 6)), np.zeros((1, 6)), np.array([0.04]), dt_unit="ms")
    assert lines[1].endswith(",40.000000)")
    (block,) = parse_script("\r\n".join(lines), dt_unit="ms").commands
    assert block.dt[0] == pytest.approx(0.04)


def test_script_errors_name_lines_and_short_segments_warn():
    """An unknown function is an error on its line; a segment under 25 ms is a warning on its line."""
    import numpy as np

    bad = parse_script("QueueTag(1)\r\nNoSuchThing(3)")
    assert bad.errors == [2]
    short = parse_script("\r\n".join(pvt_lines(np.zeros((1, 6)), np.zeros((1, 6)), np.array([0.01]))))
    assert short.errors == [] and short.warnings == [2]


def test_ptp_line_parses():
    """A PTP("JPP", ...) line parses to the same joint target in rad and speed fraction."""
    import numpy as np

    q = np.radians([1, -2, 3, -4, 5, -6])
    (cmd,) = parse_script(ptp_joint_line(q, 0.1)).commands
    assert np.allclose(cmd.q, q) and cmd.speed_fraction == pytest.approx(0.1)
