"""Client of the TMflow listen node: TMSCT scripts, TMSTA queries, queue-tag pushes, CPERR replies.

One socket, used from one thread. Everything the robot sends is parsed by LEN (framing.py) and
sorted: replies to our scripts by ID, TMSTA answers, unasked queue-tag pushes and entry messages, CPERR.
Nothing depends on being greeted: a robot already in its Listen node says nothing until asked, so
`connect` asks (TMSTA 00); an entry message may come at any time (the node was left and entered again).
Any failure is a HardwareError naming host:port and the packet.
"""

from __future__ import annotations

import random
import select
import socket
import threading
import time
from typing import NamedTuple

from ..errors import HardwareError
from .framing import CPERR_NOT_LISTEN, CPERR_TEXT, BadPacket, PacketParser, encode_packet
from .tm_script import KEEPALIVE, STOP_PRIORITY

ENTRY_ID = "0"  # the ID of the node's entry message; our scripts use 1..9999
STATE_PERIODS = 2.5  # TMSTA 00 this many keep-alive periods apart when TMSCT feeds the node
TAGS = range(1, 16)  # QueueTag numbers the controller takes (docs/hardware.md "Queue tags")


class ListenNodeLeft(HardwareError):
    """The robot answered CPERR F1: its project is not in the Listen node (left it, or never reached it)."""


class ScriptReply(NamedTuple):
    """The robot's answer to one TMSCT script: OK (queued) or ERROR, with the line numbers it names."""

    ok: bool
    lines: tuple[int, ...]


def parse_tmsct_reply(data: str) -> tuple[str, ScriptReply | None, str]:
    """Split TMSCT DATA `ID,OK[;L..]` / `ID,ERROR;L..` into (id, reply or None, text)."""
    sid, _, rest = data.partition(",")
    word, _, tail = rest.partition(";")
    if word not in ("OK", "ERROR"):
        return sid, None, rest  # e.g. the node's entry message (ID 0)
    lines = tuple(int(x) for x in tail.split(";") if x.strip().isdigit())
    return sid, ScriptReply(word == "OK", lines), rest


