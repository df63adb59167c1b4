"""The mutable state of one run: its links, log, supervisor, what it last measured, and how the listen node
and the wrist's drives are kept fed between the loop's Modbus round trips."""

from __future__ import annotations

import contextlib
import functools
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from ..files.writers import RowWriter
from ..model.kinematics import Kinematics
from ..planning.body import BodyMonitor
from .commissioning import CommissionedSettings
from .links import Links
from .node_keeper import HEARTBEAT_S
from .program import RunProgram
from .servo import Coupling
from .streamer import PvtStreamer
from .supervisor import Supervisor
from .wrist_feed import WristFeed

if TYPE_CHECKING:
    from ..planning.planner import Plan


@dataclass
class RunState:
    """Mutable state of one run, used by the loop's thread (the wrist feed keeps its own): its links, log,
    supervisor and what it last measured."""

    plan: Plan
    program: RunProgram
    links: Links
    log: RowWriter
    kin: Kinematics
    coupling: Coupling
    supervisor: Supervisor
    monitor: BodyMonitor
    settings: CommissionedSettings = field(default_factory=CommissionedSettings)
    entries: int = 0  # listen-node entry messages seen when the run took over the links
    t0: float = field(default_factory=time.monotonic)
    last_regs: list[int] | None = None
    last_change: float = 0.0
    moved: bool = False
    rows: list[tuple] = field(default_factory=list)
    last_q: np.ndarray | None = None  # joints q1..q8 at the last sample [rad]
    pvt_open: bool = False  # a PVT trajectory is being streamed (PVTEnter sent, PVTExit not yet executed)
    streamer: PvtStreamer | None = None
    keeper: Any = None  # the NodeKeeper feeding the node between the loops
    last_discs: np.ndarray | None = None  # discs measured at the last sample [rad]
    last_discs_t: float = 0.0  # run time they were read [s]
    disc_target: np.ndarray | None = None  # last disc command: held by the wrist feed while the loop waits
    wrist_feed: WristFeed | None = None  # while it runs, the disc targets go through it (wrist_feed.py)

    @functools.cached_property
    def plan_t(self) -> np.ndarray:
        """The plan's sample times from its start [s] (the progress tracker's and the feed's axis)."""
        return self.plan.t - self.plan.t[0]

    def now(self) -> float:
        return time.monotonic() - self.t0

    def command_discs(self, target: np.ndarray) -> None:
        """Give the discs their target: the wrist feed holds it while it runs (the loops), otherwise it is
        written once."""
        self.disc_target = np.asarray(target, dtype=float)
        if self.wrist_feed is not None:
            self.wrist_feed.hold(self.disc_target)
        else:
            self.links.servo.write_targets(target)

    def feed_drives(self) -> None:
        """Between the loop's Modbus round trips: renew the wrist feed's lease (a loaded PC can take tens of ms
        per round trip; a PC that stops running renews nothing, so the drives' watchdog still holds the wrist of
        a dead or stalled control PC) and raise what its writes met."""
        if self.wrist_feed is not None:
            self.wrist_feed.check()
            self.wrist_feed.renew()

    @contextlib.contextmanager
    def wrist_fed(self) -> Iterator[WristFeed]:
        """The wrist feed running for the block (the approach and the path); stopped, with nothing more written,
        when the block ends, so that a stop's hold of the drives is the last word."""
        feed = WristFeed(self.links.servo, self.now, self.plan_t, self.program.discs)
        if self.disc_target is not None:
            feed.hold(self.disc_target)
        self.wrist_feed = feed
        feed.start()
        try:
            yield feed
        finally:
            feed.close()
            self.wrist_feed = None
            if feed.sent is not None:
                self.disc_target = feed.sent

    @contextlib.contextmanager
    def loop_feeds(self) -> Iterator[None]:
        """The loop inside feeds the listen node itself; the keeper holds off meanwhile."""
        with self.keeper.suspended() if self.keeper is not None else contextlib.nullcontext():
            yield

    def feed(self) -> None:
        """Keep the listen node fed between the loop's blocking reads and writes (a no-op until it is due)."""
        self.links.listen.keep_fed(HEARTBEAT_S, self.settings.tmsta_keeps_node_alive)
        if self.keeper is not None:
            self.keeper.loop_fed_at = time.monotonic()

    @property
    def silence_s(self) -> float:
        """The robot may leave our packets unanswered this long before the link counts as lost [s]."""
        return max(self.supervisor.limits.feedback_age_s, 5 * HEARTBEAT_S)
