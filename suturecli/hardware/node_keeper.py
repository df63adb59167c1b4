"""The listen node fed and watched in every phase of a run (docs/hardware.md "Keeping the node fed").

The node's data timeout is the dead man for a dead control PC, so it must never expire while the PC is
alive: from the connection to the end of the run the node gets a packet it counts as data every
`HEARTBEAT_S`. The supervised loops (approach, docking waits, path) do that themselves, between their
Modbus round trips; the keeper thread fills the gaps a slow round trip leaves only while the loop holds
its lease (it fed the node within `LOOP_LEASE_S`), so a stalled loop still lets the node time out. Where
the run's own thread blocks (connect, checks, the prompt, the stop) the keeper feeds the node and also
watches it: the node leaving, re-entering or falling silent, an E-stop or a robot error interrupts the
run's thread (SIGUSR1 raising `KeeperBreach`) within one period.
"""

from __future__ import annotations

import contextlib
import signal
import threading
import time
from collections.abc import Iterator
from typing import TYPE_CHECKING

from ..errors import HardwareError
from .helper_thread import HelperThread
from .supervisor import Breach, Supervisor
from .tm_listen import ListenNodeLeft, TmListenClient

if TYPE_CHECKING:
    from .tm_state import TmStateClient

HEARTBEAT_S = 0.02  # a packet the node counts as data at least this often; 5 of them fit its 0.1 s timeout
STALLED_S = 5 * HEARTBEAT_S  # this PC sent the node no data for this long: it stalled (the node's 0.1 s timeout)
LOOP_LEASE_S = 0.2  # a supervised loop that has not fed the node for this long is stalled: the keeper stops too


class KeeperBreach(Exception):
    """Raised in the run's thread when the keeper saw a breach while that thread was blocked."""


def node_breach(listen: TmListenClient, entries: int, silence_s: float, tmsta_counts: bool) -> Breach | None:
    """What the listen node tells after a poll: left (TMSTA 00 false), re-entered (an entry message since
    `entries`; named a stall of this PC when it once sent the node no data for STALLED_S), or silent for more
    than silence_s since a packet went unanswered. What has arrived is read first: a reply that came while this
    PC was stalled is not the robot's silence."""
    listen.poll(0.0)
    for answer in listen.take_status():
        if answer.startswith("00,false"):
            return Breach("project_stopped", f"robot left its listen node ({listen.endpoint} TMSTA 00 false)")
    if listen.node_entries != entries:
        gap = listen.longest_silence_s(tmsta_counts)
        why = f"this PC once sent it no data for {gap * 1e3:.0f} ms: the control PC stalled" \
            if gap >= STALLED_S else "its data timeout?"
        return Breach("project_stopped", f"the listen node {listen.endpoint} was left and re-entered ({why}): the "
                                         f"queued motion is gone")
    silent = listen.unanswered_s()
    if silent > silence_s:
        return Breach("link", f"listen node {listen.endpoint} silent for {silent * 1e3:.0f} ms")
    return None


class NodeKeeper(HelperThread):
    """A helper thread that keeps the node fed all run long and, while `watching`, supervises it."""

    def __init__(self, listen: TmListenClient, tmsta_counts: bool, silence_s: float) -> None:
        super().__init__("listen-keeper")
        self.listen = listen
        self.tmsta_counts = tmsta_counts
        self.silence_s = silence_s
        self.state: TmStateClient | None = None  # the robot's Modbus state, once connected
        self.entries = listen.node_entries
        self.breach: Breach | None = None
        self._feeding = False
        self._suspended = False  # a supervised loop feeds the node itself (so that a stalled loop starves it)
        self.loop_fed_at = 0.0  # when the supervised loop last fed the node (its lease)
        self._watch = False
        self._cycle = threading.Lock()
        self._main = threading.main_thread().ident

    @contextlib.contextmanager
    def feeding(self) -> Iterator[None]:
        """Keep the node fed (no watching) while the run's thread does something else with the links."""
        with self._cycle:
            previous, self._feeding = self._feeding, True
        try:
            yield
        finally:
            with self._cycle:
                self._feeding = previous

    @contextlib.contextmanager
    def suspended(self) -> Iterator[None]:
        """No feeding by the keeper while a supervised loop runs: the loop feeds, and if it stalls the node's
        data timeout must be free to stop the arm."""
        with self._cycle:
            self._suspended = True
        try:
            yield
        finally:
            with self._cycle:
                self._suspended = False

    @contextlib.contextmanager
    def watching(self) -> Iterator[None]:
        """Feed and supervise while the run's thread blocks; a breach raises KeeperBreach in that thread."""
        in_main = threading.current_thread() is threading.main_thread()
        previous = signal.signal(signal.SIGUSR1, _raise_breach) if in_main else None
        with self._cycle:
            self.entries = self.listen.node_entries
            self._feeding = self._watch = True
            self._interrupt = in_main
        try:
            yield
            self._raise_if_breached()
        finally:
            with self._cycle:  # after this no signal is sent: the keeper checks _watch under the same lock
                self._feeding = self._watch = False
            if in_main:
                signal.signal(signal.SIGUSR1, previous)

    def _raise_if_breached(self) -> None:
        if self.breach is not None:
            raise KeeperBreach(self.breach.detail)

    def _run(self) -> None:
        while not self._stop.wait(HEARTBEAT_S):
            with self._cycle:
                if self._feeding and (not self._suspended or time.monotonic() - self.loop_fed_at < LOOP_LEASE_S):
                    self._beat()

    def _beat(self) -> None:
        try:
            self.listen.keep_fed(HEARTBEAT_S, self.tmsta_counts)
            if not self._watch:
                return
            breach = node_breach(self.listen, self.entries, self.silence_s, self.tmsta_counts)
            if breach is None and self.state is not None:
                breach = Supervisor.status_breach(self.state.read_status())
        except ListenNodeLeft as exc:
            breach = Breach("project_stopped", f"robot left its listen node ({exc})")
        except HardwareError as exc:
            breach = Breach("link", str(exc)) if self._watch else None
            self._feeding = self._watch  # a dead socket cannot be fed; watching, the breach says so
        if breach is not None and self._watch:
            self.breach, self._watch = breach, False
            if self._interrupt and self._main is not None:
                signal.pthread_kill(self._main, signal.SIGUSR1)


def _raise_breach(signum: int, frame: object) -> None:
    raise KeeperBreach("the listen keeper saw a breach")