class TmListenClient:
    """Talks to the listen node at host:port (default 5890)."""

    def __init__(self, host: str, port: int = 5890, timeout_s: float = 1.0) -> None:
        self.host, self.port, self.timeout_s = host, port, timeout_s
        self._sock: socket.socket | None = None
        self._parser = PacketParser()
        self._replies: dict[str, ScriptReply] = {}
        self._status: list[str] = []
        self.tags_reached: set[int] = set()  # every tag the robot reported, whatever its motion
        self.tags_awaited: set[int] = set()  # tags whose motion was sent and not yet reported
        self.tags_done: set[int] = set()  # awaited tags reported since their motion was sent
        self.stale_tags: list[int] = []  # reports of tags not awaited (ignored: a cleared motion's, or foreign)
        self._next_tag = random.SystemRandom().choice(TAGS)  # a fresh tag sequence on every connection
        self._keepalive_ids: set[str] = set()
        self._lock = threading.RLock()  # a keep-alive thread may send or poll while the run's thread waits
        self.last_tmsct = 0.0  # when the last TMSCT went out (the packets the node surely counts as data)
        self.longest_script_gap_s = 0.0  # longest time between two TMSCT packets sent
        self._unanswered_since: float | None = None  # first send after the robot last spoke
        self.packets_sent = 0
        self.last_sent = 0.0
        self.longest_gap_s = 0.0  # longest time between two packets sent (the node's data timeout must exceed it)
        self.node_message: str | None = None
        self.node_entries = 0  # entry messages seen: one mid-run means the node was left and its queue cleared
        self._errors: list[str] = []
        self._next_id = 1
        self.last_rx = 0.0
        self.last_heartbeat = 0.0
        self._closed = False
        self._good = False  # a well-formed packet has arrived (bad ones after that are not a wrong port)

    @property
    def endpoint(self) -> str:
        return f"{self.host}:{self.port}"

    def _fail(self, what: str) -> HardwareError:
        return HardwareError(f"TM listen node {self.endpoint}: {what}")

    def connect(self, check_listen: bool = True) -> None:
        """Connect and (unless told not to) check with TMSTA 00 that the robot sits in its listen node."""
        try:
            self._sock = socket.create_connection((self.host, self.port), timeout=self.timeout_s)
        except ConnectionRefusedError:
            raise self._fail("connection refused (is the project running in a Listen node?)") from None
        except TimeoutError:
            raise self._fail(f"no connection within {self.timeout_s:g} s (host unreachable?)") from None
        except OSError as exc:
            raise self._fail(f"cannot connect ({exc.strerror or exc})") from None
        self._sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self._sock.setblocking(False)
        if check_listen and not self.in_listen_mode():
            raise self._fail("robot is not in its listen node (TMSTA 00 answered false)")

    def close(self) -> None:
        """Close the socket."""
        if self._sock is not None:
            self._sock.close()
            self._sock = None

    # ------------------------------------------------------------------ I/O
    def _send(self, header: str, data: str) -> None:
        with self._lock:
            if self._sock is None:
                raise self._fail("not connected")
            packet = encode_packet(header, data)
            try:
                self._sock.setblocking(True)
                self._sock.settimeout(self.timeout_s)
                self._sock.sendall(packet)
            except OSError as exc:
                raise self._fail(f"send failed ({exc.strerror or exc})") from None
            finally:
                if self._sock is not None:
                    self._sock.setblocking(False)
            now = time.monotonic()
            if self.packets_sent:
                self.longest_gap_s = max(self.longest_gap_s, now - self.last_sent)
            self.last_sent = now
            self.packets_sent += 1
            if header == "TMSCT":
                if self.last_tmsct:
                    self.longest_script_gap_s = max(self.longest_script_gap_s, now - self.last_tmsct)
                self.last_tmsct = now
            if self._unanswered_since is None:
                self._unanswered_since = now

    def longest_silence_s(self, tmsta_counts: bool) -> float:
        """The longest time the node went without a packet it counts as data, up to now [s]: any packet when
        TMSTA keeps it alive, else TMSCT only."""
        last, longest = (self.last_sent, self.longest_gap_s) if tmsta_counts else \
            (self.last_tmsct, self.longest_script_gap_s)
        return max(longest, time.monotonic() - last) if last else longest

    def unanswered_s(self) -> float:
        """How long the robot has said nothing since we sent a packet [s] (0 if it answered everything)."""
        since = self._unanswered_since
        return 0.0 if since is None else max(time.monotonic() - since, 0.0)

    def poll(self, wait_s: float = 0.0) -> None:
        """Read what has arrived (waiting up to wait_s for the first bytes); raise on CPERR, bad packets, EOF.

        A close that arrives behind good data is raised on the next call, so the data is not lost.
        """
        with self._lock:
            self._poll(wait_s)

    def _poll(self, wait_s: float) -> None:
        if self._sock is None:
            raise self._fail("not connected")
        if self._closed:
            raise self._fail("connection closed by the robot")
        timeout, got_data = wait_s, False
        while True:
            try:
                readable, _, _ = select.select([self._sock], [], [], timeout)
            except (OSError, ValueError) as exc:
                raise self._fail(f"socket error ({exc})") from None
            if not readable:
                break
            try:
                chunk = self._sock.recv(65536)
            except BlockingIOError:
                break
            except OSError as exc:
                raise self._fail(f"connection lost ({exc.strerror or exc})") from None
            if not chunk:
                self._closed = True
                if not got_data:  # nothing came before the close
                    raise self._fail("connection closed by the robot")
                break
            self.last_rx = time.monotonic()
            self._unanswered_since = None
            for item in self._parser.feed(chunk):
                self._dispatch(item)
            timeout, got_data = 0.0, True  # drain what is already here, then return
        if self._errors:
            text = self._errors.pop(0)
            if text.upper().startswith(f"CPERR {CPERR_NOT_LISTEN}"):
                raise ListenNodeLeft(f"TM listen node {self.endpoint}: {text}")
            raise self._fail(text)

    def _dispatch(self, item: object) -> None:
        if isinstance(item, BadPacket):
            shown = item.raw[:60].decode("ascii", "replace").strip()
            hint = "" if self._good else " (wrong protocol on the port?)"
            self._errors.append(f"bad packet from the robot: {item.reason} in {shown!r}{hint}")
            return
        header, data = item  # type: ignore[misc]
        self._good = True
        if header == "CPERR":
            code = data.strip().upper()  # robots send hex codes in either case (F1, f1)
            text = CPERR_TEXT.get(code, "unknown code")
            if code == CPERR_NOT_LISTEN:
                self._errors.append(f"CPERR {data}: {text} (start the project and let it reach the Listen node)")
            else:
                self._errors.append(f"CPERR {data}: {text} in a packet we sent")
        elif header == "TMSCT":
            sid, reply, text = parse_tmsct_reply(data)
            if sid == ENTRY_ID or reply is None:
                # The node's entry message: unasked, whenever the project (re-)enters the Listen node.
                self.node_message = data.partition(",")[2]
                self.node_entries += 1
            elif sid in self._keepalive_ids:
                self._keepalive_ids.discard(sid)
                if not reply.ok:
                    self._errors.append(f"keep-alive script {KEEPALIVE!r} rejected (ERROR): this controller does "
                                        f"not take it; see docs/hardware.md \"Keeping the node fed\"")
            else:
                self._replies[sid] = reply
        elif header == "TMSTA":
            parts = data.split(",")
            if len(parts) >= 3 and parts[0] == "01" and parts[2] == "true" and parts[1].isdigit():
                self._tag_done(int(parts[1]))
            self._status.append(data)

    def _tag_done(self, n: int) -> None:
        # Only a tag whose motion we sent counts: a report of any other (a motion cleared by a stop, or a
        # number reused from an earlier run) is ignored (docs/hardware.md "Queue tags").
        self.tags_reached.add(n)
        if n in self.tags_awaited:
            self.tags_awaited.discard(n)
            self.tags_done.add(n)
        else:
            self.stale_tags.append(n)

    def new_tag(self) -> int:
        """A queue tag for the next motion: the next of 1..15 not awaited, never the last one handed out."""
        with self._lock:
            for _ in TAGS:
                n = self._next_tag
                self._next_tag = n % len(TAGS) + 1
                if n not in self.tags_awaited:
                    break
            self.tags_done.discard(n)
            return n

    def expect_tag(self, n: int) -> None:
        """Tag n's motion is about to be sent: from now on a report of n means that motion is done."""
        with self._lock:
            self.tags_done.discard(n)
            self.tags_awaited.add(n)

    def ask_tag(self, n: int) -> None:
        """TMSTA 01,NN without waiting: a `true` answer counts as the push (for controllers that do not push)."""
        self._send("TMSTA", f"01,{n:02d}")

    def _await(self, have: object, what: str, timeout_s: float | None = None) -> None:
        deadline = time.monotonic() + (timeout_s if timeout_s is not None else self.timeout_s)
        while not have():  # type: ignore[operator]
            left = deadline - time.monotonic()
            if left <= 0.0:
                hint = "" if self._good else " (wrong protocol on the port?)"
                raise self._fail(f"no {what} within {timeout_s or self.timeout_s:g} s{hint}")
            self.poll(min(left, 0.05))

    # ------------------------------------------------------------------ requests
    def query_status(self, data: str) -> str:
        """Send TMSTA DATA and return the answer's DATA: the same subcommand and, for 01, the same tag (a tag
        reached meanwhile is pushed as "01,NN,true" too, and must not pass for the answer about another)."""
        key = data + ","
        self._status = [s for s in self._status if not s.startswith(key)]
        self._send("TMSTA", data)
        self._await(lambda: any(s.startswith(key) for s in self._status), f"TMSTA {data} answer")
        answer = next(s for s in self._status if s.startswith(key))
        self._status.remove(answer)
        return answer

    def in_listen_mode(self) -> bool:
        """TMSTA 00: whether the project sits in its listen node."""
        return self.query_status("00").split(",")[1:2] == ["true"]

    def query_tag(self, n: int) -> str:
        """TMSTA 01,NN: 'true' (reached), 'false' (not yet) or 'none' (unknown)."""
        parts = self.query_status(f"01,{n:02d}").split(",")
        return parts[2] if len(parts) > 2 else "none"

    def send_heartbeat(self) -> None:
        """Ask TMSTA 00 without waiting; `poll` collects the answer (a link check during motion)."""
        self._send("TMSTA", "00")

    def send_keepalive(self) -> None:
        """A TMSCT script that changes nothing (docs/hardware.md "Keeping the node fed"), without waiting.

        Its reply is dropped when it comes; an ERROR reply is raised by the next `poll`.
        """
        self.post_script([KEEPALIVE], keepalive=True)

    def keep_fed(self, period_s: float, tmsta_counts: bool) -> None:
        """Cheap to call often: a keep-alive TMSCT when no script went out for period_s (unless TMSTA alone
        keeps the node alive), and TMSTA 00 for the node's state every period_s when it is the feed, every
        STATE_PERIODS periods otherwise (an exit also shows as an entry message or CPERR F1)."""
        now = time.monotonic()
        if now - self.last_heartbeat >= period_s * (1 if tmsta_counts else STATE_PERIODS):
            self.send_heartbeat()
            self.last_heartbeat = now
        if not tmsta_counts and now - self.last_tmsct >= period_s:
            self.send_keepalive()

    def take_status(self) -> list[str]:
        """TMSTA answers and pushes received since the last call."""
        out, self._status = self._status, []
        return out

    def send_script(self, lines: list[str], wait: bool = True, timeout_s: float | None = None) -> ScriptReply | None:
        """Send lines as one TMSCT script; with wait, return the reply and raise on ERROR."""
        sid = self.post_script(lines)
        if not wait:
            return None
        self._await(lambda: sid in self._replies, f"TMSCT {sid} reply", timeout_s)
        return self.check_reply(sid, lines)

    def post_script(self, lines: list[str], keepalive: bool = False) -> str:
        """Send lines as one TMSCT script without waiting; returns its ID (see check_reply)."""
        with self._lock:
            sid = str(self._next_id)
            self._next_id = self._next_id % 9999 + 1
            if keepalive:
                self._keepalive_ids.add(sid)  # before sending: another thread may read the reply at once
            self._send("TMSCT", sid + "," + "\r\n".join(lines))
            return sid

    def check_reply(self, sid: str, lines: list[str]) -> ScriptReply | None:
        """The reply to script `sid` if it has arrived (None if not yet); raises naming the lines on ERROR."""
        reply = self._replies.pop(sid, None)
        if reply is not None and not reply.ok:
            bad = [f"line {n}: {lines[n - 1][:60]!r}" for n in reply.lines if 0 < n <= len(lines)]
            raise self._fail(f"script {sid} rejected (ERROR; {', '.join(bad) or 'no line given'})")
        return reply

    def send_stop(self, timeout_s: float, script: str = STOP_PRIORITY) -> str:
        """Send a stop script and wait briefly for its reply: 'ok', 'error' or 'none'.

        Never raises: a stop must go on to its fallbacks whatever this socket does.
        """
        return self.await_stop(self.start_stop(script), timeout_s)

    def start_stop(self, script: str = STOP_PRIORITY) -> str | None:
        """Send a stop script (e.g. `StopAndClearBuffer(0)`) without waiting; its ID, or None if it could not go."""
        try:
            return self.post_script([script])
        except HardwareError:
            return None

    def await_stop(self, sid: str | None, timeout_s: float) -> str:
        """Wait up to timeout_s for the reply to the stop `sid`: 'ok', 'error' or 'none' (never raises)."""
        if sid is None:
            return "none"
        deadline = time.monotonic() + timeout_s
        try:
            while sid not in self._replies and time.monotonic() < deadline:
                self.poll(max(min(deadline - time.monotonic(), 0.01), 0.0))
        except HardwareError:
            return "none"
        reply = self._replies.pop(sid, None)
        return "none" if reply is None else ("ok" if reply.ok else "error")
