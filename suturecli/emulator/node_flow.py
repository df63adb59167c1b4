"""The project flow around the emulated controller's Listen node: packets, the data timeout, exits and
re-entry, queue-tag pushes (a mixin of `controller.EmulatedController`, whose state it reads and writes).

The data timeout is wall-clock silence: `data_timeout_s` of wall time is `speed` x as much emulator time,
and time the emulator itself did not run (a loaded PC) is not counted as the client's silence.
"""

from __future__ import annotations

import math
import threading
from typing import Any

from .listen_node import NODE_MESSAGE

STALL_S = 0.02  # wall-clock gap between two state updates that means the emulator itself was not running


class NodeFlow:
    """Listen-node state of the emulated controller (its attributes are set by EmulatedController.__init__)."""

    listen_mode: bool
    quirks: Any
    motion: Any
    drives: list[Any]
    events: list[tuple[float, str]]
    speed: float
    data_timeout_s: float
    table: Any
    _lock: Any
    _sim_t: float
    _last_packet_s: float | None
    _reenter: bool
    _posts: list[tuple[str, str]]
    _updated_at: float
    _node: Any
    _loop: Any
    _thread: Any
    now: Any  # EmulatedController.now, _update
    _update: Any

    def set_listen(self, listening: bool) -> None:
        """Put the robot's project in (True) or out of (False) its listen node."""
        with self._lock:
            self._reenter = False
            if listening and not self.listen_mode:
                self._enter_node(self._sim_t)
            elif not listening:
                self.listen_mode = False
        self._flush_posts()

    def on_packet(self, header: str) -> None:
        """A packet (`header`: TMSCT, TMSTA, or "" for a bad one) arrived at the listen node: the data timeout
        starts over (with the status-no-keepalive quirk, only for TMSCT)."""
        self._update()
        with self._lock:
            if self.listen_mode and (header == "TMSCT" or not self.quirks.status_no_keepalive):
                self._last_packet_s = self.now()

    def exit_node(self, why: str) -> None:
        """Leave the listen node by its fail path now (ScriptExit(0)): stop, then the flow loops back."""
        with self._lock:
            if not self.quirks.exit_keeps_motion:
                self.motion.stop(self._sim_t)
            self._leave_node(why)

    def took_motion(self) -> None:
        """A script queued motion: with the stale-tags quirk, the tags the last stop cleared are reported done."""
        with self._lock:
            stale, self.motion.cleared_tags = self.motion.cleared_tags, []
            if self.quirks.stale_tags and stale:
                for n in stale:
                    self.motion._reach(n)
                self._reached(stale)
                self.events.append((self._sim_t, f"stale tags reported done: {stale}"))
        self._flush_posts()

    def _leave_node(self, why: str) -> None:
        self.listen_mode = False
        self._reenter = True
        self._last_packet_s = None
        self.events.append((self._sim_t, f"listen node left: {why}"))

    def _enter_node(self, t: float) -> None:
        self.listen_mode = True
        self._last_packet_s = None
        self.events.append((t, "listen node entered"))
        self._posts.append(("TMSCT", f"0,{NODE_MESSAGE}"))

    def _flush_posts(self) -> None:
        """Send queued pushes (entry message, tags) to the clients, on the server thread."""
        with self._lock:
            posts, self._posts = self._posts, []
        if not posts or self._loop is None:
            return
        if threading.current_thread() is self._thread:
            for header, data in posts:
                self._node.broadcast(header, data)
        else:
            for header, data in posts:
                self._loop.call_soon_threadsafe(self._node.broadcast, header, data)

    def _forgive_stall(self, t: float) -> None:
        """Time the emulator itself did not run (a loaded PC) is not the client's silence: the data timeout
        and the watchdogs count from where they would have been had it kept running (a real controller does)."""
        gap = t - self._updated_at
        self._updated_at = t
        if gap > STALL_S * self.speed:
            if self._last_packet_s is not None:
                self._last_packet_s += gap
            for d in self.drives:
                d.last_command_s += gap

    def _data_deadline(self) -> float:
        """Emulator time the listen node's data timeout runs out (inf: off, or no packet since entering).

        The timeout is wall-clock silence: data_timeout_s of wall time is speed x as much emulator time.
        """
        if not self.listen_mode or self._last_packet_s is None or self.data_timeout_s <= 0.0:
            return math.inf
        return self._last_packet_s + self.data_timeout_s * self.speed

    def _flow(self, t: float) -> None:
        """The project flow around the Listen node: leave on a queued ScriptExit, loop back in once at rest."""
        if self.motion.exit_requested:
            self.motion.exit_requested = False
            if not self.quirks.exit_keeps_motion:  # what was queued behind the exit goes with the node
                self.motion.queue.clear()
                self.motion.pvt_mode = False
            self._leave_node("ScriptExit()")
        if self._reenter and self.motion.active is None and self.table.project_running and not self.table.estop:
            self._reenter = False
            self._enter_node(t)

    def _reached(self, tags: list[int]) -> None:
        if not self.quirks.no_tag_push:  # with no-tag-push only TMSTA 01 queries tell
            self._posts += [("TMSTA", f"01,{n:02d},true") for n in tags]

