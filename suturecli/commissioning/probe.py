"""The commissioning probe: the listen node and the TM's Modbus table, small joint-6 moves and what they did.

Every move is joint 6 alone (it rolls the instrument about its own shaft), a few degrees at `ROLL_SPEED`,
toward the middle of its range, in PVT segments of `SEGMENT_S`. The arm's answer is read over Modbus only:
joint 6's angle and speed (registers 7013 and 7913), sampled as fast as the link answers.
"""

from __future__ import annotations

import math
import time
from typing import NamedTuple

import numpy as np

from ..errors import HardwareError
from ..hardware.modbus_link import ModbusLink
from ..hardware.registers import registers_to_floats
from ..hardware.tm_listen import ListenNodeLeft, TmListenClient
from ..hardware.tm_script import PVT_ENTER, PVT_EXIT, pvt_point_lines, queue_tag_line
from ..hardware.tm_state import DI_ERROR, DI_ESTOP, DI_PROJECT_RUNNING, REG_JOINT_ANGLES, REG_JOINT_SPEEDS

ROLL_SPEED = math.radians(3.0)  # joint 6 cruise [rad/s]: 0.3 deg per segment
SEGMENT_S = 0.1  # PVT segment [s]: long enough for the arm to show a stop between two packets
KEEPALIVE_TAG = 15  # the tag of TMSCT keep-alive packets (QueueTag: accepted in and out of PVT mode)
KEEPALIVE_S = 0.02  # packet period while the probe keeps the node alive [s]
REST_RATIO = 0.05  # joint 6 slower than this fraction of ROLL_SPEED: at rest


class Sample(NamedTuple):
    """Joint 6 at one Modbus read: monotonic time [s], angle [rad], speed [rad/s]."""

    t: float
    q6: float
    v6: float


