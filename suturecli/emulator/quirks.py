"""Controller behaviours the TM documentation leaves open (`suture emulate --quirk NAME`), one switch each.

The emulator's default is what the vendor's driver relies on; each quirk is the other reading of one
undocumented point, so `suture commission` and `suture run` can be tried against both. Sources of every
choice: docs/hardware.md "Emulator quirks".
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..errors import TaskError

# name -> what its value is ("" for a switch without one)
QUIRKS: dict[str, str] = {
    "status-no-keepalive": "",  # TMSTA packets do not restart the node's data timeout (only TMSCT does)
    "stop0-current-packet": "",  # StopAndClearBuffer(0) clears only the packet being executed
    "no-tag-push": "",  # reached queue tags are never pushed; TMSTA 01 still answers
    "stale-tags": "",  # after a stop, the cleared motion's tags are reported done when the next motion comes
    "slow-stop-reply": "S",  # replies to stop scripts come S seconds late (the stop acts at once)
    "packet-join": "N",  # a packet of fewer than N PVT points is not joined to the next: the arm rests at its end
    "status-block-refused": "",  # a Modbus read of more than one discrete input gets exception 2
    "data-timeout": "S",  # the node's data timeout is S seconds, whatever the robot file says
    "exit-keeps-motion": "",  # leaving the listen node does not stop queued motion
}


@dataclass(frozen=True)
class Quirks:
    """The quirks an emulated controller has (all off: the default controller)."""

    status_no_keepalive: bool = False
    stop0_current_packet: bool = False
    no_tag_push: bool = False
    stale_tags: bool = False
    slow_stop_reply_s: float = 0.0
    packet_join_points: int = 1  # 1: every packet joins the next
    status_block_refused: bool = False
    data_timeout_s: float | None = None  # None: the robot file's tm.listen_data_timeout_s
    exit_keeps_motion: bool = False

    @property
    def names(self) -> list[str]:
        """The quirks as `--quirk` spells them (for the start-up line and logs)."""
        out = [n for n, on in (("status-no-keepalive", self.status_no_keepalive),
                                ("stop0-current-packet", self.stop0_current_packet),
                                ("no-tag-push", self.no_tag_push), ("stale-tags", self.stale_tags)) if on]
        if self.slow_stop_reply_s > 0.0:
            out.append(f"slow-stop-reply:{self.slow_stop_reply_s:g}")
        if self.packet_join_points > 1:
            out.append(f"packet-join:{self.packet_join_points}")
        if self.status_block_refused:
            out.append("status-block-refused")
        if self.data_timeout_s is not None:
            out.append(f"data-timeout:{self.data_timeout_s:g}")
        if self.exit_keeps_motion:
            out.append("exit-keeps-motion")
        return out


def _usage() -> str:
    return ", ".join(n + (f":{v}" if v else "") for n, v in QUIRKS.items())


def _seconds(text: str, spec: str, low: float, high: float) -> float:
    try:
        value = float(text)
    except ValueError:
        raise TaskError(f"--quirk: {text!r} in {spec!r} is not a number of seconds") from None
    if not (math.isfinite(value) and low <= value <= high):
        raise TaskError(f"--quirk: {spec!r}: the seconds must be in {low:g}..{high:g}")
    return value


def parse_quirks(specs: list[str] | tuple[str, ...]) -> Quirks:
    """Quirks from `--quirk` texts such as `no-tag-push` or `slow-stop-reply:0.2`; a bad one is a TaskError."""
    fields: dict[str, object] = {}
    for spec in specs:
        name, colon, value = spec.strip().partition(":")
        if name not in QUIRKS:
            raise TaskError(f"--quirk: {spec!r} is not a quirk; one of {_usage()}")
        if bool(colon) != bool(QUIRKS[name]):
            form = f"{name}:{QUIRKS[name]}" if QUIRKS[name] else f"{name} (no value)"
            raise TaskError(f"--quirk: {spec!r} must be written {form}")
        if colon and not value:
            raise TaskError(f"--quirk: {spec!r} needs a value after ':' ({name}:{QUIRKS[name]})")
        if name == "slow-stop-reply":
            fields["slow_stop_reply_s"] = _seconds(value, spec, 0.0, 10.0)
        elif name == "data-timeout":
            fields["data_timeout_s"] = _seconds(value, spec, 0.0, 60.0)
        elif name == "packet-join":
            if not value.isdigit() or not 1 <= int(value) <= 1000:
                raise TaskError(f"--quirk: {spec!r}: N must be a whole number of points in 1..1000")
            fields["packet_join_points"] = int(value)
        else:
            fields[name.replace("-", "_")] = True
    return Quirks(**fields)  # type: ignore[arg-type]
