"""The emulated TM5-700 controller's motion queue: PTP moves, PVT (cubic Hermite), queue tags, stops.

This is the controller's interpolator: it gives the commanded joints q, v at any time; `emulator_arm`
makes the joints follow them. Times are emulator seconds; joints are rad and rad/s (the listen node
converts from deg at its edge). Like the robot, commands run in order from one queue, and a target
beyond a joint's position or speed limit puts the robot in error instead of moving.

PVT may arrive in pieces: a block that opens PVT mode (`PVTEnter(0)` + points), blocks of points only,
and one that closes it (`PVTExit()`). Points that arrive while the trajectory runs are appended to it, so
the arm does not stop between packets (with `join_points` N > 1, the `packet-join:N` quirk, a packet of
fewer than N points ends at rest and the next starts from there). Stated assumptions (docs/hardware.md, "What the documentation leaves open"):

- **Queue run dry.** When the last queued point is reached while PVT mode is still open, the controller
  brings every joint to rest along its current direction at the stop deceleration, all joints together
  (T = max_j |v_j| / a_j, each joint decelerating at v_j / T), stays in PVT mode, and the next points
  start from where it stopped (at rest).
- **Stops.** A stop (`StopAndClearBuffer()` in any form), the stop coil, a listen-node exit, an error or
  E-stop decelerate the same way (with `stop_decel=None`, the ideal arm, they stop at once) and clear every
  queued packet; `stop(t, current_only=True)` (the `stop0-current-packet` quirk) clears only the packet
  being executed, and the packets after it run on from where the arm came to rest.
"""

from __future__ import annotations

import itertools
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from ..planning.trajectory import quintic_duration

# Emulator error codes (the TM's own codes are not published; these name the cause in the register).
ERR_JOINT_LIMIT = 0x1001
ERR_SPEED_LIMIT = 0x1002
ERR_ESTOP = 0x2001
QUERYABLE_TAGS = 4  # TMSTA 01 knows only the last four tags (docs/hardware.md)


@dataclass
class PvtBlock:
    """Joint PVT points (rad, rad/s) with segment times (s), and whether the block opens/closes PVT mode.

    `PVTEnter(0)`, points, `PVTExit()` in one script is one block that opens and closes; a streamed
    trajectory is an opening block, blocks of points only, and a closing block (which may have no points).
    """

    q: np.ndarray  # (M, 6)
    v: np.ndarray  # (M, 6)
    dt: np.ndarray  # (M,)
    opens: bool = True
    closes: bool = True


@dataclass
class Ptp:
    """A joint point-to-point move at a fraction of the joint speed limits, top speed reached in accel_s."""

    q: np.ndarray  # (6,)
    speed_fraction: float
    accel_s: float = 0.2


@dataclass
class Tag:
    """QueueTag(n): reached when every motion before it has finished."""

    n: int


@dataclass
class ScriptExit:
    """ScriptExit(): leaves the listen node when reached."""


@dataclass
class _Active:
    """The motion being executed: a chain of Hermite segments, and tags reached on the way."""

    kind: str  # "ptp", "pvt" or "stop" (a deceleration to rest)
    knots_t: np.ndarray  # (K+1,) segment boundaries, emulator time
    knots_q: np.ndarray  # (K+1, 6)
    knots_v: np.ndarray  # (K+1, 6)
    open: bool = False  # a PVT chain that later points extend
    marks: list[tuple[float, int]] = field(default_factory=list)  # (time, tag) reached at that time
    packet_ends: list[int] = field(default_factory=list)  # knot index ending each packet of the chain
    joinable: bool = True  # False: its last packet was too short to join the next (packet-join quirk)


