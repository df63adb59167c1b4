"""Bounded look-ahead PVT streaming: never more than `run.lookahead_s` of arm motion queued (docs/method.md
"Dead man", docs/hardware.md "Streaming").

The controller executes PVT points on its own clock from a queue. Sending a whole trajectory at once
leaves the arm driving to the end of it if the control PC dies; sending point by point makes the arm
stutter (users of the vendor's driver report about 15 Hz). So the trajectory goes out in packets of
several points as the measured progress confirms the arm is following: the first packet opens PVT mode
with the first `lookahead_s` of points, each later packet tops the queue up to `lookahead_s` ahead of the
measured plan time once at least `min_points` fit, and the last closes PVT mode and queues the completion
tag. If the queue ever holds less than `dry_margin_s` (the PC fell behind), the run is stopped
deliberately rather than letting the arm run dry mid-throw.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ..errors import TaskError
from .program import RunProgram
from .tm_script import PVT_ENTER, PVT_EXIT, pvt_point_lines, queue_tag_line

DRY_MARGIN_SEGMENTS = 3  # stop when fewer segments than this are queued ahead of the arm


class Piece(NamedTuple):
    """Script lines to send and the plan time the queue reaches once they are executed."""

    lines: list[str]
    until_s: float


class PvtStreamer:
    """Cuts a RunProgram's PVT points into look-ahead pieces."""

    def __init__(self, program: RunProgram, lookahead_s: float, min_segment_s: float, dt_unit: str,
                 end_tag: int, min_points: int = 1) -> None:
        self.p = program
        self.lookahead_s = float(lookahead_s)
        self.dt_unit = dt_unit
        self.end_tag = end_tag
        self.min_points = int(min_points)
        self.sent = 0  # PVT points sent so far
        self.closed = False  # PVTExit and the end tag sent
        self.segment_s = float(min_segment_s)
        self.dry_margin_s = DRY_MARGIN_SEGMENTS * float(min_segment_s)
        self.packet_points: list[int] = []  # PVT points of each packet sent
        seg = float(np.max(program.pvt_dt)) if len(program.pvt_dt) else float(min_segment_s)
        if self.min_points * seg > self.lookahead_s - self.dry_margin_s + 1e-9:
            raise TaskError(
                f"run.min_points_per_packet: {self.min_points} points of {seg * 1e3:.1f} ms do not fit "
                f"run.lookahead_s {self.lookahead_s:g} s less the {self.dry_margin_s * 1e3:.0f} ms kept queued; "
                f"lower it or raise run.lookahead_s")

    @property
    def sent_until_s(self) -> float:
        """Plan time of the last point sent (0 before the first)."""
        return float(self.p.pvt_t[self.sent - 1]) if self.sent else 0.0

    def _points(self, upto: int) -> list[str]:
        a, b = self.sent, upto
        self.sent = upto
        self.packet_points.append(b - a)
        return pvt_point_lines(self.p.pvt_q[a:b], self.p.pvt_qd[a:b], self.p.pvt_dt[a:b], self.dt_unit)

    def _upto(self, s: float) -> int:
        # every point due by s + lookahead, and at least one more than already sent
        return max(int(np.searchsorted(self.p.pvt_t, s + self.lookahead_s + 1e-9, side="right")), self.sent + 1)

    def first(self) -> Piece:
        """PVTEnter(0) and the first look-ahead of points (the arm is at the plan's start)."""
        lines = [PVT_ENTER, *self._points(min(self._upto(0.0), len(self.p.pvt_t)))]
        return Piece(lines + self._close_if_done(), self.sent_until_s)

    def next(self, s: float) -> Piece | None:
        """The points due to keep `lookahead_s` queued ahead of measured plan time s, or None if none are due."""
        if self.closed:
            return None
        upto = min(self._upto(s), len(self.p.pvt_t))
        if self.p.pvt_t[upto - 1] > s + self.lookahead_s + 1e-9:  # the next point would exceed the bound
            return None
        if upto - self.sent < self.min_points and upto < len(self.p.pvt_t):  # wait until a packet's worth fits
            return None
        return Piece(self._points(upto) + self._close_if_done(), self.sent_until_s)

    def _close_if_done(self) -> list[str]:
        if self.sent < len(self.p.pvt_t) or self.closed:
            return []
        self.closed = True
        return [PVT_EXIT, queue_tag_line(self.end_tag)]

    def queued_ahead_s(self, s: float) -> float:
        """Seconds of planned motion sent but not yet reached by measured plan time s."""
        return self.sent_until_s - s

    def running_dry(self, s: float) -> bool:
        """Fewer than DRY_MARGIN_SEGMENTS segments queued while points remain to be sent."""
        return not self.closed and self.queued_ahead_s(s) < self.dry_margin_s
