"""What `suture run` assumes about the TM controller: the robot file's `tm.commissioned` block, or safe defaults.

`suture commission --write` measures, on the controller itself, what its documentation leaves open
(docs/hardware.md "What the documentation leaves open") and records it under `tm.commissioned`. Without
that block the client assumes the least it can: TMSTA does not keep the listen node alive (TMSCT
keep-alive scripts are sent), no tag is pushed (TMSTA 01 is polled), stale tags may be reported after a
stop (every motion gets a fresh tag), no StopAndClearBuffer option is known to clear every packet (the
priority and the plain form are both sent), discrete inputs are read one at a time, and the controller's
join of separate PVT packets is trusted from `run.min_points_per_packet` points on. Two things cannot be
made safe by the client and are only measured by commissioning: that leaving the node stops the queued
motion, and the fewest points per packet the arm joins without coming to rest beyond that default.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class CommissionedSettings:
    """The controller facts `suture run` relies on (commissioned=False: the safe defaults)."""

    commissioned: bool = False
    date: str | None = None
    tmsta_keeps_node_alive: bool = False
    data_timeout_s: float | None = None
    node_exit_stops_motion: bool = True  # assumed: the dead-man design rests on it (commissioning checks it)
    node_exit_stop_s: float | None = None
    stop_clear_all_option: int | None = None  # StopAndClearBuffer(k) known to clear every packet, None: unknown
    stop_reply_s: float | None = None
    tag_push: bool = False
    stale_tags_after_stop: bool = True
    min_points_per_packet: int = 1  # the task's run.min_points_per_packet applies on top
    status_block_read: bool = False
    ok: bool = True

    def summary(self) -> dict[str, Any]:
        """The keys summary.json records: `commissioned` and, when true, the commission date."""
        out: dict[str, Any] = {"commissioned": self.commissioned}
        if self.commissioned:
            out["commissioned_date"] = self.date
        return out


_KEYS = ("tmsta_keeps_node_alive", "data_timeout_s", "node_exit_stops_motion", "node_exit_stop_s",
         "stop_clear_all_option", "stop_reply_s", "tag_push", "stale_tags_after_stop", "min_points_per_packet",
         "status_block_read", "ok")


def commissioned_settings(tm_section: Any) -> CommissionedSettings:
    """The robot file's `tm.commissioned` block (a model or a mapping) as settings; defaults when absent."""
    block = getattr(tm_section, "commissioned", None)
    if block is None:
        return CommissionedSettings()
    get = block.get if isinstance(block, dict) else (lambda key, default=None: getattr(block, key, default))
    values = {key: get(key) for key in _KEYS if get(key) is not None}  # a null keeps the safe default
    date = get("date")
    values["min_points_per_packet"] = max(1, int(values.get("min_points_per_packet", 1)))
    return CommissionedSettings(commissioned=True, date=None if date is None else str(date), **values)


def not_commissioned_note() -> str:
    """The line `suture run` prints when the robot file has no `tm.commissioned` block."""
    return ("robot not commissioned (no tm.commissioned in the robot file): using the safe defaults; run "
            "`suture commission` on the controller before any run in a phantom")