def _hermite(t: float, a: _Active) -> tuple[np.ndarray, np.ndarray]:
    """Position and velocity of the chain at time t (cubic Hermite on the segment holding t)."""
    last = len(a.knots_t) - 2
    k = min(max(int(np.searchsorted(a.knots_t, t, side="right")) - 1, 0), last)
    t0, t1 = float(a.knots_t[k]), float(a.knots_t[k + 1])
    h = t1 - t0
    s = min(max((t - t0) / h, 0.0), 1.0)
    s2 = s * s
    s3 = s2 * s
    p0, p1, v0, v1 = a.knots_q[k], a.knots_q[k + 1], a.knots_v[k] * h, a.knots_v[k + 1] * h
    q = (2 * s3 - 3 * s2 + 1) * p0 + (s3 - 2 * s2 + s) * v0 + (3 * s2 - 2 * s3) * p1 + (s3 - s2) * v1
    qd = ((6 * s2 - 6 * s) * (p0 - p1) + (3 * s2 - 4 * s + 1) * v0 + (3 * s2 - 2 * s) * v1) / h
    return q, qd


def _ptp_active(t0: float, q0: np.ndarray, move: Ptp, vmax: np.ndarray) -> _Active:
    """A quintic (rest to rest) joint move: the fastest joint peaks at speed_fraction of its limit, and no
    joint accelerates faster than that top speed over accel_s (TMflow's acceleration time)."""
    dq = np.abs(move.q - q0)
    peak = move.speed_fraction * vmax
    accel = peak / move.accel_s
    # Quintic peaks: speed 15/8 dq/T (planning.trajectory), acceleration 10/sqrt(3) dq/T^2.
    T = max(float(np.max(quintic_duration(dq, peak))), float(np.sqrt(np.max(5.7735 * dq / accel))), 1e-3)
    n = 40
    tau = np.linspace(0.0, 1.0, n + 1)
    u = tau**3 * (10 - 15 * tau + 6 * tau**2)
    du = 30 * tau**2 * (1 - tau) ** 2 / T
    return _Active("ptp", t0 + tau * T, q0 + u[:, None] * (move.q - q0), du[:, None] * (move.q - q0))


