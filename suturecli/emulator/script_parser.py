"""The emulated controller's TMscript parser: one TMSCT script into motion-queue commands, with CPERR lines.

Joint values cross this edge in deg and deg/s (docs/hardware.md); the queue works in rad. Every form of
`StopAndClearBuffer` acts at once: the plain `StopAndClearBuffer()` is what the vendor's driver sends to
abort a running PVT trajectory, and options 0, 1, 2 (ClearCurrentPacket, ClearAndExitCurrent,
ClearAllPacket) are priority forms (docs/hardware.md).
"""

from __future__ import annotations

import math
import re
from typing import NamedTuple

import numpy as np

from .motion_queue import Ptp, PvtBlock, ScriptExit, Tag

_CALL = re.compile(r"^\s*([A-Za-z_][A-Za-z0-9_]*)\s*\((.*)\)\s*;?\s*$")
# A variable declared with a literal: TMflow runs such lines at once, outside the motion queue (docs/hardware.md
# "Keeping the node fed"), so they are taken in and out of PVT mode and change nothing here.
_DECLARATION = re.compile(r"^\s*(int|float|double|bool|string)\s+[A-Za-z_][A-Za-z0-9_]*\s*=\s*[-+0-9.eE]+\s*$")
_NOOPS = {"ChangeBase", "ChangeTCP", "ChangeLoad", "Pause", "Resume"}

class ParsedScript(NamedTuple):
    """Commands of one TMSCT script, the lines (1-based) in error, the lines with warnings."""

    commands: list[object]
    priority: list[str]  # "stop" (plain), "stop0" / "stop1" / "stop2" (with the option), "exit": act at once
    errors: list[int]
    warnings: list[int]
    pvt_open: bool = False  # PVT mode still open after this script (a streamed trajectory continues)


def _split_args(text: str) -> list[str]:
    args, depth, cur, quoted = [], 0, [], False
    for ch in text:
        if ch == '"':
            quoted = not quoted
        if ch == "," and depth == 0 and not quoted:
            args.append("".join(cur).strip())
            cur = []
            continue
        depth += (ch == "(") - (ch == ")")
        cur.append(ch)
    if cur or args:
        args.append("".join(cur).strip())
    return args


def _numbers(args: list[str]) -> list[float] | None:
    try:
        vals = [float(a) for a in args]
    except ValueError:
        return None
    return vals if all(math.isfinite(v) for v in vals) else None


class _Parser:
    """Reads a script line by line; PVT mode may be open on entry (streamed PVT) and stay open on exit."""

    def __init__(self, dt_unit: str, min_segment_s: float, pvt_open: bool) -> None:
        self.dt_scale = 1e-3 if dt_unit == "ms" else 1.0
        self.min_segment_s = min_segment_s
        self.out = ParsedScript([], [], [], [])
        self.pvt_open = pvt_open
        self.points: list[list[float]] = []
        self.opens = False  # this script's PVTEnter opened the block being collected

    def line(self, no: int, text: str) -> None:
        if not text.strip() or _DECLARATION.match(text):
            return
        m = _CALL.match(text)
        if m is None:
            self.out.errors.append(no)
            return
        name, args = m.group(1), _split_args(m.group(2))
        handler = getattr(self, f"_{name}", None)
        if handler is None and name in _NOOPS and not self.pvt_open:
            return
        if self.pvt_open and name not in _IN_PVT:
            handler = None  # PVT mode takes points, PVTExit, tags and the priority stops only (assumption)
        if handler is None or handler(no, args) is False:
            self.out.errors.append(no)

    def flush(self, closes: bool) -> None:
        """Emit the points collected so far as one block (also a bare PVTEnter or PVTExit)."""
        if self.points or self.opens or closes:
            a = np.array(self.points, dtype=float).reshape(-1, 13)
            self.out.commands.append(
                PvtBlock(np.radians(a[:, :6]), np.radians(a[:, 6:12]), a[:, 12] * self.dt_scale, self.opens, closes)
            )
        self.points, self.opens = [], False

    def _PVTEnter(self, no: int, args: list[str]) -> bool:
        if args != ["0"] or self.pvt_open:
            return False  # only joint PVT is emulated
        self.pvt_open = self.opens = True
        return True

    def _PVTPoint(self, no: int, args: list[str]) -> bool:
        vals = _numbers(args)
        if not self.pvt_open or vals is None or len(vals) != 13 or vals[12] * self.dt_scale <= 0.0:
            return False
        if vals[12] * self.dt_scale < self.min_segment_s - 1e-9:
            self.out.warnings.append(no)
        self.points.append(vals)
        return True

    def _PVTExit(self, no: int, args: list[str]) -> bool:
        if not self.pvt_open or args not in ([], [""]):
            return False
        self.flush(closes=True)
        self.pvt_open = False
        return True

    def _QueueTag(self, no: int, args: list[str]) -> bool:
        vals = _numbers(args)
        if vals is None or len(vals) not in (1, 2) or vals[0] != int(vals[0]) or not 1 <= vals[0] <= 15:
            return False
        if self.pvt_open:
            self.flush(closes=False)  # the tag comes after the points before it
        self.out.commands.append(Tag(int(vals[0])))
        return True

    def _PTP(self, no: int, args: list[str]) -> bool:
        if len(args) != 11 or args[0] != '"JPP"' or args[10] not in ("true", "false"):
            return False
        vals = _numbers(args[1:10])
        if vals is None or not 0 < vals[6] <= 100 or not vals[7] > 0:
            return False
        self.out.commands.append(Ptp(np.radians(np.array(vals[:6])), vals[6] / 100.0, vals[7] / 1000.0))
        return True

    def _StopAndClearBuffer(self, no: int, args: list[str]) -> bool:
        """Acts at once in every form: `()` and the options 0, 1, 2."""
        if args in ([], [""]):
            self.out.priority.append("stop")
        elif len(args) == 1 and args[0] in ("0", "1", "2"):
            self.out.priority.append("stop" + args[0])
        else:
            return False
        return True

    def _ScriptExit(self, no: int, args: list[str]) -> bool:
        """`ScriptExit(0)` acts at once (a priority command); `ScriptExit()` is queued behind the motion sent."""
        if args == ["0"]:
            self.out.priority.append("exit")
        elif args in ([], [""]) and not self.pvt_open:
            self.out.commands.append(ScriptExit())
        else:
            return False
        return True


_IN_PVT = {"PVTPoint", "PVTExit", "QueueTag", "StopAndClearBuffer", "ScriptExit"}


def parse_script(script: str, dt_unit: str = "s", min_segment_s: float = 0.025, pvt_open: bool = False) -> ParsedScript:
    """Parse a TMSCT script (lines joined by CR LF) into emulator commands.

    `pvt_open`: PVT mode is open when the script arrives (an earlier script's `PVTEnter(0)` without
    `PVTExit()`), so it may hold only `PVTPoint` lines; the result says whether it is still open after.
    """
    p = _Parser(dt_unit, min_segment_s, pvt_open)
    lines = script.replace("\r\n", "\n").split("\n")
    for no, text in enumerate(lines, start=1):
        p.line(no, text)
    if p.pvt_open:
        p.flush(closes=False)
    return p.out._replace(pvt_open=p.pvt_open)
