"""TM packet framing `$HEADER,LEN,DATA,*CS\\r\\n` (docs/hardware.md), shared by client and emulator.

LEN is the UTF-8 byte length of DATA; CS is the XOR of every byte after `$` up to and including the
comma before `*`, as two hex digits (either case accepted, upper case sent). DATA may hold commas and
CR LF, so packets are cut by LEN, never by splitting, and one TCP read may hold several packets or
part of one.
"""

from __future__ import annotations

import re
from typing import NamedTuple

HEADERS = ("TMSCT", "TMSTA", "CPERR", "TMSVR")
MAX_DATA_BYTES = 1 << 20  # a whole 1 kHz trajectory of PVT points is well under this
_PREFIX = re.compile(rb"\$([A-Za-z0-9]{1,16}),(\d{1,8}),")

# CPERR codes a robot answers a bad packet with.
CPERR_PACKET = "01"
CPERR_CHECKSUM = "02"
CPERR_HEADER = "03"
CPERR_DATA = "04"
CPERR_NOT_LISTEN = "F1"
CPERR_TEXT = {
    CPERR_PACKET: "packet error",
    CPERR_CHECKSUM: "checksum error",
    CPERR_HEADER: "header error",
    CPERR_DATA: "data error",
    CPERR_NOT_LISTEN: "robot not in its listen node",
}


class Packet(NamedTuple):
    """One well-formed packet: its header and DATA text."""

    header: str
    data: str


class BadPacket(NamedTuple):
    """A malformed packet: the CPERR code a robot would answer, a reason and the raw bytes."""

    code: str
    reason: str
    raw: bytes


def checksum(body: bytes) -> int:
    """XOR of the bytes between `$` and `*` (both excluded)."""
    cs = 0
    for b in body:
        cs ^= b
    return cs


def encode_packet(header: str, data: str, corrupt: bool = False) -> bytes:
    """Frame DATA under HEADER with an upper-case checksum (`corrupt` flips it, for fault injection)."""
    payload = data.encode("utf-8")
    body = f"{header},{len(payload)},".encode("ascii") + payload + b","
    cs = checksum(body) ^ (0xFF if corrupt else 0)
    return b"$" + body + f"*{cs:02X}\r\n".encode("ascii")


class PacketParser:
    """Incremental parser: feed raw bytes, get whole packets (and bad ones) back in order."""

    def __init__(self) -> None:
        self._buf = bytearray()

    @property
    def pending(self) -> int:
        """Bytes held back waiting for the rest of a packet."""
        return len(self._buf)

    def feed(self, chunk: bytes) -> list[Packet | BadPacket]:
        """Add bytes; return every packet they complete."""
        self._buf.extend(chunk)
        out: list[Packet | BadPacket] = []
        while True:
            item = self._next()
            if item is None:
                return out
            out.append(item)

    def _skip_to_dollar(self) -> bytes:
        i = self._buf.find(b"$", 1)
        cut = len(self._buf) if i < 0 else i
        raw = bytes(self._buf[:cut])
        del self._buf[:cut]
        return raw

    def _next(self) -> Packet | BadPacket | None:
        if not self._buf:
            return None
        if self._buf[0:1] != b"$":
            raw = self._skip_to_dollar() if b"$" in self._buf else self._take_line()
            if raw is None:
                return None
            return BadPacket(CPERR_PACKET, "bytes outside a packet", raw)
        m = _PREFIX.match(self._buf)
        if m is None:
            return self._bad_prefix()
        header = m.group(1).decode("ascii")
        length = int(m.group(2))
        if length > MAX_DATA_BYTES:
            return BadPacket(CPERR_PACKET, f"length {length} too large", self._skip_to_dollar())
        start = m.end()
        end = start + length  # DATA, then ",*CS\r\n"
        if len(self._buf) < end + 6:
            return None
        raw = bytes(self._buf[: end + 6])
        tail = raw[end:]
        if tail[0:2] != b",*" or tail[4:6] != b"\r\n":
            return BadPacket(CPERR_PACKET, "length does not match the data", self._skip_to_dollar())
        del self._buf[: end + 6]
        try:
            sent = int(tail[2:4].decode("ascii"), 16)
        except ValueError:
            return BadPacket(CPERR_CHECKSUM, f"checksum {tail[2:4]!r} is not hex", raw)
        body = raw[1 : end + 1]
        if sent != checksum(body):
            return BadPacket(CPERR_CHECKSUM, f"checksum {sent:02X}, expected {checksum(body):02X}", raw)
        if header not in HEADERS:
            return BadPacket(CPERR_HEADER, f"unknown header {header!r}", raw)
        try:
            data = raw[start:end].decode("utf-8")
        except UnicodeDecodeError:
            return BadPacket(CPERR_DATA, "data is not UTF-8", raw)
        return Packet(header, data)

    def _take_line(self) -> bytes | None:
        i = self._buf.find(b"\n")
        if i < 0:
            if len(self._buf) > 4096:  # garbage without a line end: drop it rather than grow forever
                raw = bytes(self._buf)
                self._buf.clear()
                return raw
            return None
        raw = bytes(self._buf[: i + 1])
        del self._buf[: i + 1]
        return raw

    def _bad_prefix(self) -> BadPacket | None:
        # Wait while the prefix could still complete; the longest legal one is `$` + 16 + `,` + 8 + `,`.
        head = bytes(self._buf[:28])
        if re.fullmatch(rb"\$[A-Za-z0-9]{0,16}(,\d{0,8})?", head) and len(head) < 28:
            return None
        return BadPacket(CPERR_PACKET, "malformed header or length", self._skip_to_dollar())