@dataclass
class MotionQueue:
    """The controller's commanded joints q, v and its command queue, advanced on the emulator clock."""

    q: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    vmax: np.ndarray
    stop_decel: np.ndarray | None = None  # (6,) [rad/s^2]; None: stops act at once (the ideal arm)
    join_points: int = 1  # a PVT packet of fewer points ends at rest (the packet-join:N quirk)
    v: np.ndarray = field(default_factory=lambda: np.zeros(6))
    queue: deque = field(default_factory=deque)
    active: _Active | None = None
    pvt_mode: bool = False  # PVTEnter reached and PVTExit not yet
    error_code: int = 0
    moving_since: float | None = None  # emulator time of the first motion ever started
    tags: list[list] = field(default_factory=list)  # [n, reached] of the last QUERYABLE_TAGS tags queued
    exit_requested: bool = False
    started: list[tuple[float, str]] = field(default_factory=list)  # (time, "ptp" | "pvt") of each motion
    events: list[tuple[float, str]] = field(default_factory=list)  # queue run dry; drained by the emulator
    cleared_tags: list[int] = field(default_factory=list)  # tags the last stop cleared before they were reached
    t: float = 0.0  # time of the last advance

    # ------------------------------------------------------------------ queries
    def velocity(self, t: float) -> np.ndarray:
        """Commanded joint speeds [rad/s] at time t."""
        if self.active is None or t >= self.active.knots_t[-1]:
            return np.zeros(6)
        return _hermite(t, self.active)[1]

    def tag_state(self, n: int) -> str:
        """TMSTA 01 answer for tag n: 'true' (reached), 'false' (queued, not reached) or 'none' (unknown)."""
        for m, reached in self.tags:
            if m == n:
                return "true" if reached else "false"
        return "none"

    def pvt_ahead_s(self, t: float) -> float:
        """Seconds of PVT motion queued ahead of time t: the rest of the running chain plus queued points."""
        ahead = 0.0
        if self.active is not None and self.active.kind == "pvt":
            ahead = max(float(self.active.knots_t[-1]) - t, 0.0)
        return ahead + sum(float(item.dt.sum()) for item in self.queue if isinstance(item, PvtBlock))

    def pvt_open_after_queue(self) -> bool:
        """Whether PVT mode is open once everything queued so far has run (how the next script is read)."""
        is_open = self.pvt_mode
        for item in self.queue:
            if isinstance(item, PvtBlock):
                is_open = (is_open or item.opens) and not item.closes
        return is_open

    # ------------------------------------------------------------------ commands
    def push(self, item: PvtBlock | Ptp | Tag | ScriptExit) -> None:
        """Queue a command (runs after everything queued before it; PVT points extend a running chain)."""
        if isinstance(item, Tag):
            self.tags = ([e for e in self.tags if e[0] != item.n] + [[item.n, False]])[-QUERYABLE_TAGS:]
        self.queue.append(item)
        self._absorb()

    def advance(self, t: float) -> list[int]:
        """Bring the command to time t; return the queue tags reached on the way."""
        t = max(t, self.t)
        self.t = t
        reached: list[int] = []
        while True:
            if self.active is not None:
                a = self.active
                reached += self._marks_until(min(t, float(a.knots_t[-1])))
                if t < a.knots_t[-1]:
                    self.q, self.v = _hermite(t, a)
                    return reached
                self.q, self.v = a.knots_q[-1].copy(), a.knots_v[-1].copy()
                start = float(a.knots_t[-1])
                self.active = None
                if a.kind == "pvt" and a.open and a.joinable:
                    self.events.append((start, "queue dry: last PVT point reached in PVT mode, decelerating"))
                if self._decelerate(start):
                    continue
            else:
                start = t
            if not self.queue or self.error_code:
                return reached
            item = self.queue.popleft()
            if isinstance(item, Tag):
                reached.append(item.n)
                self._reach(item.n)
            elif isinstance(item, ScriptExit):
                self.exit_requested = True
                return reached  # the node is left here: nothing queued behind the exit runs
            elif isinstance(item, PvtBlock):
                self._start_pvt(item, start)
            else:
                self._start_ptp(item, start)

    def stop(self, t: float, current_only: bool = False) -> None:
        """Stop (decelerating, or at once without stop_decel) and clear the buffer (StopAndClearBuffer).

        current_only: clear only the packet being executed; later packets stay queued and run after the stop.
        """
        self.advance(t)
        later = self._later_packets() if current_only else []
        self.cleared_tags = self._tags_in_flight(later)
        self.queue.clear()
        self.queue.extend(later)
        if not later:
            self.pvt_mode = False
        self.active = None
        self._decelerate(self.t)

    def fault(self, code: int) -> None:
        """Enter the error state: stop as `stop` does, clear the queue, remember the code."""
        self.error_code = code
        self.stop(self.t)

    def set_joints(self, q: np.ndarray) -> None:
        """Free-drive: put the arm at q and forget any motion."""
        self.active = None
        self.queue.clear()
        self.pvt_mode = False
        self.q = np.array(q, dtype=float)
        self.v = np.zeros(6)

    # ------------------------------------------------------------------ internals
    def _later_packets(self) -> list[object]:
        """What follows the packet being executed: the running chain's later packets (with their tags), then the queue."""
        a, out = self.active, []
        if a is not None and a.kind == "pvt":
            ends = [k for k in a.packet_ends if a.knots_t[k] > self.t]
            for k0, k1 in itertools.pairwise(ends):
                sl = slice(k0 + 1, k1 + 1)
                out.append(PvtBlock(a.knots_q[sl].copy(), a.knots_v[sl].copy(), np.diff(a.knots_t[k0:k1 + 1]),
                                    opens=False, closes=False))
                out += [Tag(n) for tm, n in a.marks if abs(tm - float(a.knots_t[k1])) < 1e-12]
            if out and not a.open:
                out.append(PvtBlock(np.zeros((0, 6)), np.zeros((0, 6)), np.zeros(0), opens=False, closes=True))
        return out + list(self.queue)

    def _tags_in_flight(self, kept: list[object]) -> list[int]:
        """Tags a stop clears before they are reached: the running chain's and the queue's, less those kept."""
        pending = [n for _, n in self.active.marks] if self.active is not None else []
        pending += [item.n for item in self.queue if isinstance(item, Tag)]
        keep = {item.n for item in kept if isinstance(item, Tag)}
        return [n for n in pending if n not in keep]

    def _reach(self, n: int) -> None:
        for e in self.tags:
            if e[0] == n:
                e[1] = True

    def _marks_until(self, t: float) -> list[int]:
        a = self.active
        due = [n for tm, n in a.marks if tm <= t]
        a.marks = [(tm, n) for tm, n in a.marks if tm > t]
        for n in due:
            self._reach(n)
        return due

    def _absorb(self) -> None:
        """Merge queued points and tags into a running open PVT chain (seamless streaming)."""
        a = self.active
        while a is not None and a.kind == "pvt" and a.open and a.joinable and self.queue:
            item = self.queue[0]
            if isinstance(item, Tag):
                a.marks.append((float(a.knots_t[-1]), item.n))
            elif isinstance(item, PvtBlock) and not item.opens:
                if len(item.dt) and not self._points_ok(item):
                    return
                a.knots_t = np.concatenate([a.knots_t, a.knots_t[-1] + np.cumsum(item.dt)])
                a.knots_q = np.vstack([a.knots_q, item.q])
                a.knots_v = np.vstack([a.knots_v, item.v])
                if len(item.dt):
                    self._end_packet(a, len(item.dt))
                if item.closes:
                    a.open = self.pvt_mode = False
            else:
                return
            self.queue.popleft()

    def _start_pvt(self, item: PvtBlock, t0: float) -> None:
        self.pvt_mode = self.pvt_mode or item.opens
        if len(item.dt):
            if not self._points_ok(item):
                return
            knots_t = t0 + np.concatenate([[0.0], np.cumsum(item.dt)])
            # From rest: a chain starts after idling, a PTP or a stop, all of which end at rest.
            self.active = _Active("pvt", knots_t, np.vstack([self.q, item.q]), np.vstack([np.zeros(6), item.v]))
            self._end_packet(self.active, len(item.dt))
            self._began(t0, "pvt")
        if item.closes:
            self.pvt_mode = False
        elif self.active is not None:
            self.active.open = True
            self._absorb()

    def _end_packet(self, a: _Active, points: int) -> None:
        """A packet's points are in the chain: remember where it ends; a short one ends at rest (packet-join)."""
        a.packet_ends.append(len(a.knots_t) - 1)
        if points < self.join_points:
            a.knots_v[-1] = 0.0
            a.joinable = False

    def _start_ptp(self, item: Ptp, t0: float) -> None:
        if self._inside(item.q[None, :]):
            self.active = _ptp_active(t0, self.q.copy(), item, self.vmax)
            self._began(t0, "ptp")

    def _began(self, t0: float, kind: str) -> None:
        self.started.append((t0, kind))
        if self.moving_since is None:
            self.moving_since = t0

    def _decelerate(self, t0: float) -> bool:
        """Start a synchronised stop ramp from the current command; False if already at rest or stops are instant."""
        if self.stop_decel is None or not np.any(self.v):
            self.v = np.zeros(6)
            return False
        T = float(np.max(np.abs(self.v) / self.stop_decel))
        # Constant deceleration v/T on every joint: the cubic Hermite of these end values is that parabola.
        self.active = _Active("stop", np.array([t0, t0 + T]), np.vstack([self.q, self.q + 0.5 * T * self.v]),
                              np.vstack([self.v, np.zeros(6)]))
        return True

    def _points_ok(self, item: PvtBlock) -> bool:
        return self._inside(item.q) and not self._too_fast(item.v)

    def _inside(self, q: np.ndarray) -> bool:
        if np.any(q < self.lower) or np.any(q > self.upper):
            self.fault(ERR_JOINT_LIMIT)
            return False
        return True

    def _too_fast(self, v: np.ndarray) -> bool:
        if np.any(np.abs(v) > self.vmax * (1.0 + 1e-6)):
            self.fault(ERR_SPEED_LIMIT)
            return True
        return False
