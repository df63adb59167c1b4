"""The emulated TM5-700 motion queue: PTP joint moves, PVT segments (cubic Hermite), queue tags, stops.

Times are emulator seconds; joints are rad and rad/s (the listen node converts from deg at its edge).
Like the robot, commands run in order from one queue, and a target beyond a joint's position or speed
limit puts the robot in error instead of moving.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

import numpy as np

# Emulator error codes (the TM's own codes are not published; these name the cause in the register).
ERR_JOINT_LIMIT = 0x1001
ERR_SPEED_LIMIT = 0x1002
ERR_ESTOP = 0x2001


@dataclass
class PvtBlock:
    """A joint PVT trajectory: absolute points (rad), velocities (rad/s) and segment times (s)."""

    q: np.ndarray  # (M, 6)
    v: np.ndarray  # (M, 6)
    dt: np.ndarray  # (M,)


@dataclass
class Ptp:
    """A joint point-to-point move at a fraction of the joint speed limits."""

    q: np.ndarray  # (6,)
    speed_fraction: float


@dataclass
class Tag:
    """QueueTag(n): reached when every motion before it has finished."""

    n: int


@dataclass
class ScriptExit:
    """ScriptExit(): leaves the listen node when reached."""


@dataclass
class QueuedStop:
    """StopAndClearBuffer() without the priority argument: clears the queue when reached."""


@dataclass
class _Active:
    """The motion being executed: a chain of Hermite segments starting at t0."""

    t0: float
    knots_t: np.ndarray  # (K+1,) segment boundaries, emulator time
    knots_q: np.ndarray  # (K+1, 6)
    knots_v: np.ndarray  # (K+1, 6)


def _hermite(t: float, a: _Active) -> tuple[np.ndarray, np.ndarray]:
    k = int(np.clip(np.searchsorted(a.knots_t, t, side="right") - 1, 0, len(a.knots_t) - 2))
    h = a.knots_t[k + 1] - a.knots_t[k]
    s = float(np.clip((t - a.knots_t[k]) / h, 0.0, 1.0))
    p0, p1, v0, v1 = a.knots_q[k], a.knots_q[k + 1], a.knots_v[k] * h, a.knots_v[k + 1] * h
    h00, h10, h01, h11 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s, -2 * s**3 + 3 * s**2, s**3 - s**2
    q = h00 * p0 + h10 * v0 + h01 * p1 + h11 * v1
    d00, d10, d01, d11 = 6 * s**2 - 6 * s, 3 * s**2 - 4 * s + 1, -6 * s**2 + 6 * s, 3 * s**2 - 2 * s
    qd = (d00 * p0 + d10 * v0 + d01 * p1 + d11 * v1) / h
    return q, qd


def _ptp_active(t0: float, q0: np.ndarray, move: Ptp, vmax: np.ndarray) -> _Active:
    """A quintic (rest to rest) joint move whose fastest joint peaks at speed_fraction of its limit."""
    dq = move.q - q0
    peak = move.speed_fraction * vmax
    T = max(float(np.max(1.875 * np.abs(dq) / peak)), 1e-3)  # quintic peak speed = 15/8 * mean speed
    n = 40
    tau = np.linspace(0.0, 1.0, n + 1)
    u = tau**3 * (10 - 15 * tau + 6 * tau**2)
    du = 30 * tau**2 * (1 - tau) ** 2 / T
    return _Active(t0, t0 + tau * T, q0 + u[:, None] * dq, du[:, None] * dq)


@dataclass
class MotionQueue:
    """Joint state of the emulated arm and its command queue, advanced on the emulator clock."""

    q: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    vmax: np.ndarray
    queue: deque = field(default_factory=deque)
    active: _Active | None = None
    error_code: int = 0
    moving_since: float | None = None  # emulator time of the first motion ever started
    tags_reached: list[int] = field(default_factory=list)
    tags_queued: list[int] = field(default_factory=list)
    exit_requested: bool = False
    started: list[tuple[float, str]] = field(default_factory=list)  # (time, "ptp" | "pvt") of each motion

    def velocity(self, t: float) -> np.ndarray:
        """Joint speeds [rad/s] at time t."""
        if self.active is None or t >= self.active.knots_t[-1]:
            return np.zeros(6)
        return _hermite(t, self.active)[1]

    def push(self, item: PvtBlock | Ptp | Tag | ScriptExit | QueuedStop) -> None:
        """Queue a command (runs after everything queued before it)."""
        if isinstance(item, Tag):
            self.tags_queued = ([n for n in self.tags_queued if n != item.n] + [item.n])[-4:]
            self.tags_reached = [n for n in self.tags_reached if n != item.n]
        self.queue.append(item)

    def advance(self, t: float) -> list[int]:
        """Bring the state to time t; return the queue tags reached on the way."""
        reached: list[int] = []
        while True:
            if self.active is not None:
                if t < self.active.knots_t[-1]:
                    self.q = _hermite(t, self.active)[0]
                    return reached
                self.q = self.active.knots_q[-1].copy()
                start = float(self.active.knots_t[-1])
                self.active = None
            else:
                start = t
            if not self.queue or self.error_code:
                return reached
            item = self.queue.popleft()
            if isinstance(item, Tag):
                reached.append(item.n)
                self.tags_reached = (self.tags_reached + [item.n])[-4:]
            elif isinstance(item, ScriptExit):
                self.exit_requested = True
            elif isinstance(item, QueuedStop):
                self.queue.clear()
            else:
                self._start(item, start)

    def _start(self, item: PvtBlock | Ptp, t0: float) -> None:
        if isinstance(item, Ptp):
            if not self._inside(item.q[None, :]):
                return
            self.active = _ptp_active(t0, self.q.copy(), item, self.vmax)
        else:
            if not self._inside(item.q) or self._too_fast(item.v):
                return
            knots_t = t0 + np.concatenate([[0.0], np.cumsum(item.dt)])
            self.active = _Active(t0, knots_t, np.vstack([self.q, item.q]), np.vstack([np.zeros(6), item.v]))
        self.started.append((t0, "ptp" if isinstance(item, Ptp) else "pvt"))
        if self.moving_since is None:
            self.moving_since = t0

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

    def stop(self, t: float) -> None:
        """Stop at once where the arm is now and clear the buffer (StopAndClearBuffer)."""
        self.advance(t)
        self.active = None
        self.queue.clear()

    def fault(self, code: int) -> None:
        """Enter the error state: stop, clear the queue, remember the code."""
        self.error_code = code
        self.active = None
        self.queue.clear()

    def set_joints(self, q: np.ndarray) -> None:
        """Free-drive: put the arm at q and forget any motion."""
        self.active = None
        self.queue.clear()
        self.q = np.array(q, dtype=float)
