"""The emulator's TMflow listen node: answers TMSCT, TMSTA and bad packets (CPERR) as the robot does.

The node greets nobody on connecting: its entry message goes out when the project flow enters the node,
to the clients connected at that moment (the emulator posts it). Every packet received restarts the
node's data timeout (the emulator keeps the clock; with the status-no-keepalive quirk only TMSCT does).
With the slow-stop-reply:S quirk the reply to a script holding a stop goes out S wall-clock seconds late.
"""

from __future__ import annotations

import asyncio
from typing import Any

from ..hardware.framing import (
    CPERR_DATA,
    CPERR_HEADER,
    CPERR_NOT_LISTEN,
    BadPacket,
    Packet,
    PacketParser,
    encode_packet,
)
from .motion_queue import Ptp, PvtBlock
from .script_parser import parse_script

NODE_MESSAGE = "Listen1"


class ListenNode:
    """Connections of the listen node and the answers it gives; `emu` holds the robot state."""

    def __init__(self, emu: Any) -> None:
        self.emu = emu
        self.writers: set[asyncio.StreamWriter] = set()

    def close_all(self) -> None:
        """Close every client connection (shutdown, or the `drop` fault)."""
        for w in list(self.writers):
            w.close()

    def send(self, w: asyncio.StreamWriter, header: str, data: str) -> None:
        if not w.is_closing():
            w.write(encode_packet(header, data, corrupt=self.emu.garble))

    def broadcast(self, header: str, data: str) -> None:
        for w in list(self.writers):
            self.send(w, header, data)

    async def serve(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        self.writers.add(writer)
        parser = PacketParser()
        try:
            while True:
                chunk = await reader.read(65536)
                if not chunk:
                    break
                for item in parser.feed(chunk):
                    self.emu.on_packet(item.header if isinstance(item, Packet) else "")
                    self._answer(writer, item)
                await writer.drain()
        except (ConnectionError, OSError):
            pass
        finally:
            self.writers.discard(writer)
            writer.close()

    def _answer(self, w: asyncio.StreamWriter, item: Packet | BadPacket) -> None:
        if isinstance(item, BadPacket):
            self.send(w, "CPERR", item.code)
        elif item.header == "TMSCT":
            self._answer_tmsct(w, item.data)
        elif item.header == "TMSTA":
            self._answer_tmsta(w, item.data)
        else:
            self.send(w, "CPERR", CPERR_HEADER)

    def _answer_tmsct(self, w: asyncio.StreamWriter, data: str) -> None:
        emu = self.emu
        sid, sep, script = data.partition(",")
        if not sep or not sid.isalnum():
            self.send(w, "CPERR", CPERR_DATA)
            return
        if not emu.listen_mode:
            emu.events.append((emu.now(), "script refused: not in the listen node (CPERR F1)"))
            self.send(w, "CPERR", CPERR_NOT_LISTEN)
            return
        tm = emu.robot.config.tm
        emu._update()
        with emu._lock:
            parsed = parse_script(script, tm.pvt_dt_unit, tm.min_segment_s, emu.motion.pvt_open_after_queue())
            stops = [p for p in parsed.priority if p.startswith("stop")]
            if not parsed.errors:
                for stop in stops:
                    emu._stop_motion(f"stop (StopAndClearBuffer({stop[4:]}), at once)", stop[4:])
                if "exit" in parsed.priority:
                    emu.exit_node("ScriptExit(0)")
                else:
                    for cmd in parsed.commands:
                        emu.motion.push(cmd)
        if parsed.errors:
            self.send(w, "TMSCT", f"{sid},ERROR;" + ";".join(str(n) for n in parsed.errors))
            return
        warn = (";" + ";".join(str(n) for n in parsed.warnings)) if parsed.warnings else ""
        late = emu.quirks.slow_stop_reply_s if stops else 0.0
        if late > 0.0:
            asyncio.get_running_loop().call_later(late, self.send, w, "TMSCT", f"{sid},OK{warn}")
        else:
            self.send(w, "TMSCT", f"{sid},OK{warn}")  # the reply precedes any tag this script reaches
        if any(isinstance(c, Ptp) or (isinstance(c, PvtBlock) and len(c.dt)) for c in parsed.commands):
            emu.took_motion()
        emu._update()  # start a motion now rather than at the next tick
        if parsed.commands:
            emu._after_script()

    def _answer_tmsta(self, w: asyncio.StreamWriter, data: str) -> None:
        parts = data.split(",")
        if parts == ["00"]:
            self.send(w, "TMSTA", f"00,true,{NODE_MESSAGE}" if self.emu.listen_mode else "00,false,")
        elif len(parts) == 2 and parts[0] == "01" and len(parts[1]) == 2 and parts[1].isdigit():
            with self.emu._lock:
                state = self.emu.motion.tag_state(int(parts[1]))
            self.send(w, "TMSTA", f"01,{parts[1]},{state}")
        else:
            self.send(w, "CPERR", CPERR_DATA)
