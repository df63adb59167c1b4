"""What `suture commission` found: the keys of commission.json, whether the dead-man stop holds, and what
each finding means for `suture run`."""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any


@dataclass(frozen=True)
class Commissioning:
    """The measurements (commission.json holds exactly these keys, in this order, and `ok`).

    None: not measurable on this controller (e.g. no data timeout within 3 s, so nothing to time).
    """

    tmsta_keeps_node_alive: bool | None
    data_timeout_s: float | None
    node_exit_stops_motion: bool | None
    node_exit_stop_s: float | None
    stop_clear_all_option: int | None
    stop_reply_s: float | None
    tag_push: bool
    stale_tags_after_stop: bool
    min_points_per_packet: int | None
    status_block_read: bool

    @property
    def ok(self) -> bool:
        """The dead-man stop works: the node has a data timeout, and leaving the node stops queued motion."""
        return bool(self.data_timeout_s) and self.node_exit_stops_motion is True

    def to_json(self) -> dict[str, Any]:
        """commission.json: the measurements and `ok`."""
        return {**asdict(self), "ok": self.ok}


def meanings(c: Commissioning) -> list[tuple[str, str, str]]:
    """(key, value shown, what it means for `suture run`) for every key of commission.json."""

    def show(v: object, unit: str = "") -> str:
        if v is None:
            return "null"
        if isinstance(v, bool):
            return "true" if v else "false"
        return f"{v:g}{unit}" if isinstance(v, float) else str(v)

    d = c.data_timeout_s
    return [
        ("tmsta_keeps_node_alive", show(c.tmsta_keeps_node_alive),
         "status queries keep the node alive" if c.tmsta_keeps_node_alive else
         "only TMSCT packets count as data: keep-alives must be scripts" if c.tmsta_keeps_node_alive is False
         else "no data timeout to keep alive"),
        ("data_timeout_s", show(d, " s"),
         f"{d * 1e3:.0f} ms of silence leaves the node: the run must send more often" if d else
         "no data timeout within 3 s: a dead PC would not stop the arm (set Data Timeout in TMflow)"),
        ("node_exit_stops_motion", show(c.node_exit_stops_motion),
         "leaving the node stops queued motion: the dead man works" if c.node_exit_stops_motion else
         "queued motion runs on after the node is left: no dead-man stop, do not run" if
         c.node_exit_stops_motion is False else "not measured (no data timeout)"),
        ("node_exit_stop_s", show(c.node_exit_stop_s, " s"),
         "from the last packet to the arm at rest when the PC goes silent"),
        ("stop_clear_all_option", show(c.stop_clear_all_option),
         f"StopAndClearBuffer({c.stop_clear_all_option}) clears every queued packet" if
         c.stop_clear_all_option is not None else "no option cleared every packet: stops must end the project"),
        ("stop_reply_s", show(c.stop_reply_s, " s"), "a stop's reply takes this long: wait longer before the coil"),
        ("tag_push", show(c.tag_push),
         "reached tags are pushed" if c.tag_push else "tags are not pushed: the run must poll TMSTA 01"),
        ("stale_tags_after_stop", show(c.stale_tags_after_stop),
         "a stopped motion's tags come back as done: tags must be unique per motion" if c.stale_tags_after_stop
         else "a stopped motion's tags stay not done"),
        ("min_points_per_packet", show(c.min_points_per_packet),
         f"packets of {c.min_points_per_packet} PVT points or more roll on without rest" if c.min_points_per_packet
         else "the arm rests between packets of up to 16 points: stream in larger packets"),
        ("status_block_read", show(c.status_block_read),
         "status inputs may be read in one block" if c.status_block_read else "read the status inputs one by one"),
        ("ok", show(c.ok), "the dead-man stop works on this controller" if c.ok else
         "the dead-man stop does not work: no run in a phantom or a patient"),
    ]