class Probe:
    """The listen node and the Modbus table of one controller, with the moves and reads commissioning needs."""

    def __init__(self, host: str, tm_port: int, modbus_port: int, unit: int, limits: tuple[float, float],
                 dt_unit: str = "s") -> None:
        self.listen = TmListenClient(host, tm_port, timeout_s=1.0)
        self.modbus = ModbusLink.tcp(host, modbus_port, 0.5, "TM Modbus")
        self.unit, self.limits, self.dt_unit = unit, limits, dt_unit
        self.tmsta_alive = False  # TMSTA counts as data for the node: keep-alives may be status queries
        self._next_beat = 0.0
        self._tag = 0

    def connect(self) -> None:
        """Open both links; the robot must be in its listen node, without error or E-stop."""
        self.listen.connect()
        self.modbus.connect()
        self.check_status()

    def close(self) -> None:
        self.listen.close()
        self.modbus.close()

    # ------------------------------------------------------------------ Modbus
    def check_status(self) -> None:
        """Raise HardwareError naming the flag if the robot is in error, E-stopped or its project is stopped.

        One address per read: whether the block read is accepted is one of the things measured.
        """
        flags = {a: self.modbus.read_discrete(a, 1, self.unit)[0] for a in (DI_ERROR, DI_PROJECT_RUNNING, DI_ESTOP)}
        where = f"TM Modbus {self.modbus.endpoint}"
        if flags[DI_ESTOP]:
            raise HardwareError(f"{where}: E-stop pressed (input {DI_ESTOP}); release it and restart the project")
        if flags[DI_ERROR]:
            raise HardwareError(f"{where}: robot in error (input {DI_ERROR}); clear it in TMflow")
        if not flags[DI_PROJECT_RUNNING]:
            raise HardwareError(f"{where}: project not running (input {DI_PROJECT_RUNNING}); start it in TMflow")

    def joints(self) -> np.ndarray:
        """q1..q6 [rad]."""
        regs = self.modbus.read_input(REG_JOINT_ANGLES, 12, self.unit)
        return np.radians(registers_to_floats(regs, 6, f"TM Modbus {self.modbus.endpoint} register {REG_JOINT_ANGLES}"))

    def sample(self) -> Sample:
        """Joint 6's angle and speed now."""
        t = time.monotonic()
        q = self.modbus.read_input(REG_JOINT_ANGLES + 10, 2, self.unit)
        v = self.modbus.read_input(REG_JOINT_SPEEDS + 10, 2, self.unit)
        where = f"TM Modbus {self.modbus.endpoint} register"
        return Sample(t, math.radians(registers_to_floats(q, 1, f"{where} {REG_JOINT_ANGLES + 10}")[0]),
                      math.radians(registers_to_floats(v, 1, f"{where} {REG_JOINT_SPEEDS + 10}")[0]))

    # ------------------------------------------------------------------ listen node
    def new_tag(self) -> int:
        """A queue tag not used before in this commissioning (1..14; 15 is the keep-alive's)."""
        self._tag = self._tag % 14 + 1
        self.listen.tags_reached.discard(self._tag)  # a number used before: forget that it was reached then
        return self._tag

    def beat(self, force: bool = False) -> None:
        """Keep the node fed: a packet every KEEPALIVE_S (TMSTA 00 if status counts as data, else a TMSCT tag)."""
        now = time.monotonic()
        if force or now >= self._next_beat:
            if self.tmsta_alive:
                self.listen.send_heartbeat()
            else:
                self.listen.post_script([queue_tag_line(KEEPALIVE_TAG)])
            self._next_beat = now + KEEPALIVE_S
        self.listen.poll(0.0)
        self.listen.take_status()  # keep-alive answers; tags land in tags_reached

    def in_node(self, timeout_s: float = 3.0) -> None:
        """Wait until the project sits in its listen node again (it loops back after leaving)."""
        deadline = time.monotonic() + timeout_s
        while True:
            try:
                if self.listen.in_listen_mode():
                    return
            except ListenNodeLeft:
                pass
            if time.monotonic() > deadline:
                raise HardwareError(f"TM listen node {self.listen.endpoint}: not back in the listen node within "
                                    f"{timeout_s:g} s (loop both exits of the Listen node back into it)")
            time.sleep(0.02)

    def script(self, lines: list[str]) -> str:
        """Send a script without waiting; its ID (the reply is checked by `reply`)."""
        return self.listen.post_script(lines)

    def reply(self, sid: str) -> bool | None:
        """Whether script `sid` was accepted (OK); None if its reply has not come yet."""
        self.listen.poll(0.0)
        try:
            return None if self.listen.check_reply(sid, []) is None else True
        except HardwareError as exc:
            if "rejected" in str(exc):
                return False
            raise

    # ------------------------------------------------------------------ joint-6 moves
    def direction(self) -> float:
        """+1 or -1: toward the middle of joint 6's range from where it is."""
        lo, hi = self.limits
        return 1.0 if self.joints()[5] <= 0.5 * (lo + hi) else -1.0

    def roll_packets(self, sizes: list[int], tag: int | None = None) -> list[list[str]]:
        """Scripts of one joint-6 roll at ROLL_SPEED: packets of `sizes` PVT points, rest to rest, PVTEnter in
        the first, PVTExit (and `tag`) in the last. The first segment accelerates, the last decelerates."""
        q0 = self.joints()
        n = sum(sizes)
        v = self.direction() * ROLL_SPEED
        t = np.arange(1, n + 1) * SEGMENT_S
        q = np.tile(q0, (n, 1))
        qd = np.zeros((n, 6))
        q[:, 5] += v * (t - 0.5 * SEGMENT_S)  # constant acceleration v / h in the first segment, then cruise
        q[-1, 5] = q[-2, 5] + 0.5 * v * SEGMENT_S if n > 1 else q0[5] + 0.5 * v * SEGMENT_S
        qd[:-1, 5] = v  # and constant deceleration to rest in the last
        lines = pvt_point_lines(q, qd, np.full(n, SEGMENT_S), self.dt_unit)
        out, k = [], 0
        for i, size in enumerate(sizes):
            chunk = lines[k : k + size]
            k += size
            head = [PVT_ENTER] if i == 0 else []
            tail = [PVT_EXIT] + ([queue_tag_line(tag)] if tag is not None else []) if i == len(sizes) - 1 else []
            out.append(head + chunk + tail)
        return out

    def send_all(self, scripts: list[list[str]]) -> float:
        """Send the scripts back to back; raise if one is rejected. Returns the time the last one went out
        (taken just before it is sent, so intervals from it are never under-reported)."""
        sids = [self.script(s) for s in scripts[:-1]]
        t_last = time.monotonic()
        sids.append(self.script(scripts[-1]))
        deadline = t_last + 2.0
        pending = list(sids)
        while pending:
            ok = self.reply(pending[0])
            if ok is False:
                raise HardwareError(f"TM listen node {self.listen.endpoint}: a joint-6 PVT script was rejected")
            if ok:
                pending.pop(0)
            elif time.monotonic() > deadline:
                raise HardwareError(f"TM listen node {self.listen.endpoint}: no reply to a PVT script within 2 s")
            else:
                self.listen.poll(0.005)
        return t_last

    def watch(self, until: float, keep_alive: bool = True, stop_at_rest: bool = False) -> list[Sample]:
        """Sample joint 6 until monotonic time `until` (keeping the node fed unless told not to); with
        stop_at_rest, end early once the arm has moved and is at rest again for 50 ms."""
        out: list[Sample] = []
        moved, rest_since = False, None
        while time.monotonic() < until:
            if keep_alive:
                self.beat()
            else:
                self.listen.poll(0.0)
            s = self.sample()
            out.append(s)
            moving = abs(s.v6) > REST_RATIO * ROLL_SPEED
            moved = moved or moving
            rest_since = None if moving else (rest_since if rest_since is not None else s.t)
            if stop_at_rest and moved and rest_since is not None and s.t - rest_since >= 0.05:
                break
        return out


def has_dip(samples: list[Sample], high: float = 0.6, drop: float = 0.7, back: float = 0.9) -> bool:
    """Whether joint 6's speed, once above `high` x ROLL_SPEED, fell below `drop` x its peak so far and came
    back to `back` x that peak: the arm slowed toward rest between two packets instead of rolling through.

    A roll that joins its packets has one hump (up, cruise, down); one that stops between them has two.
    The servo loop smooths the stop, so the test is relative to the peak, not a speed near zero.
    """
    peak, dipped = 0.0, False
    for s in samples:
        r = abs(s.v6) / ROLL_SPEED
        if not dipped:
            peak = max(peak, r)
            dipped = peak >= high and r < drop * peak
        elif r >= back * peak:
            return True
    return False


def rest_time(samples: list[Sample]) -> float | None:
    """Monotonic time the arm came to rest after its last motion (None if it never moved or still moves)."""
    last_moving = None
    for i, s in enumerate(samples):
        if abs(s.v6) > REST_RATIO * ROLL_SPEED:
            last_moving = i
    if last_moving is None or last_moving == len(samples) - 1:
        return None
    return samples[last_moving + 1].t
